//! The report's tables, built once and rendered twice (HTML and Markdown), so the two reports
//! can never disagree about a number.

use crate::reference::Source;
use crate::verify::{CaseResult, Check, Obtained, VerifyReport};

/// How a row (or a case) came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Pass,
    Fail,
    Error,
}

impl Status {
    /// CSS class in the HTML report.
    pub fn class(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "fail",
            Status::Error => "error",
        }
    }
    /// Word shown in a verdict cell: lower case when fine, capitals when not, so it stands out
    /// in plain text too.
    pub fn word(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "FAIL",
            Status::Error => "ERROR",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub text: String,
    /// Longer text shown on hover in the HTML (the Markdown shows `text` only).
    pub title: Option<String>,
    /// A link target in the HTML (the Markdown shows `text` only).
    pub href: Option<String>,
}

impl Cell {
    fn new(text: impl Into<String>) -> Cell {
        Cell {
            text: text.into(),
            title: None,
            href: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub cells: Vec<Cell>,
    /// Colours the row; `None` for rows without a verdict (engines).
    pub status: Option<Status>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Right,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub headers: Vec<(&'static str, Align)>,
    pub rows: Vec<Row>,
}

/// A number for a table: 7 significant digits, scientific; `—` where there is none.
pub fn num(v: Option<f64>) -> String {
    match v {
        Some(0.0) => "0".into(),
        Some(v) if v.is_finite() => format!("{v:.6e}"),
        Some(v) => format!("{v}"),
        None => "—".into(),
    }
}

/// A short number (|Δ|, rates): 4 significant digits.
pub fn short(v: Option<f64>) -> String {
    match v {
        Some(0.0) => "0".into(),
        Some(v) if v.is_finite() => format!("{v:.3e}"),
        Some(v) => format!("{v}"),
        None => "—".into(),
    }
}

/// A time in seconds without the round-off of t = n·dt: 9 significant digits, shortest form.
pub fn time(t: f64) -> String {
    match format!("{t:.8e}").parse::<f64>() {
        Ok(r) if t.is_finite() => format!("{r}"),
        _ => format!("{t}"),
    }
}

/// A share of a tolerance, in per cent.
pub fn percent(u: f64) -> String {
    let p = u * 100.0;
    if p == 0.0 {
        "0 %".into()
    } else if !(0.1..1e4).contains(&p) {
        format!("{p:.1e} %")
    } else {
        format!("{p:.1} %")
    }
}

/// `live` or `stored`: how an engine's results were obtained.
pub fn source_kind(source: &Source) -> &'static str {
    match source {
        Source::Live => "live",
        Source::Stored { .. } => "stored",
    }
}

pub fn check_status(c: &Check) -> Status {
    if c.pass {
        Status::Pass
    } else if c.source.is_error() {
        Status::Error
    } else {
        Status::Fail
    }
}

pub fn case_status(c: &CaseResult) -> Status {
    if !c.errors.is_empty() || c.checks.iter().any(|k| check_status(k) == Status::Error) {
        Status::Error
    } else if c.checks.iter().any(|k| !k.pass) {
        Status::Fail
    } else {
        Status::Pass
    }
}

/// One line per case: what ran, how many checks held.
pub fn overview(report: &VerifyReport) -> Table {
    use Align::*;
    let rows = report
        .cases
        .iter()
        .map(|c| {
            let failed = c.checks.iter().filter(|k| !k.pass).count();
            let engines: Vec<String> = c
                .engines
                .iter()
                .map(|e| format!("{} ({})", e.engine, source_kind(&e.source)))
                .chain(c.errors.iter().map(|(e, _)| format!("{e} (error)")))
                .collect();
            let status = case_status(c);
            Row {
                cells: vec![
                    Cell::new(status.word()),
                    Cell {
                        href: Some(format!("#{}", anchor(&c.case))),
                        ..Cell::new(&c.case)
                    },
                    Cell::new(engines.join(", ")),
                    Cell::new(c.checks.len().to_string()),
                    Cell::new((c.checks.len() - failed).to_string()),
                    Cell::new(failed.to_string()),
                    Cell::new(c.errors.len().to_string()),
                ],
                status: Some(status),
            }
        })
        .collect();
    Table {
        headers: vec![
            ("verdict", Left),
            ("case", Left),
            ("engines", Left),
            ("checks", Right),
            ("passed", Right),
            ("failed", Right),
            ("engine errors", Right),
        ],
        rows,
    }
}

fn engine_row(e: &Obtained) -> Row {
    let r = &e.summary.run;
    Row {
        cells: vec![
            Cell::new(e.engine.to_string()),
            Cell::new(e.source.to_string()),
            Cell::new(&e.version),
            Cell::new(format!("{:e}", r.dt)),
            Cell::new(format!("{:.4}", r.dt_over_critical)),
            Cell::new(format!("{:.3}", r.wall_time_s)),
            Cell::new(short(Some(r.particle_steps_per_s).filter(|v| *v > 0.0))),
        ],
        status: None,
    }
}

/// The engines of a case, from their summaries.
pub fn engines(c: &CaseResult) -> Table {
    use Align::*;
    Table {
        headers: vec![
            ("engine", Left),
            ("source", Left),
            ("version", Left),
            ("dt [s]", Right),
            ("dt/critical", Right),
            ("wall time [s]", Right),
            ("particle-steps/s", Right),
        ],
        rows: c.engines.iter().map(engine_row).collect(),
    }
}

/// Every check of a case, coloured by verdict.
pub fn checks(c: &CaseResult) -> Table {
    use Align::*;
    let rows = c
        .checks
        .iter()
        .map(|k| {
            let status = check_status(k);
            let text = k.source_text();
            let source = Cell {
                title: (text != "live").then_some(text),
                ..Cell::new(k.source.kind())
            };
            let used = k.used().map_or("—".into(), percent);
            Row {
                cells: vec![
                    Cell::new(status.word()),
                    Cell::new(k.label()),
                    Cell::new(k.pair()),
                    source,
                    Cell::new(num(k.value)),
                    Cell::new(num(k.reference)),
                    Cell::new(short(k.difference)),
                    Cell::new(k.tolerance_text()),
                    Cell::new(used),
                    Cell::new(k.first_exceeded_at.map_or("—".into(), time)),
                    Cell::new(&k.tolerance.reason),
                ],
                status: Some(status),
            }
        })
        .collect();
    Table {
        headers: vec![
            ("verdict", Left),
            ("metric", Left),
            ("pair", Left),
            ("source", Left),
            ("value", Right),
            ("reference", Right),
            ("|Δ|", Right),
            ("tolerance", Left),
            ("of tol.", Right),
            ("exceeded at [s]", Right),
            ("reason", Left),
        ],
        rows,
    }
}

/// `3 cases · 20 checks · 20 passed · 0 failed · 0 engine errors`.
pub fn counts(report: &VerifyReport) -> String {
    let n = |k: usize, one: &str, many: &str| format!("{k} {}", if k == 1 { one } else { many });
    let checks = report.checks().count();
    let failed = report.checks().filter(|c| !c.pass).count();
    let errors: usize = report.cases.iter().map(|c| c.errors.len()).sum();
    [
        n(report.cases.len(), "case", "cases"),
        n(checks, "check", "checks"),
        format!("{} passed", checks - failed),
        format!("{failed} failed"),
        n(errors, "engine error", "engine errors"),
    ]
    .join(" · ")
}

/// What exit code the report's run has, in words.
pub fn exit_meaning(code: u8) -> &'static str {
    match code {
        0 => "every check within tolerance",
        1 => "a check out of tolerance",
        _ => "an error: an engine could not be run or read",
    }
}

/// The HTML id of a case's section.
pub fn anchor(case: &str) -> String {
    let id: String = case
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("case-{id}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_shares_read_well() {
        assert_eq!(time(0.225_900_000_000_000_02), "0.2259");
        assert_eq!(time(1.5), "1.5");
        assert_eq!(time(0.0), "0");
        assert_eq!(time(3.0), "3");
        assert_eq!(time(1.234_567_8e-7), "0.00000012345678");
        assert_eq!(percent(0.823), "82.3 %");
        assert_eq!(percent(950_115.832), "9.5e7 %");
        assert_eq!(percent(3e-5), "3.0e-3 %");
        assert_eq!(percent(0.0), "0 %");
    }
}
