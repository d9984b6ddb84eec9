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
            (flat(&w.pos), flat(&w.vel), flat(&w.omega), flat(&w.force))
        })
    };
    assert_eq!(state(1), state(3));
}
