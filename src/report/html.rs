//! `report.html`: one self-contained page (inline CSS and SVG, no script, no external resource)
//! that opens offline in any browser.

use super::plot::{self, Curve, DiffPlot};
use super::table::{self, Align, Status, Table};
use crate::engine::EngineId;
use crate::verify::{CaseResult, Check, Obtained, VerifyReport};
use std::fmt::Write;

// The page and its SVGs share one escaping: `plot` owns it, beneath both.
pub use super::plot::esc;

const CSS: &str = r#"
*{box-sizing:border-box}
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;color:#1d1d1f;margin:0;background:#f6f7f9}
main{max-width:1380px;margin:0 auto;padding:16px 20px 40px}
h1{font-size:22px;margin:4px 0 10px}
h2{font-size:19px;margin:0 0 4px;display:flex;align-items:center;gap:10px}
h3{font-size:15px;margin:16px 0 6px;color:#333}
code{font:12px ui-monospace,"DejaVu Sans Mono",monospace;background:#eef0f3;padding:0 3px;border-radius:3px}
.banner{border-radius:8px;padding:12px 16px;margin:0 0 14px;color:#fff}
.banner.pass{background:#1e7e34}.banner.fail{background:#c62828}.banner.error{background:#8e0000}
.banner .big{font-size:20px;font-weight:700}
.banner .codes{opacity:.9;font-size:12.5px;margin-top:2px}
.banner ul{margin:6px 0 0;padding-left:20px}
.banner pre{white-space:pre-wrap;background:rgba(0,0,0,.25);padding:6px 8px;border-radius:4px;margin:4px 0;font-size:12px;max-height:12em;overflow:auto}
.help{font-size:12.5px;color:#444;margin:0 0 14px}
.case{background:#fff;border:1px solid #dcdfe4;border-radius:8px;padding:14px 16px;margin:16px 0}
.desc{margin:0 0 6px;color:#444}
.badge{font-size:12px;font-weight:700;border-radius:10px;padding:1px 9px;color:#fff}
.badge.pass{background:#1e7e34}.badge.fail{background:#c62828}.badge.error{background:#8e0000}
table{border-collapse:collapse;width:100%;font-size:12.5px;margin:2px 0}
th,td{border:1px solid #dcdfe4;padding:3px 6px;vertical-align:top;text-align:left}
th{background:#eef0f3;font-weight:600;white-space:nowrap}
td.r,th.r{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.nw{white-space:nowrap}
td.reason{font-size:11.5px;color:#333;min-width:260px}
tr.pass td:first-child{background:#d4edda;color:#155724;font-weight:700}
tr.pass td{background:#f3fbf5}
tr.fail td{background:#fde2e2}tr.fail td:first-child{background:#c62828;color:#fff;font-weight:700}
tr.error td{background:#fde2e2}tr.error td:first-child{background:#8e0000;color:#fff;font-weight:700}
td a{color:inherit}
.legend{display:flex;flex-wrap:wrap;gap:16px;font-size:12.5px;margin:4px 0 8px}
.legend span.sw{display:inline-block;width:26px;height:0;vertical-align:middle;margin-right:5px}
.plots{display:grid;grid-template-columns:repeat(auto-fill,minmax(400px,1fr));gap:10px}
figure{margin:0;border:1px solid #e3e5e8;border-radius:6px;padding:4px;background:#fff}
figure svg{display:block;width:100%;height:auto;margin:0 auto}
figcaption{font-size:11.5px;color:#555;padding:2px 4px}
pre.err{white-space:pre-wrap;background:#fff3f3;border:1px solid #f1b0b0;padding:6px 8px;border-radius:4px;font-size:12px;max-height:16em;overflow:auto}
.plot-error{color:#c62828}
footer{font-size:12px;color:#666;margin-top:20px}
"#;

pub fn table(t: &Table) -> String {
    let mut s = String::from("<table>\n<thead><tr>");
    for (h, a) in &t.headers {
        let class = if *a == Align::Right {
            " class=\"r\""
        } else {
            ""
        };
        let _ = write!(s, "<th{class}>{}</th>", esc(h));
    }
    s.push_str("</tr></thead>\n<tbody>\n");
    for r in &t.rows {
        match r.status {
            Some(st) => {
                let _ = write!(s, "<tr class=\"{}\">", st.class());
            }
            None => s.push_str("<tr>"),
        }
        for (i, c) in r.cells.iter().enumerate() {
            let (header, align) = t.headers.get(i).copied().unwrap_or(("", Align::Left));
            let class = match (align, header) {
                (Align::Right, _) => " class=\"r\"",
                (_, "reason") => " class=\"reason\"",
                (_, "metric" | "pair" | "tolerance" | "verdict" | "engine" | "case") => {
                    " class=\"nw\""
                }
                _ => "",
            };
            let title = c
                .title
                .as_ref()
                .map_or(String::new(), |t| format!(" title=\"{}\"", esc(t)));
            let inner = match &c.href {
                Some(h) => format!("<a href=\"{}\">{}</a>", esc(h), esc(&c.text)),
                None => esc(&c.text),
            };
            let _ = write!(s, "<td{class}{title}>{inner}</td>");
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</tbody>\n</table>\n");
    s
}

fn unit_of(e: &Obtained, column: &str) -> String {
    e.trace
        .series
        .iter()
        .find(|s| s.name == column)
        .map_or(String::new(), |s| s.unit.clone())
}

fn curves(c: &CaseResult, column: &str, span: Option<(f64, f64)>) -> Vec<Curve> {
    c.engines
        .iter()
        .filter_map(|e| {
            let (t, y) = (e.trace.time(), e.trace.get(column)?);
            let n = t.len().min(y.len());
            let (lo, hi) = match span {
                None => (0, n),
                Some((a, b)) => (
                    t[..n].partition_point(|x| *x < a),
                    t[..n].partition_point(|x| *x <= b),
                ),
            };
            let (t, y) = (&t[lo..hi], &y[lo..hi]);
            Some(Curve {
                engine: e.engine.to_string(),
                points: plot::downsample(t, y, plot::MAX_POINTS),
            })
        })
        .collect()
}

/// The first contact of a force column, widened by its duration on each side, if it is short
/// against the run (so that it is worth a close-up).
fn first_contact(c: &CaseResult, column: &str) -> Option<(f64, f64)> {
    let core = c.engines.first()?;
    let (t, f) = (core.trace.time(), core.trace.get(column)?);
    let s = f.iter().position(|x| *x != 0.0)?;
    let e = s + f[s..].iter().position(|x| *x == 0.0)?;
    let (ts, te) = (t[s.saturating_sub(1)], t[e]);
    let d = te - ts;
    let total = t.last()? - t.first()?;
    (d > 0.0 && d < 0.2 * total).then_some((ts - d, te + d))
}

/// Columns of the case's traces, in the core's order, then any only other engines have.
fn columns(c: &CaseResult) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for e in &c.engines {
        for n in e.trace.names() {
            if !out.iter().any(|o| o == n) {
                out.push(n.to_string());
            }
        }
    }
    out
}

/// Energy terms worth a plot: e_total first, then the main terms, leaving out terms that are
/// zero throughout in every engine (e.g. rotational energy of a ball that never spins).
fn energy_columns(c: &CaseResult) -> Vec<String> {
    const ORDER: [&str; 5] = [
        "e_total",
        "e_kin_trans",
        "e_pot",
        "e_el_normal",
        "e_diss_normal",
    ];
    let all = columns(c);
    let nonzero = |n: &str| {
        c.engines
            .iter()
            .any(|e| e.trace.get(n).is_some_and(|v| v.iter().any(|x| *x != 0.0)))
    };
    let mut out: Vec<String> = ORDER
        .iter()
        .filter(|n| all.iter().any(|a| a == *n) && nonzero(n))
        .map(|n| n.to_string())
        .collect();
    for n in &all {
        if n.starts_with("e_") && !out.contains(n) && nonzero(n) && out.len() < 8 {
            out.push(n.clone());
        }
    }
    out
}

fn figure(svg: String, caption: &str) -> String {
    format!(
        "<figure>{svg}<figcaption>{}</figcaption></figure>\n",
        esc(caption)
    )
}

fn overlay_figure(
    c: &CaseResult,
    column: &str,
    what: &str,
    span: Option<(f64, f64)>,
) -> Option<String> {
    let cs = curves(c, column, span);
    if cs.is_empty() {
        return None;
    }
    let unit = c
        .engines
        .iter()
        .map(|e| unit_of(e, column))
        .find(|u| !u.is_empty())
        .unwrap_or_default();
    let y_desc = if unit.is_empty() {
        column.to_string()
    } else {
        format!("{column} [{unit}]")
    };
    let names: Vec<&str> = cs.iter().map(|k| k.engine.as_str()).collect();
    let title = match span {
        None => column.to_string(),
        Some(_) => format!("{column}, first contact"),
    };
    Some(figure(
        plot::overlay(&title, "t [s]", &y_desc, &cs),
        &format!("{what}: {}", names.join(", ")),
    ))
}

/// A staged specimen's curves: σ1/σ3 and the void ratio against ε11 over the last stage (the
/// compression), and the mean speed against cycles over the first (the consolidation).
fn specimen_figures(c: &CaseResult) -> String {
    // Rows of one stage of an engine's trace, as (x, y) pairs.
    let pairs = |e: &Obtained, x: &str, y: &str, first: bool| -> Option<Vec<(f64, f64)>> {
        let (st, xs, ys) = (e.trace.get("stage")?, e.trace.get(x)?, e.trace.get(y)?);
        let last = st.last()? - 1.0;
        let keep = |k: usize| if first { st[k] == 0.0 } else { st[k] >= last };
        let pts: Vec<(f64, f64)> = (0..st.len())
            .filter(|&k| keep(k) && ys[k].is_finite())
            .map(|k| (xs[k], ys[k]))
            .collect();
        let (px, py): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
        Some(plot::downsample(&px, &py, plot::MAX_POINTS))
    };
    let mut out = String::new();
    for (x, y, first, title, x_desc, y_desc) in [
        (
            "eps11",
            "stress_ratio",
            false,
            "σ1/σ3 against axial strain",
            "ε11 [-]",
            "σ1/σ3 [-]",
        ),
        (
            "eps11",
            "void_ratio",
            false,
            "void ratio against axial strain",
            "ε11 [-]",
            "e [-]",
        ),
        (
            "t",
            "mean_speed",
            true,
            "mean speed, consolidation",
            "cycles",
            "mean speed [m/s]",
        ),
    ] {
        let curves: Vec<Curve> = c
            .engines
            .iter()
            .filter_map(|e| {
                let mut points = pairs(e, x, y, first)?;
                if x == "t" {
                    // Cycles are time over the engine's step.
                    points.iter_mut().for_each(|p| p.0 /= e.summary.run.dt);
                }
                Some(Curve {
                    engine: e.engine.to_string(),
                    points,
                })
            })
            .filter(|k| !k.points.is_empty())
            .collect();
        if curves.is_empty() {
            continue;
        }
        let names: Vec<&str> = curves.iter().map(|k| k.engine.as_str()).collect();
        out.push_str(&figure(
            plot::overlay(title, x_desc, y_desc, &curves),
            &format!("{title}: {}", names.join(", ")),
        ));
    }
    out
}

/// The |Δ| plot of a column check, or why there is none.
fn diff_figure(k: &Check) -> Option<String> {
    let s = k.differences.as_ref()?;
    let (column, window) = k.tolerance.column()?;
    let (of, other) = (k.tolerance.of, k.tolerance.against?);
    if s.t.is_empty() {
        return Some(format!(
            "<figure><p class=\"plot-error\">{}: no rows at common times</p></figure>\n",
            esc(&k.label())
        ));
    }
    let span = (s.t[0], s.t[s.t.len() - 1]);
    let (a, b) = window.map_or(span, |(a, b)| (a.max(span.0), b.min(span.1)));
    let tol: Vec<(f64, f64)> = match (k.bound_at(a), k.bound_at(b)) {
        (Some(ya), Some(yb)) if b >= a => vec![(a, ya), (b, yb)],
        _ => Vec::new(),
    };
    let rows = if s.t.len() < s.rows_of {
        format!(
            "{} aligned rows of {}: the other trace is stored decimated",
            s.t.len(),
            s.rows_of
        )
    } else {
        format!("{} aligned rows", s.t.len())
    };
    let mut caption = format!(
        "|Δ {column}| {of} vs {other} ({}; {rows}); upper envelope, exact zeros on the bottom axis",
        k.source.kind()
    );
    if let (Some(&(_, y0)), Some(bound)) = (tol.first(), k.tolerance.bound()) {
        let _ = write!(caption, "; dashed: tolerance {}", table::short(Some(y0)));
        if bound.rel.is_some() {
            let _ = write!(
                caption,
                " = rel × max|{other}| ({})",
                table::short(k.reference)
            );
        }
        if let Some(d) = bound.decade_s {
            let _ = write!(caption, ", growing ×10 per {d} s");
        }
    }
    if k.tolerance.expected_disagreement {
        caption.push_str("; an expected disagreement: it must exceed the line");
    }
    if let Some((a, b)) = window {
        let _ = write!(caption, "; checked over {a}–{b} s only (grey: not checked)");
    }
    if let Some(t) = k.first_exceeded_at {
        let _ = write!(caption, "; FIRST EXCEEDED at t = {} s", table::time(t));
    }
    // The core's own comparisons read "vs ENGINE"; the core under another engine's
    // conventions names itself, so the two plots of one column tell apart.
    let title = match of {
        EngineId::Crossdem => format!("|Δ {column}| vs {other}"),
        _ => format!("|Δ {column}| {of} vs {other}"),
    };
    let p = DiffPlot {
        title,
        y_desc: if s.unit.is_empty() {
            "|Δ|".into()
        } else {
            format!("|Δ| [{}]", s.unit)
        },
        curve: Curve {
            engine: other.to_string(),
            points: plot::envelope(&s.t, &s.d, plot::MAX_POINTS),
        },
        span,
        tolerance: tol,
        window,
        first_exceeded: k.first_exceeded_at,
    };
    Some(figure(plot::diff(&p), &caption))
}

fn legend(c: &CaseResult) -> String {
    let mut s = String::from("<div class=\"legend\">");
    for e in &c.engines {
        let name = e.engine.to_string();
        let (_, width, alpha) = plot::engine_style(&name);
        let _ = write!(
            s,
            "<span><span class=\"sw\" style=\"border-top:{}px solid {};opacity:{alpha}\"></span>{} ({})</span>",
            width.max(2),
            plot::css_color(&name),
            esc(&name),
            table::source_kind(&e.source)
        );
    }
    s.push_str("</div>\n");
    s
}

fn case_section(c: &CaseResult) -> String {
    let mut s = String::new();
    let st = table::case_status(c);
    let _ = writeln!(
        s,
        "<section class=\"case\" id=\"{}\">\n<h2>{} <span class=\"badge {}\">{}</span></h2>\n<p class=\"desc\">{}</p>",
        esc(&table::anchor(&c.case)),
        esc(&c.case),
        st.class(),
        st.word(),
        esc(&c.description)
    );
    if !c.errors.is_empty() {
        s.push_str("<h3>Engine errors</h3>\n");
        for (engine, e) in &c.errors {
            let _ = writeln!(
                s,
                "<p><b>{}</b>:</p><pre class=\"err\">{}</pre>",
                esc(&engine.to_string()),
                esc(e)
            );
        }
    }
    s.push_str("<h3>Engines</h3>\n");
    s.push_str(&table(&table::engines(c)));
    s.push_str("<h3>Checks</h3>\n");
    s.push_str(&table(&table::checks(c)));

    let cols = columns(c);
    let mut traces = String::new();
    for col in cols.iter().filter(|n| n.ends_with(".z")) {
        traces.extend(overlay_figure(c, col, "position", None));
    }
    for col in cols.iter().filter(|n| n.ends_with(".fn")) {
        traces.extend(overlay_figure(c, col, "contact force", None));
        if let Some(span) = first_contact(c, col) {
            let what = format!(
                "close-up of the first contact, {:.4}–{:.4} s",
                span.0, span.1
            );
            traces.extend(overlay_figure(c, col, &what, Some(span)));
        }
    }
    traces.push_str(&specimen_figures(c));
    for col in energy_columns(c) {
        traces.extend(overlay_figure(c, &col, "energy term", None));
    }
    if !traces.is_empty() {
        s.push_str("<h3>Traces, all engines overlaid</h3>\n");
        s.push_str(&legend(c));
        let _ = write!(s, "<div class=\"plots\">\n{traces}</div>\n");
    }
    let diffs: String = c.checks.iter().filter_map(diff_figure).collect();
    if !diffs.is_empty() {
        let _ = writeln!(
            s,
            "<h3 id=\"{}-differences\">Differences of every compared pair (log scale), with the \
             tolerance</h3>",
            esc(&table::anchor(&c.case))
        );
        let _ = write!(s, "<div class=\"plots\">\n{diffs}</div>\n");
    }
    s.push_str("</section>\n");
    s
}

fn banner(report: &VerifyReport) -> String {
    let code = report.exit_code();
    let class = match code {
        0 => Status::Pass,
        1 => Status::Fail,
        _ => Status::Error,
    }
    .class();
    let errors: Vec<(&str, String, &str)> = report
        .cases
        .iter()
        .flat_map(|c| {
            c.errors
                .iter()
                .map(move |(e, m)| (c.case.as_str(), e.to_string(), m.as_str()))
        })
        .collect();
    let mut s = format!(
        "<div class=\"banner {class}\">\n<div class=\"big\">{} — exit code {code}: {}</div>\n\
         <div>{}</div>\n\
         <div class=\"codes\">exit codes: 0 every check within tolerance · 1 a check out of tolerance · 2 an error (bad scene, engine crash, missing reference)</div>\n",
        super::markdown::verdict_word(code),
        table::exit_meaning(code),
        esc(&table::counts(report)),
    );
    if !errors.is_empty() {
        s.push_str("<ul>\n");
        for (case, engine, m) in errors {
            let _ = writeln!(
                s,
                "<li><b>{}</b> · {}:<pre>{}</pre></li>",
                esc(case),
                esc(&engine),
                esc(m)
            );
        }
        s.push_str("</ul>\n");
    }
    let failing: Vec<&Check> = report.checks().filter(|c| !c.pass).collect();
    if !failing.is_empty() {
        s.push_str("<ul>\n");
        for c in failing {
            let status = table::check_status(c);
            let what = if status == Status::Error {
                c.source_text().lines().next().unwrap_or("").to_string()
            } else {
                let exceeded = c.first_exceeded_at.map_or(String::new(), |t| {
                    format!(", first exceeded at t = {} s", table::time(t))
                });
                format!(
                    "|Δ| {} against {}{exceeded}",
                    table::short(c.difference),
                    c.tolerance_text()
                )
            };
            let _ = writeln!(
                s,
                "<li>{} {} · {} · {}: {}</li>",
                status.word(),
                esc(&c.case),
                esc(&c.pair()),
                esc(&c.label()),
                esc(&what)
            );
        }
        s.push_str("</ul>\n");
    }
    s.push_str("</div>\n");
    s
}

pub fn render(report: &VerifyReport) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>crossdem verify — {}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        super::markdown::verdict_word(report.exit_code())
    );
    let _ = writeln!(
        s,
        "<h1>crossdem verify <small style=\"font-weight:400;color:#666\">crossdem {}</small></h1>",
        esc(&report.crossdem_version)
    );
    s.push_str(&banner(report));
    s.push_str(&table(&table::overview(report)));
    s.push_str(
        "<p class=\"help\">Each case lists the engines that ran (<b>live</b> on this machine, or \
         <b>stored</b> from <code>reference/</code>, with the reason), then every tolerance its \
         case file declares: a metric of the core against the exact solution or another engine, \
         or a trace column compared row by row at common times. <i>of tol.</i> is |Δ| as a share \
         of what the tolerance allows (a relative tolerance allows rel × |reference|), \
         <i>exceeded at</i> the first time a column broke its bound. The plots overlay every \
         engine's trace (crossdem wide and translucent underneath), then show |Δ| against time \
         on a log scale with the tolerance dashed in red; a grey band is outside the checked \
         window.</p>\n",
    );
    for c in &report.cases {
        s.push_str(&case_section(c));
    }
    let _ = writeln!(
        s,
        "<footer>Written by <code>crossdem verify</code>; the same tables are in report.md, the \
         results in summary.json (schema {}) and junit.xml.</footer>\n</main>\n</body>\n</html>",
        super::schema::SCHEMA
    );
    s
}

/// `converge.html`: the ladder, the references, the fits and the plots of one case, as one
/// self-contained page. The case name comes from the scene (untrusted): every text is escaped.
pub fn converge(r: &crate::converge::Report, plots: &[(String, String, String)]) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>crossdem converge — {}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        esc(&r.case)
    );
    let _ = writeln!(s, "<h1>crossdem converge: {}</h1>", esc(&r.case));
    let _ = writeln!(
        s,
        "<p class=\"help\">dt ladder {} s (case dt {:e} s{}). {}. {}. {}.</p>",
        esc(&r
            .dts
            .iter()
            .map(|d| format!("{d:.4e}"))
            .collect::<Vec<_>>()
            .join(", ")),
        r.case_dt,
        r.stable_step
            .map_or(String::new(), |x| format!(", stable step {x:.4e} s")),
        esc(&r.phase_method),
        esc(&r.error_method),
        esc(&r.order_method)
    );
    for n in &r.notes {
        let _ = writeln!(s, "<p class=\"help\">note: {}</p>", esc(n));
    }
    let failed: Vec<&crate::converge::RunRecord> =
        r.runs.iter().filter(|x| x.failed.is_some()).collect();
    if !failed.is_empty() {
        s.push_str("<div class=\"banner fail\"><div class=\"big\">Some runs failed</div><ul>\n");
        for f in failed {
            let _ = writeln!(
                s,
                "<li>{} {} dt {:e} phase {}: <pre>{}</pre></li>",
                esc(&f.engine),
                esc(&f.variant),
                f.dt,
                f.phase,
                esc(f.failed.as_deref().unwrap_or(""))
            );
        }
        s.push_str("</ul></div>\n");
    }
    s.push_str("<div class=\"case\"><h3>References</h3>\n<table><thead><tr><th>metric</th><th>kind</th><th>note</th></tr></thead><tbody>\n");
    for x in &r.references {
        let _ = writeln!(
            s,
            "<tr><td class=\"nw\">{}</td><td>{}</td><td class=\"reason\">{}</td></tr>",
            esc(&x.metric),
            esc(&x.kind),
            esc(&x.note)
        );
    }
    s.push_str("</tbody></table>\n<h3>Fitted orders</h3>\n<table><thead><tr><th>engine</th><th>variant</th><th>metric</th><th class=\"r\">order</th><th class=\"r\">lo</th><th class=\"r\">hi</th><th class=\"r\">finest error</th></tr></thead><tbody>\n");
    for f in &r.fits {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"nw\">{}</td><td class=\"r\">{:.3}</td><td class=\"r\">{:.3}</td><td class=\"r\">{:.3}</td><td class=\"r\">{:.3e}</td></tr>",
            esc(&f.engine),
            esc(&f.variant),
            esc(&f.metric),
            f.order,
            f.order_lo,
            f.order_hi,
            f.finest_error
        );
    }
    s.push_str("</tbody></table>\n<h3>Runs</h3>\n<table><thead><tr><th>engine</th><th>variant</th><th class=\"r\">dt [s]</th><th class=\"r\">phase</th><th class=\"r\">steps</th><th class=\"r\">solver [s]</th><th class=\"r\">process [s]</th><th class=\"r\">trace [B]</th><th>status</th></tr></thead><tbody>\n");
    for x in &r.runs {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td class=\"r\">{:.4e}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{:.4}</td><td class=\"r\">{:.4}</td><td class=\"r\">{}</td><td>{}</td></tr>",
            esc(&x.engine),
            esc(&x.variant),
            x.dt,
            x.phase,
            x.steps,
            x.wall_s,
            x.process_s,
            x.trace_bytes,
            esc(x.failed.as_deref().unwrap_or("ok"))
        );
    }
    s.push_str("</tbody></table></div>\n");
    s.push_str(
        "<p class=\"help\">Each metric: |error| against dt and against the solver's wall time, \
         log–log, one series per engine and core variant. On the time plot the dashed black \
         staircase through ringed points is the Pareto front: the lowest error any engine or \
         variant reached for that much time or less.</p>\n<div class=\"plots\">\n",
    );
    for (m, a, b) in plots {
        let _ = writeln!(
            s,
            "<figure>{a}<figcaption>{}: error against dt</figcaption></figure>\n<figure>{b}<figcaption>{}: error against solver time</figcaption></figure>",
            esc(m),
            esc(m)
        );
    }
    s.push_str(
        "</div>\n<footer>Written by <code>crossdem converge</code>; the numbers are in \
         converge.json.</footer>\n</main>\n</body>\n</html>\n",
    );
    s
}
