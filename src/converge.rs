//! `crossdem converge`: one case on a ladder of time steps, in each engine and core variant;
//! every summary metric's error against the best reference there is, the fitted order of
//! convergence with its spread, and the cost of each run.
//!
//! References, best first: the exact value (the drop solution of [`crate::analytic`]; for
//! `energy_max_rel_dev` 0, because the trace's total includes every dissipated term and so is
//! conserved exactly); else Richardson extrapolation of the finest three dts of the series
//! whose extrapolation is the most certain; else none (no error, no fit).
//!
//! Sub-step phases (`phases = K`): where the first contact starts inside a step changes the
//! error of a drop by a sawtooth as large as the error itself (one halving of drop-damped
//! measures orders from −4.4 to +5.2). Each dt is therefore run K times, the dropped body's
//! initial height raised by `v_impact·dt·φ_j` with `φ_j = (j + ½)/K − ½`, j = 0…K−1, which
//! moves the contact start by φ_j of a step (to first order in dt: the extra height is fallen
//! at the impact speed). The offsets are centred on 0, so the first-order change of the
//! physical problem they make cancels in their mean; where an exact solution exists each
//! phase is compared with its own exact solution. A row's value is the mean over the phases,
//! its error the mean of the per-phase |errors| (what a run of unknown phase can expect),
//! `error_max` the largest of them and `bias` the |mean of the signed errors| (what remains
//! when the sawtooth averages out: for drop-damped's restitution it falls faster than the
//! error, whose first-order part is the onset sawtooth itself).

use crate::error::{Error, Result};
use crate::run::{self, Engine, RunOptions};
use crate::scene::{Integrator, ResolvedSummary, SceneFile, Setup};
use crate::summary::{fitted_order, Metrics};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Most rungs a ladder may have: each halving doubles a run's cost, so 16 rungs below a case's
/// dt would take 65,000× its run; beyond this a typo is likelier than intent.
pub const MAX_RUNGS: usize = 16;
/// Most halvings past the case's dt (`--halvings`): 2¹⁰ = 1024× the case's steps.
pub const MAX_HALVINGS: u32 = 10;
/// Most sub-step phases (`--phases`).
pub const MAX_PHASES: usize = 64;
/// The default halvings past the case's dt: enough finer rungs for Richardson's finest three.
pub const DEFAULT_HALVINGS: u32 = 2;
/// Rows the core's trace keeps at most when its metrics are accumulated while it runs
/// ([`run::accumulates_metrics`]): the trace is then only for looking at.
pub const SPARSE_ROWS: u64 = 1000;

/// What `converge` is asked to do.
#[derive(Debug, Clone)]
pub struct Plan {
    pub engines: Vec<Engine>,
    /// Core variants; the engines run only `default`.
    pub variants: Vec<Integrator>,
    pub dts: Vec<f64>,
    pub phases: usize,
    /// Simulated time instead of the case's (verify's order tolerances run short).
    pub duration: Option<f64>,
    /// Only these metrics (all when empty).
    pub metrics: Vec<String>,
}

/// One run: one engine and variant at one dt and phase.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    pub engine: String,
    pub variant: String,
    pub dt: f64,
    pub phase: usize,
    /// The sub-step offset φ of this phase, in steps.
    pub phase_offset: f64,
    pub steps: u64,
    /// The solver's own time (`wall_time_s` of the summary), s.
    pub wall_s: f64,
    /// The whole call: building the scene, generating, starting the engine, reading back, s.
    pub process_s: f64,
    /// The trace's size as crossdem writes it (CSV), bytes.
    pub trace_bytes: u64,
    /// Trace rows every this many steps.
    pub output_every: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
    #[serde(skip)]
    pub metrics: Metrics,
    #[serde(skip)]
    pub exact: Option<BTreeMap<String, f64>>,
}

/// One metric of one engine/variant at one dt, over its phases.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub engine: String,
    pub variant: String,
    pub dt: f64,
    pub metric: String,
    pub value: Option<f64>,
    pub reference: Option<f64>,
    pub error: Option<f64>,
    pub error_max: Option<f64>,
    /// |mean over the phases of (value − reference)|: the part of the error no phase escapes.
    pub bias: Option<f64>,
    pub wall_s: f64,
    pub process_s: f64,
    pub steps: u64,
    pub trace_bytes: u64,
    pub phases: usize,
    /// On the front of lowest error for its wall time across all engines and variants.
    pub pareto: bool,
}

/// The fitted order of one series.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    pub engine: String,
    pub variant: String,
    pub metric: String,
    pub order: f64,
    /// The smallest and the largest slope between successive rungs: how much one halving on
    /// its own could mislead.
    pub order_lo: f64,
    pub order_hi: f64,
    pub points: usize,
    /// The error at the finest dt.
    pub finest_error: f64,
}

/// The reference a metric's errors are measured against.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    pub metric: String,
    /// `exact`, `richardson` or `none`.
    pub kind: String,
    /// The extrapolated value (Richardson; exact values are per phase and per dt).
    pub value: Option<f64>,
    /// Richardson: the series extrapolated, the order it implies, and the estimated error of
    /// the reference (|R − R′| with R′ from the three rungs before the finest, or with three
    /// rungs only |finest value − R|).
    pub series: Option<String>,
    pub implied_order: Option<f64>,
    pub estimated_error: Option<f64>,
    pub note: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub schema: String,
    pub case: String,
    pub dts: Vec<f64>,
    pub case_dt: f64,
    pub stable_step: Option<f64>,
    pub phases: usize,
    pub phase_method: String,
    pub error_method: String,
    pub order_method: String,
    pub references: Vec<Reference>,
    pub fits: Vec<Fit>,
    pub rows: Vec<Row>,
    pub runs: Vec<RunRecord>,
    pub notes: Vec<String>,
}

pub const SCHEMA: &str = "crossdem.converge/1";

/// The ladder: `dts` as given (each checked against the stable step, naming `--dt`), or from
/// half the stable step down by halvings to `halvings` past the case's dt. Rungs coarser than
/// the steps-per-contact guard allows are left out of a default ladder (they would be stopped),
/// with a note.
pub fn ladder(
    setup: &Setup,
    dts: &[f64],
    halvings: Option<u32>,
) -> Result<(Vec<f64>, Vec<String>)> {
    let mut notes = Vec::new();
    let stable = setup
        .stability
        .binding()
        .map(|_| setup.stability.stable_step());
    if !dts.is_empty() {
        if halvings.is_some() {
            return Err(Error::Usage(
                "--dt and --halvings: give one of them (a ladder, or halvings of the default one)"
                    .into(),
            ));
        }
        if dts.len() < 2 || dts.len() > MAX_RUNGS {
            return Err(Error::Usage(format!(
                "--dt: give 2 to {MAX_RUNGS} time steps (s), got {}",
                dts.len()
            )));
        }
        for &dt in dts {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::Usage(format!(
                    "--dt: every time step must be a finite number > 0 s, got {dt}"
                )));
            }
            if let Some(s) = stable {
                if dt >= s {
                    return Err(Error::Usage(format!(
                        "--dt: {dt:e} s is not below the stable step {s:e} s of `{}`; allowed: \
                         (0, {s:e}) s",
                        setup.name
                    )));
                }
            }
        }
        let mut v = dts.to_vec();
        v.sort_by(|a, b| b.total_cmp(a));
        v.dedup();
        if v.len() < 2 {
            return Err(Error::Usage(
                "--dt: give at least 2 different time steps".into(),
            ));
        }
        return Ok((v, notes));
    }
    let n = halvings.unwrap_or(DEFAULT_HALVINGS);
    if n > MAX_HALVINGS {
        return Err(Error::Usage(format!(
            "--halvings: must be in 0..={MAX_HALVINGS} (each halving doubles the finest run), \
             got {n}"
        )));
    }
    let Some(stable) = stable else {
        return Err(Error::Usage(format!(
            "scene `{}` can form no contact, so it has no stable step to start a ladder from; \
             give the ladder with --dt",
            setup.name
        )));
    };
    let finest = setup.dt / 2f64.powi(n as i32);
    let mut dt = stable / 2.0;
    let guard = setup.contact_duration / setup.guards.min_steps_per_contact;
    let mut v = Vec::new();
    let mut skipped = 0;
    while dt >= finest * (1.0 - 1e-9) {
        if dt <= guard || !guard.is_finite() {
            v.push(dt);
        } else {
            skipped += 1;
        }
        dt /= 2.0;
    }
    if skipped > 0 {
        notes.push(format!(
            "{skipped} coarsest rung(s) from half the stable step left out: fewer than {} steps \
             per contact, which the steps-per-contact guard stops",
            setup.guards.min_steps_per_contact
        ));
    }
    if v.len() > MAX_RUNGS {
        let drop = v.len() - MAX_RUNGS;
        v.drain(..drop);
        notes.push(format!(
            "ladder cut to its finest {MAX_RUNGS} rungs ({drop} coarser ones left out)"
        ));
    }
    if v.len() < 2 {
        return Err(Error::Usage(format!(
            "--halvings: {n} halvings past dt = {:e} s leave {} rung(s) between the guard's \
             coarsest step and the finest; give more halvings or the ladder with --dt",
            setup.dt,
            v.len()
        )));
    }
    Ok((v, notes))
}

/// The sub-step offset of phase j of K, in steps: centred, so that the offsets' mean is 0.
pub fn phase_offset(j: usize, k: usize) -> f64 {
    if k <= 1 {
        0.0
    } else {
        (j as f64 + 0.5) / k as f64 - 0.5
    }
}

/// The body a phase shift moves, its plane's normal and its impact speed: drop scenes only.
fn drop_shift(setup: &Setup) -> Option<(usize, nalgebra::Vector3<f64>, f64)> {
    let Some(ResolvedSummary::Drop { body, plane, .. }) = &setup.summary else {
        return None;
    };
    let b = setup.sphere_by_name(body)?;
    let p = setup.planes.iter().find(|p| &p.name == plane)?;
    let s = &setup.spheres[b];
    let n = p.normal;
    let h = (s.position - p.point).dot(&n) - s.radius;
    let g = -setup.gravity.dot(&n);
    let vn = s.velocity.dot(&n);
    let v2 = vn * vn + 2.0 * g * h.max(0.0);
    (v2 > 0.0).then(|| (b, n, v2.sqrt()))
}

/// The scene for one run: variant, dt, phase, trace density and duration applied to the parsed
/// scene, then validated again, so that a variant the core does not have yet is refused by the
/// same check a scene file meets.
pub fn run_setup(
    base: &Setup,
    file: &SceneFile,
    engine: Engine,
    variant: Integrator,
    dt: f64,
    offset: f64,
    duration: Option<f64>,
) -> Result<Setup> {
    let mut f = file.clone();
    f.integrator.scheme = variant;
    if let Some(d) = duration {
        f.time.duration = d;
    }
    if offset != 0.0 {
        let (b, n, v) = drop_shift(base).ok_or_else(|| {
            Error::Usage(format!(
                "--phases: sub-step phases are defined for drop scenes (a [summary] of kind \
                 \"drop\"); `{}` is not one: give --phases 1",
                base.name
            ))
        })?;
        let dz = n * (v * dt * offset);
        let p = &mut f.spheres[b].position.0;
        for (k, d) in dz.iter().enumerate() {
            p[k] += d;
        }
    }
    let setup = crate::scene::validate(f, &base.source)?;
    let mut setup = setup.with_dt(dt)?;
    // The engines' drop summaries read every step from their trace; the core accumulates what
    // its summary needs while it runs and keeps a sparse trace.
    setup.output_every = if engine == Engine::Crossdem && run::accumulates_metrics(&setup) {
        setup.steps.div_ceil(SPARSE_ROWS).max(1) as usize
    } else {
        1
    };
    Ok(setup)
}

/// Runs the plan; one failed run is recorded and the others go on.
pub fn run_plan(
    base: &Setup,
    plan: &Plan,
    opts: &RunOptions,
    mut progress: impl FnMut(&RunRecord),
) -> Result<Vec<RunRecord>> {
    if plan.phases == 0 || plan.phases > MAX_PHASES {
        return Err(Error::Usage(format!(
            "--phases: must be in 1..={MAX_PHASES}, got {}",
            plan.phases
        )));
    }
    if plan.phases > 1 && drop_shift(base).is_none() {
        return Err(Error::Usage(format!(
            "--phases: sub-step phases are defined for drop scenes (a [summary] of kind \
             \"drop\" whose body falls onto its plane); `{}` is not one: give --phases 1",
            base.name
        )));
    }
    // The variants are derived from the scene as written and validated again.
    let file = crate::scene::load_file(&base.source)?;
    // Every run is checked before any starts: a ladder whose finest rung needs too much is
    // refused at once, not after an hour of coarser rungs.
    for &engine in &plan.engines {
        let finest = *plan.dts.last().unwrap_or(&base.dt);
        let s = run_setup(
            base,
            &file,
            engine,
            Integrator::Default,
            finest,
            0.0,
            plan.duration,
        )?;
        run::check_resources(&s, false, &opts.limits)?;
    }
    let mut out = Vec::new();
    for &engine in &plan.engines {
        let variants: Vec<Integrator> = if engine == Engine::Crossdem {
            plan.variants.clone()
        } else {
            vec![Integrator::Default]
        };
        for &variant in &variants {
            // A variant the scene validation refuses (a scheme not in this core yet) is
            // refused at every dt: recorded once, and the other variants go on.
            let first = plan.dts.first().copied().unwrap_or(base.dt);
            if let Err(e) = run_setup(base, &file, engine, variant, first, 0.0, plan.duration) {
                if matches!(e, Error::Scene(_)) {
                    let mut rec = empty_record(engine, variant, first, 0, 0.0);
                    rec.failed = Some(format!("variant `{}` refused: {e}", variant.name()));
                    progress(&rec);
                    out.push(rec);
                    continue;
                }
            }
            for &dt in &plan.dts {
                for j in 0..plan.phases {
                    let offset = phase_offset(j, plan.phases);
                    let start = Instant::now();
                    let mut rec = empty_record(engine, variant, dt, j, offset);
                    let got = run_setup(base, &file, engine, variant, dt, offset, plan.duration)
                        .and_then(|s| {
                            let o = run::run(&s, engine, opts)?;
                            Ok((s, o))
                        });
                    rec.process_s = start.elapsed().as_secs_f64();
                    match got {
                        Ok((s, o)) => {
                            rec.steps = o.summary.run.steps;
                            rec.wall_s = o.summary.run.wall_time_s;
                            rec.trace_bytes = o.trace.csv_bytes();
                            rec.output_every = s.output_every;
                            rec.metrics = o.summary.metrics;
                            rec.exact = crate::analytic::metrics(&s).map(|mut m| {
                                m.insert("energy_max_rel_dev".into(), 0.0);
                                m
                            });
                        }
                        Err(e) => rec.failed = Some(e.to_string()),
                    }
                    progress(&rec);
                    out.push(rec);
                }
            }
        }
    }
    Ok(out)
}

fn empty_record(
    engine: Engine,
    variant: Integrator,
    dt: f64,
    phase: usize,
    offset: f64,
) -> RunRecord {
    RunRecord {
        engine: engine.name().into(),
        variant: variant.name().into(),
        dt,
        phase,
        phase_offset: offset,
        steps: 0,
        wall_s: 0.0,
        process_s: 0.0,
        trace_bytes: 0,
        output_every: 1,
        failed: None,
        metrics: Metrics::new(),
        exact: None,
    }
}

/// Series key: engine and variant.
fn series_name(engine: &str, variant: &str) -> String {
    if variant == "default" {
        engine.to_string()
    } else {
        format!("{engine}:{variant}")
    }
}

/// Richardson extrapolation of three values at h1 > h2 > h3 for v = R + C·h^p: (R, p), or
/// `None` when the differences do not shrink monotonically (no asymptotic regime).
pub fn richardson(h: [f64; 3], v: [f64; 3]) -> Option<(f64, f64)> {
    let (d1, d2) = (v[0] - v[1], v[1] - v[2]);
    if d2 == 0.0 {
        return (d1 == 0.0).then_some((v[2], f64::INFINITY));
    }
    let q = d1 / d2;
    if !(q > 1.0 && q.is_finite()) {
        return None;
    }
    let (a, b) = (h[0] / h[2], h[1] / h[2]);
    // g(p) = (a^p − b^p)/(b^p − 1) grows with p from ln(a/b)/ln b-ish to ∞.
    let g = |p: f64| (a.powf(p) - b.powf(p)) / (b.powf(p) - 1.0);
    let (mut lo, mut hi) = (0.05, 12.0);
    if q < g(lo) || q > g(hi) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = 0.5 * (lo + hi);
    let r = v[2] - d2 / (b.powf(p) - 1.0);
    Some((r, p))
}

/// The fitted order of (dt, error) pairs, and the min/max of the slopes between successive
/// rungs.
pub fn fit(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(h, e)| h > 0.0 && e > 0.0 && e.is_finite())
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let (hs, es): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
    let order = fitted_order(&hs, &es);
    let slopes: Vec<f64> = pts
        .windows(2)
        .map(|w| (w[0].1 / w[1].1).ln() / (w[0].0 / w[1].0).ln())
        .collect();
    let lo = slopes.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = slopes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some((order, lo, hi))
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Rows, fits and references from the runs.
pub fn analyse(runs: &[RunRecord], plan: &Plan) -> (Vec<Reference>, Vec<Row>, Vec<Fit>) {
    // Series in the order they ran.
    let mut series: Vec<(String, String)> = Vec::new();
    for r in runs {
        let k = (r.engine.clone(), r.variant.clone());
        if !series.contains(&k) {
            series.push(k);
        }
    }
    let mut metrics: Vec<String> = Vec::new();
    for r in runs.iter().filter(|r| r.failed.is_none()) {
        for (m, v) in &r.metrics {
            if v.is_some()
                && !metrics.contains(m)
                && (plan.metrics.is_empty() || plan.metrics.contains(m))
            {
                metrics.push(m.clone());
            }
        }
    }
    metrics.sort();
    // Per series, metric and dt: the phases' runs.
    let group = |e: &str, v: &str, dt: f64| -> Vec<&RunRecord> {
        runs.iter()
            .filter(|r| r.engine == e && r.variant == v && r.dt == dt && r.failed.is_none())
            .collect()
    };
    let value_of = |rs: &[&RunRecord], m: &str| -> Option<Vec<f64>> {
        rs.iter()
            .map(|r| r.metrics.get(m).copied().flatten())
            .collect::<Option<Vec<f64>>>()
            .filter(|v| !v.is_empty())
    };
    let mut references = Vec::new();
    let mut rows = Vec::new();
    let mut fits = Vec::new();
    for m in &metrics {
        let exact = runs
            .iter()
            .filter(|r| r.failed.is_none())
            .all(|r| r.exact.as_ref().is_some_and(|x| x.contains_key(m)));
        // Richardson candidates: each series' finest three complete rungs.
        let mut best: Option<(f64, f64, f64, String)> = None;
        if !exact {
            for (e, v) in &series {
                let pts: Vec<(f64, f64)> = plan
                    .dts
                    .iter()
                    .filter_map(|&dt| value_of(&group(e, v, dt), m).map(|x| (dt, mean(&x))))
                    .collect();
                if pts.len() < 3 {
                    continue;
                }
                let n = pts.len();
                let tri = |k: usize| {
                    richardson(
                        [pts[k].0, pts[k + 1].0, pts[k + 2].0],
                        [pts[k].1, pts[k + 1].1, pts[k + 2].1],
                    )
                };
                let Some((r, p)) = tri(n - 3) else { continue };
                let est = match (n >= 4).then(|| tri(n - 4)).flatten() {
                    Some((r2, _)) => (r - r2).abs(),
                    None => (pts[n - 1].1 - r).abs(),
                };
                if best.as_ref().is_none_or(|b| est < b.2) {
                    best = Some((r, p, est, series_name(e, v)));
                }
            }
        }
        let reference = if exact {
            Reference {
                metric: m.clone(),
                kind: "exact".into(),
                value: None,
                series: None,
                implied_order: None,
                estimated_error: Some(0.0),
                note: if m == "energy_max_rel_dev" {
                    "0: the total includes every dissipated term, so it is conserved exactly".into()
                } else {
                    "the exact solution of each run's own scene (phase and dt)".into()
                },
            }
        } else if let Some((r, p, est, s)) = &best {
            Reference {
                metric: m.clone(),
                kind: "richardson".into(),
                value: Some(*r),
                series: Some(s.clone()),
                implied_order: Some(*p),
                estimated_error: Some(*est),
                note: format!(
                    "Richardson extrapolation of {s}'s finest three rungs (implied order \
                     {p:.3}); estimated reference error {est:.3e}"
                ),
            }
        } else {
            Reference {
                metric: m.clone(),
                kind: "none".into(),
                value: None,
                series: None,
                implied_order: None,
                estimated_error: None,
                note: "no exact solution, and no series converges monotonically over its \
                       finest three rungs: no error is measured"
                    .into(),
            }
        };
        for (e, v) in &series {
            let mut pts = Vec::new();
            for &dt in &plan.dts {
                let rs = group(e, v, dt);
                if rs.is_empty() {
                    continue;
                }
                let vals = value_of(&rs, m);
                let refs: Option<Vec<f64>> = match reference.kind.as_str() {
                    "exact" => rs
                        .iter()
                        .map(|r| r.exact.as_ref().and_then(|x| x.get(m).copied()))
                        .collect(),
                    "richardson" => Some(vec![reference.value.unwrap_or(f64::NAN); rs.len()]),
                    _ => None,
                };
                let (value, refv, error, error_max, bias) = match (&vals, &refs) {
                    (Some(x), Some(r)) => {
                        let d: Vec<f64> = x.iter().zip(r).map(|(a, b)| a - b).collect();
                        let abs: Vec<f64> = d.iter().map(|x| x.abs()).collect();
                        (
                            Some(mean(x)),
                            Some(mean(r)),
                            Some(mean(&abs)),
                            Some(abs.iter().fold(0.0f64, |a, &b| a.max(b))),
                            Some(mean(&d).abs()),
                        )
                    }
                    (Some(x), None) => (Some(mean(x)), None, None, None, None),
                    _ => (None, None, None, None, None),
                };
                if let Some(err) = error {
                    pts.push((dt, err));
                }
                let walls: Vec<f64> = rs.iter().map(|r| r.wall_s).collect();
                let procs: Vec<f64> = rs.iter().map(|r| r.process_s).collect();
                rows.push(Row {
                    engine: e.clone(),
                    variant: v.clone(),
                    dt,
                    metric: m.clone(),
                    value,
                    reference: refv,
                    error,
                    error_max,
                    bias,
                    wall_s: mean(&walls),
                    process_s: mean(&procs),
                    steps: rs[0].steps,
                    trace_bytes: rs.iter().map(|r| r.trace_bytes).sum::<u64>() / rs.len() as u64,
                    phases: rs.len(),
                    pareto: false,
                });
            }
            if let Some((order, lo, hi)) = fit(&pts) {
                fits.push(Fit {
                    engine: e.clone(),
                    variant: v.clone(),
                    metric: m.clone(),
                    order,
                    order_lo: lo,
                    order_hi: hi,
                    points: pts.iter().filter(|p| p.1 > 0.0).count(),
                    finest_error: pts.last().map_or(f64::NAN, |p| p.1),
                });
            }
        }
        references.push(reference);
    }
    mark_pareto(&mut rows);
    (references, rows, fits)
}

/// Marks, per metric, the rows no other row beats in both wall time and error.
fn mark_pareto(rows: &mut [Row]) {
    let mut by_metric: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (i, r) in rows.iter().enumerate() {
        if r.error.is_some_and(|e| e > 0.0) {
            by_metric.entry(r.metric.clone()).or_default().push(i);
        }
    }
    for idx in by_metric.values() {
        let mut sorted = idx.clone();
        sorted.sort_by(|&a, &b| {
            rows[a].wall_s.total_cmp(&rows[b].wall_s).then(
                rows[a]
                    .error
                    .unwrap_or(0.0)
                    .total_cmp(&rows[b].error.unwrap_or(0.0)),
            )
        });
        let mut best = f64::INFINITY;
        for i in sorted {
            let e = rows[i].error.unwrap_or(f64::INFINITY);
            if e < best {
                best = e;
                rows[i].pareto = true;
            }
        }
    }
}

/// The whole measurement: ladder runs, then the analysis.
pub fn converge(
    base: &Setup,
    plan: &Plan,
    opts: &RunOptions,
    notes: Vec<String>,
    progress: impl FnMut(&RunRecord),
) -> Result<Report> {
    let runs = run_plan(base, plan, opts, progress)?;
    let (references, rows, fits) = analyse(&runs, plan);
    Ok(Report {
        schema: SCHEMA.into(),
        case: base.name.clone(),
        dts: plan.dts.clone(),
        case_dt: base.dt,
        stable_step: base
            .stability
            .binding()
            .map(|_| base.stability.stable_step()),
        phases: plan.phases,
        phase_method: format!(
            "{} run(s) per dt; phase j raises the dropped body by v_impact·dt·((j + 1/2)/K − \
             1/2), moving the first contact's start by that fraction of a step",
            plan.phases
        ),
        error_method: "value = mean over the phases; error = mean over the phases of |value − \
                       reference|; error_max = the largest of them; bias = |mean of the signed \
                       differences|"
            .into(),
        order_method: "order = least-squares slope of ln(error) on ln(dt) over the rungs with a \
                       non-zero error; order_lo/order_hi = the smallest/largest slope between \
                       successive rungs"
            .into(),
        references,
        fits,
        rows,
        runs,
        notes,
    })
}

/// A file name for a metric: names come from summaries, but stay safe whatever they hold.
pub fn file_stem(metric: &str) -> String {
    metric
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The terminal table: the runs, the references and the fits.
pub fn table(report: &Report) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} dt ladder: {} (case dt {:e} s{}), {} phase(s)",
        report.case,
        report
            .dts
            .iter()
            .map(|d| format!("{d:.4e}"))
            .collect::<Vec<_>>()
            .join(", "),
        report.case_dt,
        report
            .stable_step
            .map_or(String::new(), |s| format!(", stable step {s:.4e} s")),
        report.phases
    );
    for n in &report.notes {
        let _ = writeln!(s, "note: {n}");
    }
    let _ = writeln!(
        s,
        "\n{:<18} {:>11} {:>10} {:>11} {:>11} {:>12}  status",
        "engine", "dt [s]", "steps", "solver [s]", "process [s]", "trace [B]"
    );
    let mut seen: Vec<(String, String, f64)> = Vec::new();
    for r in &report.runs {
        let k = (r.engine.clone(), r.variant.clone(), r.dt);
        if seen.contains(&k) {
            continue;
        }
        seen.push(k);
        let same: Vec<&RunRecord> = report
            .runs
            .iter()
            .filter(|x| x.engine == r.engine && x.variant == r.variant && x.dt == r.dt)
            .collect();
        let ok: Vec<&&RunRecord> = same.iter().filter(|x| x.failed.is_none()).collect();
        let avg = |f: &dyn Fn(&RunRecord) -> f64| {
            if ok.is_empty() {
                f64::NAN
            } else {
                ok.iter().map(|x| f(x)).sum::<f64>() / ok.len() as f64
            }
        };
        let status = match same.iter().find_map(|x| x.failed.as_deref()) {
            None => format!("ok ({} phase(s))", same.len()),
            Some(e) => format!(
                "FAILED {}/{}: {}",
                same.len() - ok.len(),
                same.len(),
                e.lines().next().unwrap_or("")
            ),
        };
        let _ = writeln!(
            s,
            "{:<18} {:>11.4e} {:>10} {:>11.4} {:>11.4} {:>12}  {status}",
            series_name(&r.engine, &r.variant),
            r.dt,
            ok.first().map_or(0, |x| x.steps),
            avg(&|x| x.wall_s),
            avg(&|x| x.process_s),
            ok.first().map_or(0, |x| x.trace_bytes),
        );
    }
    let _ = writeln!(s, "\nreferences");
    for r in &report.references {
        let _ = writeln!(s, "  {:<22} {:<10} {}", r.metric, r.kind, r.note);
    }
    let _ = writeln!(
        s,
        "\n{:<18} {:<22} {:>8} {:>8} {:>8} {:>13}",
        "engine", "metric", "order", "lo", "hi", "finest error"
    );
    for f in &report.fits {
        let _ = writeln!(
            s,
            "{:<18} {:<22} {:>8.3} {:>8.3} {:>8.3} {:>13.4e}",
            series_name(&f.engine, &f.variant),
            f.metric,
            f.order,
            f.order_lo,
            f.order_hi,
            f.finest_error
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn richardson_recovers_a_power_law() {
        let h = [4e-4, 2e-4, 1e-4];
        let v = h.map(|h: f64| 0.8 + 3.0 * h.powf(1.5));
        let (r, p) = richardson(h, v).unwrap();
        assert!((r - 0.8).abs() < 1e-12 && (p - 1.5).abs() < 1e-9, "{r} {p}");
        // Unequal ratios.
        let h = [1e-3, 4e-4, 1e-4];
        let v = h.map(|h: f64| 2.0 - 5.0 * h * h);
        let (r, p) = richardson(h, v).unwrap();
        assert!((r - 2.0).abs() < 1e-12 && (p - 2.0).abs() < 1e-8, "{r} {p}");
        // Not converging monotonically: no reference.
        assert!(richardson([4e-4, 2e-4, 1e-4], [1.0, 1.1, 1.0]).is_none());
    }

    #[test]
    fn fit_spread_brackets_the_order() {
        let pts: Vec<(f64, f64)> = [8e-4, 4e-4, 2e-4, 1e-4]
            .iter()
            .zip([1.0, 0.4, 0.26, 0.12])
            .map(|(&h, e)| (h, e))
            .collect();
        let (o, lo, hi) = fit(&pts).unwrap();
        assert!(lo <= o && o <= hi, "{lo} {o} {hi}");
        assert!(fit(&pts[..1]).is_none());
    }

    #[test]
    fn phases_are_centred() {
        let k = 4;
        let s: f64 = (0..k).map(|j| phase_offset(j, k)).sum();
        assert!(s.abs() < 1e-15);
        assert_eq!(phase_offset(0, 1), 0.0);
        assert!((phase_offset(0, 4) + 0.375).abs() < 1e-15);
    }
}
