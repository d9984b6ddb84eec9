//! What `crossdem verify` prints: one line per check, the failures explained, each distinct
//! source once, the checks `--engines` skipped and why, and the counts; and `verify.json`, the
//! checks as flat records.

use crate::engine::EngineId;
use crate::verify::{Check, VerifyReport};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

fn num(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.6e}"))
}

/// The check table.
fn rows(checks: &[&Check], s: &mut String) {
    let _ = writeln!(
        s,
        "{:<14} {:<24} {:<22} {:<7} {:>13} {:>13} {:>12}  {:<26} verdict",
        "case", "metric", "pair", "source", "value", "reference", "|Δ|", "tolerance"
    );
    for c in checks {
        let _ = writeln!(
            s,
            "{:<14} {:<24} {:<22} {:<7} {:>13} {:>13} {:>12}  {:<26} {}",
            c.case,
            c.label(),
            c.pair(),
            c.source.kind(),
            num(c.value),
            num(c.reference),
            num(c.difference),
            c.tolerance_text(),
            match (c.pass, c.source.is_error()) {
                (true, _) => "pass",
                (false, true) => "ERROR",
                (false, false) => "FAIL",
            }
        );
    }
}

/// Why each check out of tolerance failed (engine errors are listed once each by the caller,
/// not once per check they stop).
fn failures(checks: &[&Check], s: &mut String) {
    for c in checks.iter().filter(|c| !c.pass && !c.source.is_error()) {
        let (pair, label, tol) = (c.pair(), c.label(), c.tolerance_text());
        let reason = &c.tolerance.reason;
        let _ = match (c.tolerance.expected_disagreement, c.first_exceeded_at) {
            (true, _) => writeln!(
                s,
                "FAIL {} {pair} {label}: listed as an expected disagreement but within {tol} \
                 now: update the list",
                c.case
            ),
            (false, Some(t)) => writeln!(
                s,
                "FAIL {} {pair} {label}: tolerance {tol} first exceeded at t = {t} s ({reason})",
                c.case
            ),
            (false, None) => writeln!(
                s,
                "FAIL {} {pair} {label}: {tol} ({}; {reason})",
                c.case,
                match (c.value, c.reference) {
                    (None, None) => "neither side has this value".to_string(),
                    (None, Some(_)) => "the first side has no value".to_string(),
                    (Some(_), None) => "the reference side has no value".to_string(),
                    (Some(v), Some(r)) => format!("value {v:e}, reference {r:e}"),
                }
            ),
        };
    }
}

/// One line per engine `--engines` left out: how many checks needed it, in which cases.
fn skipped(report: &VerifyReport, s: &mut String) {
    let mut by: BTreeMap<EngineId, (usize, Vec<&str>)> = BTreeMap::new();
    for c in &report.cases {
        for k in &c.skipped {
            for e in &k.missing {
                let entry = by.entry(*e).or_default();
                entry.0 += 1;
                if !entry.1.contains(&c.case.as_str()) {
                    entry.1.push(&c.case);
                }
            }
        }
    }
    for (e, (n, cases)) in by {
        let _ = writeln!(
            s,
            "skipped: {n} {} {e}, which --engines leaves out ({})",
            if n == 1 { "check needs" } else { "checks need" },
            cases.join(", ")
        );
    }
}

/// Everything `verify` prints on standard output; `verify_json` is where the details are.
pub fn render(report: &VerifyReport, verify_json: &Path) -> String {
    let checks: Vec<&Check> = report.checks().collect();
    let mut s = String::new();
    rows(&checks, &mut s);
    failures(&checks, &mut s);
    // Each distinct source once, in first-seen order.
    let mut notes: Vec<String> = Vec::new();
    for c in &checks {
        let n = c.source_text();
        if n != "live" && !notes.contains(&n) {
            notes.push(n);
        }
    }
    for n in notes {
        let _ = writeln!(s, "note: {n}");
    }
    skipped(report, &mut s);
    let errors = checks
        .iter()
        .filter(|c| !c.pass && c.source.is_error())
        .count();
    let failed = checks.iter().filter(|c| !c.pass).count() - errors;
    let skipped = report.skipped().count();
    let _ = writeln!(
        s,
        "{} check{}, {} passed, {} failed{}{}; details in {}",
        checks.len(),
        if checks.len() == 1 { "" } else { "s" },
        checks.len() - failed - errors,
        failed,
        if errors > 0 {
            format!(", {errors} not made (engine errors)")
        } else {
            String::new()
        },
        if skipped > 0 {
            format!(", {skipped} skipped")
        } else {
            String::new()
        },
        verify_json.display()
    );
    s
}

/// The engine errors, one line each, for standard error.
pub fn errors(report: &VerifyReport) -> Vec<String> {
    report
        .cases
        .iter()
        .flat_map(|c| {
            c.errors
                .iter()
                .map(move |(engine, e)| format!("crossdem: error: {}: {engine}: {e}", c.case))
        })
        .collect()
}

/// One check in `verify.json`.
#[derive(Debug, Clone, Serialize)]
struct Record {
    case: String,
    metric: String,
    pair: String,
    source: String,
    value: Option<f64>,
    reference: Option<f64>,
    difference: Option<f64>,
    tolerance: String,
    pass: bool,
    first_exceeded_at: Option<f64>,
    expected_disagreement: bool,
    reason: String,
}

/// `verify.json`: every check as a flat record.
pub fn verify_json(report: &VerifyReport) -> String {
    let records: Vec<Record> = report
        .checks()
        .map(|c| Record {
            case: c.case.clone(),
            metric: c.label(),
            pair: c.pair(),
            source: c.source_text(),
            value: c.value,
            reference: c.reference,
            difference: c.difference,
            tolerance: c.tolerance_text(),
            pass: c.pass,
            first_exceeded_at: c.first_exceeded_at,
            expected_disagreement: c.tolerance.expected_disagreement,
            reason: c.tolerance.reason.clone(),
        })
        .collect();
    let json = serde_json::to_string_pretty(&records).expect("checks serialise");
    format!("{json}\n")
}
