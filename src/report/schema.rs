//! `summary.json`, schema `crossdem.verify/1`: the machine-readable result of a verification run.
//!
//! These structs are the schema: `summary.json` is written by serialising [`VerifySummary`] and
//! can be read back with `serde_json::from_str::<VerifySummary>` (unknown fields are rejected,
//! so a file of another schema version fails loudly instead of being half read). The same
//! schema as JSON Schema (draft 2020-12) is `docs/verify-summary.schema.json`.
//!
//! A field changes meaning, or one is removed, only with a new schema identifier
//! (`crossdem.verify/2`, …).

use crate::verify::{CaseResult, Check, Obtained, VerifyReport};
use serde::{Deserialize, Serialize};

/// The schema identifier written in [`VerifySummary::schema`].
pub const SCHEMA: &str = "crossdem.verify/1";

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerifySummary {
    /// Always [`SCHEMA`], `"crossdem.verify/1"`.
    pub schema: String,
    /// Version of the crossdem that ran the verification (Cargo package version).
    pub crossdem_version: String,
    /// The exit code of `crossdem verify`: 0 every check within tolerance, 1 at least one check
    /// out of tolerance, 2 an error (an engine could not be run or read).
    pub exit_code: u8,
    /// One entry per case, in the order they were run.
    pub cases: Vec<CaseSummary>,
}

/// One case: which engines took part, every declared check, and what went wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSummary {
    /// Case name (`cases/<case>.toml`); the runs' files are under `<out>/<case>/<engine>/`.
    pub case: String,
    /// The case file's one-line description.
    pub description: String,
    /// Engines whose traces were obtained: `crossdem` first, then `analytic` where an exact
    /// solution exists, then the reference engines the tolerances name.
    pub engines: Vec<EngineSummary>,
    /// One entry per `[[tolerances]]` entry of the case file, in file order.
    pub checks: Vec<CheckSummary>,
    /// Engines that could not be obtained (crash, timeout, missing stored reference).
    pub errors: Vec<EngineError>,
}

/// How one engine's run was obtained, from its `summary.json` `run` block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSummary {
    /// `crossdem`, `analytic`, `yade` or `liggghts`.
    pub engine: String,
    /// `live` (run now, on this machine) or `stored (<why no live run>)` (read from
    /// `reference/<case>/<engine>/`).
    pub source: String,
    /// The engine's version as it reported it, with its variant, e.g. `2023.02a (double)`;
    /// `exact` for the analytic solution, the crate version for crossdem.
    pub version: String,
    /// Time step, s.
    pub dt: f64,
    /// dt over the scene's critical step 2/ω_max.
    pub dt_over_critical: f64,
    /// dt over the scene's stable step (the smallest limit of its modes, docs/physics.md);
    /// absent for a stored reference written before it was recorded, or without contacts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_over_stable: Option<f64>,
    /// Wall-clock time of the run, s (of the original run, for a stored reference).
    pub wall_time_s: f64,
}

/// Whether a check held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Within tolerance.
    Pass,
    /// Out of tolerance, or not evaluable (an engine error, a missing metric).
    Fail,
}

/// One declared tolerance, checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckSummary {
    /// A summary metric (`restitution_1`), or a trace column compared step by step, with its
    /// time window if it has one (`top.z [0–1.5 s]`).
    pub metric: String,
    /// `crossdem` for a bound on the core alone, `crossdem vs <engine>` for a comparison.
    pub pair: String,
    /// Where the other engine's result came from: `live`, `stored (<why>)`, or `error: <what>`.
    pub source: String,
    /// The core's value of the metric; `null` for a trace column (compared row by row).
    pub value: Option<f64>,
    /// The other side's value of the metric; for a trace column, the largest |value| of the
    /// other engine's column over the compared rows (the scale a `rel` tolerance refers to).
    /// `null` for a bound.
    pub reference: Option<f64>,
    /// |value − reference| for a metric; the largest |Δ| over the aligned rows for a column.
    /// `null` where it could not be computed.
    pub difference: Option<f64>,
    /// The tolerance as declared: `≤ 3e-5` (bound), `|Δ| ≤ 1e-9` (absolute),
    /// `|Δ|/|ref| ≤ 1e-6` (relative to `reference`), or both joined by ` and `; a bound that
    /// grows with time ends `, ×10 per <s> s`; an expected disagreement starts
    /// `expected to exceed `.
    pub tolerance: String,
    /// For a trace column: the first time (s) in the window at which |Δ| exceeded the bound;
    /// `null` if it never did, and for a metric.
    pub first_exceeded_at: Option<f64>,
    /// The tolerance is a listed, explained disagreement: the check passes when the bound is
    /// exceeded and fails when the engines agree (so the list stays true).
    pub expected_disagreement: bool,
    /// `pass` or `fail` (for an expected disagreement: `pass` when it is still there).
    pub verdict: Verdict,
    /// The case file's one-line reason for this tolerance.
    pub reason: String,
}

/// An engine that could not be obtained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineError {
    /// The engine's name.
    pub engine: String,
    /// The error, as the CLI prints it (may span several lines: an engine's stderr tail).
    pub error: String,
}

impl VerifySummary {
    pub fn from_report(report: &VerifyReport) -> VerifySummary {
        VerifySummary {
            schema: SCHEMA.into(),
            crossdem_version: report.crossdem_version.clone(),
            exit_code: report.exit_code(),
            cases: report.cases.iter().map(CaseSummary::from_case).collect(),
        }
    }
}

impl CaseSummary {
    fn from_case(c: &CaseResult) -> CaseSummary {
        CaseSummary {
            case: c.case.clone(),
            description: c.description.clone(),
            engines: c.engines.iter().map(EngineSummary::from_engine).collect(),
            checks: c.checks.iter().map(CheckSummary::from_check).collect(),
            errors: c
                .errors
                .iter()
                .map(|(engine, error)| EngineError {
                    engine: engine.to_string(),
                    error: error.clone(),
                })
                .collect(),
        }
    }
}

impl EngineSummary {
    fn from_engine(e: &Obtained) -> EngineSummary {
        EngineSummary {
            engine: e.engine.to_string(),
            source: e.source.to_string(),
            version: e.version.clone(),
            dt: e.summary.run.dt,
            dt_over_critical: e.summary.run.dt_over_critical,
            dt_over_stable: finite(e.summary.run.dt_over_stable),
            wall_time_s: e.summary.run.wall_time_s,
        }
    }
}

/// Non-finite numbers have no JSON form; they are written as `null`.
fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

impl CheckSummary {
    fn from_check(c: &Check) -> CheckSummary {
        CheckSummary {
            metric: c.label(),
            pair: c.pair(),
            source: c.source_text(),
            value: finite(c.value),
            reference: finite(c.reference),
            difference: finite(c.difference),
            tolerance: c.tolerance_text(),
            first_exceeded_at: finite(c.first_exceeded_at),
            expected_disagreement: c.tolerance.expected_disagreement,
            verdict: if c.pass { Verdict::Pass } else { Verdict::Fail },
            reason: c.tolerance.reason.clone(),
        }
    }
}
