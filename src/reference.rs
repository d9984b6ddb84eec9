//! Stored references: traces produced by the real engines, kept in `reference/<case>/<engine>/`
//! with their provenance, so that the harness works without the binaries and a changed result
//! shows up as a diff.
//!
//! Each directory holds `trace.csv` (decimated to at most [`MAX_ROWS`] rows on a round stride),
//! `summary.json` (computed from the full-resolution run) and `meta.json` (engine version,
//! precision or ranks, script sha256, exact command, date, stride).

use crate::error::{Error, Result};
use crate::run::{self, Engine, RunOptions};
use crate::scene::Setup;
use crate::summary::Summary;
use crate::trace::{write_atomic, Trace};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Rows kept in a stored trace: enough to compare every quantity along the whole run, small
/// enough (≈ 1 MB) to commit.
pub const MAX_ROWS: usize = 5000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    #[serde(flatten)]
    pub provenance: crate::adapters::Provenance,
    /// Every how many rows of the run's trace were kept.
    pub stride: usize,
    pub rows: usize,
}

/// Keeps every `stride`-th row (and the last), stride the smallest of 1, 2, 5, 10, 20, 50, …
/// that leaves at most `max` rows.
pub fn decimate(t: &Trace, max: usize) -> (Trace, usize) {
    let n = t.len();
    let mut stride = 1;
    let steps = [1, 2, 5];
    'outer: for decade in 0.. {
        for s in steps {
            let cand = s * 10usize.pow(decade);
            if n.div_ceil(cand) <= max {
                stride = cand;
                break 'outer;
            }
        }
    }
    let keep: Vec<usize> = (0..n).filter(|i| i % stride == 0 || *i == n - 1).collect();
    let mut out = t.clone();
    for s in &mut out.series {
        s.values = keep.iter().map(|&i| s.values[i]).collect();
    }
    (out, stride)
}

/// `root/<case>/<engine>/`, the case name confined to one folder under `root`.
pub fn dir_of(root: &Path, case: &str, engine: Engine) -> Result<PathBuf> {
    Ok(crate::lifecycle::confined(root, case)?.join(engine.name()))
}

/// Runs the engine live and rewrites its stored reference.
pub fn refresh(setup: &Setup, engine: Engine, root: &Path) -> Result<PathBuf> {
    let opts = RunOptions {
        adapter: crate::adapters::AdapterOptions::from_env(),
        ..Default::default()
    };
    let outcome = run::run(setup, engine, &opts)?;
    let provenance = outcome
        .provenance
        .clone()
        .ok_or_else(|| Error::Usage(format!("{} is not an external engine", engine.name())))?;
    let dir = dir_of(root, &setup.name, engine)?;
    let (trace, stride) = decimate(&outcome.trace, MAX_ROWS);
    // One set: a stored reference is never a new trace beside an old summary or meta.
    let set = crate::lifecycle::OutputSet::begin(&dir)?;
    trace.write_csv(&set.path().join("trace.csv"))?;
    let json = serde_json::to_string_pretty(&outcome.summary).expect("summary serialises");
    write_atomic(
        &set.path().join("summary.json"),
        format!("{json}\n").as_bytes(),
    )?;
    let meta = Meta {
        provenance,
        stride,
        rows: trace.len(),
    };
    let json = serde_json::to_string_pretty(&meta).expect("meta serialises");
    write_atomic(
        &set.path().join("meta.json"),
        format!("{json}\n").as_bytes(),
    )?;
    set.commit()?;
    Ok(dir)
}

/// A stored reference, read back.
pub struct Stored {
    pub trace: Trace,
    pub summary: Summary,
    pub meta: Meta,
}

pub fn load(root: &Path, case: &str, engine: Engine) -> Result<Stored> {
    let dir = dir_of(root, case, engine)?;
    let read_json = |name: &str| -> Result<String> {
        let p = dir.join(name);
        std::fs::read_to_string(&p).map_err(|e| Error::io(p, e))
    };
    let bad = |name: &str, e: serde_json::Error| Error::Trace {
        path: dir.join(name),
        message: format!("not a valid {name}: {e}"),
    };
    Ok(Stored {
        trace: Trace::read_csv(&dir.join("trace.csv"))?,
        summary: serde_json::from_str(&read_json("summary.json")?)
            .map_err(|e| bad("summary.json", e))?,
        meta: serde_json::from_str(&read_json("meta.json")?).map_err(|e| bad("meta.json", e))?,
    })
}

/// A stored reference that may stand in for a live run of `setup`: made by exactly the files the
/// generator writes today (else it is *stale*: reported, never used), and whose trace passes the
/// same [`crate::integrity`] check as a live run's (its declared columns, finite values, every
/// `stride`-th row of the scene's plan).
pub fn load_checked(root: &Path, setup: &Setup, engine: Engine) -> Result<Stored> {
    let dir = dir_of(root, &setup.name, engine)?;
    let stored = load(root, &setup.name, engine)?;
    let generated = crate::adapters::generate(setup, engine)?;
    let now = generated.sha256();
    if stored.meta.provenance.script_sha256 != now {
        return Err(Error::Trace {
            path: dir.join("meta.json"),
            message: format!(
                "stale reference: made by generated files with sha256 {}, but the generator now \
                 writes {now}; not used. Refresh it where {} is installed: crossdem \
                 refresh-references {} --engines {}",
                stored.meta.provenance.script_sha256,
                engine.name(),
                setup.name,
                engine.name()
            ),
        });
    }
    let expected = crate::integrity::Expected {
        columns: generated.columns,
        rows: crate::integrity::RowPlan {
            stride: stored.meta.stride.max(1) as u64,
            ..crate::integrity::RowPlan::of(setup)
        },
    };
    crate::integrity::check(&stored.trace, &expected).map_err(|d| Error::Trace {
        path: dir.join("trace.csv"),
        message: format!("stored reference not usable: {d}"),
    })?;
    // The run-time guards on its trace, as on a live run's: an exploding engine's output is no
    // more a reference for being stored.
    crate::adapters::guard_output(setup, &stored.trace, engine.name()).map_err(|why| {
        Error::Trace {
            path: dir.join("trace.csv"),
            message: format!("stored reference not usable: {why}"),
        }
    })?;
    Ok(stored)
}

/// Where a trace came from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Run now, on this machine.
    Live,
    /// Read from `reference/`; `reason` says why no live run happened.
    Stored { reason: String },
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Live => write!(f, "live"),
            Source::Stored { reason } => write!(f, "stored ({reason})"),
        }
    }
}

/// An engine's results for one case, with where they came from.
#[derive(Debug, Clone)]
pub struct Obtained {
    pub trace: Trace,
    pub summary: Summary,
    pub source: Source,
    pub provenance: Option<crate::adapters::Provenance>,
}

/// The engine's trace and summary: live where the engine is installed, else the stored
/// reference. Only a *missing* engine falls back; a crash or a hang is an error, never hidden
/// behind a stored trace.
pub fn live_or_stored(
    setup: &Setup,
    engine: Engine,
    opts: &RunOptions,
    root: &Path,
) -> Result<Obtained> {
    match run::run(setup, engine, opts) {
        Ok(o) => Ok(Obtained {
            trace: o.trace,
            summary: o.summary,
            source: Source::Live,
            provenance: o.provenance,
        }),
        Err(Error::EngineMissing { why, .. }) => {
            let dir = dir_of(root, &setup.name, engine)?;
            if !dir.join("trace.csv").exists() {
                // Say both halves: "cannot open trace.csv" alone reads as a broken reference.
                return Err(Error::Trace {
                    path: dir,
                    message: format!(
                        "no stored reference here, and {} is not installed to run live \
                         ({why}); `crossdem refresh-references {} --engines {}` makes one where \
                         it is",
                        engine.name(),
                        setup.name,
                        engine.name()
                    ),
                });
            }
            let s = load_checked(root, setup, engine)?;
            Ok(Obtained {
                trace: s.trace,
                summary: s.summary,
                source: Source::Stored {
                    reason: format!("{} not found: {why}", engine.name()),
                },
                provenance: Some(s.meta.provenance),
            })
        }
        Err(e) => Err(e),
    }
}
