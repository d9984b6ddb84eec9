//! `report.md`: the HTML report's tables in Markdown (GitHub/GitLab flavour), without plots;
//! for a merge-request comment or a CI job summary.

use super::table::{self, Align, Table};
use crate::verify::VerifyReport;
use std::fmt::Write;

/// Text shown as text, never as markup: HTML and emphasis characters escaped, one line, `|`
/// escaped (so it is safe in a pipe table too).
fn cell(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '\\' => out.push_str("\\\\"),
            '|' => out.push_str("\\|"),
            '*' => out.push_str("\\*"),
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\n' | '\r' => out.push(' '),
            c if c.is_control() => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

pub fn table(t: &Table) -> String {
    let mut s = String::new();
    let head: Vec<String> = t.headers.iter().map(|(h, _)| cell(h)).collect();
    let _ = writeln!(s, "| {} |", head.join(" | "));
    let rule: Vec<&str> = t
        .headers
        .iter()
        .map(|(_, a)| match a {
            Align::Left => "---",
            Align::Right => "---:",
        })
        .collect();
    let _ = writeln!(s, "|{}|", rule.join("|"));
    for r in &t.rows {
        let cells: Vec<String> = r
            .cells
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let text = cell(&c.text);
                // The verdict column of a failed row in bold.
                if i == 0 && r.status.is_some_and(|s| s != table::Status::Pass) {
                    format!("**{text}**")
                } else {
                    text
                }
            })
            .collect();
        let _ = writeln!(s, "| {} |", cells.join(" | "));
    }
    s
}

/// A fenced block that the text itself cannot close.
fn fenced(text: &str) -> String {
    let mut longest = 0;
    let mut run = 0;
    for ch in text.chars() {
        run = if ch == '`' { run + 1 } else { 0 };
        longest = longest.max(run);
    }
    let fence = "`".repeat((longest + 1).max(3));
    // Terminal escape codes from an engine's stderr would garble the page.
    let clean: String = text
        .trim_end()
        .chars()
        .map(|c| {
            if c.is_control() && c != '\n' && c != '\t' {
                '\u{FFFD}'
            } else {
                c
            }
        })
        .collect();
    format!("{fence}text\n{clean}\n{fence}\n")
}

pub fn render(report: &VerifyReport) -> String {
    let mut s = String::new();
    let code = report.exit_code();
    let _ = writeln!(s, "# crossdem verify — {}\n", verdict_word(code));
    let _ = writeln!(
        s,
        "**Exit code {code}: {}.** {}. crossdem {}.\n",
        table::exit_meaning(code),
        table::counts(report),
        cell(&report.crossdem_version)
    );
    let _ = writeln!(
        s,
        "Exit codes: 0 every check within tolerance · 1 a check out of tolerance · 2 an error.\n"
    );
    s.push_str(&table(&table::overview(report)));
    let failing: Vec<_> = report.checks().filter(|c| !c.pass).collect();
    if !failing.is_empty() {
        s.push('\n');
        for c in failing {
            let exceeded = c.first_exceeded_at.map_or(String::new(), |t| {
                format!(", first exceeded at t = {} s", table::time(t))
            });
            let status = table::check_status(c);
            let what = if status == table::Status::Error {
                c.source_text().lines().next().unwrap_or("").to_string()
            } else {
                format!(
                    "|Δ| {} against {}{exceeded}",
                    table::short(c.difference),
                    c.tolerance_text()
                )
            };
            let _ = writeln!(
                s,
                "- **{}** {} · {} · {}: {}",
                status.word(),
                cell(&c.case),
                cell(&c.pair()),
                cell(&c.label()),
                cell(&what)
            );
        }
    }
    for c in &report.cases {
        let status = table::case_status(c);
        let _ = writeln!(s, "\n## {} — {}\n", cell(&c.case), status.word());
        let _ = writeln!(s, "{}\n", cell(c.description.trim()));
        if !c.errors.is_empty() {
            let _ = writeln!(s, "### Engine errors\n");
            for (engine, e) in &c.errors {
                let _ = writeln!(s, "- **{}**:\n", cell(&engine.to_string()));
                for line in fenced(e).lines() {
                    let _ = writeln!(s, "  {line}");
                }
                s.push('\n');
            }
        }
        let _ = writeln!(s, "### Engines\n");
        s.push_str(&table(&table::engines(c)));
        let _ = writeln!(s, "\n### Checks\n");
        s.push_str(&table(&table::checks(c)));
        if !c.skipped.is_empty() {
            let _ = writeln!(s, "\n### Skipped\n");
            for k in &c.skipped {
                let missing: Vec<String> = k.missing.iter().map(|e| e.to_string()).collect();
                let _ = writeln!(
                    s,
                    "- {} · {}: needs {}, which `--engines` left out",
                    cell(&k.tolerance.pair()),
                    cell(&k.tolerance.label()),
                    cell(&missing.join(", "))
                );
            }
        }
        let notes: Vec<String> = {
            let mut v: Vec<String> = c
                .checks
                .iter()
                .filter(|k| k.source.kind() == "stored")
                .map(|k| k.source_text())
                .collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        for n in notes {
            let _ = writeln!(s, "\nNote: {}", cell(&n));
        }
    }
    s
}

pub fn verdict_word(code: u8) -> &'static str {
    match code {
        0 => "PASS",
        1 => "FAIL",
        _ => "ERROR",
    }
}
