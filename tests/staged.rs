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
    // The frictionless consolidation (μ = 0 read at step 0's set-up) to round-off: measured
    // 0 difference above 1e-9 before t = 0.1 s, as the frictionless specimen above.
    let end = setup.stages[0].until.max_time;
    assert_step_by_step(
        "staged, μ = 0 stage: crossdem@liggghts vs LIGGGHTS",
        &core,
        &l,
        end,
        1e-8,
    );
    // After it the deck's `run 0` set-up reads μ = 0.75 back, and its re-evaluation of the
    // forces at the stage start moves LIGGGHTS off the core: measured 2.7e-4 of the largest
    // wall force and 4.6e-5 of the spin energy, and a `run 0` alone, with no μ change and no
    // friction, moves the wall forces by 2e-2 (docs/engines.md). The test that μ was taken
    // is that LIGGGHTS stays far closer to the core with μ restored than to the core with
    // μ = 0 kept, which leaves it by 0.15–0.67 of these columns' largest values (by all of
    // the spin energy, which frictionless spheres never get).
    let (kept, _) = run_core_as(
        &scene(|f| {
            consolidated_without_friction(f);
            f.stages[1].contacts = f.stages[0].contacts.clone();
        }),
        Engine::Liggghts,
        &RunOptions::default(),
    )
    .unwrap();
    let al = align(&core, &l);
    let rel = |a: &Trace, name: &str| {
        let (x, y) = (a.get(name).unwrap(), l.get(name).unwrap());
        let scale = core
            .get(name)
            .unwrap()
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        al.pairs
            .iter()
            .map(|&(i, j)| (x[i] - y[j]).abs())
            .fold(0.0f64, f64::max)
            / scale
    };
    for name in ["e_kin_rot", "bottom.fn", "top.fn", "mean_speed"] {
        let (restored, not) = (rel(&core, name), rel(&kept, name));
        eprintln!(
            "staged μ: {name}: LIGGGHTS vs core {restored:.3e}, vs core with μ = 0 kept {not:.3e}"
        );
        // 1e-3: about four times the measured 2.7e-4, the set-up's kick grown over the
        // compression's steps; 100 times that still lies below what keeping μ = 0 gives.
        assert!(
            restored <= 1e-3,
            "{name}: LIGGGHTS leaves the core by {restored:e}"
        );
        assert!(
            not > 100.0 * restored,
            "{name}: LIGGGHTS is as close to μ = 0 kept ({not:e})"
        );
    }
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
