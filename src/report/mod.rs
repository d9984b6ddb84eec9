//! Reports of a verification run: HTML with SVG plots and Markdown for people, JSON and JUnit
//! XML for CI. Everything is computed from the [`VerifyReport`] (traces, summaries, checks);
//! nothing here runs an engine or reads a scene.
//!
//! | file | for | what |
//! |---|---|---|
//! | `report.html` | people | self-contained page: verdict banner, per case the engines, the checks coloured by verdict, every engine's traces overlaid, the differences vs crossdem on a log scale with the tolerance |
//! | `report.md` | merge requests, CI job summaries | the same tables, no plots |
//! | `summary.json` | programs | schema `crossdem.verify/1`, see [`schema`] and `docs/verify-summary.schema.json` |
//! | `junit.xml` | CI test reports | one test case per check, see [`junit`] |
//! | `verify.json` | scripts | every check as a flat record, see [`console`] |
//!
//! Every writer renders the typed [`crate::verify::Check`]s: the tolerance, the sources and a
//! column's |Δ| series come with each check, so no writer parses another's text. The tables
//! are built once ([`table`]) and rendered by both the HTML and the Markdown writer; the
//! console's lines are [`console`]'s.

pub mod console;
pub mod html;
pub mod junit;
pub mod markdown;
pub mod plot;
pub mod schema;
pub mod table;

pub use schema::{CaseSummary, CheckSummary, EngineError, EngineSummary, Verdict, VerifySummary};

use crate::error::Result;
use crate::trace::write_atomic;
use crate::verify::VerifyReport;
use std::path::Path;

/// Writes `report.html`, `report.md`, `summary.json`, `junit.xml` and `verify.json` into `out`
/// (created if missing), each atomically (a temporary file renamed into place).
pub fn write_all(out: &Path, report: &VerifyReport) -> Result<()> {
    write_atomic(&out.join("report.html"), html::render(report).as_bytes())?;
    write_atomic(&out.join("report.md"), markdown::render(report).as_bytes())?;
    let json = serde_json::to_string_pretty(&VerifySummary::from_report(report))
        .expect("the summary serialises");
    write_atomic(&out.join("summary.json"), format!("{json}\n").as_bytes())?;
    write_atomic(&out.join("junit.xml"), junit::render(report).as_bytes())?;
    write_atomic(
        &out.join("verify.json"),
        console::verify_json(report).as_bytes(),
    )?;
    Ok(())
}
