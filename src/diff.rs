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
//! Contacts: every side also writes every contact every step (the core's probes, YADE's
//! `O.interactions`, LIGGGHTS' `pair/gran/local`, `wall/gran/local` and wall fixes), matched by
//! the bodies' identities and compared quantity by quantity (see `docs/diff.md` for what each
//! engine's output can and cannot say). Diff takes scenes of at most [`MAX_SPHERES`].

use crate::adapters::{self, AdapterOptions, ContactKey};
use crate::dem::{ContactProbe, World};
use crate::engine::EngineId;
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
        let (base, unclamped) = match s.split_once(':') {
            Some((base, "unclamped")) => (base, Some(true)),
            Some(_) => (s, None),
            None => (s, Some(false)),
        };
        let who = match base.parse::<EngineId>() {
            Ok(EngineId::Crossdem) => Some(Who::Core),
            Ok(EngineId::CrossdemAs(e)) => Some(Who::CoreAs(e.into())),
            Ok(EngineId::External(e)) => Some(Who::External(e.into())),
            Ok(EngineId::Analytic) | Err(_) => None,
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
    /// Keep the engines' work directories (their decks, scripts and dumps) and say where.
    pub keep: bool,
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

/// Runs one side on the prepared scene: its trace, and its own contacts where it writes them
/// (the core's probes; LIGGGHTS' `pair/gran/local` and wall fixes; `None` for YADE, whose
/// interactions are not read yet).
fn obtain(setup: &Setup, side: Side, opts: &Options) -> Result<(Trace, Option<Log>)> {
    match side.who {
        Who::Core | Who::CoreAs(_) => {
            let set = follower(setup, side);
            let t = core_under(setup, set)?;
            let log = core_log(setup, set, setup.steps as usize)?;
            Ok((t, Some(log)))
        }
        Who::External(e) => {
            let (timeout, keep) = (opts.timeout, opts.keep);
            let mut opts = AdapterOptions::from_env();
            opts.timeout = Some(timeout);
            opts.keep = keep;
            opts.contacts = true;
            let s = as_side(setup, side);
            let run = match e {
                Engine::Yade => adapters::yade::run(&s, &opts)?,
                _ => adapters::liggghts::run(&s, &opts)?,
            };
            let log = run
                .contacts
                .as_ref()
                .map(|c| engine_log(setup, &run.trace, c));
            if let Some(w) = &run.workdir {
                eprintln!("{side}: work directory kept at {}", w.display());
            }
            Ok((run.trace, log))
        }
    }
}

/// One contact's quantities as diff compares them: overlap, the signed normal force (positive
/// pushes the bodies apart), the tangential force and spring on the second body.
///
/// `applied` is false for LIGGGHTS' forces: `pair/gran/local` and `wall/gran/local` do not
/// report the force the step applied but evaluate the contact again when the dump asks, after
/// the step, with the end-of-step velocities (the step's dashpot saw the half-step ones) and a
/// moving mesh's velocity for the next step (measured on the staged specimen: a top-wall
/// contact's reported f_n is 11233.42 N where the sphere received 11266.04 N, the same in the
/// core and in LIGGGHTS' own per-atom force). Those are shown, not judged; the overlap and the
/// spring are state, and are judged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Cq {
    delta: f64,
    fn_: f64,
    ft: [f64; 3],
    spring: Option<[f64; 3]>,
    /// The rolling slot's moment on the second body (N·m): state, like the spring.
    rolling: Option<[f64; 3]>,
    applied: bool,
}

/// Each step's contacts, keyed by the bodies' identities.
type Log = BTreeMap<usize, BTreeMap<ContactKey, Cq>>;

/// The key of a core probe, and the sign that turns its force on `b` into the force on the
/// key's second body.
fn probe_key(p: &ContactProbe) -> (ContactKey, f64) {
    use crate::scene::Body;
    match (p.a, p.b) {
        (Body::Sphere(i), Body::Sphere(j)) => (
            ContactKey::Pair(i.min(j), i.max(j)),
            if j > i { 1.0 } else { -1.0 },
        ),
        (Body::Plane(k), Body::Sphere(i)) => (
            ContactKey::Wall {
                sphere: i,
                plane: k,
            },
            1.0,
        ),
        (Body::Sphere(i), Body::Plane(k)) => (
            ContactKey::Wall {
                sphere: i,
                plane: k,
            },
            -1.0,
        ),
        (Body::Plane(k), Body::Plane(l)) => (ContactKey::Pair(usize::MAX - k, usize::MAX - l), 1.0),
    }
}

/// The core's contacts over the first `steps` steps under `c`, from its probes.
fn core_log(setup: &Setup, c: Set, steps: usize) -> Result<Log> {
    let series = contact_series(setup, c, steps)?;
    let mut log: Log = BTreeMap::new();
    for probes in series.values() {
        for (k, p) in probes {
            let (key, sign) = probe_key(p);
            let v = |x: nalgebra::Vector3<f64>| [sign * x.x, sign * x.y, sign * x.z];
            log.entry(*k).or_default().insert(
                key,
                Cq {
                    delta: p.delta,
                    fn_: p.fn_,
                    ft: v(p.ft),
                    spring: Some(v(p.spring)),
                    rolling: Some(v(p.rolling_moment)),
                    applied: true,
                },
            );
        }
    }
    Ok(log)
}

/// An engine's contacts: the normal force signed along the line from the first body to the
/// second (the plane's normal for a wall), taken from the side's own positions at that step.
fn engine_log(setup: &Setup, trace: &Trace, c: &adapters::ContactLog) -> Log {
    let pos = |i: usize, row: usize| -> Option<nalgebra::Vector3<f64>> {
        let n = sphere_name(setup, i);
        let g = |f: &str| {
            trace
                .get(&format!("{n}.{f}"))
                .and_then(|v| v.get(row).copied())
        };
        Some(nalgebra::Vector3::new(g("x")?, g("y")?, g("z")?))
    };
    let mut log: Log = BTreeMap::new();
    for (&step, contacts) in c {
        let row = step as usize;
        let day = log.entry(row).or_default();
        for (key, st) in contacts {
            let dir = match *key {
                ContactKey::Pair(i, j) => match (pos(i, row), pos(j, row)) {
                    (Some(a), Some(b)) => (b - a).normalize(),
                    _ => continue,
                },
                ContactKey::Wall { plane, .. } => setup.planes[plane].normal,
            };
            let n = nalgebra::Vector3::from(st.normal);
            // A rule without a tangential slot has no spring in the core; LIGGGHTS' pair style
            // keeps integrating its history there (capped by μ = 0), which means nothing.
            let mats = match *key {
                ContactKey::Pair(i, j) => (setup.spheres[i].material, setup.spheres[j].material),
                ContactKey::Wall { sphere, plane } => {
                    (setup.spheres[sphere].material, setup.planes[plane].material)
                }
            };
            let sprung = setup
                .rule(mats.0, mats.1)
                .is_some_and(|r| r.tangential.is_some());
            // Split the total force along the normal, as the core's probe does: YADE's shear
            // force, rotated to first order, keeps a normal part of order |f_t|·|Δn|² (5.7e-9 N
            // of 5,394 N on rolling-pair), which a split of the law's parts would put on the
            // other side of the ledger than the core's.
            let total = n + nalgebra::Vector3::from(st.tangential);
            let fn_ = total.dot(&dir);
            let ft = total - dir * fn_;
            day.insert(
                *key,
                Cq {
                    delta: st.delta,
                    fn_,
                    ft: [ft.x, ft.y, ft.z],
                    spring: st.spring.filter(|_| sprung),
                    rolling: st.rolling,
                    applied: st.applied,
                },
            );
        }
    }
    log
}

fn key_name(setup: &Setup, k: &ContactKey) -> String {
    match *k {
        ContactKey::Pair(i, j) if i < setup.spheres.len() && j < setup.spheres.len() => {
            format!("{}–{}", sphere_name(setup, i), sphere_name(setup, j))
        }
        ContactKey::Pair(..) => "planes".into(),
        ContactKey::Wall { sphere, plane } => {
            format!(
                "{}–{}",
                sphere_name(setup, sphere),
                setup.planes[plane].name
            )
        }
    }
}

type CqGet = fn(&Cq) -> Option<[f64; 3]>;

/// The contact quantities, in the order a step computes them (springs, then forces, then the
/// motion's overlap): that orders quantities that part at the same step, the cause first. A
/// force is there only where it is the one the step applied.
fn contact_quantities() -> [(&'static str, CqGet); 5] {
    [
        ("tangential spring", |c| c.spring),
        ("rolling moment", |c| c.rolling),
        ("tangential force", |c| c.applied.then_some(c.ft)),
        ("normal force", |c| c.applied.then_some([c.fn_, 0.0, 0.0])),
        ("overlap", |c| Some([c.delta, 0.0, 0.0])),
    ]
}

/// Each (contact, quantity)'s first parting between two logs over the rows `rows`, by step
/// then quantity rank. A contact one side has and the other has not at a step counts as zero
/// there (a contact that starts a step apart parts on its force); a quantity only one side
/// writes (YADE's spring, a primitive wall's) is not compared.
fn contact_partings(
    a: &Log,
    b: &Log,
    rel: f64,
    abs: f64,
    rows: std::ops::Range<usize>,
) -> Vec<(usize, ContactKey, &'static str)> {
    // An absent contact is judged on its overlap and spring (zero), not on forces that might
    // be re-evaluations on the other side.
    let zero = Cq {
        spring: None,
        applied: false,
        ..Default::default()
    };
    let mut out = Vec::new();
    for (rank, (name, get)) in contact_quantities().into_iter().enumerate() {
        let scale = [a, b]
            .iter()
            .flat_map(|l| l.range(rows.clone()))
            .flat_map(|(_, m)| m.values())
            .filter_map(get)
            .flatten()
            .map(f64::abs)
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let bound = abs + rel * scale;
        let mut first: BTreeMap<ContactKey, usize> = BTreeMap::new();
        for row in rows.clone() {
            let (Some(ma), Some(mb)) = (a.get(&row), b.get(&row)) else {
                continue;
            };
            for key in ma.keys().chain(mb.keys()) {
                if first.contains_key(key) {
                    continue;
                }
                let (ca, cb) = (ma.get(key).unwrap_or(&zero), mb.get(key).unwrap_or(&zero));
                let (x, y) = match (get(ca), get(cb)) {
                    (Some(x), Some(y)) => (x, y),
                    // Absent on one side: zero there, for the quantities the other writes.
                    (Some(x), None) if !mb.contains_key(key) => (x, [0.0; 3]),
                    (None, Some(y)) if !ma.contains_key(key) => ([0.0; 3], y),
                    _ => continue,
                };
                let d = (0..3).map(|i| (x[i] - y[i]).abs()).fold(0.0, f64::max);
                if d.is_nan() || d > bound {
                    first.insert(*key, row);
                }
            }
        }
        out.extend(first.into_iter().map(|(k, row)| (row, rank, k, name)));
    }
    out.sort_by_key(|x| (x.0, x.1, x.2));
    out.into_iter().map(|(row, _, k, n)| (row, k, n)).collect()
}

/// The contact's state on both sides at `rows`.
fn contact_table(
    setup: &Setup,
    (la, lb): (&Log, &Log),
    names: (&str, &str),
    key: &ContactKey,
    rows: &[usize],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "  {:<20} {:>5} {:>24} {:>24} {:>11} {:>11}",
        "quantity", "step", names.0, names.1, "|Δ|", "rel Δ"
    );
    let _ = setup;
    for &r in rows {
        let get = |l: &Log| l.get(&r).and_then(|m| m.get(key)).copied();
        let (ca, cb) = (get(la), get(lb));
        if ca.is_none() && cb.is_none() {
            let _ = writeln!(s, "  (no contact on either side at step {r})");
            continue;
        }
        let cells = |c: Option<Cq>| -> Vec<Option<f64>> {
            match c {
                None => vec![Some(0.0); 11],
                Some(c) => {
                    let mut v = vec![Some(c.delta), Some(c.fn_)];
                    v.extend(c.ft.iter().map(|x| Some(*x)));
                    for slot in [c.spring, c.rolling] {
                        match slot {
                            Some(sp) => v.extend(sp.iter().map(|x| Some(*x))),
                            None => v.extend([None, None, None]),
                        }
                    }
                    v
                }
            }
        };
        let labels = [
            "overlap",
            "normal force",
            "tangential x",
            "tangential y",
            "tangential z",
            "spring x",
            "spring y",
            "spring z",
            "rolling moment x",
            "rolling moment y",
            "rolling moment z",
        ];
        for (k, (x, y)) in cells(ca).into_iter().zip(cells(cb)).enumerate() {
            let (Some(x), Some(y)) = (x, y) else { continue };
            if x == 0.0 && y == 0.0 {
                continue;
            }
            let d = (x - y).abs();
            let m = x.abs().max(y.abs());
            let _ = writeln!(
                s,
                "  {:<20} {:>5} {:>24.16e} {:>24.16e} {:>11.3e} {:>11.3e}",
                labels[k],
                r,
                x,
                y,
                d,
                if m > 0.0 { d / m } else { 0.0 }
            );
        }
        for (side, c) in [(names.0, ca), (names.1, cb)] {
            if c.is_none() {
                let _ = writeln!(s, "  ({side} has no such contact at step {r}: zero above)");
            }
        }
    }
    s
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

/// Each option: its name, and how to switch it alone. The conventions, then the clamp.
fn options() -> [(&'static str, Switch); 8] {
    // One convention switched alone; its option's name is its field's, which is also how the
    // scene's `[conventions]` table spells it (`spelled`).
    macro_rules! convention {
        ($field:ident) => {
            (stringify!($field), |a: &Set, b: &Set| Set {
                conventions: Conventions {
                    $field: b.conventions.$field,
                    ..a.conventions
                },
                ..*a
            })
        };
    }
    [
        convention!(tangential_history),
        convention!(wall_torque_arm),
        convention!(history_at_step0),
        convention!(rolling_history),
        convention!(wall_rolling_spin),
        // A Hertz–Mindlin spring's convention (issue 19); a linear scene never sees it act.
        convention!(mindlin_spring),
        convention!(touch_at_zero),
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
    let (ta, la) = obtain(&prepared, a, opts)?;
    let (tb, lb) = obtain(&prepared, b, opts)?;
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
        // Bodies agree: the contacts are reported, and the exit status stays the bodies'.
        let _ = contacts_section(
            &prepared,
            (a, b),
            (la.as_ref(), lb.as_ref()),
            &ta,
            None,
            opts,
            &mut r,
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
    let first_contact = contacts_section(
        &prepared,
        (a, b),
        (la.as_ref(), lb.as_ref()),
        &ta,
        Some(&p),
        opts,
        &mut r,
    );
    let mut plots = plots(&ta, &tb, &p, opts);
    if let (Some(c), Some(la), Some(lb)) = (first_contact, la.as_ref(), lb.as_ref()) {
        plots.extend(contact_plots(
            &prepared,
            (la, lb),
            c,
            ta.get("t").unwrap_or(&[]),
            opts,
        ));
    }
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

/// The sides' own contacts (the core's probes, the engines' per-contact output): which
/// contact quantity parts first, the chain, and that contact on both sides at the step before
/// and the step of the first contact parting.
fn contacts_section(
    setup: &Setup,
    (a, b): (Side, Side),
    (la, lb): (Option<&Log>, Option<&Log>),
    ta: &Trace,
    p: Option<&Parting>,
    opts: &Options,
    r: &mut String,
) -> Option<(ContactKey, usize)> {
    let (Some(la), Some(lb)) = (la, lb) else {
        let missing = if la.is_none() { a } else { b };
        let _ = writeln!(
            r,
            "contacts: {missing} writes no per-contact output diff reads (YADE's interactions \
             are not read yet); the contact chain below is the core's reproduction only"
        );
        return None;
    };
    let t = ta.get("t").unwrap_or(&[]);
    let (lo, hi) = window_rows(t, opts.window);
    let parts = contact_partings(la, lb, opts.rel, opts.abs, lo..hi);
    let Some((row, key, q)) = parts.first().copied() else {
        let _ = writeln!(
            r,
            "contacts (each side's own output): every contact within the bound over the window \
             ({} contact-steps on {a}, {} on {b}){}",
            la.range(lo..hi).map(|(_, m)| m.len()).sum::<usize>(),
            lb.range(lo..hi).map(|(_, m)| m.len()).sum::<usize>(),
            p.map_or(String::new(), |p| format!(
                ", though the bodies part at step {}",
                p.row
            ))
        );
        return None;
    };
    let _ = writeln!(
        r,
        "contacts (each side's own output): `{}` {q} parts first, at step {row}{}",
        key_name(setup, &key),
        if p.is_none() {
            " (the bodies agree within the bound: the exit status is the bodies')"
        } else {
            ""
        }
    );
    let chain: Vec<String> = parts
        .iter()
        .take(10)
        .map(|(k, c, q)| format!("{} {q} (step {k})", key_name(setup, c)))
        .collect();
    let _ = writeln!(
        r,
        "contact chain (the sides' own contacts): {}",
        chain.join(" → ")
    );
    let rows: Vec<usize> = [row.saturating_sub(1), row]
        .into_iter()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let _ = writeln!(
        r,
        "contact `{}` at the step before and the step it parts (forces and spring on `{}`):",
        key_name(setup, &key),
        match key {
            ContactKey::Pair(_, j) => sphere_name(setup, j),
            ContactKey::Wall { sphere, .. } => sphere_name(setup, sphere),
        }
    );
    r.push_str(&contact_table(
        setup,
        (la, lb),
        (&a.to_string(), &b.to_string()),
        &key,
        &rows,
    ));
    if q == "tangential spring" {
        carried_history(setup, (a, b), (la, lb), ta, key, row, r);
    }
    Some((key, row))
}

/// |Δ| against time of each compared quantity of the first contact to part, the bound and its
/// parting marked (the largest component's |Δ| for the vectors).
fn contact_plots(
    setup: &Setup,
    (la, lb): (&Log, &Log),
    (key, row): (ContactKey, usize),
    t: &[f64],
    opts: &Options,
) -> Vec<String> {
    use crate::report::plot;
    if t.is_empty() {
        return Vec::new();
    }
    let span = (t[0], t[t.len() - 1]);
    let (lo, hi) = window_rows(t, opts.window);
    let mut out = Vec::new();
    for (name, get) in contact_quantities() {
        let value = |l: &Log, k: usize| l.get(&k).and_then(|m| m.get(&key)).and_then(get);
        let scale = [la, lb]
            .iter()
            .flat_map(|l| l.range(lo..hi))
            .flat_map(|(_, m)| m.values())
            .filter_map(get)
            .flatten()
            .map(f64::abs)
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let mut both = false;
        let d: Vec<f64> = (0..t.len())
            .map(|k| {
                let (x, y) = (value(la, k), value(lb, k));
                both |= x.is_some() && y.is_some();
                let (x, y) = (x.unwrap_or([0.0; 3]), y.unwrap_or([0.0; 3]));
                (0..3).map(|i| (x[i] - y[i]).abs()).fold(0.0, f64::max)
            })
            .collect();
        if !both {
            continue; // a quantity one side does not write for this contact
        }
        let bound = opts.abs + opts.rel * scale;
        out.push(plot::diff(&plot::DiffPlot {
            title: format!("|Δ| {} {name}", key_name(setup, &key)),
            y_desc: "|Δ|".into(),
            curve: plot::Curve {
                engine: "crossdem".into(),
                points: plot::downsample(t, &d, 2000),
            },
            span,
            tolerance: vec![(span.0, bound), (span.1, bound)],
            window: opts.window,
            first_exceeded: t.get(row).copied(),
        }));
    }
    out
}

/// A contact that parts on its spring at its first step: does one side's spring equal the
/// other's plus the spring the same pair had when an earlier contact of theirs ended, turned
/// into the new tangent plane? Then that side kept the old contact's history across the
/// separation instead of starting from zero, and the report says so with the numbers.
fn carried_history(
    setup: &Setup,
    (a, b): (Side, Side),
    (la, lb): (&Log, &Log),
    ta: &Trace,
    key: ContactKey,
    row: usize,
    r: &mut String,
) {
    let at = |l: &Log, k: usize| l.get(&k).and_then(|m| m.get(&key)).copied();
    if row == 0 || at(la, row - 1).is_some() || at(lb, row - 1).is_some() {
        return;
    }
    let normal = match key {
        ContactKey::Pair(i, j) => {
            let p = |s: usize| -> Option<nalgebra::Vector3<f64>> {
                let n = sphere_name(setup, s);
                let g = |f: &str| {
                    ta.get(&format!("{n}.{f}"))
                        .and_then(|v| v.get(row).copied())
                };
                Some(nalgebra::Vector3::new(g("x")?, g("y")?, g("z")?))
            };
            match (p(i), p(j)) {
                (Some(x), Some(y)) => (y - x).normalize(),
                _ => return,
            }
        }
        ContactKey::Wall { plane, .. } => setup.planes[plane].normal,
    };
    for (side, own, other) in [(b, lb, la), (a, la, lb)] {
        let (Some(now), Some(then)) = (
            at(own, row).and_then(|c| c.spring),
            at(other, row).and_then(|c| c.spring),
        ) else {
            continue;
        };
        let Some((ended, old)) = (0..row - 1)
            .rev()
            .find_map(|k| at(own, k).and_then(|c| c.spring).map(|s| (k, s)))
        else {
            continue;
        };
        let old = nalgebra::Vector3::from(old);
        let turned = old - normal * old.dot(&normal);
        let extra = nalgebra::Vector3::from(now) - nalgebra::Vector3::from(then);
        let off = (extra - turned).norm() / turned.norm().max(f64::MIN_POSITIVE);
        if turned.norm() > 0.0 && off <= 1e-3 {
            let _ = writeln!(
                r,
                "history carried over: {side}'s spring at step {row} is the other side's plus the \
                 spring {side} had when the earlier `{}` contact ended (step {ended}, |ξ| = \
                 {:.4e} m), turned into the new tangent plane, to {off:.1e}: {side} kept that \
                 history through the separation (steps {}..{}) instead of starting the new \
                 contact from zero",
                key_name(setup, &key),
                old.norm(),
                ended + 1,
                row - 1
            );
        }
    }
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
    crate::lifecycle::make_dir(&opts.out)?;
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
        // Only a Hertz–Mindlin spring has a mindlin_spring to switch.
        .filter(|(name, _)| {
            *name != "mindlin_spring" || prepared.rules.iter().any(|r| r.hertz.is_some())
        })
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
    let mut ctl = specimen::Controller::new(&s, &mut w);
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
    // The reduced scene is the scene as written with the spheres replaced.
    let mut file = crate::scene::load_file(&setup.source)?;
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
    crate::lifecycle::make_dir(&opts.out)?;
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
