//! Comparing two traces: it works on traces alone (never on a scene), so any comparison can be
//! redone from stored files.
//!
//! Rows are aligned on time: an exact step match where both traces sample the same times (the
//! same dt, possibly different decimation), which is what the engines' step-by-step agreement
//! is measured on.

use crate::trace::Trace;

/// Rows of `a` and `b` at the same time.
#[derive(Debug, Clone)]
pub struct Alignment {
    pub pairs: Vec<(usize, usize)>,
}

/// Matches rows whose times agree to 1e-9 of the smaller sampling interval.
pub fn align(a: &Trace, b: &Trace) -> Alignment {
    let (ta, tb) = (a.time(), b.time());
    let step = |t: &[f64]| {
        t.windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min)
    };
    let tol = 1e-9 * step(ta).min(step(tb)).min(1.0);
    let mut pairs = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < ta.len() && j < tb.len() {
        let d = ta[i] - tb[j];
        if d.abs() <= tol {
            pairs.push((i, j));
            i += 1;
            j += 1;
        } else if d < 0.0 {
            i += 1;
        } else {
            j += 1;
        }
    }
    Alignment { pairs }
}

/// Differences of one quantity over aligned rows.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnDiff {
    pub name: String,
    pub rows: usize,
    pub max_abs: f64,
    /// Time of the largest difference.
    pub at: f64,
    /// Largest |value| of `b` over the same rows (the scale a relative tolerance refers to).
    pub scale: f64,
    pub rms: f64,
}

/// A bound on |Δ| that may grow with time: `abs` at t = 0 (or `rel`·scale), multiplied by 10
/// every `decade_s` seconds when that is given (chaotic cases, ENGINES.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    pub abs: Option<f64>,
    pub rel: Option<f64>,
    pub decade_s: Option<f64>,
}

impl Bound {
    /// The bound at time t for a column whose scale (max |reference|) is `scale`.
    pub fn at(&self, t: f64, scale: f64) -> f64 {
        let base = match (self.abs, self.rel) {
            (Some(a), Some(r)) => a.min(r * scale),
            (Some(a), None) => a,
            (None, Some(r)) => r * scale,
            (None, None) => f64::INFINITY,
        };
        base * self.decade_s.map_or(1.0, |d| 10f64.powf(t / d))
    }
}

/// The first aligned time (in `window`) at which |Δ| of `name` exceeds the bound, if any.
pub fn first_exceeding(
    a: &Trace,
    b: &Trace,
    al: &Alignment,
    name: &str,
    window: Option<(f64, f64)>,
    bound: &Bound,
    scale: f64,
) -> Option<f64> {
    let (va, vb, t) = (a.get(name)?, b.get(name)?, a.time());
    al.pairs
        .iter()
        .filter(|&&(i, _)| window.is_none_or(|(lo, hi)| t[i] >= lo && t[i] <= hi))
        .find(|&&(i, j)| (va[i] - vb[j]).abs() > bound.at(t[i], scale))
        .map(|&(i, _)| t[i])
}

/// Differences of column `name` over the aligned rows with t in `window` (inclusive).
pub fn column_diff(
    a: &Trace,
    b: &Trace,
    al: &Alignment,
    name: &str,
    window: Option<(f64, f64)>,
) -> Option<ColumnDiff> {
    let (va, vb, t) = (a.get(name)?, b.get(name)?, a.time());
    let mut d = ColumnDiff {
        name: name.into(),
        rows: 0,
        max_abs: 0.0,
        at: f64::NAN,
        scale: 0.0,
        rms: 0.0,
    };
    let mut sum2 = 0.0;
    for &(i, j) in &al.pairs {
        if window.is_some_and(|(lo, hi)| t[i] < lo || t[i] > hi) {
            continue;
        }
        let e = (va[i] - vb[j]).abs();
        d.rows += 1;
        sum2 += e * e;
        d.scale = d.scale.max(vb[j].abs());
        if e > d.max_abs || d.at.is_nan() {
            d.max_abs = e;
            d.at = t[i];
        }
    }
    if d.rows == 0 {
        return None;
    }
    d.rms = (sum2 / d.rows as f64).sqrt();
    Some(d)
}
