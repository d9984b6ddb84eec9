//! One tolerance judged on what two engines produced: [`check`] is a pure function of the
//! resolved tolerance and the two sides, and its [`Check`] carries everything the reports show
//! (the tolerance, where each side came from, the row-by-row differences of a column).

use super::stats::{mean_sd, student_quantile};
use crate::compare::{align, column_diff, first_exceeding, within};
use crate::engine::EngineId;
use crate::reference::Source;
use crate::scene::tolerance::{Criterion, Ladder, Tolerance};
use crate::summary::Summary;
use crate::trace::Trace;
use std::fmt;

/// One engine's results for a case, and where they came from.
#[derive(Debug, Clone)]
pub struct Obtained {
    pub engine: EngineId,
    pub source: Source,
    pub version: String,
    pub trace: Trace,
    pub summary: Summary,
}

/// Where a check's two sides came from.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckSource {
    /// Both run now, on this machine.
    Live,
    /// One or both read from `reference/`: why no live run happened, per stored side.
    Stored(Vec<String>),
    /// A side could not be obtained, or the check not evaluated: why.
    Error(String),
}

impl CheckSource {
    fn of_sides(a: &Source, b: &Source) -> CheckSource {
        let mut stored: Vec<String> = Vec::new();
        for s in [a, b] {
            if let Source::Stored { reason } = s {
                if !stored.contains(reason) {
                    stored.push(reason.clone());
                }
            }
        }
        if stored.is_empty() {
            CheckSource::Live
        } else {
            CheckSource::Stored(stored)
        }
    }

    /// `live`, `stored` or `error`.
    pub fn kind(&self) -> &'static str {
        match self {
            CheckSource::Live => "live",
            CheckSource::Stored(_) => "stored",
            CheckSource::Error(_) => "error",
        }
    }

    pub fn is_error(&self) -> bool {
        matches!(self, CheckSource::Error(_))
    }
}

/// `live`, `stored (why)` (both sides' joined by `; `), `error: why`.
impl fmt::Display for CheckSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckSource::Live => f.write_str("live"),
            CheckSource::Stored(why) => {
                let parts: Vec<String> = why.iter().map(|r| format!("stored ({r})")).collect();
                f.write_str(&parts.join("; "))
            }
            CheckSource::Error(e) => write!(f, "error: {e}"),
        }
    }
}

/// |Δ| of a compared column at every aligned row (the window's and the rest: reports grey out
/// what was not checked).
#[derive(Debug, Clone, PartialEq)]
pub struct Differences {
    /// Times of the aligned rows: the `of` side's.
    pub t: Vec<f64>,
    pub d: Vec<f64>,
    /// Rows of the `of` side's trace: more than `t.len()` when the other side is decimated.
    pub rows_of: usize,
    /// The other side was interpolated at this side's times (their sample times differ).
    pub interpolated: bool,
    /// The column's unit.
    pub unit: String,
}

/// What a check measured beyond value and difference.
#[derive(Debug, Clone, PartialEq)]
pub enum Detail {
    /// An order: the range of the orders between successive halvings of the ladder.
    Halvings { lo: f64, hi: f64 },
    /// Seed means: n_a vs n_b members, the t quantile, the pooled deviation, the bound.
    Seeds {
        na: usize,
        nb: usize,
        t: f64,
        pooled: f64,
        bound: f64,
    },
}

/// One tolerance, checked.
#[derive(Debug, Clone)]
pub struct Check {
    pub case: String,
    pub tolerance: Tolerance,
    pub source: CheckSource,
    /// The `of` side's metric (none for a column).
    pub value: Option<f64>,
    /// The `against` side's metric; for a column the largest |value| of its column over the
    /// window (the scale a `rel` bound refers to); for an order the expected order.
    pub reference: Option<f64>,
    /// |value − reference|, or the largest |Δ| over the window's rows.
    pub difference: Option<f64>,
    pub pass: bool,
    /// For a column: the first time in the window |Δ| exceeded the bound.
    pub first_exceeded_at: Option<f64>,
    /// For a column: |Δ| row by row.
    pub differences: Option<Differences>,
    pub detail: Option<Detail>,
    /// Wall time spent on this check beyond the case's runs (an order's ladder), s.
    pub time_s: f64,
}

impl Check {
    /// A check not yet (or never) evaluated.
    pub fn unevaluated(case: &str, tolerance: &Tolerance, source: CheckSource) -> Check {
        Check {
            case: case.to_string(),
            tolerance: tolerance.clone(),
            source,
            value: None,
            reference: None,
            difference: None,
            pass: false,
            first_exceeded_at: None,
            differences: None,
            detail: None,
            time_s: 0.0,
        }
    }

    /// The subject as reports name it (a seed mean with its member counts).
    pub fn label(&self) -> String {
        match (&self.detail, self.tolerance.metric()) {
            (Some(Detail::Seeds { na, nb, .. }), Some(m)) => {
                format!("{m}, mean of {na} vs {nb} seeds")
            }
            _ => self.tolerance.label(),
        }
    }

    pub fn pair(&self) -> String {
        self.tolerance.pair()
    }

    /// The tolerance with what was measured of it: an order's halvings, a seed mean's bound.
    pub fn tolerance_text(&self) -> String {
        match (&self.detail, &self.tolerance.criterion) {
            (Some(Detail::Halvings { lo, hi }), _) => {
                format!("{} (successive halvings {lo:.3}…{hi:.3})", self.tolerance)
            }
            (
                Some(Detail::Seeds {
                    na,
                    nb,
                    t,
                    pooled,
                    bound,
                }),
                Criterion::SeedMeans { sigmas, floor_rel },
            ) => format!(
                "|Δ mean| ≤ {bound:.3e} = max(t·s_p·√(1/{na} + 1/{nb}), {floor_rel}·|mean|), \
                 t = {t:.2} ({sigmas}σ-equivalent, {} dof), s_p = {pooled:.3e}",
                na + nb - 2
            ),
            _ => self.tolerance.to_string(),
        }
    }

    /// The source, with a note when one column was interpolated at the other's times.
    pub fn source_text(&self) -> String {
        let mut s = self.source.to_string();
        if self.differences.as_ref().is_some_and(|d| d.interpolated) {
            s.push_str(" (interpolated: different sample times)");
        }
        s
    }

    /// Whether time t was checked (inside the column's window).
    pub fn inside(&self, t: f64) -> bool {
        match self.tolerance.column() {
            Some((_, Some((a, b)))) => t >= a && t <= b,
            _ => true,
        }
    }

    /// The bound on |Δ| at time t (a comparison only).
    pub fn bound_at(&self, t: f64) -> Option<f64> {
        let scale = self.reference.unwrap_or(0.0).abs();
        Some(self.tolerance.bound()?.at(t, scale))
    }

    /// How much of its tolerance the check uses, |Δ|/allowed (value/max for a bound; the
    /// largest ratio over the window's rows for a column); above 1 exceeds it.
    pub fn used(&self) -> Option<f64> {
        let u = match (&self.tolerance.criterion, &self.differences) {
            (Criterion::Max(max), _) => self.value? / max,
            (Criterion::Within(_), Some(s)) => {
                let mut used = 0.0f64;
                for (&t, &d) in s.t.iter().zip(&s.d).filter(|(t, _)| self.inside(**t)) {
                    let b = self.bound_at(t)?;
                    if b > 0.0 {
                        used = used.max(d / b);
                    } else if d > 0.0 {
                        used = f64::INFINITY;
                    }
                }
                used
            }
            (Criterion::Within(_), None) => self.difference? / self.bound_at(0.0)?,
            (Criterion::Order(_), _) | (Criterion::SeedMeans { .. }, _) => return None,
        };
        u.is_finite().then_some(u)
    }
}

/// The value of metric `m` on one side: the exact solution's for the analytic engine.
fn metric(side: &Obtained, m: &str) -> Option<f64> {
    match side.engine {
        EngineId::Analytic => side.summary.exact.get(m).copied(),
        _ => side.summary.metrics.get(m).copied().flatten(),
    }
}

/// Judges `t` on its two sides (`of`, and `against` for a comparison; a bound reads `of` only).
/// Pure: everything it needs is in its arguments. Orders and seed means, which need a ladder
/// of runs or an ensemble of cases, are judged by [`order`] and [`seed_means`].
pub fn check(t: &Tolerance, of: &Obtained, against: &Obtained) -> Check {
    let mut c = Check::unevaluated(
        &of.summary.run.case,
        t,
        CheckSource::of_sides(&of.source, &against.source),
    );
    match (&t.criterion, t.column()) {
        (Criterion::Max(max), _) => {
            c.value = t.metric().and_then(|m| metric(of, m));
            c.pass = c.value.is_some_and(|v| v <= *max);
        }
        (Criterion::Within(bound), None) => {
            let m = t.metric().unwrap_or_default();
            c.value = metric(of, m);
            c.reference = metric(against, m);
            if let (Some(v), Some(r)) = (c.value, c.reference) {
                let d = (v - r).abs();
                c.difference = Some(d);
                c.pass = within(d, bound.at(0.0, r.abs()));
            }
        }
        (Criterion::Within(bound), Some((name, window))) => {
            let (a, b) = (&of.trace, &against.trace);
            let al = align(a, b);
            if let (Some(va), Some(vb)) = (a.get(name), b.get(name)) {
                let ta = a.time();
                let (t, d) = al
                    .pairs
                    .iter()
                    .enumerate()
                    .map(|(k, &(i, _))| (ta[i], (va[i] - al.b_value(vb, k)).abs()))
                    .unzip();
                c.differences = Some(Differences {
                    t,
                    d,
                    rows_of: a.len(),
                    interpolated: al.interpolated(),
                    unit: a
                        .series
                        .iter()
                        .find(|s| s.name == name)
                        .map_or(String::new(), |s| s.unit.clone()),
                });
            }
            if let Some(d) = column_diff(a, b, &al, name, window) {
                c.difference = Some(d.max_abs);
                c.reference = Some(d.scale);
                c.first_exceeded_at = first_exceeding(a, b, &al, name, window, bound, d.scale);
                c.pass = c.first_exceeded_at.is_none();
            }
        }
        (Criterion::Order(_), _) | (Criterion::SeedMeans { .. }, _) => {
            c.source = CheckSource::Error(format!(
                "`{}` is judged on a ladder of runs or an ensemble, not on two sides",
                t.label()
            ));
        }
    }
    expected(c)
}

/// A listed disagreement that disappeared fails, so the list stays true. A NaN difference is
/// no disagreement to expect: it stays a failure.
fn expected(mut c: Check) -> Check {
    if c.tolerance.expected_disagreement && c.difference.is_some_and(f64::is_finite) {
        c.pass = !c.pass;
    }
    c
}

/// An order tolerance judged on its ladder's fit: `fit` is the fitted order and the range of
/// the successive halvings', or why there is none.
pub fn order(case: &str, t: &Tolerance, fit: Result<(f64, f64, f64), String>) -> Check {
    let Criterion::Order(Ladder {
        expected: want,
        within: tol,
        ..
    }) = t.criterion
    else {
        let e = CheckSource::Error(format!("`{}` is not an order", t.label()));
        return Check::unevaluated(case, t, e);
    };
    let mut c = Check::unevaluated(case, t, CheckSource::Live);
    c.reference = Some(want);
    match fit {
        Err(e) => c.source = CheckSource::Error(e),
        Ok((order, lo, hi)) => {
            c.value = Some(order);
            let d = (order - want).abs();
            c.difference = Some(d);
            c.pass = d <= tol;
            c.detail = Some(Detail::Halvings { lo, hi });
        }
    }
    expected(c)
}

/// A seed-mean tolerance: the mean of the metric over `of`'s members (`a`) against the core's
/// (`b`), with the sources of `a`'s members.
pub fn seed_means(
    case: &str,
    t: &Tolerance,
    values: Option<(Vec<f64>, CheckSource)>,
    core: Option<Vec<f64>>,
) -> Check {
    let Criterion::SeedMeans { sigmas, floor_rel } = t.criterion else {
        let e = CheckSource::Error(format!("`{}` is not a seed mean", t.label()));
        return Check::unevaluated(case, t, e);
    };
    let mut c = Check::unevaluated(case, t, CheckSource::Live);
    match (values, core) {
        (Some((a, src)), Some(b)) if b.len() >= 2 => {
            let (na, nb) = (a.len() as f64, b.len() as f64);
            let (ma, sa) = mean_sd(&a);
            let (mb, sb) = mean_sd(&b);
            // Pooled over both engines' members; one run of an engine brings no spread of its
            // own, the core's seeds give it.
            let pooled = (((na - 1.0) * sa * sa + (nb - 1.0) * sb * sb) / (na + nb - 2.0)).sqrt();
            let q = student_quantile(sigmas, na + nb - 2.0);
            let bound = (q * pooled * (1.0 / na + 1.0 / nb).sqrt()).max(floor_rel * mb.abs());
            c.source = src;
            c.value = Some(ma);
            c.reference = Some(mb);
            c.difference = Some((ma - mb).abs());
            c.pass = (ma - mb).abs() <= bound;
            c.detail = Some(Detail::Seeds {
                na: a.len(),
                nb: b.len(),
                t: q,
                pooled,
                bound,
            });
        }
        _ => {
            c.source = CheckSource::Error(format!(
                "{} has no {} in any member, or crossdem in fewer than two",
                t.of,
                t.metric().unwrap_or_default()
            ));
        }
    }
    c
}
