//! The `mindlin_spring` convention reproduces LIGGGHTS' Hertz–Mindlin spring (issue 19): one
//! sphere of Chung & Ooi's test 4 at θ = 20°, where the contact sticks and micro-slips and the
//! tangential stiffness changes under a loaded spring, run by the core with `total` (LIGGGHTS'
//! `tangential history`) and with `incremental` (YADE's), and by LIGGGHTS live; and the same
//! sphere, and an elastic normal impact, by YADE's Mindlin law live. Needs LIGGGHTS and YADE
//! (CI installs both; elsewhere each test says loudly that it did not run).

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

/// [`SCENE`] as YADE can run it (its Mindlin law clamps the dashpot, so no tensile tail), under
/// YADE's conventions with the given spring.
fn yade_scene(spring: MindlinSpring) -> scene::Setup {
    let p = Path::new("hertz-oblique-20-yade.toml");
    let text = SCENE.replace("no_tension = false", "no_tension = true");
    let mut f = scene::parse_file(&text, p).unwrap();
    f.conventions = crossdem::adapters::yade::conventions(f.conventions);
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

/// YADE's Mindlin law is the core's Hertz law under `mindlin_spring = "incremental"`: the
/// sphere at θ = 20° (sticking, micro-slip and a loaded spring whose stiffness changes) follows
/// YADE to 1e-10 of each column, the total spring does not (≥ 1e-6). The bound is not 1e-14
/// because the plane is a YADE Box (the scene's R − δ/2 torque arm), whose δ is computed from a
/// centre BOX_HALF = 2 m away: 2e-16 m of δ ≈ 8e-6 m, measured ≤ 2.7e-12 here (s.wy).
#[test]
fn yade_mindlin_is_the_incremental_spring() {
    let incremental = yade_scene(MindlinSpring::Incremental);
    let total = yade_scene(MindlinSpring::Total);
    let (Some(y), Some(i), Some(t)) = (
        trace(&incremental, Engine::Yade),
        trace(&incremental, Engine::Crossdem),
        trace(&total, Engine::Crossdem),
    ) else {
        return;
    };
    for c in ["s.vx", "s.vz", "s.wy"] {
        let (di, dt) = (diff(&i, &y, c), diff(&t, &y, c));
        eprintln!("{c}: incremental {di:e}, total {dt:e} of the column's largest value");
        assert!(di < 1e-10, "{c}: incremental {di:e}");
        if c != "s.vz" {
            assert!(dt > 1e-6, "{c}: total {dt:e}");
        }
    }
}

/// The rigid plane is exact in YADE: an elastic Hertz impact on a frictionless plane (a YADE
/// Wall, with the rigid kno written into the interaction before the run) follows the core to
/// round-off, the force to 1e-14 of its peak.
#[test]
fn yade_rigid_plane_is_exact() {
    let p = Path::new("hertz-normal-yade.toml");
    let text = SCENE
        .replace("tangential = { model = \"mindlin\", mu = 0.092 }\n", "")
        .replace(
            "damping = { model = \"restitution\", e = 0.98, rule = \"liggghts\" }\n",
            "",
        )
        .replace(
            "velocity = [1.3338666, 0.0, -3.6647857]",
            "velocity = [0.0, 0.0, -3.9]",
        )
        .replace("\"vx\", \"vz\", \"wy\"", "\"vz\", \"fz\"");
    let f = scene::parse_file(&text, p).unwrap();
    let s = scene::validate(f, p).unwrap();
    let (Some(y), Some(c)) = (trace(&s, Engine::Yade), trace(&s, Engine::Crossdem)) else {
        return;
    };
    for col in ["s.vz", "s.fz"] {
        let d = diff(&c, &y, col);
        eprintln!("{col}: {d:e} of the column's largest value");
        assert!(d < 1e-13, "{col}: {d:e}");
    }
}

/// The s45 sphere of chung-ooi-4-alumina-yade's sweep (clamped, so no tensile tail) with the
/// damping given or taken out, at step `dt`: the core's miss of the rigid-body sliding rule.
fn sliding_miss(damped: bool, dt: f64) -> f64 {
    let p = Path::new("hertz-oblique-45.toml");
    let mut text = SCENE
        .replace("no_tension = false", "no_tension = true")
        .replace(
            "velocity = [1.3338666, 0.0, -3.6647857]",
            "velocity = [2.7577164466275352, 0.0, -2.7577164466275357]",
        )
        .replace(
            "[output]",
            "[summary]\nkind = \"sweep\"\nplane = \"floor\"\n[output]",
        );
    if !damped {
        text = text.replace(
            "damping = { model = \"restitution\", e = 0.98, rule = \"liggghts\" }\n",
            "",
        );
    }
    let mut f = scene::parse_file(&text, p).unwrap();
    f.time.dt = Some(dt);
    let s = scene::validate(f, p).unwrap();
    let t = trace(&s, Engine::Crossdem).unwrap();
    let m = crossdem::summary::summarize(&t, s.summary.as_ref(), s.dt);
    m["sliding_rule_max_err"].unwrap()
}

/// docs/hertz.md, "Test 4 in gross sliding": an undamped Hertz–Mindlin contact slides at every
/// step and meets v_t' = v_t − μ(1 + e)·v_n to round-off; a damped one sticks for its first
/// ~8 ns, where the dashpot's c_n·δ^(1/4)·δ̇ is most of f_n and the spring k_t·|s| ∝ √δ·|s| is
/// still below μ·|f_n|, and the tangential dashpot added on top (≈ 10·μ·|f_n|) leaves v_t' below
/// the rule by a miss that lasts a fixed time, so halving dt does not halve it (measured
/// 2.90e-5 and 2.75e-5 m/s at dt = 2e-9 and 1e-9).
#[test]
fn a_damped_hertz_contact_sticks_at_its_start_and_misses_the_sliding_rule() {
    assert!(sliding_miss(false, 2e-9) < 1e-12);
    let (coarse, fine) = (sliding_miss(true, 2e-9), sliding_miss(true, 1e-9));
    assert!((2e-5..4e-5).contains(&coarse), "{coarse}");
    assert!((0.8..1.25).contains(&(fine / coarse)), "{coarse} {fine}");
}
