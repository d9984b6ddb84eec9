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
