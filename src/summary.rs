//! Scalar metrics from a trace: one function for every engine, so that the core, the analytic
//! solution and (later) YADE and LIGGGHTS are measured the same way.
//!
//! Event times are interpolated between samples, never rounded to a step: a contact starts where
//! z crosses R (linear in z, the ball is in free flight on one side); it ends where the contact
//! force, extrapolated linearly from its last two positive samples, reaches zero (the clamped and
//! the elastic case), or where z crosses R when the last sample is in tension (no clamp).
//! Approach and separation speeds are extrapolated from the two nearest free-flight samples,
//! where the velocity is exactly linear in time.

use crate::scene::ResolvedSummary;
use crate::trace::Trace;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Speed below which a ball counts as at rest: 1 mm/s
/// (docs/cases.md#drop-elastic-and-drop-damped).
pub const REST_SPEED: f64 = 1e-3;

/// Run information recorded with every summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub engine: String,
    pub case: String,
    pub dt: f64,
    pub dt_over_critical: f64,
    pub dt_over_contact_duration: f64,
    /// The stable step, s: the smallest limit of the scene's modes (`crate::scene::stability`); absent
    /// when no contact can form, and in summaries written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stable_step: Option<f64>,
    /// The mode that sets it, e.g. `damped normal`, `coordination`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stable_step_mode: Option<String>,
    /// dt over the stable step: refused at 1, warned from `stability::WARN_FRACTION`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_over_stable: Option<f64>,
    pub steps: u64,
    pub particles: usize,
    pub threads: usize,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    /// How each loading stage ended (scenes with stages only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageEnd>,
    /// The run-time guards: each one's worst value, and those that fired (`crate::guards`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guards: Option<crate::guards::GuardReport>,
}

/// The end of one loading stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageEnd {
    pub name: String,
    /// Time the stage ended, s.
    pub t: f64,
    /// Its end conditions held (false: its max_time ran out first).
    pub converged: bool,
}

pub type Metrics = BTreeMap<String, Option<f64>>;

/// The file `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Schema identifier; bumped when a field changes meaning.
    pub schema: String,
    pub run: RunInfo,
    pub metrics: Metrics,
    /// Exact values, for the analytic engine only.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub exact: BTreeMap<String, f64>,
}

pub const SCHEMA: &str = "crossdem.summary/1";

/// Vertex of the parabola through (−h, y0), (0, y1), (h, y2): (offset, value).
fn vertex(y0: f64, y1: f64, y2: f64, h: f64) -> (f64, f64) {
    let curv = y0 - 2.0 * y1 + y2;
    if curv == 0.0 {
        return (0.0, y1);
    }
    (
        h * (y0 - y2) / (2.0 * curv),
        y1 - (y0 - y2).powi(2) / (8.0 * curv),
    )
}

/// Refined extremum around sample i (max if `max`), falling back to the sample at the ends.
fn extremum(t: &[f64], y: &[f64], i: usize, lo: usize, hi: usize) -> (f64, f64) {
    if i > lo && i < hi {
        let h = t[i + 1] - t[i];
        let (dt, v) = vertex(y[i - 1], y[i], y[i + 1], h);
        (t[i] + dt, v)
    } else {
        (t[i], y[i])
    }
}

/// Largest departure of the energy total from its start, relative to the initial energy or, when
/// moving walls feed energy in (a specimen that starts at rest has E0 = 0), to the most work
/// they have done, whichever is larger.
pub(crate) fn max_rel_dev(e: &[f64], wall_work: Option<&[f64]>) -> Option<f64> {
    let e0 = *e.first()?;
    let fed = wall_work.map_or(0.0, |w| w.iter().fold(0.0, |m: f64, x| m.max(x.abs())));
    let scale = e0.abs().max(fed).max(f64::MIN_POSITIVE);
    Some(e.iter().map(|x| (x - e0).abs()).fold(0.0, f64::max) / scale)
}

fn lerp_at(t: &[f64], y: &[f64], i: usize, j: usize, at: f64) -> f64 {
    y[i] + (y[j] - y[i]) / (t[j] - t[i]) * (at - t[i])
}

/// The trace columns [`summarize`] reads for a summary spec: a run that streams its trace to disk
/// keeps only these in memory. `tests` below hold it to `summarize` on every canonical case.
pub fn columns_needed(spec: Option<&ResolvedSummary>) -> Vec<String> {
    let mut c: Vec<String> = ["t", "e_total", "e_wall_work"].map(String::from).to_vec();
    let of = |body: &str, fields: &[&str]| -> Vec<String> {
        fields.iter().map(|f| format!("{body}.{f}")).collect()
    };
    match spec {
        None => {}
        Some(ResolvedSummary::Stack { body }) => c.extend(of(body, &["z"])),
        Some(ResolvedSummary::Drop { body, plane, .. }) => {
            c.extend(of(body, &["z", "vx", "vy", "vz"]));
            c.push(format!("{plane}.fn"));
        }
        Some(ResolvedSummary::Impact { a, b }) => {
            c.extend(of(a, &["x", "y", "z"]));
            c.extend(of(b, &["x", "y", "z", "fx", "fy", "fz"]));
        }
        Some(ResolvedSummary::Rolling { body, .. }) => c.extend(of(body, &["vx"])),
        Some(ResolvedSummary::Collision { a, b, .. }) => {
            c.extend(of(a, &["x", "y", "z", "vx", "vy", "vz"]));
            c.extend(of(b, &["x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz"]));
        }
        Some(ResolvedSummary::Sweep {
            mu, spin_radius, ..
        }) => {
            for ((body, _), r) in mu.iter().zip(spin_radius) {
                c.extend(of(body, &["vx", "vz"]));
                if r.is_some() {
                    c.extend(of(body, &["wy"]));
                }
            }
        }
        Some(ResolvedSummary::Biaxial { .. }) => c.extend(
            [
                "stage",
                "eps11",
                "stress_ratio",
                "void_ratio",
                "sigma_xx",
                "sigma_zz",
                "lw_xx",
                "lw_zz",
            ]
            .map(String::from),
        ),
    }
    c
}

pub fn summarize(trace: &Trace, spec: Option<&ResolvedSummary>, dt: f64) -> Metrics {
    let mut m = Metrics::new();
    if let Some(e) = trace.get("e_total") {
        m.insert(
            "energy_max_rel_dev".into(),
            max_rel_dev(e, trace.get("e_wall_work")),
        );
    }
    match spec {
        None => {}
        Some(ResolvedSummary::Stack { body }) => {
            if let Some(e) = trace.get("e_total") {
                m.insert("e0".into(), e.first().copied());
            }
            if let Some(z) = trace.get(&format!("{body}.z")) {
                m.insert("top_z_min".into(), z.iter().cloned().reduce(f64::min));
                m.insert("top_z_max".into(), z.iter().cloned().reduce(f64::max));
            }
        }
        Some(ResolvedSummary::Drop {
            body,
            plane,
            radius,
            plane_z,
        }) => drop_metrics(trace, body, plane, *radius, *plane_z, dt, &mut m),
        Some(ResolvedSummary::Impact { a, b }) => impact_metrics(trace, a, b, &mut m),
        Some(ResolvedSummary::Collision { a, b, radii }) => {
            collision_metrics(trace, a, b, *radii, &mut m)
        }
        Some(ResolvedSummary::Rolling { body, .. }) => rolling_metrics(trace, body, &mut m),
        Some(ResolvedSummary::Sweep {
            mu, spin_radius, ..
        }) => sweep_metrics(trace, mu, spin_radius, &mut m),
        Some(ResolvedSummary::Biaxial { sigma3 }) => biaxial_metrics(trace, *sigma3, &mut m),
    }
    m
}

/// Normal and tangential impulse on `b`, each sample's contact force split along that sample's
/// line of centres (the frame turns during an oblique contact, so fixed axes would not do).
fn impact_metrics(trace: &Trace, a: &str, b: &str, m: &mut Metrics) {
    let col = |body: &str, f: &str| trace.get(&format!("{body}.{f}"));
    let (Some(ax), Some(ay), Some(az), Some(bx), Some(by), Some(bz), Some(fx), Some(fy), Some(fz)) = (
        col(a, "x"),
        col(a, "y"),
        col(a, "z"),
        col(b, "x"),
        col(b, "y"),
        col(b, "z"),
        col(b, "fx"),
        col(b, "fy"),
        col(b, "fz"),
    ) else {
        return;
    };
    let t = trace.time();
    let dt = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
    let (mut jn, mut jt) = (0.0, 0.0);
    for k in 0..t.len() {
        let (fn_, ft) = impact_parts(
            [ax[k], ay[k], az[k]],
            [bx[k], by[k], bz[k]],
            [fx[k], fy[k], fz[k]],
        );
        jn += fn_ * dt;
        jt += ft * dt;
    }
    insert_impulses(m, jn, jt);
}

/// A head-on collision along the line of centres n (a to b): the contact is the run of samples
/// with overlap r_a + r_b − |x_b − x_a| > 0, its ends interpolated linearly in the overlap (in
/// free flight the overlap is linear in t), the extremes refined by the parabola through the
/// largest sample and its neighbours, and e = −v_n'/v_n from the free-flight samples on each
/// side (no gravity: they are constant).
fn collision_metrics(trace: &Trace, a: &str, b: &str, (ra, rb): (f64, f64), m: &mut Metrics) {
    for key in [
        "contact_duration",
        "max_overlap",
        "peak_force",
        "restitution",
    ] {
        m.insert(key.into(), None);
    }
    let col = |body: &str, f: &str| trace.get(&format!("{body}.{f}"));
    let three =
        |body: &str, f: [&str; 3]| Some([col(body, f[0])?, col(body, f[1])?, col(body, f[2])?]);
    let (Some(xa), Some(xb), Some(va), Some(vb), Some(fb)) = (
        three(a, ["x", "y", "z"]),
        three(b, ["x", "y", "z"]),
        three(a, ["vx", "vy", "vz"]),
        three(b, ["vx", "vy", "vz"]),
        three(b, ["fx", "fy", "fz"]),
    ) else {
        return;
    };
    let t = trace.time();
    let n_rows = t.len();
    let v3 = |c: &[&[f64]; 3], k: usize| nalgebra::Vector3::new(c[0][k], c[1][k], c[2][k]);
    let normal = |k: usize| (v3(&xb, k) - v3(&xa, k)).normalize();
    let overlap: Vec<f64> = (0..n_rows)
        .map(|k| ra + rb - (v3(&xb, k) - v3(&xa, k)).norm())
        .collect();
    let force: Vec<f64> = (0..n_rows).map(|k| v3(&fb, k).dot(&normal(k))).collect();
    let Some(s) = overlap.iter().position(|&d| d > 0.0) else {
        return;
    };
    let Some(len) = overlap[s..].iter().position(|&d| d <= 0.0) else {
        return;
    };
    let e = s + len - 1;
    if s < 1 || e + 1 >= n_rows {
        return;
    }
    let cross = |i: usize, j: usize| t[i] + overlap[i] / (overlap[i] - overlap[j]) * (t[j] - t[i]);
    m.insert(
        "contact_duration".into(),
        Some(cross(e, e + 1) - cross(s - 1, s)),
    );
    let imax = (s..=e)
        .max_by(|&i, &j| overlap[i].total_cmp(&overlap[j]))
        .unwrap_or(s);
    m.insert(
        "max_overlap".into(),
        Some(extremum(t, &overlap, imax, s, e).1),
    );
    let fmax = (s..=e)
        .max_by(|&i, &j| force[i].total_cmp(&force[j]))
        .unwrap_or(s);
    m.insert("peak_force".into(), Some(extremum(t, &force, fmax, s, e).1));
    let approach = (v3(&vb, s - 1) - v3(&va, s - 1)).dot(&normal(s - 1));
    let separation = (v3(&vb, e + 1) - v3(&va, e + 1)).dot(&normal(e + 1));
    if approach < 0.0 {
        m.insert("restitution".into(), Some(-separation / approach));
    }
}

/// One sample's normal and tangential contact force on `b` (positions of a and b, force on b).
pub(crate) fn impact_parts(a: [f64; 3], b: [f64; 3], f: [f64; 3]) -> (f64, f64) {
    let d = nalgebra::Vector3::new(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
    let n = d / d.norm();
    let f = nalgebra::Vector3::new(f[0], f[1], f[2]);
    let fn_ = f.dot(&n);
    (fn_, (f - n * fn_).norm())
}

pub(crate) fn insert_impulses(m: &mut Metrics, jn: f64, jt: f64) {
    m.insert("normal_impulse".into(), Some(jn));
    m.insert("tangential_impulse".into(), Some(jt));
    m.insert("impulse_ratio".into(), (jn > 0.0).then_some(jt / jn));
}

/// The rolling body's stopping time (first vx ≤ 0, interpolated), the straight line fitted to
/// vx over the middle 80 % of the roll (the constant-torque deceleration and its own zero), and
/// the largest departure from that line: the spring–slider oscillation riding on top.
fn rolling_metrics(trace: &Trace, body: &str, m: &mut Metrics) {
    let Some(vx) = trace.get(&format!("{body}.vx")) else {
        return;
    };
    let t = trace.time();
    let stop = (1..t.len())
        .find(|&k| vx[k] <= 0.0)
        .map(|k| t[k - 1] + vx[k - 1] / (vx[k - 1] - vx[k]) * (t[k] - t[k - 1]));
    m.insert("stop_time".into(), stop);
    let Some(ts) = stop else { return };
    let window: Vec<usize> = (0..t.len())
        .filter(|&k| t[k] >= 0.1 * ts && t[k] <= 0.9 * ts)
        .collect();
    if window.len() < 3 {
        return;
    }
    let n = window.len() as f64;
    let (st, sv) = window
        .iter()
        .fold((0.0, 0.0), |(a, b), &k| (a + t[k], b + vx[k]));
    let (tm, vm) = (st / n, sv / n);
    let (mut stt, mut stv) = (0.0, 0.0);
    for &k in &window {
        stt += (t[k] - tm) * (t[k] - tm);
        stv += (t[k] - tm) * (vx[k] - vm);
    }
    let slope = stv / stt;
    let v0 = vm - slope * tm;
    let amp = window
        .iter()
        .map(|&k| (vx[k] - (v0 + slope * t[k])).abs())
        .fold(0.0, f64::max);
    m.insert("deceleration".into(), Some(slope));
    m.insert("stop_time_trend".into(), Some(-v0 / slope));
    m.insert("oscillation_amplitude".into(), Some(amp));
}

/// Rebound of each swept sphere against the rigid-body impulse formula. In gross sliding
/// throughout the contact J_t = μ·J_n, so v_t' = v_t − μ·(1 + e)·v_n with e the sphere's own
/// normal restitution; the contact point keeps sliding to the end when
/// v_t > (7/2)·μ·(1 + e)·v_n (solid sphere, no initial spin), required here with a 10 % margin.
/// Where wy is tracked, the same impulse about the centre gives the rebound spin
/// R·ω_y' = (5/2)·μ·(1 + e)·v_n (I = 2/5·m·R²), judged as Chung & Ooi's normalised spin
/// −R·ω_y'/(μ·v_n) = −(5/2)·(1 + e), and the contact point's recoil v_t' − R·ω_y' as their
/// normalised recoil angle ψ₂ = (v_t' − R·ω_y')/(μ·e·v_n) = (ψ₁ − (7/2)·(1 + e))/e with
/// ψ₁ = v_t/(μ·v_n). The sign of ω_y is the crossdem frame's (+z normal, sliding along +x);
/// Chung & Ooi's ω' is −ω_y.
fn sweep_metrics(
    trace: &Trace,
    mu: &[(String, f64)],
    spin_radius: &[Option<f64>],
    m: &mut Metrics,
) {
    let worse = |w: Option<f64>, err: f64| Some(w.map_or(err, |w: f64| w.max(err)));
    let (mut worst, mut spin, mut psi2) = (None, None, None);
    let mut sliding = 0.0;
    for ((body, mu), r) in mu.iter().zip(spin_radius) {
        let (Some(vx), Some(vz)) = (
            trace.get(&format!("{body}.vx")),
            trace.get(&format!("{body}.vz")),
        ) else {
            continue;
        };
        let (vt, vn) = (vx[0], -vz[0]);
        let (vt1, vn1) = (*vx.last().unwrap_or(&vt), *vz.last().unwrap_or(&0.0));
        if vn <= 0.0 {
            continue;
        }
        let e = vn1 / vn;
        if vt > 1.1 * 3.5 * mu * (1.0 + e) * vn {
            sliding += 1.0;
            let err = (vt1 - (vt - mu * (1.0 + e) * vn)).abs();
            worst = worse(worst, err);
            let wy = r.zip(trace.get(&format!("{body}.wy")));
            if let Some((r, Some(&w1))) = wy.map(|(r, w)| (r, w.last())) {
                let norm_spin = -r * w1 / (mu * vn);
                spin = worse(spin, (norm_spin + 2.5 * (1.0 + e)).abs());
                let psi1 = vt / (mu * vn);
                let recoil = (vt1 - r * w1) / (mu * vn1);
                psi2 = worse(psi2, (recoil - (psi1 - 3.5 * (1.0 + e)) / e).abs());
            }
        }
    }
    m.insert("sliding_count".into(), Some(sliding));
    m.insert("sliding_rule_max_err".into(), worst);
    m.insert("sliding_spin_max_err".into(), spin);
    m.insert("sliding_psi2_max_err".into(), psi2);
}

/// The compression (the last stage) of a staged box: the peak of σ1/σ3 and its strain, the mean
/// ratio over 10–15 % strain (where the paper's curve has softened), the void ratio at the
/// stage's start, its minimum and that strain, and at the end; how far σ3 strays from its target
/// once the compression is under way (ε11 > 1 %); and Love–Weber against the wall stresses at
/// the end of the stage before (the consolidated, quasi-static state).
fn biaxial_metrics(trace: &Trace, sigma3: f64, m: &mut Metrics) {
    let col = |n: &str| trace.get(n);
    let (Some(stage), Some(eps), Some(ratio), Some(e), Some(sx), Some(sz)) = (
        col("stage"),
        col("eps11"),
        col("stress_ratio"),
        col("void_ratio"),
        col("sigma_xx"),
        col("sigma_zz"),
    ) else {
        return;
    };
    // The engines' traces have no Love–Weber columns.
    let lw = col("lw_xx").zip(col("lw_zz"));
    let Some(&done) = stage.last() else { return };
    // Rows of the last stage: the final row has the index of the stage after it.
    let last = done - 1.0;
    let rows: Vec<usize> = (0..stage.len())
        .filter(|&k| stage[k] == last || (k + 1 == stage.len() && stage[k] == done))
        .collect();
    let Some(&first) = rows.first() else { return };
    let peak = rows
        .iter()
        .copied()
        .filter(|&k| ratio[k].is_finite())
        .max_by(|&a, &b| ratio[a].total_cmp(&ratio[b]));
    m.insert("peak_ratio".into(), peak.map(|k| ratio[k]));
    m.insert("strain_at_peak".into(), peak.map(|k| eps[k]));
    let late: Vec<f64> = rows
        .iter()
        .filter(|&&k| (0.10..=0.15).contains(&eps[k]))
        .map(|&k| ratio[k])
        .collect();
    m.insert(
        "mean_ratio_10_15".into(),
        (!late.is_empty()).then(|| late.iter().sum::<f64>() / late.len() as f64),
    );
    let emin = rows.iter().copied().min_by(|&a, &b| e[a].total_cmp(&e[b]));
    m.insert("e_start".into(), Some(e[first]));
    m.insert("e_min".into(), emin.map(|k| e[k]));
    m.insert("strain_at_e_min".into(), emin.map(|k| eps[k]));
    m.insert("e_end".into(), rows.last().map(|&k| e[k]));
    // Signs of the expected path, as bounds can check them: ≤ 0 when the specimen first
    // contracts, ≤ 0 when it dilates after its densest state, < 1 when the ratio softens.
    m.insert("e_min_minus_e_start".into(), emin.map(|k| e[k] - e[first]));
    m.insert(
        "e_min_minus_e_end".into(),
        emin.zip(rows.last()).map(|(k, &l)| e[k] - e[l]),
    );
    m.insert(
        "residual_over_peak".into(),
        peak.zip(m.get("mean_ratio_10_15").copied().flatten())
            .map(|(k, mean)| mean / ratio[k]),
    );
    m.insert("strain_end".into(), rows.last().map(|&k| eps[k]));
    let dev = rows
        .iter()
        .filter(|&&k| eps[k] > 0.01)
        .map(|&k| (sx[k] - sigma3).abs() / sigma3)
        .fold(None, |a: Option<f64>, d| Some(a.map_or(d, |a| a.max(d))));
    m.insert("sigma3_max_dev".into(), dev);
    // The last row of the stage before the compression.
    let before = (first > 0).then(|| first - 1);
    if let Some((lx, lz)) = lw {
        m.insert(
            "love_weber_dev_consolidated".into(),
            before.map(|k| {
                ((lx[k] - sx[k]) / sx[k])
                    .abs()
                    .max(((lz[k] - sz[k]) / sz[k]).abs())
            }),
        );
    }
}

/// A ball's bounces on a horizontal plane at height `plane_z`; every height (apex, overlap, rest)
/// is measured from the plane.
fn drop_metrics(
    trace: &Trace,
    body: &str,
    plane: &str,
    r: f64,
    plane_z: f64,
    dt: f64,
    m: &mut Metrics,
) {
    let t = trace.time();
    let (Some(z_abs), Some(vz), Some(f)) = (
        trace.get(&format!("{body}.z")),
        trace.get(&format!("{body}.vz")),
        trace.get(&format!("{plane}.fn")),
    ) else {
        return;
    };
    let heights: Vec<f64>;
    let z: &[f64] = if plane_z == 0.0 {
        z_abs
    } else {
        heights = z_abs.iter().map(|z| z - plane_z).collect();
        &heights
    };
    let n = t.len();
    // Contact intervals: maximal runs of samples with a non-zero force.
    let mut contacts = Vec::new();
    let mut i = 0;
    while i < n {
        if f[i] != 0.0 {
            let s = i;
            while i + 1 < n && f[i + 1] != 0.0 {
                i += 1;
            }
            contacts.push((s, i));
        }
        i += 1;
    }
    for (k, &(s, e)) in contacts.iter().take(2).enumerate() {
        let num = k + 1;
        // Needs two free-flight samples on each side.
        if s < 2 || e + 2 >= n {
            continue;
        }
        let frac = ((z[s - 1] - r) / (z[s - 1] - z[s])).clamp(0.0, 1.0);
        let t_start = t[s - 1] + frac * (t[s] - t[s - 1]);
        let t_end = if f[e] > 0.0 && e > s && f[e - 1] > f[e] {
            (t[e] + f[e] * (t[e] - t[e - 1]) / (f[e - 1] - f[e])).clamp(t[e], t[e + 1])
        } else {
            let frac = ((r - z[e]) / (z[e + 1] - z[e])).clamp(0.0, 1.0);
            t[e] + frac * (t[e + 1] - t[e])
        };
        let v_in = lerp_at(t, vz, s - 2, s - 1, t_start);
        let v_out = lerp_at(t, vz, e + 1, e + 2, t_end);
        m.insert(format!("contact_start_{num}"), Some(t_start));
        m.insert(format!("contact_end_{num}"), Some(t_end));
        m.insert(format!("contact_duration_{num}"), Some(t_end - t_start));
        m.insert(format!("restitution_{num}"), Some(-v_out / v_in));
        if num == 1 {
            let imin = (s..=e).min_by(|&a, &b| z[a].total_cmp(&z[b])).unwrap_or(s);
            let (_, zmin) = extremum(t, z, imin, s, e);
            m.insert("max_overlap_1".into(), Some(r - zmin));
            let imax = (s..=e).max_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap_or(s);
            let (_, fmax) = extremum(t, f, imax, s, e);
            m.insert("peak_force_1".into(), Some(fmax));
        }
        // Apex of the flight that follows.
        let next = contacts.get(k + 1).map_or(n - 1, |c| c.0 - 1);
        if next > e + 2 {
            let imax = (e + 1..=next)
                .max_by(|&a, &b| z[a].total_cmp(&z[b]))
                .unwrap_or(e + 1);
            if imax > e + 1 && imax < next {
                let (ta, za) = extremum(t, z, imax, e + 1, next);
                m.insert(format!("apex_{num}"), Some(za));
                m.insert(format!("apex_time_{num}"), Some(ta));
            }
        }
    }
    for key in [
        "contact_duration_1",
        "restitution_1",
        "restitution_2",
        "apex_1",
        "apex_2",
        "max_overlap_1",
        "peak_force_1",
    ] {
        m.entry(key.into()).or_insert(None);
    }
    m.insert("rest_z".into(), z.last().copied());
    // Rest: the first sample after which the speed never again reaches REST_SPEED.
    let speed = |i: usize| {
        let mut s2 = vz[i] * vz[i];
        for c in ["vx", "vy"] {
            if let Some(v) = trace.get(&format!("{body}.{c}")) {
                s2 += v[i] * v[i];
            }
        }
        s2.sqrt()
    };
    let last_moving = (0..n).rev().find(|&i| speed(i) >= REST_SPEED);
    let rest = match last_moving {
        None => Some(0),
        Some(i) if i + 1 < n => Some(i + 1),
        Some(_) => None,
    };
    m.insert("steps_to_rest".into(), rest.map(|i| (t[i] / dt).round()));
}

/// Least-squares slope of log(error) against log(dt): the measured order of convergence.
pub fn fitted_order(dts: &[f64], errors: &[f64]) -> f64 {
    let n = dts.len() as f64;
    let xs: Vec<f64> = dts.iter().map(|d| d.ln()).collect();
    let ys: Vec<f64> = errors.iter().map(|e| e.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    xs.iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>()
}

#[cfg(test)]
mod names {
    use crate::scene::resolve::metric_names;
    use std::collections::{BTreeMap, BTreeSet};

    /// Validation refuses a tolerance on a metric [`metric_names`] does not list, so the list
    /// must be what [`super::summarize`] writes: held here to every stored reference's summary
    /// (each summary kind has some), both ways.
    #[test]
    fn metric_names_are_what_summarize_writes() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
        let mut seen: BTreeMap<String, (BTreeSet<String>, Vec<String>)> = BTreeMap::new();
        for case in std::fs::read_dir(&root).unwrap() {
            let case = case.unwrap().path();
            let name = case.file_name().unwrap().to_str().unwrap().to_string();
            let setup = crate::cases::load(&name).unwrap();
            let names = metric_names(setup.summary.as_ref());
            let kind = serde_json::to_value(&setup.summary).unwrap()["kind"].to_string();
            for engine in std::fs::read_dir(&case).unwrap() {
                let p = engine.unwrap().path().join("summary.json");
                let s: super::Summary =
                    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                for k in s.metrics.keys() {
                    assert!(names.contains(k), "{}: `{k}` is not listed", p.display());
                }
                let e = seen
                    .entry(kind.clone())
                    .or_insert((BTreeSet::new(), names.clone()));
                e.0.extend(s.metrics.keys().cloned());
            }
        }
        // The engines' traces have no Love–Weber columns and not every energy column: only
        // the core's summaries have these two.
        let core_only = ["love_weber_dev_consolidated", "energy_max_rel_dev"];
        for (kind, (keys, names)) in &seen {
            for n in names.iter().filter(|n| !core_only.contains(&n.as_str())) {
                assert!(
                    keys.contains(n),
                    "{kind}: `{n}` is listed but never written"
                );
            }
        }
        assert!(seen.len() >= 6, "kinds covered: {:?}", seen.keys());
    }
}
