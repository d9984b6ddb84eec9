//! `crossdem bench CASE`: the same scene and the same steps in the core (1 and 2 threads),
//! LIGGGHTS (1 and 2 MPI ranks) and YADE (1 and 2 OpenMP threads), measured one after another
//! in one run, as particle-steps per second and as ratios to the core on one thread.
//!
//! Each engine's time is its whole process (start-up, reading the packing, the generated
//! script's per-step servo and stage logic included), which is what a user waits for; the
//! core's is its run, trace writing excluded. A scene with stages runs its first `steps` steps
//! whatever stage that reaches.

use crate::adapters::{liggghts, yade, AdapterOptions};
use crate::error::Result;
use crate::run::{run_core, RunOptions};
use crate::scene::Setup;
use std::time::Duration;

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct Row {
    pub engine: String,
    /// Threads or MPI ranks.
    pub workers: usize,
    pub steps: u64,
    pub wall_s: Option<f64>,
    /// Why there is no time (an engine missing or failing).
    pub failure: Option<String>,
}

impl Row {
    pub fn rate(&self, spheres: usize) -> Option<f64> {
        self.wall_s.map(|w| self.steps as f64 * spheres as f64 / w)
    }
}

/// The scene cut to `steps` steps.
pub fn cut(setup: &Setup, steps: u64) -> Setup {
    let mut s = setup.clone();
    s.steps = steps.min(setup.steps);
    // Output every 1,000 steps at most, so that no engine's time is its trace.
    s.output_every = s.output_every.max(1000).min(s.steps.max(1) as usize);
    s
}

/// Runs every configuration of `engines` (crossdem, liggghts, yade) on `setup`.
pub fn bench(setup: &Setup, engines: &[String], timeout: Duration) -> Vec<Row> {
    let mut rows = Vec::new();
    let steps = setup.steps;
    for workers in [1usize, 2] {
        if engines.iter().any(|e| e == "crossdem") {
            let opts = RunOptions {
                threads: Some(workers),
                ..Default::default()
            };
            let r = run_core(setup, &opts);
            rows.push(Row {
                engine: "crossdem".into(),
                workers,
                steps,
                wall_s: r.as_ref().ok().map(|(_, s)| s.run.wall_time_s),
                failure: r.err().map(|e| e.to_string()),
            });
        }
    }
    for engine in ["liggghts", "yade"] {
        if !engines.iter().any(|e| e == engine) {
            continue;
        }
        for workers in [1usize, 2] {
            let mut opts = AdapterOptions::from_env();
            opts.timeout = Some(timeout);
            let run = if engine == "liggghts" {
                opts.mpi = (workers > 1).then_some(workers);
                liggghts::run(setup, &opts)
            } else {
                opts.yade_threads = Some(workers);
                yade::run(setup, &opts)
            };
            rows.push(match run {
                Ok(r) => Row {
                    engine: engine.into(),
                    workers,
                    steps,
                    wall_s: Some(r.wall.as_secs_f64()),
                    failure: None,
                },
                Err(e) => Row {
                    engine: engine.into(),
                    workers,
                    steps,
                    wall_s: None,
                    failure: Some(e.to_string()),
                },
            });
        }
    }
    rows
}

/// The table `crossdem bench` prints.
pub fn table(setup: &Setup, rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let n = setup.spheres.len();
    let base = rows
        .iter()
        .find(|r| r.engine == "crossdem" && r.workers == 1)
        .and_then(|r| r.rate(n));
    let mut s = String::new();
    let _ = writeln!(
        s,
        "bench {}: {n} spheres, {} steps of dt = {} s, every configuration run once, one after another",
        setup.name, setup.steps, setup.dt
    );
    let _ = writeln!(
        s,
        "{:<10} {:>8} {:>10} {:>20} {:>22}",
        "engine", "workers", "wall [s]", "particle-steps/s", "core (1 thread) / this"
    );
    for r in rows {
        let unit = if r.engine == "liggghts" {
            "ranks"
        } else {
            "threads"
        };
        match (r.wall_s, r.rate(n)) {
            (Some(w), Some(rate)) => {
                let ratio = base.map_or("-".to_string(), |b| format!("{:.2}", b / rate));
                let _ = writeln!(
                    s,
                    "{:<10} {:>2} {unit:<7} {w:>8.2} {rate:>20.4e} {ratio:>22}",
                    r.engine, r.workers
                );
            }
            _ => {
                let _ = writeln!(
                    s,
                    "{:<10} {:>2} {unit:<7} failed: {}",
                    r.engine,
                    r.workers,
                    r.failure.as_deref().unwrap_or("no time")
                );
            }
        }
    }
    s
}

/// Loads a case or scene and cuts it.
pub fn setup_for(case: &str, steps: u64) -> Result<Setup> {
    Ok(cut(&crate::cases::load(case)?, steps))
}
