//! The specimen box and its stages (issue 7, core side): moving walls, the servo law, the
//! measurements, and the energy the walls feed in.

use crossdem::run::{run_core, RunOptions};
use crossdem::scene;
use std::path::Path;

const BOX: &str = r#"
version = 1
name = "squeeze"

[time]
dt = 1e-5
duration = 1.0

[[materials]]
name = "grain"
density = 2600.0

[[materials]]
name = "wall"

[[contacts]]
between = ["grain", "wall"]
normal = { model = "linear", kn = 1e7 }
# Damped, so that the servo test can come to rest; the energy test books the dissipation.
damping = { model = "ratio", zeta = 0.2 }

[[spheres]]
name = "ball"
material = "grain"
radius = 0.5
position = [0.5, 0.5, 0.5]

[[planes]]
name = "left"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]

[[planes]]
name = "right"
material = "wall"
point = [1.0, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]

[[planes]]
name = "front"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]

[[planes]]
name = "back"
material = "wall"
point = [0.0, 1.0, 0.0]
normal = [0.0, -1.0, 0.0]

[[planes]]
name = "bottom"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[planes]]
name = "top"
material = "wall"
point = [0.0, 0.0, 1.0]
normal = [0.0, 0.0, -1.0]

[specimen]
x = ["left", "right"]
y = ["front", "back"]
z = ["bottom", "top"]

[servo]
gain = 0.1
max_speed = 0.1

[output]
every = 100
track = [{ body = "ball", fields = ["z", "vz"] }]
"#;

fn setup(stages: &str) -> scene::Setup {
    let text = format!("{BOX}\n{stages}");
    scene::parse(&text, Path::new("squeeze.toml")).unwrap()
}

fn last(t: &crossdem::trace::Trace, k: &str) -> f64 {
    *t.get(k).unwrap().last().unwrap()
}

/// A sphere squeezed between a wall moving in at 0.1 m/s and a fixed one: the work the wall
/// does, booked by the trapezoid, is what the sphere stores (elastic + kinetic) or its dashpots
/// dissipate, to the integrator's O(dt²).
#[test]
fn a_moving_wall_feeds_in_the_energy_the_sphere_stores() {
    let s = setup(
        r#"
[[stages]]
name = "squeeze"
walls = { top = { velocity = 0.1 } }
until = { axial_strain = 0.002, max_time = 1.0 }
"#,
    );
    let (t, summary) = run_core(&s, &RunOptions::default()).unwrap();
    let work = last(&t, "e_wall_work");
    let total = last(&t, "e_total");
    let eps = last(&t, "eps11");
    eprintln!(
        "W = {work:.6} J, e_total = {total:.3e} J, ε11 = {eps:.6}, stages {:?}",
        summary.run.stages
    );
    assert!(summary.run.stages[0].converged);
    // 2 mm of travel (eps11 ≥ 0.002 of a 1 m box), stopped on the first step past it.
    assert!((0.002..0.002 + 1e-5).contains(&eps), "{eps}");
    assert!(work > 0.0);
    assert!(total.abs() < 1e-6 * work, "e_total {total:e} vs W {work:e}");
}

/// Servo-controlled, the top wall comes to rest where the sphere pushes back with the target
/// stress, and the (damped) sphere at rest between the z walls carries the same stress on both:
/// the mean wall stress is the target and the Love–Weber stress of its contacts agrees.
#[test]
fn the_servo_settles_the_wall_on_its_target_stress() {
    let s = setup(
        r#"
[[stages]]
name = "load"
walls = { top = { stress = 2e4 } }
until = { stress_tolerance = 1e-4, mean_speed_below = 1e-5, max_time = 1.0 }
"#,
    );
    let (t, summary) = run_core(&s, &RunOptions::default()).unwrap();
    let sz = last(&t, "sigma_zz");
    eprintln!(
        "σ_zz = {sz:.3} Pa (target 2e4), top at ε = {:.6}, Love–Weber {:.3} Pa, stages {:?}",
        last(&t, "eps11"),
        last(&t, "lw_zz"),
        summary.run.stages
    );
    assert!(summary.run.stages[0].converged, "{:?}", summary.run.stages);
    assert!((sz - 2e4).abs() <= 1e-4 * 2e4, "{sz}");
    // The ball sits at rest between the two z walls: its contact stresses are the walls'
    // (the box volume here is what both divide by).
    let lw = last(&t, "lw_zz");
    // At rest the sphere's two forces are equal and opposite, so the identity is exact up to
    // the servo's residual speed (mean speed below 1e-5 m/s).
    assert!((lw - sz).abs() < 1e-6 * sz, "Love–Weber {lw} vs walls {sz}");
}

/// The scaled biaxial specimen (432 spheres) completes both stages, the consolidation by its
/// own conditions; σ1/σ3 peaks and softens; the void ratio contracts, then dilates; Love–Weber
/// matches the walls once consolidated.
#[test]
fn the_scaled_biaxial_specimen_consolidates_peaks_softens_and_dilates() {
    let s = crossdem::cases::load("biaxial-small").unwrap();
    let (_, summary) = run_core(&s, &RunOptions::default()).unwrap();
    let m = |k: &str| summary.metrics[k].unwrap();
    eprintln!("{:?}\n{:#?}", summary.run.stages, summary.metrics);
    assert!(summary.run.stages.iter().all(|st| st.converged));
    assert!(m("strain_end") >= 0.15);
    assert!(m("peak_ratio") > 1.5 && m("residual_over_peak") < 0.95);
    assert!(m("e_min_minus_e_start") < 0.0 && m("e_min_minus_e_end") < 0.0);
    assert!(m("love_weber_dev_consolidated") < 1e-3);
}

/// A stage's friction (issue 18): the biaxial specimen's preparation (cases/prep/), run with the
/// rule's μ = 0.75 and its consolidation stage setting μ = 0, is the committed preparation (the
/// rule's own μ = 0) bit for bit, so a stage's μ is exactly that rule's; a stage after it has the
/// rule's μ again and its tangential springs load.
#[test]
fn a_stage_without_friction_is_the_frictionless_rule_and_the_next_restores_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/prep/biaxial-small-prep.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let plain = scene::parse_file(&text, &path).unwrap();
    let mut f = plain.clone();
    match &mut f.contacts[0].tangential {
        scene::format::TangentialSpec::Spring { mu, .. } => {
            assert_eq!(*mu, 0.0, "the preparation is frictionless");
            *mu = 0.75;
        }
        other => panic!("grain–grain has a tangential spring, got {other:?}"),
    }
    f.stages[0].contacts = vec![scene::format::StageContactSpec {
        between: ["grain".into(), "grain".into()],
        mu: 0.0,
    }];
    let mut next = f.stages[0].clone();
    next.name = "friction".into();
    next.contacts.clear();
    // A stage with no condition ends at its first check: a strain it cannot reach in 0.5 s
    // keeps it going for that long.
    next.until = scene::format::UntilSpec {
        stress_tolerance: None,
        mean_speed_below: None,
        axial_strain: Some(0.5),
        max_time: 0.5,
    };
    f.stages.push(next);
    let frictionless = scene::validate(f.clone(), Path::new("mu0.toml")).unwrap();
    let (t, _) = run_core(&frictionless, &RunOptions::default()).unwrap();
    let (tp, _) = run_core(
        &scene::validate(plain, &path).unwrap(),
        &RunOptions::default(),
    )
    .unwrap();
    let stage = t.get("stage").unwrap().to_vec();
    let k = stage.iter().position(|&x| x >= 1.0).unwrap();
    for column in [
        "void_ratio",
        "sigma_xx",
        "sigma_yy",
        "sigma_zz",
        "mean_speed",
        "box_z",
    ] {
        let (a, b) = (t.get(column).unwrap(), tp.get(column).unwrap());
        assert!(
            a[..k]
                .iter()
                .zip(b)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{column}: the stage's μ = 0 differs from the rule's"
        );
    }
    let el_t = t.get("e_el_tangential").unwrap();
    assert!(
        el_t[..k].iter().all(|&e| e == 0.0),
        "no tangential spring loads at μ = 0"
    );
    assert!(
        el_t[k + 1..].iter().any(|&e| e > 0.0),
        "the next stage restores μ"
    );
    assert!(stage[k..].iter().all(|&x| x >= 1.0));
    // The committed packing's void ratio (cases/packings/README.md): dense, well below 1.
    let e0 = t.get("void_ratio").unwrap()[k];
    assert!(
        e0 < 0.76,
        "void ratio {e0} at the end of the frictionless consolidation"
    );

    // Both engines take a stage's friction (docs/engines.md, "Per-stage friction"; held to the
    // core step by step in tests/staged.rs): their scripts and decks set it.
    for (engine, set_by) in [
        (crossdem::run::Engine::Yade, "tangensOfFrictionAngle"),
        (crossdem::run::Engine::Liggghts, "coefficientFriction"),
    ] {
        let g = crossdem::adapters::generate(&frictionless, engine)
            .unwrap_or_else(|e| panic!("{engine:?}: {e}"));
        assert!(
            g.main().contains(set_by),
            "{engine:?} does not set {set_by}"
        );
    }
    // A bad override is a scene error naming its field.
    for (mat, mu, field) in [
        ("sand", 0.0, "stages[0].contacts[0].between[0]"),
        ("grain", -1.0, "stages[0].contacts[0].mu"),
        ("grain", f64::NAN, "stages[0].contacts[0].mu"),
    ] {
        let mut g = f.clone();
        g.stages[0].contacts[0].between[0] = mat.into();
        g.stages[0].contacts[0].mu = mu;
        let e = scene::validate(g, Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{e}");
    }
}
