//! What the reports need to know about a check beyond its text: the tolerance as numbers and,
//! for a trace column, the column, its window and |Δ| row by row.
//!
//! [`Check`] carries the tolerance as the text `verify` wrote (`≤ 3e-5`, `|Δ| ≤ 1e-9`,
//! `|Δ|/|ref| ≤ 1e-6`, joined by ` and `, optionally `, ×10 per 0.5 s`, optionally prefixed
//! `expected to exceed `) and the column as its label (`top.z [0–1.5 s]`); this module reads
//! them back. Text it does not recognise gives `None`, so a report loses the tolerance line of a
//! plot, never a check.

use crate::compare::{align, Bound};
use crate::verify::{CaseResult, Check};

/// The numbers of a declared tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// A bound on the core's metric alone.
    pub max: Option<f64>,
    /// |Δ| ≤ abs.
    pub abs: Option<f64>,
    /// |Δ| ≤ rel·scale, scale = |reference|.
    pub rel: Option<f64>,
    /// The bound grows ×10 every this many seconds.
    pub decade_s: Option<f64>,
    /// A listed disagreement: the check passes when the bound is exceeded.
    pub expected: bool,
}

impl Limits {
    pub fn parse(text: &str) -> Option<Limits> {
        let mut l = Limits::default();
        let mut text = text.trim();
        if let Some(rest) = text.strip_prefix("expected to exceed ") {
            l.expected = true;
            text = rest;
        }
        if let Some((head, growth)) = text.rsplit_once(", ×10 per ") {
            l.decade_s = Some(growth.strip_suffix(" s")?.trim().parse().ok()?);
            text = head;
        }
        for part in text.split(" and ") {
            let part = part.trim();
            let number = |prefix: &str| -> Option<f64> {
                part.strip_prefix(prefix)?.trim().parse::<f64>().ok()
            };
            if let Some(v) = number("|Δ|/|ref| ≤") {
                l.rel = Some(v);
            } else if let Some(v) = number("|Δ| ≤") {
                l.abs = Some(v);
            } else if let Some(v) = number("≤") {
                l.max = Some(v);
            } else {
                return None;
            }
        }
        (l.max.is_some() || l.abs.is_some() || l.rel.is_some()).then_some(l)
    }

    /// The bound on |Δ| (none for a bound on the metric alone).
    pub fn bound(&self) -> Option<Bound> {
        (self.abs.is_some() || self.rel.is_some()).then_some(Bound {
            abs: self.abs,
            rel: self.rel,
            decade_s: self.decade_s,
        })
    }
}

/// A trace column compared row by row: the column, its window, the other engine.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantityCheck {
    pub column: String,
    pub window: Option<(f64, f64)>,
    pub other: String,
}

/// The column a check compares, if it compares one (a metric check has a value).
pub fn quantity(c: &Check) -> Option<QuantityCheck> {
    let other = c.pair.strip_prefix("crossdem vs ")?.to_string();
    if c.value.is_some() {
        return None;
    }
    let (column, window) = match c
        .metric
        .strip_suffix(" s]")
        .and_then(|s| s.rsplit_once(" ["))
    {
        Some((col, w)) => {
            let (a, b) = w.split_once('–')?;
            (
                col.to_string(),
                Some((a.trim().parse().ok()?, b.trim().parse().ok()?)),
            )
        }
        None => (c.metric.clone(), None),
    };
    Some(QuantityCheck {
        column,
        window,
        other,
    })
}

/// |Δ| of a compared column at every aligned row, with the bound it was held to.
#[derive(Debug, Clone)]
pub struct DiffSeries {
    pub q: QuantityCheck,
    /// Times of the aligned rows (the core's).
    pub t: Vec<f64>,
    pub d: Vec<f64>,
    /// Rows of the core's trace (more than `t.len()` when the other trace is decimated).
    pub core_rows: usize,
    /// max |other| over the window: what a `rel` tolerance is relative to.
    pub scale: f64,
    pub limits: Option<Limits>,
    /// First time in the window |Δ| exceeded the bound.
    pub first_exceeded: Option<f64>,
    /// Largest |Δ|/bound over the window.
    pub used: Option<f64>,
}

impl DiffSeries {
    pub fn inside(&self, t: f64) -> bool {
        self.q.window.is_none_or(|(a, b)| t >= a && t <= b)
    }
    pub fn bound_at(&self, t: f64) -> Option<f64> {
        Some(self.limits?.bound()?.at(t, self.scale))
    }
}

/// The row-by-row differences behind a column check, from the case's traces.
pub fn diff_series(case: &CaseResult, c: &Check) -> Option<DiffSeries> {
    let q = quantity(c)?;
    let core = case.engines.iter().find(|e| e.engine == "crossdem")?;
    let other = case.engines.iter().find(|e| e.engine == q.other)?;
    let (va, vb) = (core.trace.get(&q.column)?, other.trace.get(&q.column)?);
    let ta = core.trace.time();
    let al = align(&core.trace, &other.trace);
    let mut s = DiffSeries {
        t: Vec::with_capacity(al.pairs.len()),
        d: Vec::with_capacity(al.pairs.len()),
        core_rows: ta.len(),
        scale: 0.0,
        limits: Limits::parse(&c.tolerance),
        first_exceeded: None,
        used: None,
        q,
    };
    let mut scale = 0.0f64;
    for (k, &(i, _)) in al.pairs.iter().enumerate() {
        let bv = al.b_value(vb, k);
        s.t.push(ta[i]);
        s.d.push((va[i] - bv).abs());
        if s.inside(ta[i]) {
            scale = scale.max(bv.abs());
        }
    }
    s.scale = c.reference.unwrap_or(scale);
    if s.limits.and_then(|l| l.bound()).is_some() {
        let mut used = 0.0f64;
        for (&t, &d) in s.t.iter().zip(&s.d) {
            if !s.inside(t) {
                continue;
            }
            let b = s.bound_at(t).unwrap_or(f64::INFINITY);
            if d > b && s.first_exceeded.is_none() {
                s.first_exceeded = Some(t);
            }
            if b > 0.0 {
                used = used.max(d / b);
            } else if d > 0.0 {
                used = f64::INFINITY;
            }
        }
        s.used = Some(used);
    }
    if c.first_exceeded_at.is_some() {
        s.first_exceeded = c.first_exceeded_at;
    }
    Some(s)
}

/// How much of its tolerance a check uses: |Δ|/allowed (value/max for a bound; the largest
/// ratio over the rows for a column, `series` from [`diff_series`]); above 1 exceeds it.
pub fn used(c: &Check, series: Option<&DiffSeries>) -> Option<f64> {
    if let Some(u) = series.and_then(|s| s.used) {
        return u.is_finite().then_some(u);
    }
    let l = Limits::parse(&c.tolerance)?;
    let u = if let Some(max) = l.max {
        c.value? / max
    } else {
        c.difference? / l.bound()?.at(0.0, c.reference.unwrap_or(0.0).abs())
    };
    u.is_finite().then_some(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_what_verify_writes() {
        assert_eq!(
            Limits::parse("≤ 3e-5"),
            Some(Limits {
                max: Some(3e-5),
                ..Default::default()
            })
        );
        let l = Limits::parse("|Δ| ≤ 1e-9 and |Δ|/|ref| ≤ 1e-6").unwrap();
        assert_eq!((l.abs, l.rel), (Some(1e-9), Some(1e-6)));
        assert_eq!(l.bound().unwrap().at(0.0, 1e5), 1e-9);
        assert_eq!(
            Limits::parse("|Δ|/|ref| ≤ 1e-8")
                .unwrap()
                .bound()
                .unwrap()
                .at(0.0, 2.0),
            2e-8
        );
        let g = Limits::parse("expected to exceed |Δ| ≤ 1e-12, ×10 per 0.5 s").unwrap();
        assert!(g.expected);
        assert_eq!((g.abs, g.decade_s), (Some(1e-12), Some(0.5)));
        assert!((g.bound().unwrap().at(1.0, 0.0) - 1e-10).abs() < 1e-24);
        assert_eq!(Limits::parse("whatever"), None);
        assert_eq!(Limits::parse(""), None);
    }

    #[test]
    fn reads_column_and_window() {
        let c = Check {
            case: "stack9".into(),
            metric: "top.z [0–1.5 s]".into(),
            pair: "crossdem vs yade".into(),
            source: "live".into(),
            value: None,
            reference: Some(8.5),
            difference: Some(1e-12),
            tolerance: "|Δ| ≤ 1e-9".into(),
            pass: true,
            first_exceeded_at: None,
            expected_disagreement: false,
            reason: String::new(),
        };
        let q = quantity(&c).unwrap();
        assert_eq!(q.column, "top.z");
        assert_eq!(q.window, Some((0.0, 1.5)));
        assert_eq!(q.other, "yade");
        let m = Check {
            metric: "restitution_1".into(),
            pair: "crossdem vs analytic".into(),
            value: Some(0.85),
            ..c
        };
        assert_eq!(quantity(&m), None);
    }
}
