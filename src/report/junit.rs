//! `junit.xml` in the common JUnit layout that GitLab, Jenkins, GitHub actions and most test
//! report viewers read: `testsuites > testsuite > (properties?, testcase*, system-out?)`,
//! `testcase > (failure | error)?`.
//!
//! - one `<testsuite name="<case>">` per case;
//! - one `<testcase name="<case> :: <pair> :: <metric>" classname="crossdem.<case>">` per check;
//!   a check out of tolerance has `<failure type="tolerance">`, one whose other engine could not
//!   be obtained has `<error type="engine">`;
//! - one more `<testcase name="<case> :: <engine> :: run">` with `<error type="engine">` per
//!   engine that could not be obtained, so an error is reported even where no check names it.
//!
//! `tests`, `failures`, `errors` count test cases; `time` is the wall time (s) of the engines
//! run live for a suite (a stored reference took none now) and of the ladders its order checks
//! ran, their sum for `testsuites`. A test case's `time` is its share of that: each live run's
//! wall time split evenly among the checks that compared it, plus an order check's own ladder,
//! so that the test cases of a suite add up to the suite. `<properties>` name each engine's
//! source, version, dt, dt/critical and wall time. Every attribute and text is escaped, and
//! characters XML 1.0 forbids (terminal escape codes in an engine's stderr) are replaced by
//! U+FFFD.

use super::table::{self, Status};
use crate::reference::Source;
use crate::scene::Criterion;
use crate::verify::{CaseResult, Check, VerifyReport};
use std::fmt::Write;

/// Text safe in an XML 1.0 attribute or element: escaped, forbidden characters replaced; in an
/// attribute, line breaks and tabs are kept as character references (parsers would otherwise
/// turn them into spaces).
pub fn escape(s: &str, attribute: bool) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' if attribute => out.push_str("&quot;"),
            '\'' if attribute => out.push_str("&apos;"),
            '\n' if attribute => out.push_str("&#10;"),
            '\r' if attribute => out.push_str("&#13;"),
            '\t' if attribute => out.push_str("&#9;"),
            '\t' | '\n' | '\r' => out.push(ch),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

fn attr(s: &str) -> String {
    escape(s, true)
}

fn text(s: &str) -> String {
    escape(s, false)
}

struct Case {
    name: String,
    body: String,
    status: Status,
    time: f64,
}

/// A finite wall time, or none.
fn finite(t: f64) -> f64 {
    if t.is_finite() {
        t
    } else {
        0.0
    }
}

/// Each check's time: its share of the live runs it compared, plus its own ladder.
fn check_times(c: &CaseResult) -> Vec<f64> {
    let compares = |k: &Check, e| {
        !matches!(k.tolerance.criterion, Criterion::Order(_))
            && k.tolerance.engines().any(|x| x == e)
    };
    let shares: Vec<(&Check, f64)> = c.checks.iter().map(|k| (k, finite(k.time_s))).collect();
    let mut times: Vec<f64> = shares.iter().map(|s| s.1).collect();
    for e in c.engines.iter().filter(|e| e.source == Source::Live) {
        let users: Vec<usize> = (0..c.checks.len())
            .filter(|&i| compares(&c.checks[i], e.engine))
            .collect();
        for &i in &users {
            times[i] += finite(e.summary.run.wall_time_s) / users.len() as f64;
        }
    }
    times
}

fn cases_of(c: &CaseResult) -> Vec<Case> {
    let mut out = Vec::new();
    let times = check_times(c);
    for (k, &time) in c.checks.iter().zip(&times) {
        let name = format!("{} :: {} :: {}", c.case, k.pair(), k.label());
        let status = table::check_status(k);
        let exceeded = k.first_exceeded_at.map_or(String::new(), |t| {
            format!(", first exceeded at t = {} s", table::time(t))
        });
        let detail = format!(
            "value = {}, reference = {}, |Δ| = {}, tolerance {}{exceeded}; source: {}; reason: {}",
            table::num(k.value),
            table::num(k.reference),
            table::short(k.difference),
            k.tolerance_text(),
            k.source_text(),
            k.tolerance.reason
        );
        let body = match status {
            Status::Pass => String::new(),
            Status::Fail => format!(
                "      <failure message=\"{}\" type=\"tolerance\">{}</failure>\n",
                attr(&detail),
                text(&detail)
            ),
            Status::Error => format!(
                "      <error message=\"{}\" type=\"engine\">{}</error>\n",
                attr(&format!("{}: {}", k.pair(), k.source_text())),
                text(&detail)
            ),
        };
        out.push(Case {
            name,
            body,
            status,
            time,
        });
    }
    for (engine, e) in &c.errors {
        let first = e.lines().next().unwrap_or("");
        out.push(Case {
            name: format!("{} :: {engine} :: run", c.case),
            body: format!(
                "      <error message=\"{}\" type=\"engine\">{}</error>\n",
                attr(&format!("{engine}: {first}")),
                text(e)
            ),
            status: Status::Error,
            time: 0.0,
        });
    }
    out
}

fn counts(cases: &[Case]) -> (usize, usize, usize) {
    let failures = cases.iter().filter(|c| c.status == Status::Fail).count();
    let errors = cases.iter().filter(|c| c.status == Status::Error).count();
    (cases.len(), failures, errors)
}

pub fn render(report: &VerifyReport) -> String {
    let mut suites = String::new();
    let (mut tests, mut failures, mut errors, mut time) = (0, 0, 0, 0.0);
    for c in &report.cases {
        let cases = cases_of(c);
        let (t, f, e) = counts(&cases);
        let wall: f64 = c
            .engines
            .iter()
            .filter(|e| e.source == Source::Live)
            .map(|e| finite(e.summary.run.wall_time_s))
            .chain(c.checks.iter().map(|k| finite(k.time_s)))
            .sum();
        tests += t;
        failures += f;
        errors += e;
        time += wall;
        let _ = writeln!(
            suites,
            "  <testsuite name=\"{}\" tests=\"{t}\" failures=\"{f}\" errors=\"{e}\" skipped=\"0\" \
             time=\"{wall:.3}\">",
            attr(&c.case)
        );
        suites.push_str("    <properties>\n");
        let _ = writeln!(
            suites,
            "      <property name=\"description\" value=\"{}\"/>",
            attr(&c.description)
        );
        for e in &c.engines {
            let r = &e.summary.run;
            let _ = writeln!(
                suites,
                "      <property name=\"engine.{}\" value=\"{}\"/>",
                attr(&e.engine.to_string()),
                attr(&format!(
                    "{}; version {}; dt {:e} s; dt/critical {:.4}; wall {:.3} s",
                    e.source, e.version, r.dt, r.dt_over_critical, r.wall_time_s
                ))
            );
        }
        suites.push_str("    </properties>\n");
        let classname = attr(&format!("crossdem.{}", c.case));
        for k in &cases {
            if k.body.is_empty() {
                let _ = writeln!(
                    suites,
                    "    <testcase name=\"{}\" classname=\"{classname}\" time=\"{:.3}\"/>",
                    attr(&k.name),
                    k.time
                );
            } else {
                let _ = writeln!(
                    suites,
                    "    <testcase name=\"{}\" classname=\"{classname}\" time=\"{:.3}\">",
                    attr(&k.name),
                    k.time
                );
                suites.push_str(&k.body);
                suites.push_str("    </testcase>\n");
            }
        }
        suites.push_str("  </testsuite>\n");
    }
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <testsuites name=\"crossdem verify\" tests=\"{tests}\" failures=\"{failures}\" \
         errors=\"{errors}\" time=\"{time:.3}\">\n{suites}</testsuites>\n"
    )
}

#[cfg(test)]
mod tests {
    use super::escape;

    #[test]
    fn escapes_markup_and_control_characters() {
        assert_eq!(
            escape("a<b & \"c\"'", true),
            "a&lt;b &amp; &quot;c&quot;&apos;"
        );
        assert_eq!(escape("x\ny", true), "x&#10;y");
        assert_eq!(escape("x\ny", false), "x\ny");
        assert_eq!(escape("\u{1b}[31mred", false), "\u{FFFD}[31mred");
    }
}
