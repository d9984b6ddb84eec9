//! The core's tangential-history option reproduces each engine's convention (issue 6): with
//! `rotate` the core follows YADE, with `project` LIGGGHTS, and each setting matches its engine
//! better than the other. Live: needs YADE and LIGGGHTS (CI installs both; elsewhere the test
//! says loudly that it did not run).

use crossdem::adapters::AdapterOptions;
use crossdem::run::{run, Engine, RunOptions};
use crossdem::scene::{self, HistoryUpdate};
use crossdem::trace::Trace;
use crossdem::Error;
use std::path::Path;

fn scene_with(history: HistoryUpdate, tangential_speed: f64) -> scene::Setup {
    let p = Path::new("tests/scenes/oblique-slide.toml");
    let mut f = scene::parse_file(&std::fs::read_to_string(p).unwrap(), p).unwrap();
    f.conventions.tangential_history = history;
    f.spheres[1].velocity[1] = tangential_speed;
    scene::validate(f, p).unwrap()
}

fn trace(s: &scene::Setup, engine: Engine) -> Option<Trace> {
    let opts = RunOptions {
        adapter: AdapterOptions::from_env(),
        ..Default::default()
    };
    match run(s, engine, &opts) {
        Ok(o) => Some(o.trace),
        Err(Error::EngineMissing { why, .. }) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must have {}: {why}",
                engine.name()
            );
            eprintln!(
                "!!! {} NOT FOUND, convention test not run: {why}",
                engine.name()
            );
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Largest relative difference of the final velocities and spins.
fn final_diff(a: &Trace, b: &Trace) -> f64 {
    let mut worst: f64 = 0.0;
    for s in &a.series {
        if !(s.name.starts_with("a.") || s.name.starts_with("b.")) {
            continue;
        }
        let x = *s.values.last().unwrap();
        let y = *b.get(&s.name).unwrap().last().unwrap();
        if x.abs() > 1e-9 {
            worst = worst.max((x - y).abs() / x.abs());
        }
    }
    worst
}

#[test]
fn each_history_setting_matches_its_engine_better_than_the_other() {
    // 3 m/s: gross sliding (oblique-slide); 0.2 m/s: the contact sticks (oblique-stick).
    for speed in [3.0, 0.2] {
        let project = scene_with(HistoryUpdate::Project, speed);
        let rotate = scene_with(HistoryUpdate::Rotate, speed);
        let core_p = trace(&project, Engine::Crossdem).unwrap();
        let core_r = trace(&rotate, Engine::Crossdem).unwrap();
        let (Some(yade), Some(lig)) = (
            trace(&rotate, Engine::Yade),
            trace(&project, Engine::Liggghts),
        ) else {
            return;
        };
        let switch = final_diff(&core_p, &core_r);
        let (yr, yp) = (final_diff(&core_r, &yade), final_diff(&core_p, &yade));
        let (lp, lr) = (final_diff(&core_p, &lig), final_diff(&core_r, &lig));
        eprintln!(
            "v_t = {speed} m/s: rotate vs project {switch:.2e}; YADE: rotate {yr:.2e}, project \
             {yp:.2e}; LIGGGHTS: project {lp:.2e}, rotate {lr:.2e}"
        );
        // The option makes a measurable difference (well above round-off)…
        assert!(
            switch > 1e-12,
            "switching the convention changed nothing: {switch:e}"
        );
        // …each setting is closer to its own engine than the other setting is…
        assert!(
            yr < yp,
            "YADE: rotate {yr:e} is not closer than project {yp:e}"
        );
        assert!(
            lp < lr,
            "LIGGGHTS: project {lp:e} is not closer than rotate {lr:e}"
        );
        // …and with the matching setting final velocities agree to 1e-8 relative (issue 6).
        assert!(yr < 1e-8 && lp < 1e-8, "yade {yr:e}, liggghts {lp:e}");
    }
}

/// rolling-plane cut to its first 60 steps (the rolling moment caps at step 46), every step
/// traced: the reduced scene that pinned LIGGGHTS' wall spin factor and both engines' step-0
/// rolling history.
fn rolling_start() -> scene::Setup {
    let p = Path::new("cases/rolling-plane.toml");
    let mut f = scene::parse_file(&std::fs::read_to_string(p).unwrap(), p).unwrap();
    f.time.duration = 6e-4;
    f.output.every = 1;
    f.tolerances.clear();
    scene::validate(f, p).unwrap()
}

/// The rolling-plane sphere's columns.
const BALL: &[&str] = &["ball.vx", "ball.wy", "ball.x"];

/// Largest difference of the named columns, each relative to b's largest |value|.
fn largest_rel(a: &Trace, b: &Trace, columns: &[&str]) -> f64 {
    let mut worst: f64 = 0.0;
    for name in columns {
        let (x, y) = (a.get(name).unwrap(), b.get(name).unwrap());
        let scale = y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (p, q) in x.iter().zip(y) {
            worst = worst.max((p - q).abs() / scale);
        }
    }
    worst
}

/// LIGGGHTS feeds a wall contact's rolling spring ω·(R − δ/2)/(R − δ) and applies its set-up
/// rolling increment without keeping it: the core matches to round-off with both, and loses
/// the match when either is switched to the other engine's choice.
#[test]
fn liggghts_rolling_needs_its_wall_spin_factor_and_setup_increment() {
    use scene::{HistoryAtStep0, WallRollingSpin};
    let Some(lig) = trace(&rolling_start(), Engine::Liggghts) else {
        return;
    };
    let core = |edit: &dyn Fn(&mut scene::Conventions)| {
        let mut s = rolling_start();
        s.conventions = crossdem::adapters::conventions_of(Engine::Liggghts, s.conventions)
            .map(|mut c| {
                edit(&mut c);
                c
            })
            .unwrap();
        trace(&s, Engine::Crossdem).unwrap()
    };
    let same = largest_rel(&core(&|_| {}), &lig, BALL);
    let plain_spin = largest_rel(
        &core(&|c| c.wall_rolling_spin = WallRollingSpin::Omega),
        &lig,
        BALL,
    );
    let stored = largest_rel(
        &core(&|c| c.history_at_step0 = HistoryAtStep0::Store),
        &lig,
        BALL,
    );
    eprintln!(
        "LIGGGHTS rolling start: as LIGGGHTS {same:.2e}, plain ω {plain_spin:.2e}, step-0 \
         history stored {stored:.2e}"
    );
    assert!(same < 1e-13, "{same:e}");
    assert!(plain_spin > 1e3 * same.max(1e-16), "{plain_spin:e}");
    assert!(stored > 1e3 * same.max(1e-16), "{stored:e}");
}

/// YADE stores the first rolling increment (CohFrictMat's incremental moment law): the core
/// matches with `history_at_step0 = store` and not without.
#[test]
fn yade_rolling_stores_its_first_increment() {
    use scene::HistoryAtStep0;
    let base = rolling_start();
    let Some(yade) = trace(&base, Engine::Yade) else {
        return;
    };
    let mut as_yade = base.clone();
    as_yade.conventions =
        crossdem::adapters::conventions_of(Engine::Yade, base.conventions).unwrap();
    let mut skip = as_yade.clone();
    skip.conventions.history_at_step0 = HistoryAtStep0::Skip;
    let same = largest_rel(&trace(&as_yade, Engine::Crossdem).unwrap(), &yade, BALL);
    let skipped = largest_rel(&trace(&skip, Engine::Crossdem).unwrap(), &yade, BALL);
    eprintln!("YADE rolling start: as YADE {same:.2e}, step-0 history skipped {skipped:.2e}");
    // YADE's first increment uses ω(−dt/2), the core's ω(0): 1.5e-11 of x's 6e-4 m range, and
    // six orders of magnitude below what the other step-0 setting gives.
    assert!(same < 1e-9, "{same:e}");
    assert!(skipped > 1e3 * same, "{skipped:e}");
}

/// rolling-pair for its first 0.3 s, every step traced: the normal turns on a three-dimensional
/// path, so LIGGGHTS' unturned epsd2 moment (`rolling_history = keep`) shows.
#[test]
fn liggghts_never_turns_its_rolling_moment() {
    use scene::RollingHistory;
    let p = Path::new("cases/rolling-pair.toml");
    let mut f = scene::parse_file(&std::fs::read_to_string(p).unwrap(), p).unwrap();
    f.time.duration = 0.3;
    f.tolerances.clear();
    let base = scene::validate(f, p).unwrap();
    let Some(lig) = trace(&base, Engine::Liggghts) else {
        return;
    };
    let mut kept = base.clone();
    kept.conventions =
        crossdem::adapters::conventions_of(Engine::Liggghts, base.conventions).unwrap();
    let mut turned = kept.clone();
    turned.conventions.rolling_history = RollingHistory::AsTangential;
    let rel = |s: &scene::Setup| {
        let t = trace(s, Engine::Crossdem).unwrap();
        largest_rel(&t, &lig, &["top.x", "top.y", "top.wy"])
    };
    let (same, other) = (rel(&kept), rel(&turned));
    eprintln!("rolling-pair, 0.3 s: moment kept {same:.2e}, turned with the frame {other:.2e}");
    assert!(same < 1e-13, "{same:e}");
    assert!(other > 1e3 * same.max(1e-16), "{other:e}");
}
