//! Whole-step benchmark of the core on the 6,750-sphere specimen users shear: `biaxial`'s
//! dense, three-dimensional packing (docs/cases.md#preparing-the-specimen; committed in
//! cases/packings/, e ≈ 0.75, ≈ 4.5 contacts per sphere), with the case's law (k_n = 1e8 N/m,
//! k_s = k_n/4, μ = 0.75 between spheres, frictionless walls, constant c_n) and dt = 1e-4 s,
//! reporting particle-steps per second with one thread and with all cores. The walls stand
//! still (the stages' servo is the runner's, not `World::step`'s): the timed part is the step
//! on the packing as it starts, at rest under its 100 kPa overlaps.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use crossdem::dem::World;

fn bench_step(c: &mut Criterion) {
    let setup = crossdem::cases::load("biaxial").expect("the biaxial case and its packing");
    let n = setup.spheres.len();
    let mut group = c.benchmark_group("step-6750");
    group.throughput(Throughput::Elements(n as u64));
    group.sample_size(20);
    let cores = std::thread::available_parallelism().map_or(1, |p| p.get());
    let mut counts = vec![1];
    if cores > 1 {
        counts.push(cores);
    }
    for threads in counts {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut w = pool.install(|| World::new(&setup)).expect("world");
        eprintln!(
            "specimen: {n} spheres, {} contacts (≈ {:.2} per sphere, walls included), \
             dt = {:.3e} s",
            w.contact_count(),
            2.0 * w.contact_count() as f64 / n as f64,
            setup.dt
        );
        group.bench_with_input(BenchmarkId::new("threads", threads), &threads, |b, _| {
            b.iter(|| pool.install(|| w.step().expect("step")))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
