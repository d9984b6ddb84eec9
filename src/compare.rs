//! Comparing two traces: it works on traces alone (never on a scene), so any comparison can be
//! redone from stored files.
//!
//! Rows are aligned on time: an exact step match where both traces sample the same times (the
//! same dt, possibly different decimation), which is what the engines' step-by-step agreement
//! is measured on; otherwise (different dt) `b` is interpolated linearly at `a`'s times, and the
//! alignment says so.

use crate::trace::Trace;

/// Rows of `a` and `b` at the same time. With `weights`, row j of a pair stands for
/// b[j] + w·(b[j+1] − b[j]): `b` interpolated at `a`'s time.
#[derive(Debug, Clone)]
pub struct Alignment {
    pub pairs: Vec<(usize, usize)>,
    pub weights: Option<Vec<f64>>,
}

impl Alignment {
    /// Whether `b` was interpolated (the traces do not share their sample times).
    pub fn interpolated(&self) -> bool {
        self.weights.is_some()
    }
    /// The value of `b`'s column `vb` for aligned pair k.
    pub fn b_value(&self, vb: &[f64], k: usize) -> f64 {
        let j = self.pairs[k].1;
        match &self.weights {
            Some(w) if w[k] != 0.0 => vb[j] + w[k] * (vb[j + 1] - vb[j]),
            _ => vb[j],
        }
    }
}

/// Matches rows whose times agree to 1e-9 of the smaller sampling interval; when fewer than
/// all but one of the sparser trace's rows match that way, interpolates `b` at `a`'s times
/// inside `b`'s time range instead.
pub fn align(a: &Trace, b: &Trace) -> Alignment {
    let exact = align_exact(a, b);
    let sparser = a.len().min(b.len());
    if exact.pairs.len() + 1 >= sparser {
        return exact;
    }
    let (ta, tb) = (a.time(), b.time());
    let (mut pairs, mut weights) = (Vec::new(), Vec::new());
    let mut j = 0;
    for (i, &t) in ta.iter().enumerate() {
        if tb.is_empty() || t < tb[0] || t > tb[tb.len() - 1] {
            continue;
        }
        while j + 1 < tb.len() && tb[j + 1] <= t {
            j += 1;
        }
        let w = if j + 1 < tb.len() && tb[j + 1] > tb[j] {
            (t - tb[j]) / (tb[j + 1] - tb[j])
        } else {
            0.0
        };
        pairs.push((i, j));
        weights.push(w);
    }
    Alignment {
        pairs,
        weights: Some(weights),
    }
}

/// Two times are the same sample when they agree to 1e-9 of the smaller sampling interval.
fn time_tolerance(ta: &[f64], tb: &[f64]) -> f64 {
    let step = |t: &[f64]| {
        t.windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min)
    };
    1e-9 * step(ta).min(step(tb)).min(1.0)
}

/// Where a trace's time column is unusable for alignment: the first row (1-based, counting the
/// header as row 1, as an editor shows it) whose time is not finite or not after the one before.
pub fn bad_time(t: &[f64]) -> Option<(usize, f64)> {
    t.iter().enumerate().find_map(|(i, &x)| {
        let ok = x.is_finite() && (i == 0 || x > t[i - 1]);
        (!ok).then_some((i + 2, x))
    })
}

/// Why two traces cannot be compared at all (as against a comparison that fails).
#[derive(Debug, Clone, PartialEq)]
pub enum Unfit {
    /// Trace `which` (0 for `a`, 1 for `b`) has at `row` ([`bad_time`]'s) a time `t` that is
    /// not finite or not after the one before: the alignment assumes increasing times.
    Time { which: usize, row: usize, t: f64 },
    /// No row of one lies at a time the other has, or inside the other's times.
    NoOverlap,
    /// The window holds none of the rows the two share; `shared` is the span they do.
    EmptyWindow {
        window: (f64, f64),
        shared: (f64, f64),
    },
}

/// Aligns two traces for a comparison over `window` (all their rows without one), once what
/// the alignment and a verdict need holds: each time column finite and increasing, some rows
/// in common, and at least one of them in the window. Without the last, every bound would pass
/// on nothing compared.
pub fn aligned(a: &Trace, b: &Trace, window: Option<(f64, f64)>) -> Result<Alignment, Unfit> {
    for (which, t) in [a.time(), b.time()].into_iter().enumerate() {
        if let Some((row, t)) = bad_time(t) {
            return Err(Unfit::Time { which, row, t });
        }
    }
    let al = align(a, b);
    let t = a.time();
    let (Some(first), Some(last)) = (al.pairs.first(), al.pairs.last()) else {
        return Err(Unfit::NoOverlap);
    };
    if let Some((lo, hi)) = window {
        if !al.pairs.iter().any(|&(i, _)| t[i] >= lo && t[i] <= hi) {
            return Err(Unfit::EmptyWindow {
                window: (lo, hi),
                shared: (t[first.0], t[last.0]),
            });
        }
    }
    Ok(al)
}

/// A trace that does not reach across the span compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Shortfall {
    /// 0 for `a`, 1 for `b`.
    pub which: usize,
    /// The times the trace has, and the span it was compared over (s).
    pub has: (f64, f64),
    pub span: (f64, f64),
}

/// The traces that do not cover the span compared: from the earlier start to the later end of
/// the two, clipped to `window`. Rows are compared only where both traces have them, so a trace
/// cut short (a killed run, a truncated file) would otherwise pass on the part it kept.
pub fn shortfalls(a: &Trace, b: &Trace, window: Option<(f64, f64)>) -> Vec<Shortfall> {
    let (ta, tb) = (a.time(), b.time());
    let (Some(fa), Some(la), Some(fb), Some(lb)) = (ta.first(), ta.last(), tb.first(), tb.last())
    else {
        return Vec::new();
    };
    let (mut lo, mut hi) = (fa.min(*fb), la.max(*lb));
    if let Some((w0, w1)) = window {
        (lo, hi) = (lo.max(w0), hi.min(w1));
    }
    let tol = time_tolerance(ta, tb);
    [(fa, la), (fb, lb)]
        .into_iter()
        .enumerate()
        .filter(|(_, (f, l))| **f > lo + tol || **l < hi - tol)
        .map(|(which, (f, l))| Shortfall {
            which,
            has: (*f, *l),
            span: (lo, hi),
        })
        .collect()
}

fn align_exact(a: &Trace, b: &Trace) -> Alignment {
    let (ta, tb) = (a.time(), b.time());
    let tol = time_tolerance(ta, tb);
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
    Alignment {
        pairs,
        weights: None,
    }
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
/// every `decade_s` seconds when that is given (chaotic cases,
/// docs/engines.md#5-what-cannot-be-made-identical).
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

/// |Δ| within a bound: false when either is NaN, so that NaN never reads as agreement.
pub fn within(diff: f64, bound: f64) -> bool {
    matches!(
        diff.partial_cmp(&bound),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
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
        .enumerate()
        .filter(|&(_, &(i, _))| window.is_none_or(|(lo, hi)| t[i] >= lo && t[i] <= hi))
        // Written as "not within" so that a NaN on either side, or a NaN bound, exceeds.
        .find(|&(k, &(i, _))| !within((va[i] - al.b_value(vb, k)).abs(), bound.at(t[i], scale)))
        .map(|(_, &(i, _))| t[i])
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
    // A NaN difference ranks above every number, so the largest |Δ| of a column that holds one
    // is NaN (at its first row), never a finite value that would look like agreement.
    let rank = |e: f64| if e.is_nan() { f64::INFINITY } else { e };
    let mut first = true;
    for (k, &(i, _)) in al.pairs.iter().enumerate() {
        if window.is_some_and(|(lo, hi)| t[i] < lo || t[i] > hi) {
            continue;
        }
        let bv = al.b_value(vb, k);
        let e = (va[i] - bv).abs();
        d.rows += 1;
        sum2 += e * e;
        d.scale = if bv.is_nan() {
            f64::NAN
        } else {
            d.scale.max(bv.abs())
        };
        if first || rank(e) > rank(d.max_abs) || (e.is_nan() && !d.max_abs.is_nan()) {
            d.max_abs = e;
            d.at = t[i];
            first = false;
        }
    }
    if d.rows == 0 {
        return None;
    }
    d.rms = (sum2 / d.rows as f64).sqrt();
    Some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_on_either_side_is_never_within_a_bound() {
        let a = trace(0.1, 5, |t| t);
        let mut b = trace(0.1, 5, |t| t);
        b.series[1].values[2] = f64::NAN;
        let al = align(&a, &b);
        let d = column_diff(&a, &b, &al, "x", None).unwrap();
        assert!(d.max_abs.is_nan() && (d.at - 0.2).abs() < 1e-12, "{d:?}");
        let bound = Bound {
            abs: Some(1.0),
            rel: None,
            decade_s: None,
        };
        assert_eq!(
            first_exceeding(&a, &b, &al, "x", None, &bound, d.scale),
            Some(0.2)
        );
        let nan_bound = Bound {
            abs: Some(f64::NAN),
            ..bound
        };
        let clean = trace(0.1, 5, |t| t);
        let al = align(&a, &clean);
        assert!(first_exceeding(&a, &clean, &al, "x", None, &nan_bound, 1.0).is_some());
    }

    /// A trace cut short, or one that starts late, is named against the span compared; the
    /// window clips that span, and traces that cover it are not named.
    #[test]
    fn a_trace_that_stops_early_or_starts_late_falls_short_of_the_span() {
        let whole = trace(0.1, 11, |t| t);
        let cut = trace(0.1, 6, |t| t);
        assert!(shortfalls(&whole, &whole, None).is_empty());
        // Decimated to the same ends: no shortfall.
        assert!(shortfalls(&whole, &trace(0.5, 3, |t| t), None).is_empty());
        let s = shortfalls(&whole, &cut, None);
        assert_eq!(s.len(), 1, "{s:?}");
        assert_eq!((s[0].which, s[0].has.1), (1, 0.5));
        assert!((s[0].span.1 - 1.0).abs() < 1e-12);
        assert_eq!(shortfalls(&cut, &whole, None)[0].which, 0);
        // Inside the window both have every row; past it the cut one falls short again.
        assert!(shortfalls(&whole, &cut, Some((0.0, 0.45))).is_empty());
        assert_eq!(shortfalls(&whole, &cut, Some((0.2, 0.8))).len(), 1);
        let mut late = Trace::new(&[("t".into(), "s".into()), ("x".into(), "m".into())]);
        for k in 3..11 {
            late.push_row(&[k as f64 * 0.1, 0.0]);
        }
        assert_eq!(shortfalls(&whole, &late, None)[0].which, 1);
    }

    #[test]
    fn a_time_column_must_be_finite_and_increasing() {
        assert_eq!(bad_time(&[0.0, 0.1, 0.2]), None);
        assert_eq!(bad_time(&[0.0, 0.1, 0.1]), Some((4, 0.1)));
        assert_eq!(bad_time(&[0.0, 0.2, 0.1]), Some((4, 0.1)));
        assert!(bad_time(&[f64::NAN, 0.1]).is_some_and(|(row, _)| row == 2));
        assert!(bad_time(&[0.0, f64::INFINITY]).is_some());
    }

    /// What makes two traces unfit to compare is found before any column is: a time column
    /// that goes back on either side, no common rows, and a window holding none of them.
    #[test]
    fn traces_that_cannot_be_compared_say_why() {
        let whole = trace(0.1, 11, |t| t);
        assert!(aligned(&whole, &whole, None).is_ok_and(|al| al.pairs.len() == 11));
        let mut back = trace(0.1, 4, |t| t);
        back.push_row(&[0.2, 0.0]);
        assert_eq!(
            aligned(&whole, &back, None).unwrap_err(),
            Unfit::Time {
                which: 1,
                row: 6,
                t: 0.2
            }
        );
        assert!(matches!(
            aligned(&back, &whole, None),
            Err(Unfit::Time { which: 0, .. })
        ));
        let mut later = Trace::new(&[("t".into(), "s".into()), ("x".into(), "m".into())]);
        for k in 0..3 {
            later.push_row(&[5.0 + k as f64, 0.0]);
        }
        assert_eq!(aligned(&whole, &later, None).unwrap_err(), Unfit::NoOverlap);
        let cut = trace(0.1, 6, |t| t);
        assert!(aligned(&whole, &cut, Some((0.2, 0.8))).is_ok());
        match aligned(&whole, &cut, Some((0.7, 0.9))).unwrap_err() {
            Unfit::EmptyWindow { window, shared } => {
                assert_eq!(window, (0.7, 0.9));
                assert!(
                    shared.0 == 0.0 && (shared.1 - 0.5).abs() < 1e-12,
                    "{shared:?}"
                );
            }
            other => panic!("{other:?}"),
        }
    }

    fn trace(dt: f64, n: usize, f: impl Fn(f64) -> f64) -> Trace {
        let mut t = Trace::new(&[("t".into(), "s".into()), ("x".into(), "m".into())]);
        for k in 0..n {
            let time = k as f64 * dt;
            t.push_row(&[time, f(time)]);
        }
        t
    }

    #[test]
    fn same_times_align_exactly_even_when_decimated() {
        let a = trace(0.1, 101, |t| t);
        let b = trace(0.2, 51, |t| t);
        let al = align(&a, &b);
        assert!(!al.interpolated());
        assert_eq!(al.pairs.len(), 51);
        assert_eq!(column_diff(&a, &b, &al, "x", None).unwrap().max_abs, 0.0);
    }

    #[test]
    fn different_dt_interpolates_and_says_so() {
        let a = trace(0.03, 30, |t| 2.0 * t + 1.0);
        let b = trace(0.07, 14, |t| 2.0 * t + 1.0);
        let al = align(&a, &b);
        assert!(al.interpolated());
        // A linear signal is interpolated exactly.
        let d = column_diff(&a, &b, &al, "x", None).unwrap();
        assert!(d.max_abs < 1e-12, "{d:?}");
        // Only a's times inside b's range are compared.
        assert_eq!(
            d.rows,
            a.time().iter().filter(|&&t| t <= 0.91 + 1e-12).count()
        );
    }
}
