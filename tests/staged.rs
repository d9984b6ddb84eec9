//! Staged specimens (issue 7) in YADE and LIGGGHTS against the core, step by step, on a
//! 27-sphere specimen short enough not to be chaotic yet (`tests/scenes/staged.toml`): the same
//! servo law, the same stage ends (consolidation by its time, compression by its strain), the
//! same wall forces and box. Live where the engines are installed; in CI they must be (a
//! missing engine fails instead of skipping), elsewhere the test says loudly what it skipped.

use crossdem::adapters::{liggghts, yade, AdapterOptions};
use crossdem::compare::align;
use crossdem::run::{run_core_as, Engine, RunOptions};
use crossdem::scene::{self, Setup};
use crossdem::trace::Trace;
use std::path::Path;

mod common;
use common::in_ci;

fn scene(edit: impl FnOnce(&mut scene::SceneFile)) -> Setup {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/staged.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut f = scene::parse_file(&text, &path).unwrap();
    edit(&mut f);
    scene::validate(f, &path).unwrap()
}

/// The engine's trace, or `None` (loudly) where it is not installed outside CI.
fn engine_trace(setup: &Setup, engine: Engine) -> Option<Trace> {
    let opts = AdapterOptions::from_env();
    let run = match engine {
        Engine::Yade => yade::run(setup, &opts),
        Engine::Liggghts => liggghts::run(setup, &opts),
        _ => unreachable!(),
    };
    match run {
        Ok(r) => Some(r.trace),
        Err(crossdem::Error::EngineMissing { why, .. }) => {
            assert!(!in_ci(), "CI must have {}: {why}", engine.name());
            eprintln!(
                "!!! {} NOT FOUND: staged specimen not compared ({why})",
                engine.name()
            );
            None
        }
        Err(e) => panic!("{} run of the staged specimen failed: {e}", engine.name()),
    }
}

/// The largest |Δ| of each shared column over rows with t ≤ `until`, relative to the column's
/// largest value; asserts it is within `rel`, and that both traces switch stages on the same
/// rows.
fn assert_step_by_step(label: &str, core: &Trace, other: &Trace, until: f64, rel: f64) {
    let al = align(core, other);
    assert!(!al.interpolated(), "{label}: output rows do not line up");
    let (Some(sc), Some(so)) = (core.get("stage"), other.get("stage")) else {
        panic!("{label}: no stage column");
    };
    let t = core.get("t").unwrap();
    for &(i, j) in &al.pairs {
        assert_eq!(sc[i], so[j], "{label}: stage differs at t = {}", t[i]);
    }
    assert_eq!(
        core.len(),
        other.len(),
        "{label}: the runs end on different rows"
    );
    for name in other.names() {
        if name == "t" || name == "stage" {
            continue;
        }
        let (Some(a), Some(b)) = (core.get(name), other.get(name)) else {
            continue;
        };
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = al
            .pairs
            .iter()
            .filter(|&&(i, _)| t[i] <= until)
            .map(|&(i, j)| (a[i] - b[j]).abs())
            .fold(0.0f64, f64::max);
        eprintln!("{label}: {name}: max |Δ| = {worst:.3e} of {scale:.3e}");
        assert!(
            worst <= rel * scale,
            "{label}: {name} differs by {worst:e}, more than {rel:e} of its largest value {scale:e}"
        );
    }
}

/// The specimen consolidated without friction (stage 0 sets the grains' μ = 0, so no spring
/// holds a sphere while the servo packs them), then compressed with the rule's μ = 0.75 back.
fn consolidated_without_friction(f: &mut scene::SceneFile) {
    f.stages[0].contacts = vec![scene::format::StageContactSpec {
        between: ["grain".into(), "grain".into()],
        mu: 0.0,
    }];
}

#[test]
fn yade_takes_each_stages_friction_step_by_step_with_the_core() {
    let setup = scene(consolidated_without_friction);
    let Some(y) = engine_trace(&setup, Engine::Yade) else {
        return;
    };
    let (core, _) = run_core_as(&setup, Engine::Yade, &RunOptions::default()).unwrap();
    // Measured 2e-11 of a column's largest value over both stages (μ = 0, then 0.75 set on
    // the materials and every interaction at the stage start): the round-off of the run with
    // one friction, so the same 1e-9.
    assert_step_by_step(
        "staged, μ = 0 then 0.75: crossdem@yade vs YADE",
        &core,
        &y,
        f64::INFINITY,
        1e-9,
    );
}

#[test]
fn liggghts_takes_each_stages_friction_with_its_set_up() {
    let setup = scene(consolidated_without_friction);
    let Some(l) = engine_trace(&setup, Engine::Liggghts) else {
        return;
    };
    let (core, _) = run_core_as(&setup, Engine::Liggghts, &RunOptions::default()).unwrap();
    // μ = 0 is read at step 0's set-up, μ = 0.75 at the compression's `run 0` set-up, whose
    // force evaluation the deck gives the half-step velocities: measured 2.6e-12 of a
    // column's largest value through the change, up to t = 0.115 s. Between 0.115 and 0.12 s
    // LIGGGHTS' spin energy jumps by 5e-5 relative while the wall forces stay, the
    // neighbour-list event of the frictional specimen below; so the comparison stops there.
    assert_step_by_step(
        "staged, μ = 0 then 0.75: crossdem@liggghts vs LIGGGHTS",
        &core,
        &l,
        0.115,
        1e-8,
    );
}

#[test]
fn yade_runs_the_stages_step_by_step_with_the_core() {
    let setup = scene(|_| {});
    let Some(y) = engine_trace(&setup, Engine::Yade) else {
        return;
    };
    let (core, _) = run_core_as(&setup, Engine::Yade, &RunOptions::default()).unwrap();
    // Both stages and the whole run (0.125 s): measured 1.6e-12 of a column's largest value,
    // the rounding of two evaluation orders grown by the contacts; 1e-9 leaves room for a
    // compiler's different rounding and fails on any change of law, servo or stage logic.
    assert_step_by_step(
        "staged: crossdem@yade vs YADE",
        &core,
        &y,
        f64::INFINITY,
        1e-9,
    );
}

#[test]
fn liggghts_runs_the_stages_step_by_step_with_the_core_without_friction() {
    // Frictionless spheres: measured 1.9e-10 over the whole run. With friction LIGGGHTS leaves
    // the core at one step (see the next test), so the stage logic, the mesh walls and the
    // servo are held here, on the normal law alone.
    let setup = scene(|f| f.contacts[0].tangential = scene::format::TangentialSpec::None);
    let Some(l) = engine_trace(&setup, Engine::Liggghts) else {
        return;
    };
    let (core, _) = run_core_as(&setup, Engine::Liggghts, &RunOptions::default()).unwrap();
    assert_step_by_step(
        "staged, frictionless: crossdem@liggghts vs LIGGGHTS",
        &core,
        &l,
        f64::INFINITY,
        1e-8,
    );
}

#[test]
fn liggghts_agrees_with_friction_until_its_neighbour_list_event() {
    // With friction the two agree to 1e-12 until t = 0.0295 s (step 295), where LIGGGHTS' spin
    // energy jumps by 2e-4 relative while no wall force moves. Frictionless the jump is gone,
    // and with a neighbour skin of 0.2 m instead of 0.2·r_min it comes at step 232 instead:
    // LIGGGHTS' frictional trajectory depends on its neighbour-list skin, the core's does not
    // depend on its broad phase. So the comparison stops at 0.025 s (output every 50 steps).
    let setup = scene(|_| {});
    let Some(l) = engine_trace(&setup, Engine::Liggghts) else {
        return;
    };
    let (core, _) = run_core_as(&setup, Engine::Liggghts, &RunOptions::default()).unwrap();
    let al = align(&core, &l);
    let t = core.get("t").unwrap();
    for name in ["e_kin_rot", "mean_speed", "bottom.fn", "box_x"] {
        let (a, b) = (core.get(name).unwrap(), l.get(name).unwrap());
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = al
            .pairs
            .iter()
            .filter(|&&(i, _)| t[i] <= 0.025)
            .map(|&(i, j)| (a[i] - b[j]).abs())
            .fold(0.0f64, f64::max);
        assert!(
            worst <= 1e-10 * scale,
            "staged: {name} differs by {worst:e} before the event (of {scale:e})"
        );
    }
}
