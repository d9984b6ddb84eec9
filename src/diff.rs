//! `crossdem diff CASE A B`: where two engines' runs of one scene part, which quantity led, and
//! which of the core's convention options explains it (issue 16).
//!
//! Both sides run the scene with a trace row every step and every sphere tracked (position,
//! velocity, spin, contact force), cut to the window. The first row at which any quantity
//! differs by more than `abs + rel·scale` (scale: the largest |value| of that column over the
//! window on either side) is where the sides part; every column's own first such row orders
//! the chain (a spin that parts before the velocity it drives, before the position).
//!
//! Then the core runs under each side's set (the scene's conventions for `crossdem`, the
//! engine's for `E` and `crossdem@E`; the scene's clamp, or none for `SIDE:unclamped`), and once
//! per option on which those differ, from side A's set with that one option switched to side
//! B's value. The option whose switch alone makes the core
//! leave A where A and B part is the one that explains it; the core under B's set shows how far
//! it reproduces B. Where the core under a side's own set does not follow that side, no option
//! explains the difference: that is a new finding, and it is said so.
//!
//! Finally the spheres' state one row before the parting, from side A, is written as a scene
//! (`DIR/reduced.toml`, contact histories not carried: a scene has none) and diffed again.
//!
//! `DIR/diff.html` plots |Δ| of the parting body's quantities against time, the parting marked,
//! above the text report.
//!
//! Scope: bodies, not contacts. Per-contact quantities (spring histories, arms) from YADE's
//! interactions and LIGGGHTS' `pair/gran/local` are not read yet; the chain is of the bodies'
//! quantities, and the reduced scene holds every sphere (diff takes scenes of at most
//! [`MAX_SPHERES`]).

use crate::adapters::{self, AdapterOptions};
use crate::dem::{ContactProbe, World};
use crate::error::{Error, Result};
use crate::run::{run_core, Engine, RunOptions};
use crate::scene::{Conventions, Field, Setup, Track};
use crate::trace::Trace;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

/// Per-step output of every sphere is what diff compares: it is for reduced scenes.
pub const MAX_SPHERES: usize = 64;

/// Who runs one side of a diff.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Who {
    /// The core under the scene's own conventions.
    Core,
    /// The core under an engine's conventions, `crossdem@ENGINE`.
    CoreAs(Engine),
    /// YADE or LIGGGHTS, run live.
    External(Engine),
}

/// One side of a diff: who runs it, and whether the clamp is switched off (`SIDE:unclamped`).
///
/// The no-tension clamp is a per-rule scene setting (`no_tension`), not a convention, so a
/// side cannot take it from an engine's convention set; `:unclamped` runs that side with every
/// rule's clamp off (the deck with `limitForce off`, the core with `no_tension = false`), so
/// that a generated deck without the clamp can be held against the core with it, and diff can
/// name the clamp as the cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Side {
    pub who: Who,
    pub unclamped: bool,
}

impl Side {
    pub const CORE: Side = Side {
        who: Who::Core,
        unclamped: false,
    };
}

impl FromStr for Side {
    type Err = Error;
    fn from_str(s: &str) -> Result<Side> {
        let engine = |e: &str| match e {
            "yade" => Some(Engine::Yade),
            "liggghts" => Some(Engine::Liggghts),
            _ => None,
        };
        let (base, unclamped) = match s.split_once(':') {
            Some((base, "unclamped")) => (base, Some(true)),
            Some(_) => (s, None),
            None => (s, Some(false)),
        };
        let who = match base {
            "crossdem" => Some(Who::Core),
            _ => match base.strip_prefix("crossdem@") {
                Some(e) => engine(e).map(Who::CoreAs),
                None => engine(base).map(Who::External),
            },
        };
        match (who, unclamped) {
            (Some(who), Some(unclamped)) => Ok(Side { who, unclamped }),
            _ => Err(Error::Usage(format!(
                "diff: unknown side `{}`; choose from crossdem, crossdem@yade, \
                 crossdem@liggghts, yade, liggghts, each optionally with `:unclamped` (every \
                 rule's no-tension clamp off)",
                s.escape_debug()
            ))),
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.who {
            Who::Core => write!(f, "crossdem")?,
            Who::CoreAs(e) => write!(f, "crossdem@{}", e.name())?,
            Who::External(e) => write!(f, "{}", e.name())?,
        }
        if self.unclamped {
            write!(f, ":unclamped")?;
        }
        Ok(())
    }
}

/// What the core is set to follow a side with: the convention options, and the clamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Set {
    pub conventions: Conventions,
    /// Every rule's `no_tension`, or `None` where the scene's rules differ in it (and the side
    /// leaves them as they are).
    pub no_tension: Option<bool>,
}

impl Set {
    /// The scene with this set applied.
    pub fn apply(&self, setup: &Setup) -> Setup {
        let mut s = setup.clone();
        s.conventions = self.conventions;
        if let Some(v) = self.no_tension {
            for r in &mut s.rules {
                r.no_tension = v;
            }
        }
        s
    }
}

/// The scene's clamp when every rule agrees on it.
fn scene_clamp(setup: &Setup) -> Option<bool> {
    let first = setup.rules.first().is_none_or(|r| r.no_tension);
    setup
        .rules
        .iter()
        .all(|r| r.no_tension == first)
        .then_some(first)
}

/// The scene as a side runs it: with every rule's clamp off for `:unclamped`.
fn as_side(setup: &Setup, side: Side) -> Setup {
    let mut s = setup.clone();
    if side.unclamped {
        for r in &mut s.rules {
            r.no_tension = false;
        }
    }
    s
}

/// What `diff` is asked.
#[derive(Debug, Clone)]
pub struct Options {
    pub rel: f64,
    pub abs: f64,
    /// Simulated-time window [t0, t1], s; the runs stop at t1.
    pub window: Option<(f64, f64)>,
    pub out: PathBuf,
    pub timeout: Duration,
    /// Write and re-diff the reduced scene.
    pub reduce: bool,
}

/// Where two traces part.
#[derive(Debug, Clone, PartialEq)]
pub struct Parting {
    /// Row, which is the step (one row per step).
    pub row: usize,
    pub t: f64,
    /// The column with the largest excess over its bound at that row.
    pub column: String,
    /// Every column that parts in the window, by its own first row.
    pub chain: Vec<(String, usize)>,
}

/// The outcome: `None` when the two agree over the window.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub parting: Option<Parting>,
    /// The convention option whose switch alone explains the parting, if one does.
    pub explained_by: Option<&'static str>,
    pub report: String,
}

/// The scene with a row every step, every sphere tracked, cut to the window's end.
pub fn prepare(setup: &Setup, window: Option<(f64, f64)>) -> Result<Setup> {
    let refuse = |why: String| Error::Usage(format!("diff {}: {why}", setup.name));
    if setup.spheres.len() > MAX_SPHERES {
        return Err(refuse(format!(
            "{} spheres; diff writes every sphere's state every step and takes at most {} \
             (reduce the scene to the bodies that matter first)",
            setup.spheres.len(),
            MAX_SPHERES
        )));
    }
    let mut s = setup.clone();
    if let Some((t0, t1)) = window {
        if !(t0.is_finite() && t1.is_finite() && 0.0 <= t0 && t0 < t1) {
            return Err(Error::Usage(format!(
                "--window: need 0 ≤ T0 < T1 (s), got {t0},{t1}"
            )));
        }
        s.steps = s.steps.min((t1 / s.dt).ceil() as u64).max(1);
    }
    s.output_every = 1;
    s.summary = None;
    use Field::*;
    s.track = (0..s.spheres.len())
        .map(|i| Track {
            body: i,
            name: sphere_name(setup, i),
            fields: vec![X, Y, Z, Vx, Vy, Vz, Wx, Wy, Wz, Fx, Fy, Fz],
        })
        .collect();
    Ok(s)
}

fn sphere_name(setup: &Setup, i: usize) -> String {
    setup.spheres[i]
        .name
        .clone()
        .unwrap_or_else(|| format!("sphere{i}"))
}

/// The set under which the core follows a side: the engine's conventions, the side's clamp.
pub fn follower(setup: &Setup, side: Side) -> Set {
    let conventions = match side.who {
        Who::Core => setup.conventions,
        Who::CoreAs(e) | Who::External(e) => {
            adapters::conventions_of(e, setup.conventions).unwrap_or(setup.conventions)
        }
    };
    Set {
        conventions,
        no_tension: if side.unclamped {
            Some(false)
        } else {
            scene_clamp(setup)
        },
    }
}

fn quiet_core() -> RunOptions {
    RunOptions {
        threads: Some(1),
        ..Default::default()
    }
}

/// Runs one side on the prepared scene.
fn obtain(setup: &Setup, side: Side, timeout: Duration) -> Result<Trace> {
    match side.who {
        Who::Core | Who::CoreAs(_) => core_under(setup, follower(setup, side)),
        Who::External(e) => {
            let mut opts = AdapterOptions::from_env();
            opts.timeout = Some(timeout);
            let s = as_side(setup, side);
            let run = match e {
                Engine::Yade => adapters::yade::run(&s, &opts)?,
                _ => adapters::liggghts::run(&s, &opts)?,
            };
            Ok(run.trace)
        }
    }
}

fn core_under(setup: &Setup, c: Set) -> Result<Trace> {
    Ok(run_core(&c.apply(setup), &quiet_core())?.0)
}

/// The rows of the window, by the time column.
fn window_rows(t: &[f64], window: Option<(f64, f64)>) -> (usize, usize) {
    match window {
        None => (0, t.len()),
        Some((t0, t1)) => {
            let lo = t
                .iter()
                .position(|&x| x >= t0 - 1e-12 * t1)
                .unwrap_or(t.len());
            let hi = t
                .iter()
                .rposition(|&x| x <= t1 * (1.0 + 1e-12))
                .map_or(lo, |k| k + 1);
            (lo, hi.max(lo))
        }
    }
}

/// The bodies' quantities (`sphere.x`, `floor.fn`, …): the energy columns are bookkeeping that
/// each engine's script integrates its own way (verify compares them, with their reasons).
fn compared(column: &str) -> bool {
    column.contains('.')
}

/// `body.x` → `body.x*` (position), `body.vy` → `body.v*`, `body.wz` → `body.w*`,
/// `body.fx` → `body.f*`; other columns are their own family.
fn family(column: &str) -> String {
    match column.rsplit_once('.') {
        Some((body, q)) => match q {
            "x" | "y" | "z" => format!("{body}.x*"),
            "vx" | "vy" | "vz" => format!("{body}.v*"),
            "wx" | "wy" | "wz" => format!("{body}.w*"),
            "fx" | "fy" | "fz" => format!("{body}.f*"),
            _ => column.to_string(),
        },
        None => column.to_string(),
    }
}

/// The first row where `a` and `b` part beyond `abs + rel·scale`, over their common columns.
pub fn first_parting(
    a: &Trace,
    b: &Trace,
    rel: f64,
    abs: f64,
    window: Option<(f64, f64)>,
) -> Result<Option<Parting>> {
    let ta = a
        .get("t")
        .ok_or_else(|| Error::Usage("diff: a trace has no time column".into()))?;
    let tb = b
        .get("t")
        .ok_or_else(|| Error::Usage("diff: a trace has no time column".into()))?;
    let n = ta.len().min(tb.len());
    if ta.len() != tb.len() {
        return Err(Error::Usage(format!(
            "diff: the two traces have {} and {} rows; a run stopped early (its error says why)",
            ta.len(),
            tb.len()
        )));
    }
    let (lo, hi) = window_rows(&ta[..n], window);
    let scales = family_scales(a, b, lo..hi);
    let mut first: Option<(usize, f64, String)> = None;
    let mut chain = Vec::new();
    for s in a.series.iter().filter(|s| compared(&s.name)) {
        let Some(vb) = b.get(&s.name) else { continue };
        let va = &s.values;
        let scale = scales.get(&family(&s.name)).copied().unwrap_or(0.0);
        let bound = abs + rel * scale;
        let parted = (lo..hi).find(|&k| {
            // A NaN on either side parts the two: it is never within a bound.
            let d = (va[k] - vb[k]).abs();
            d.is_nan() || d > bound
        });
        if let Some(k) = parted {
            let excess = (va[k] - vb[k]).abs() / bound.max(f64::MIN_POSITIVE);
            chain.push((s.name.clone(), k));
            let better = match &first {
                None => true,
                Some((r, e, _)) => k < *r || (k == *r && excess > *e),
            };
            if better {
                first = Some((k, excess, s.name.clone()));
            }
        }
    }
    chain.sort_by_key(|(_, k)| *k);
    Ok(first.map(|(row, _, column)| Parting {
        row,
        t: ta[row],
        column,
        chain,
    }))
}

/// Each quantity family's scale over `rows`: its largest finite |value| on either side. A
/// quantity is judged on its family's scale on its body (x, y, z together; vx, vy, vz; …), so
/// that a component that stays near zero (a resting ball's vz) is not judged on its own
/// round-off.
fn family_scales(a: &Trace, b: &Trace, rows: std::ops::Range<usize>) -> BTreeMap<String, f64> {
    let mut scales = BTreeMap::new();
    for s in a.series.iter().filter(|s| compared(&s.name)) {
        let Some(vb) = b.get(&s.name) else { continue };
        let m = rows
            .clone()
            .map(|k| s.values[k].abs().max(vb[k].abs()))
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let e = scales.entry(family(&s.name)).or_insert(0.0f64);
        *e = e.max(m);
    }
    scales
}

/// The largest relative difference (over each quantity's family scale) up to row `upto`,
/// exclusive.
fn max_rel(a: &Trace, b: &Trace, upto: usize) -> f64 {
    let rows = a.series.first().map_or(0, |s| s.values.len());
    let rows = upto
        .min(rows)
        .min(b.series.first().map_or(0, |s| s.values.len()));
    let scales = family_scales(a, b, 0..rows);
    let mut worst = 0.0f64;
    for s in a.series.iter().filter(|s| compared(&s.name)) {
        let Some(vb) = b.get(&s.name) else { continue };
        let scale = scales.get(&family(&s.name)).copied().unwrap_or(0.0);
        if scale > 0.0 {
            for (x, y) in s.values[..rows].iter().zip(&vb[..rows]) {
                worst = worst.max((x - y).abs() / scale);
            }
        }
    }
    worst
}

/// `switch(a, b)`: set `a` with one option taken from set `b`.
type Switch = fn(&Set, &Set) -> Set;

/// Each option: its name, and how to switch it alone. The five conventions, then the clamp.
fn options() -> [(&'static str, Switch); 6] {
    fn conv(a: &Set, c: Conventions) -> Set {
        Set {
            conventions: c,
            ..*a
        }
    }
    [
        ("tangential_history", |a, b| {
            conv(
                a,
                Conventions {
                    tangential_history: b.conventions.tangential_history,
                    ..a.conventions
                },
            )
        }),
        ("wall_torque_arm", |a, b| {
            conv(
                a,
                Conventions {
                    wall_torque_arm: b.conventions.wall_torque_arm,
                    ..a.conventions
                },
            )
        }),
        ("history_at_step0", |a, b| {
            conv(
                a,
                Conventions {
                    history_at_step0: b.conventions.history_at_step0,
                    ..a.conventions
                },
            )
        }),
        ("rolling_history", |a, b| {
            conv(
                a,
                Conventions {
                    rolling_history: b.conventions.rolling_history,
                    ..a.conventions
                },
            )
        }),
        ("wall_rolling_spin", |a, b| {
            conv(
                a,
                Conventions {
                    wall_rolling_spin: b.conventions.wall_rolling_spin,
                    ..a.conventions
                },
            )
        }),
        ("no_tension", |a, b| Set {
            no_tension: b.no_tension,
            ..*a
        }),
    ]
}

/// An option's value as the scene file writes it (`no_tension` as the rules' own key).
fn spelled(c: &Set, option: &str) -> String {
    if option == "no_tension" {
        return match c.no_tension {
            Some(v) => v.to_string(),
            None => "\"per rule\"".into(),
        };
    }
    let v = serde_json::to_value(c.conventions).unwrap_or_default();
    v.get(option)
        .and_then(|x| x.as_str())
        .map(|s| format!("\"{s}\""))
        .unwrap_or_else(|| "?".into())
}

fn row_table(a: &Trace, b: &Trace, names: (&str, &str), body: &str, rows: &[usize]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "  {:<14} {:>5} {:>24} {:>24} {:>11} {:>11}",
        "quantity", "step", names.0, names.1, "|Δ|", "rel Δ"
    );
    for col in a.series.iter().filter(|c| c.name.starts_with(body)) {
        let Some(vb) = b.get(&col.name) else { continue };
        if rows.iter().all(|&r| col.values[r] == 0.0 && vb[r] == 0.0) {
            continue; // a quantity the motion does not have (a planar case's z)
        }
        for &r in rows {
            let (x, y) = (col.values[r], vb[r]);
            let d = (x - y).abs();
            let m = x.abs().max(y.abs());
            let rel = if m > 0.0 { d / m } else { 0.0 };
            let _ = writeln!(
                s,
                "  {:<14} {:>5} {:>24.16e} {:>24.16e} {:>11.3e} {:>11.3e}",
                col.name, r, x, y, d, rel
            );
        }
    }
    s
}

/// Runs the diff and writes `DIR/diff.txt` (and the reduced scene).
pub fn diff(setup: &Setup, a: Side, b: Side, opts: &Options) -> Result<Outcome> {
    let prepared = prepare(setup, opts.window)?;
    let ta = obtain(&prepared, a, opts.timeout)?;
    let tb = obtain(&prepared, b, opts.timeout)?;
    // The engines' traces come checked (declared columns, finite, complete: see
    // crate::integrity); a non-finite value left in either parts the two at its row.
    let mut r = String::new();
    let _ = writeln!(
        r,
        "diff {}: {a} vs {b}, {} steps of dt = {} s, bound |Δ| ≤ {} + {}·(the largest |value| of the quantity's family on its body)",
        setup.name, prepared.steps, prepared.dt, opts.abs, opts.rel
    );
    let parting = first_parting(&ta, &tb, opts.rel, opts.abs, opts.window)?;
    let Some(p) = parting.clone() else {
        let _ = writeln!(
            r,
            "agree: every quantity of every sphere within the bound over the window (largest \
             relative difference {:.3e})",
            max_rel(&ta, &tb, usize::MAX)
        );
        return finish(
            opts,
            Outcome {
                parting,
                explained_by: None,
                report: r,
            },
        );
    };
    let body = p.column.split('.').next().unwrap_or("").to_string();
    let _ = writeln!(
        r,
        "part at step {} (t = {} s): `{}` first, on body `{body}`",
        p.row, p.t, p.column
    );
    let chain: Vec<String> = p
        .chain
        .iter()
        .take(12)
        .map(|(c, k)| format!("{c} (step {k})"))
        .collect();
    let _ = writeln!(r, "chain: {}", chain.join(" → "));
    let rows: Vec<usize> = [p.row.saturating_sub(1), p.row]
        .into_iter()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let _ = writeln!(
        r,
        "body `{body}` at the step before and the step of the parting:"
    );
    r.push_str(&row_table(
        &ta,
        &tb,
        (&a.to_string(), &b.to_string()),
        &format!("{body}."),
        &rows,
    ));
    let plots = plots(&ta, &tb, &p, opts);
    let explained_by = explain(&prepared, a, b, (&ta, &tb), &p, opts, &mut r)?;
    if opts.reduce && !setup.stages.is_empty() {
        let _ = writeln!(
            r,
            "reduced scene: not written for a staged scene (a scene file cannot start its walls \
             where the servo has moved them, nor mid-stage)"
        );
    } else if opts.reduce {
        reduce(
            setup,
            &prepared,
            (a, b),
            &ta,
            &p,
            explained_by,
            opts,
            &mut r,
        )?;
    }
    let title = format!("diff {}: {a} vs {b}", setup.name);
    write_file(
        &opts.out.join("diff.html"),
        html(&title, &r, &plots).as_bytes(),
    )?;
    finish(
        opts,
        Outcome {
            parting: Some(p),
            explained_by,
            report: r,
        },
    )
}

/// |Δ| against time of the parting body's quantities that part, the parting step marked.
fn plots(a: &Trace, b: &Trace, p: &Parting, opts: &Options) -> Vec<String> {
    use crate::report::plot;
    let body = p.column.split('.').next().unwrap_or("");
    let Some(t) = a.get("t") else {
        return Vec::new();
    };
    let span = (t[0], *t.last().unwrap_or(&t[0]));
    p.chain
        .iter()
        .filter(|(c, _)| c.split('.').next() == Some(body))
        .take(8)
        .filter_map(|(c, _)| {
            let (va, vb) = (a.get(c)?, b.get(c)?);
            let d: Vec<f64> = va.iter().zip(vb).map(|(x, y)| (x - y).abs()).collect();
            let scale = va
                .iter()
                .chain(vb)
                .map(|x| x.abs())
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max);
            let bound = opts.abs + opts.rel * scale;
            Some(plot::diff(&plot::DiffPlot {
                title: format!("|Δ {c}|"),
                y_desc: "|Δ|".into(),
                curve: plot::Curve {
                    engine: "crossdem".into(),
                    points: plot::downsample(t, &d, 2000),
                },
                span,
                tolerance: vec![(span.0, bound), (span.1, bound)],
                window: opts.window,
                first_exceeded: Some(p.t),
            }))
        })
        .collect()
}

fn html(title: &str, report: &str, plots: &[String]) -> String {
    use crate::report::html::esc;
    let mut h = format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>{t}</title>\
         <style>body{{font-family:sans-serif;margin:2em}}pre{{font-size:12px}}\
         .plots svg{{margin:4px}}</style></head><body><h1>{t}</h1>\n",
        t = esc(title)
    );
    h.push_str("<div class=\"plots\">");
    for p in plots {
        h.push_str(p);
    }
    h.push_str("</div>\n<pre>");
    h.push_str(&esc(report));
    h.push_str("</pre></body></html>\n");
    h
}

fn finish(opts: &Options, o: Outcome) -> Result<Outcome> {
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let path = opts.out.join("diff.txt");
    write_file(&path, o.report.as_bytes())?;
    Ok(o)
}

/// Written under a partial name and renamed into place: never half a file.
fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let mut f = crate::lifecycle::PartialFile::create(path)?;
    f.write_all(bytes).map_err(|e| Error::io(path, e))?;
    f.commit()
}

/// Which convention option explains the parting: the `suggest:` lines.
fn explain(
    prepared: &Setup,
    a: Side,
    b: Side,
    (ta, tb): (&Trace, &Trace),
    p: &Parting,
    opts: &Options,
    r: &mut String,
) -> Result<Option<&'static str>> {
    let (ca, cb) = (follower(prepared, a), follower(prepared, b));
    let follows = |c: Set, side: &Trace| -> Result<(Option<Parting>, Trace)> {
        let t = core_under(prepared, c)?;
        Ok((first_parting(&t, side, opts.rel, opts.abs, opts.window)?, t))
    };
    let (fa, _) = follows(ca, ta)?;
    let (fb, core_b) = follows(cb, tb)?;
    let past = |f: &Option<Parting>| f.as_ref().is_none_or(|q| q.row > p.row);
    let differing: Vec<_> = options()
        .into_iter()
        .filter(|(name, _)| spelled(&ca, name) != spelled(&cb, name))
        .collect();
    let _ = writeln!(
        r,
        "conventions: {a} follows {}, {b} follows {}; they differ in {}",
        describe(&ca),
        describe(&cb),
        if differing.is_empty() {
            "nothing".to_string()
        } else {
            differing
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    for (side, f) in [(a, &fa), (b, &fb)] {
        if !past(f) {
            let at = f.as_ref().map(|q| q.row).unwrap_or(0);
            let _ = writeln!(
                r,
                "no convention option explains it: the core under {side}'s own conventions \
                 leaves {side} at step {at}, before the two sides part (step {}): a new \
                 finding",
                p.row
            );
        }
    }
    // Each differing option switched alone from A's set to B's value: the one whose switch
    // makes the core leave A first is the one the parting begins with.
    let mut leaves = Vec::new();
    for (name, switch) in &differing {
        let c = switch(&ca, &cb);
        let (f, t) = follows(c, ta)?;
        let at = f.map_or(usize::MAX, |q| q.row);
        let toward_b = first_parting(&t, tb, opts.rel, opts.abs, opts.window)?;
        leaves.push((*name, at, c, t, toward_b));
    }
    leaves.sort_by_key(|l| l.1);
    for (name, at, _, _, _) in &leaves {
        let at = if *at == usize::MAX {
            "never, in the window".to_string()
        } else {
            format!("at step {at}")
        };
        let _ = writeln!(
            r,
            "  {name} = {} alone (else {a}'s set): the core leaves {a} {at}",
            spelled(&cb, name)
        );
    }
    let explained = match leaves.first() {
        Some((name, at, c, t, toward_b)) if *at <= p.row + 1 => {
            let upto = toward_b.as_ref().map_or(t.len() - 1, |q| q.row);
            let upto_b = fb.as_ref().map_or(core_b.len() - 1, |q| q.row);
            let _ = writeln!(
                r,
                "suggest: {name} = {} reproduces {b} to {:.1e} up to step {upto}{}",
                spelled(c, name),
                max_rel(t, tb, upto),
                if upto + 1 >= t.len() {
                    " (the whole window)".to_string()
                } else if upto_b > upto {
                    format!("; the rest of {b}'s conventions carries it to step {upto_b}")
                } else {
                    format!("; {b}'s whole set goes no further (step {upto_b})")
                }
            );
            // The same two core runs, contact by contact: which contact quantity led.
            let steps = (p.row + 20).min(prepared.steps as usize);
            let chain = contact_chain(
                &contact_series(prepared, ca, steps)?,
                &contact_series(prepared, *c, steps)?,
                opts.rel,
                opts.abs,
            );
            if !chain.is_empty() {
                let text: Vec<String> = chain
                    .iter()
                    .take(8)
                    .map(|(k, contact, q)| format!("{contact} {q} (step {k})"))
                    .collect();
                let _ = writeln!(
                    r,
                    "contact chain (the core under {a}'s set, and with {name} switched): {}",
                    text.join(" → ")
                );
            }
            let _ = writeln!(
                r,
                "suggest: {b}'s whole set ({}) reproduces {b} to {:.1e} up to step {upto_b}",
                describe(&cb),
                max_rel(&core_b, tb, upto_b)
            );
            Some(*name)
        }
        _ => {
            let _ = writeln!(
                r,
                "no convention option explains it: no single switch from {a}'s set makes the \
                 core part from {a} where {a} and {b} part (step {}): a new finding",
                p.row
            );
            None
        }
    };
    Ok(explained)
}

/// Each contact's probes by step, keyed by its two bodies' names.
type ContactSeries = BTreeMap<(String, String), Vec<(usize, ContactProbe)>>;

/// Each contact's probes over the first `steps` steps of the core under `c`.
fn contact_series(setup: &Setup, c: Set, steps: usize) -> Result<ContactSeries> {
    use crate::dem::specimen;
    let s = c.apply(setup);
    let mut w = World::new(&s)?;
    // A staged scene's walls move by the servo and the stages, as in `run_core`: the controller
    // reads the state of each step (every step is an output row of a prepared scene).
    let solid = specimen::solid_volume(&s);
    let mut ctl = specimen::Controller::new(&s, &w);
    let mut drive = |w: &mut World| {
        if let (Some(c), Some(sp)) = (ctl.as_mut(), s.specimen.as_ref()) {
            let m = specimen::measure(w, sp, solid);
            c.update(&s, w, Some(m.mean_speed));
        }
    };
    let mut out: BTreeMap<_, Vec<_>> = BTreeMap::new();
    for step in 0..=steps {
        if step > 0 {
            w.step()?;
        }
        drive(&mut w);
        for p in w.probe() {
            out.entry((p.a.describe(setup), p.b.describe(setup)))
                .or_default()
                .push((step, p));
        }
    }
    Ok(out)
}

/// Which contact quantity parts first between two core runs: the spring before the force
/// before the overlap, say. `(step, contact, quantity)` in order of their first parting.
fn contact_chain(
    a: &ContactSeries,
    b: &ContactSeries,
    rel: f64,
    abs: f64,
) -> Vec<(usize, String, &'static str)> {
    type Get = fn(&ContactProbe) -> [f64; 3];
    // In the order a step computes them (springs, then forces, then the motion's overlap), which
    // orders quantities that part at the same step: the cause first.
    let families: [(&str, Get); 5] = [
        ("tangential spring", |p| p.spring.into()),
        ("rolling spring", |p| p.rolling.into()),
        ("tangential force", |p| p.ft.into()),
        ("normal force", |p| [p.fn_, 0.0, 0.0]),
        ("overlap", |p| [p.delta, 0.0, 0.0]),
    ];
    let mut chain = Vec::new();
    for (rank, (name, get)) in families.into_iter().enumerate() {
        let scale = a
            .values()
            .chain(b.values())
            .flatten()
            .flat_map(|(_, p)| get(p))
            .map(f64::abs)
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let bound = abs + rel * scale;
        for (key, sa) in a {
            let Some(sb) = b.get(key) else { continue };
            let by_step: BTreeMap<usize, &ContactProbe> = sb.iter().map(|(k, p)| (*k, p)).collect();
            let first = sa.iter().find_map(|(k, pa)| {
                let pb = by_step.get(k)?;
                let (x, y) = (get(pa), get(pb));
                let d = (0..3).map(|i| (x[i] - y[i]).abs()).fold(0.0, f64::max);
                (d.is_nan() || d > bound).then_some(*k)
            });
            if let Some(k) = first {
                chain.push((k, rank, format!("{}–{}", key.0, key.1), name));
            }
        }
    }
    chain.sort();
    chain.into_iter().map(|(k, _, c, q)| (k, c, q)).collect()
}

fn describe(c: &Set) -> String {
    options()
        .iter()
        .map(|(n, _)| format!("{n} = {}", spelled(c, n)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Writes the spheres' state one row before the parting (from side A) as a scene, and diffs it.
#[allow(clippy::too_many_arguments)]
fn reduce(
    setup: &Setup,
    prepared: &Setup,
    (a, b): (Side, Side),
    ta: &Trace,
    p: &Parting,
    explained_by: Option<&'static str>,
    opts: &Options,
    r: &mut String,
) -> Result<()> {
    let row = p.row.saturating_sub(1);
    let at = |name: &str| ta.get(name).map(|v| v[row]).unwrap_or(0.0);
    let mut file = setup.file.clone();
    file.name = format!("{}-reduced", setup.name);
    file.description = format!(
        "{} from step {row} of {a}'s run (diff {a} vs {b}); contact histories start at zero",
        setup.name
    );
    file.grids.clear();
    file.spheres = (0..setup.spheres.len())
        .map(|i| {
            let s = &setup.spheres[i];
            let n = sphere_name(setup, i);
            let v3 = |f: [&str; 3]| -> crate::scene::format::Vec3 {
                [
                    at(&format!("{n}.{}", f[0])),
                    at(&format!("{n}.{}", f[1])),
                    at(&format!("{n}.{}", f[2])),
                ]
                .into()
            };
            crate::scene::format::SphereSpec {
                name: Some(n.clone()),
                material: setup.materials[s.material].name.clone(),
                radius: s.radius,
                position: v3(["x", "y", "z"]),
                velocity: v3(["vx", "vy", "vz"]),
                spin: v3(["wx", "wy", "wz"]),
                mass: Some(s.mass),
                fixed: s.fixed,
            }
        })
        .collect();
    let left = prepared.steps.saturating_sub(row as u64).max(1);
    file.time.dt = Some(setup.dt);
    file.time.dt_fraction = None;
    file.time.duration = left as f64 * setup.dt;
    file.summary = None;
    file.tolerances.clear();
    // The spheres are mid-contact: let the scene start as overlapped as they are.
    let pos: Vec<nalgebra::Vector3<f64>> =
        file.spheres.iter().map(|s| (*s.position).into()).collect();
    let mut overlap = 0.0f64;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let (ri, rj) = (file.spheres[i].radius, file.spheres[j].radius);
            let d = ri + rj - (pos[j] - pos[i]).norm();
            overlap = overlap.max(d / ri.min(rj));
        }
        for pl in &setup.planes {
            let r = file.spheres[i].radius;
            let d = r - (pos[i] - pl.point).dot(&pl.normal);
            overlap = overlap.max(d / r);
        }
    }
    file.checks.initial_overlap_tolerance = file
        .checks
        .initial_overlap_tolerance
        .max((2.0 * overlap).min(0.49));
    file.output.track.clear();
    file.output.every = 1;
    let text = toml::to_string(&file)
        .map_err(|e| Error::Usage(format!("diff: cannot write the reduced scene: {e}")))?;
    let path = opts.out.join("reduced.toml");
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let header = format!(
        "# Written by `crossdem diff {} {a} {b}`: the spheres one step before they part.\n",
        setup.name
    );
    write_file(&path, format!("{header}{text}").as_bytes())?;
    let _ = writeln!(r, "reduced scene: {}", path.display());
    let again = crate::scene::load(&path)
        .map_err(Error::from)
        .and_then(|s| {
            let sub = Options {
                reduce: false,
                window: None,
                out: opts.out.join("reduced"),
                ..opts.clone()
            };
            diff(&s, a, b, &sub)
        });
    match again {
        Ok(o) => {
            match o.parting {
                Some(q) if o.explained_by == explained_by => {
                    let _ = writeln!(
                        r,
                        "  reproduces it: diffed again, the two part at its step {} (`{}` first), \
                     explained by the same option; there:",
                        q.row, q.column
                    );
                    for line in o.report.lines().filter(|l| {
                        l.starts_with("suggest:") || l.starts_with("no convention option")
                    }) {
                        let _ = writeln!(r, "    {line}");
                    }
                }
                Some(q) => {
                    let _ = writeln!(
                        r,
                        "  parts again, but not as the full run did: at its step {} (`{}` first), \
                     explained by {} (a reduced scene starts mid-contact with zero history, \
                     which can part the sides before the full run's cause does); there:",
                        q.row,
                        q.column,
                        o.explained_by.unwrap_or("no known option")
                    );
                    for line in o.report.lines().filter(|l| {
                        l.starts_with("suggest:") || l.starts_with("no convention option")
                    }) {
                        let _ = writeln!(r, "    {line}");
                    }
                }
                None => {
                    let _ = writeln!(
                    r,
                    "  does not reproduce it: diffed again, the two agree (the parting needs the \
                     contact history the scene cannot carry)"
                );
                }
            }
        }
        Err(e) => {
            let _ = writeln!(r, "  could not be diffed again: {e}");
        }
    }
    Ok(())
}

/// Parses `T0,T1`.
pub fn parse_window(s: &str) -> Result<(f64, f64)> {
    let bad = || {
        Error::Usage(format!(
            "--window: expected T0,T1 in s, got `{}`",
            s.escape_debug()
        ))
    };
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

/// Used by the CLI for the default output folder.
pub fn default_out(case: &str) -> PathBuf {
    Path::new("out").join("diff").join(
        Path::new(case)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into()),
    )
}
