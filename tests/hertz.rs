//! The `mindlin_spring` convention reproduces LIGGGHTS' Hertz–Mindlin spring (issue 19): one
//! sphere of Chung & Ooi's test 4 at θ = 20°, where the contact sticks and micro-slips and the
//! tangential stiffness changes under a loaded spring, run by the core with `total` (LIGGGHTS'
//! `tangential history`) and with `incremental` (YADE's), and by LIGGGHTS live. Needs LIGGGHTS
//! (CI installs it; elsewhere the test says loudly that it did not run).

use crossdem::adapters::AdapterOptions;
use crossdem::run::{run, Engine, RunOptions};
use crossdem::scene::{self, MindlinSpring};
use crossdem::trace::Trace;
use crossdem::Error;
use std::path::Path;

const SCENE: &str = r#"
version = 1
name = "hertz-oblique-20"
[time]
dt = 2e-9
duration = 1.2e-5
[[materials]]
name = "alumina"
density = 4000.0
young = 3.8e11
poisson = 0.23
[[materials]]
name = "wall"
[[contacts]]
between = ["alumina", "wall"]
normal = { model = "hertz" }
damping = { model = "restitution", e = 0.98, rule = "liggghts" }
tangential = { model = "mindlin", mu = 0.092 }
no_tension = false
[[planes]]
name = "floor"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[[spheres]]
name = "s"
material = "alumina"
radius = 0.0025
position = [0.0, 0.0, 0.002501]
velocity = [1.3338666, 0.0, -3.6647857]
[output]
every = 10
track = [{ body = "s", fields = ["vx", "vz", "wy"] }]
"#;

fn scene_with(spring: MindlinSpring) -> scene::Setup {
    let p = Path::new("hertz-oblique-20.toml");
    let mut f = scene::parse_file(SCENE, p).unwrap();
    f.conventions.mindlin_spring = spring;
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
                "!!! {} NOT FOUND, Hertz convention test not run: {why}",
                engine.name()
            );
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// Largest |Δ| of a column over the run, relative to its largest value.
fn diff(a: &Trace, b: &Trace, column: &str) -> f64 {
    let (x, y) = (a.get(column).unwrap(), b.get(column).unwrap());
    let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    x.iter()
        .zip(y)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn the_total_spring_is_liggghts_and_the_incremental_one_is_not() {
    let total = scene_with(MindlinSpring::Total);
    let incremental = scene_with(MindlinSpring::Incremental);
    let (Some(l), Some(t), Some(i)) = (
        trace(&total, Engine::Liggghts),
        trace(&total, Engine::Crossdem),
        trace(&incremental, Engine::Crossdem),
    ) else {
        return;
    };
    for c in ["s.vx", "s.wy"] {
        let (dt, di) = (diff(&t, &l, c), diff(&i, &l, c));
        eprintln!("{c}: total {dt:e}, incremental {di:e} of the column's largest value");
        assert!(dt < 1e-12, "{c}: total {dt:e}");
        assert!(di > 1e-6, "{c}: incremental {di:e}");
    }
}
