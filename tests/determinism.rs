//! Contract: the core's results are bit-identical for any rayon pool size (rapier's contract
//! test). The scene has every slot on and more spheres than one broad-phase chunk.

use crossdem::dem::World;
use crossdem::run::{run_core, RunOptions};
use crossdem::scene;
use std::path::Path;

fn granular() -> scene::Setup {
    scene::load(Path::new("tests/scenes/granular.toml")).unwrap()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn trace_with(s: &scene::Setup, threads: usize) -> crossdem::trace::Trace {
    let opts = RunOptions {
        threads: Some(threads),
        ..Default::default()
    };
    run_core(s, &opts).unwrap().0
}

#[test]
fn traces_are_bit_identical_with_1_and_2_threads() {
    let s = granular();
    let (a, b) = (trace_with(&s, 1), trace_with(&s, 2));
    assert!(a.len() > 10);
    for (sa, sb) in a.series.iter().zip(&b.series) {
        assert_eq!(
            bits(&sa.values),
            bits(&sb.values),
            "column {} differs",
            sa.name
        );
    }
    // And the canonical stack, through the same path the CLI takes.
    let s = crossdem::cases::load("stack9").unwrap();
    assert_eq!(trace_with(&s, 1), trace_with(&s, 2));
}

#[test]
fn every_sphere_state_is_bit_identical_with_1_and_3_threads() {
    let s = granular();
    let state = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut w = World::new(&s).unwrap();
            for _ in 0..300 {
                w.step().unwrap();
            }
            assert!(w.contact_count() > 100, "the scene must have contacts");
            let flat = |v: &[nalgebra::Vector3<f64>]| -> Vec<u64> {
                v.iter()
                    .flat_map(|x| x.iter().map(|c| c.to_bits()))
                    .collect()
            };
            (
                flat(&w.positions()),
                flat(&w.velocities()),
                flat(&w.spins()),
                flat(&w.forces()),
            )
        })
    };
    assert_eq!(state(1), state(3));
}

/// The core keeps its spheres in an order of their positions (`broad::cell_order`), so the
/// same spheres listed in another order run the same bits: every sphere's state after 300
/// steps of the granular box, listed reversed and interleaved, is its state listed as written.
#[test]
fn the_same_spheres_listed_in_another_order_run_the_same_bits() {
    let s = granular();
    let n = s.spheres.len();
    // Sphere k of the relisted scene is sphere from[k] of the scene as written.
    let from: Vec<usize> = (0..n).map(|k| (k * 389 + 17) % n).collect();
    assert!(
        !n.is_multiple_of(389),
        "389 must be prime to the count for a permutation"
    );
    let mut relisted = s.clone();
    relisted.spheres = from.iter().map(|&i| s.spheres[i].clone()).collect();
    let run = |s: &scene::Setup| {
        let mut w = World::new(s).unwrap();
        for _ in 0..300 {
            w.step().unwrap();
        }
        w
    };
    let (mut a, mut b) = (run(&s), run(&relisted));
    assert!(a.contact_count() > 100, "the scene must have contacts");
    for (k, &i) in from.iter().enumerate() {
        assert_eq!(a.sphere(i), b.sphere(k), "sphere {i} (listed {k})");
    }
    let (ea, eb) = (a.energy(), b.energy());
    assert_eq!(format!("{ea:?}"), format!("{eb:?}"));
}

/// What the world gives out names spheres by the scene's index, not by the core's order: a
/// scene that lists a far sphere first and the touching pair top before bottom (so that the
/// core's order is the reverse of the scene's) probes the pair as spheres 1 and 2, and its
/// contact state and its sphere states are theirs.
#[test]
fn probes_and_states_name_the_scene_s_spheres_whatever_the_core_s_order() {
    use crossdem::scene::Body;
    let text = r#"
version = 1
name = "relisted"
description = "three spheres, listed top first"
gravity = [0.0, 0.0, 0.0]
[time]
dt = 1e-5
duration = 1e-4
[[materials]]
name = "grain"
density = 2600.0
[[contacts]]
between = ["grain", "grain"]
normal = { model = "linear", kn = 1e6 }
damping = { model = "none" }
[[spheres]]
name = "far"
material = "grain"
radius = 0.5
position = [0.0, 0.0, 10.0]
[[spheres]]
name = "top"
material = "grain"
radius = 0.4
position = [0.0, 0.0, 0.8999999]
[[spheres]]
name = "bottom"
material = "grain"
radius = 0.5
position = [0.0, 0.0, 0.0]
"#;
    let s = scene::parse(text, Path::new("relisted.toml")).unwrap();
    let w = World::new(&s).unwrap();
    let probes = w.probe();
    assert_eq!(probes.len(), 1, "{probes:?}");
    let mut pair = [probes[0].a, probes[0].b];
    pair.sort_by_key(|b| format!("{b:?}"));
    assert_eq!(pair, [Body::Sphere(1), Body::Sphere(2)]);
    // 0.4 + 0.5 − 0.8999999 of overlap (within the start's tolerance), between the scene's
    // spheres 1 and 2.
    let c = w.contact_state(Body::Sphere(1), Body::Sphere(2));
    assert!((c.delta - 1e-7).abs() < 1e-15, "{c:?}");
    assert_eq!(w.sphere(1).radius, 0.4);
    assert_eq!(w.sphere(0).position.z, 10.0);
    // The spring pushes the top sphere up, the bottom one down.
    assert!(w.sphere(1).force.z > 0.0 && w.sphere(2).force.z < 0.0);
    assert_eq!(w.sphere(0).force.z, 0.0);
    let z: Vec<f64> = w.positions().iter().map(|p| p.z).collect();
    assert_eq!(z, [10.0, 0.8999999, 0.0]);
}
