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
    // Named where `verify` refuses cases of these names, so the two cannot drift apart.
    let [html_file, md_file, summary_file, junit_file, json_file] = crate::verify::REPORT_FILES;
    write_atomic(&out.join(html_file), html::render(report).as_bytes())?;
    write_atomic(&out.join(md_file), markdown::render(report).as_bytes())?;
    let json = serde_json::to_string_pretty(&VerifySummary::from_report(report))
        .expect("the summary serialises");
    write_atomic(&out.join(summary_file), format!("{json}\n").as_bytes())?;
    write_atomic(&out.join(junit_file), junit::render(report).as_bytes())?;
    write_atomic(
        &out.join(json_file),
        console::verify_json(report).as_bytes(),
    )?;
    Ok(())
}

/// Writes `dir/converge.json`, `dir/converge.html` and the plots as one set: `dir` is replaced
/// as a whole ([`crate::lifecycle::OutputSet`]).
pub fn write_converge(dir: &Path, report: &crate::converge::Report) -> Result<()> {
    let set = crate::lifecycle::OutputSet::begin(dir)?;
    let json = serde_json::to_string_pretty(report).expect("report serialises");
    write_atomic(
        &set.path().join("converge.json"),
        format!("{json}\n").as_bytes(),
    )?;
    let mut plots = Vec::new();
    for r in &report.references {
        let rows: Vec<&crate::converge::Row> = report
            .rows
            .iter()
            .filter(|x| x.metric == r.metric)
            .collect();
        if rows.iter().all(|x| x.error.is_none()) {
            continue;
        }
        let stem = crate::converge::file_stem(&r.metric);
        let by_dt = plot::convergence(
            &format!("{}: error against dt", r.metric),
            "dt [s]",
            &rows,
            |x| x.dt,
            false,
        );
        let by_time = plot::convergence(
            &format!("{}: error against solver time", r.metric),
            "solver wall time [s]",
            &rows,
            |x| x.wall_s,
            true,
        );
        write_atomic(&set.path().join(format!("{stem}-dt.svg")), by_dt.as_bytes())?;
        write_atomic(
            &set.path().join(format!("{stem}-time.svg")),
            by_time.as_bytes(),
        )?;
        plots.push((r.metric.clone(), by_dt, by_time));
    }
    let html = html::converge(report, &plots);
    write_atomic(&set.path().join("converge.html"), html.as_bytes())?;
    set.commit()
}
