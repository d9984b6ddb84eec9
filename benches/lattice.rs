//! What the contact slots cost on the dense lattice (issue 15: "a normal-only scene pays nothing
//! for tangential/rolling slots it lacks").
//!
//! Scene: `cases/lattice.toml`, 6,750 touching spheres (d = 0.5 m) in a 15 × 15 × 30
//! simple-cubic lattice on a floor under gravity, k_n = 1e8 N/m, no damping, no clamp,
//! dt = 2e-5 s. The same packing runs under three sets of contact rules (both rules, sphere–sphere
//! and sphere–floor, edited alike on the parsed scene before validation):
//!
//! * `normal-only`: the case's rules without their tangential slot;
//! * `tangential`: the case as written (spring k_s = 2.5e7 N/m + Coulomb slider μ = 0.75);
//! * `tangential+rolling`: the case plus a rolling slot `{ model = "spring-slider", mu_r = 0.1 }`
//!   (k_r = k_s·R*²).
//!
//! Packing, untimed: the case as written runs 1,500 steps, until the compression wave from the
//! floor has reached the top layer, and its positions, velocities and spins start every
//! variant. It then carries 6,750 contacts (225 on the floor, 6,525 between vertical
//! neighbours; the horizontal neighbours stay at δ = 0 exactly and never touch), not the
//! ≈ 19k the case's comment counts from the geometry. In this symmetric lattice no contact
//! slides or rolls: the slots' work is their per-step evaluation, which is what this measures.
//!
//! Timed: `World::step` after 50 further warm-up steps of each variant's own world, on a rayon
//! pool of 1 and of 2 threads; throughput in particle-steps/s (`Throughput::Elements`, the
//! spheres).
//!
//! Measured with `cargo bench --bench lattice -- --measurement-time 10` (criterion medians;
//! the spread between runs is about ±10 %), at commit cbdf339 on the idle 2-core machine:
//!
//! | variant            | 1 thread                 | 2 threads |
//! |--------------------|--------------------------|-----------|
//! | normal-only        | 434 µs, 15.6 M p-steps/s | 294 µs    |
//! | tangential         | 522 µs, 12.9 M p-steps/s | 376 µs    |
//! | tangential+rolling | 626 µs, 10.8 M p-steps/s | 369 µs    |
//!
//! (At 5eb4c33, before the core's block/gather/inlining work, callgrind counted 5.98 M
//! instructions per step normal-only, 7.72 M with the tangential slot, 8.97 M with both, 90 %
//! of each difference in `law::evaluate`.)
//!
//! Per-contact memory: the core's contact record (private to `src/dem/world/`) is two `u32`
//! body indices, `PairParams`, `History` and an `Option<Box<_>>` for the accurate scheme. The
//! rolling history is boxed (8 B when absent); the tangential one is an inline `Option`, so a
//! normal-only contact still carries its bytes: the normal-only row pays no slot work, but some
//! storage (the bench prints the sizes of the public types).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use crossdem::contact::PairParams;
use crossdem::dem::law::History;
use crossdem::dem::World;
use crossdem::scene::format::{RollingSpec, TangentialSpec};
use crossdem::scene::{self, Setup};
use std::path::Path;

/// Steps that pack the lattice, untimed: the touching spheres all fall alike, so contacts
/// (δ > 0) form only as the compression wave from the floor climbs the columns; it reaches the
/// top layer after ≈ 1,200 steps (measured: 3,375 contacts at step 300, 6,750 from step 1,200).
const SETTLE_STEPS: usize = 1500;
/// Untimed steps of each variant's own world before its timing.
const WARM_UP: usize = 50;

/// The lattice scene with its contact rules edited by `edit`, validated.
fn variant(edit: impl Fn(&mut scene::format::ContactRuleSpec)) -> Setup {
    let case = crossdem::cases::find("lattice").expect("the lattice benchmark case");
    let path = Path::new(case.file);
    let mut file = scene::parse_file(case.text, path).expect("lattice scene");
    assert_eq!(
        file.contacts.len(),
        2,
        "lattice: grain–grain and grain–floor"
    );
    for rule in &mut file.contacts {
        edit(rule);
    }
    scene::validate(file, path).expect("lattice variant")
}

/// The three variants, all started from one packed state: the case as written run for
/// [`SETTLE_STEPS`], its positions, velocities and spins copied into every variant.
fn variants() -> Vec<(&'static str, Setup)> {
    let as_written = variant(|_| {});
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut w = pool.install(|| World::new(&as_written)).expect("world");
    for _ in 0..SETTLE_STEPS {
        pool.install(|| w.step()).expect("settling step");
    }
    let packed = |mut s: Setup| {
        for (i, sp) in s.spheres.iter_mut().enumerate() {
            let now = w.sphere(i);
            sp.position = now.position;
            sp.velocity = now.velocity;
            sp.spin = now.spin;
        }
        s
    };
    vec![
        (
            "normal-only",
            packed(variant(|r| r.tangential = TangentialSpec::None)),
        ),
        ("tangential", packed(as_written.clone())),
        (
            "tangential+rolling",
            packed(variant(|r| {
                r.rolling = RollingSpec::SpringSlider {
                    kr: None,
                    mu_r: 0.1,
                }
            })),
        ),
    ]
}

fn bench_lattice(c: &mut Criterion) {
    let (pp, hist) = (
        std::mem::size_of::<PairParams>(),
        std::mem::size_of::<History>(),
    );
    // Two u32 indices and the accurate scheme's Option<Box<_>>.
    let rest = 2 * std::mem::size_of::<u32>() + std::mem::size_of::<Option<Box<[f64; 4]>>>();
    let record = pp + hist + rest;
    eprintln!(
        "per contact: PairParams {pp} B + History {hist} B + {rest} B = {record} B record \
         (every variant), + 72 B of per-step force and torques"
    );
    let mut group = c.benchmark_group("lattice-6750");
    group.sample_size(20);
    for (name, setup) in variants() {
        let n = setup.spheres.len();
        group.throughput(Throughput::Elements(n as u64));
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut w = pool.install(|| World::new(&setup)).expect("world");
            for _ in 0..WARM_UP {
                pool.install(|| w.step()).expect("warm-up step");
            }
            eprintln!(
                "{name}, {threads} thread(s): {n} spheres, {} contacts (≈ {:.2} per sphere, \
                 floor included)",
                w.contact_count(),
                2.0 * w.contact_count() as f64 / n as f64,
            );
            group.bench_with_input(
                BenchmarkId::new(name, format!("{threads}-thread")),
                &threads,
                |b, _| b.iter(|| pool.install(|| w.step().expect("step"))),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_lattice);
criterion_main!(benches);
