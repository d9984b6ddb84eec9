//! A scene's `[[tolerances]]` and `[ensemble]` as validation resolves them, what `verify`
//! applies: the subject (a summary metric, or a trace column with its window), the criterion,
//! the two sides as [`EngineId`]s, whether the disagreement is expected, and why. The names in
//! them are checked against the finished scene by [`super::resolve`].

use crate::compare::Bound;
use crate::engine::EngineId;
use std::fmt;

/// What a tolerance is about.
#[derive(Debug, Clone, PartialEq)]
pub enum Subject {
    /// A summary metric (`restitution_1`).
    Metric(String),
    /// A trace column compared row by row, only inside `window` (s) when given.
    Column {
        name: String,
        window: Option<(f64, f64)>,
    },
}

/// A convergence ladder: the metric's order fitted over `dts` (`crossdem converge`).
#[derive(Debug, Clone, PartialEq)]
pub struct Ladder {
    pub expected: f64,
    pub within: f64,
    /// As the scene lists them.
    pub dts: Vec<f64>,
    pub phases: usize,
    pub duration: Option<f64>,
}

/// What the subject is held to.
#[derive(Debug, Clone, PartialEq)]
pub enum Criterion {
    /// The metric of one side at most this.
    Max(f64),
    /// |Δ| between the two sides within the bound (for a column: at every row of the window).
    Within(Bound),
    /// The metric's fitted order within `within` of `expected`.
    Order(Ladder),
    /// The mean of the metric over an ensemble's seeds against the core's mean, within
    /// max(t·s_p·√(1/n_a + 1/n_b), `floor_rel`·|core mean|), t the `sigmas`-equivalent
    /// quantile of Student's t.
    SeedMeans { sigmas: f64, floor_rel: f64 },
}

/// One declared check, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    pub subject: Subject,
    pub criterion: Criterion,
    /// The side checked: the first of a comparison's pair.
    pub of: EngineId,
    /// The side it is compared with; none for a bound on `of` alone and for an order.
    pub against: Option<EngineId>,
    /// A listed, explained disagreement: the check holds when the bound is exceeded.
    pub expected_disagreement: bool,
    pub reason: String,
}

impl Tolerance {
    /// The metric it reads, if it reads one.
    pub fn metric(&self) -> Option<&str> {
        match &self.subject {
            Subject::Metric(m) => Some(m),
            Subject::Column { .. } => None,
        }
    }

    /// The column it compares, with its window, if it compares one.
    pub fn column(&self) -> Option<(&str, Option<(f64, f64)>)> {
        match &self.subject {
            Subject::Column { name, window } => Some((name, *window)),
            Subject::Metric(_) => None,
        }
    }

    /// The bound on |Δ|, for a comparison.
    pub fn bound(&self) -> Option<&Bound> {
        match &self.criterion {
            Criterion::Within(b) => Some(b),
            _ => None,
        }
    }

    /// Every engine it needs.
    pub fn engines(&self) -> impl Iterator<Item = EngineId> {
        std::iter::once(self.of).chain(self.against)
    }

    /// What reports call the subject: the metric, `column [t0–t1 s]`, `order of metric`.
    pub fn label(&self) -> String {
        match (&self.subject, &self.criterion) {
            (Subject::Metric(m), Criterion::Order(_)) => format!("order of {m}"),
            (Subject::Metric(m), Criterion::SeedMeans { .. }) => {
                format!("{m}, mean over the seeds")
            }
            (Subject::Metric(m), _) => m.clone(),
            (Subject::Column { name, window }, _) => match window {
                Some((a, b)) => format!("{name} [{a}–{b} s]"),
                None => name.clone(),
            },
        }
    }

    /// `crossdem` for a bound or an order on one side, `OF vs AGAINST` for a comparison.
    pub fn pair(&self) -> String {
        match self.against {
            Some(a) => format!("{} vs {a}", self.of),
            None => self.of.to_string(),
        }
    }
}

/// The criterion as reports print it: `≤ 3e-5`, `|Δ| ≤ 1e-9 and |Δ|/|ref| ≤ 1e-6`,
/// `, ×10 per 0.5 s` for a growing bound, `expected to exceed …` for a listed disagreement.
impl fmt::Display for Tolerance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.criterion {
            Criterion::Max(max) => write!(f, "≤ {max:e}"),
            Criterion::Order(o) => {
                let dts: Vec<String> = o.dts.iter().map(|d| format!("{d:e}")).collect();
                write!(
                    f,
                    "|order − {}| ≤ {} (dts {}, {} phase(s){})",
                    o.expected,
                    o.within,
                    dts.join(", "),
                    o.phases,
                    o.duration.map_or(String::new(), |d| format!(", {d} s"))
                )
            }
            Criterion::SeedMeans { sigmas, floor_rel } => write!(
                f,
                "|Δ mean| ≤ max(t·s_p·√(1/n_a + 1/n_b), {floor_rel}·|mean|), t {sigmas}σ-equivalent"
            ),
            Criterion::Within(b) => {
                if self.expected_disagreement {
                    f.write_str("expected to exceed ")?;
                }
                let mut parts = Vec::new();
                if let Some(a) = b.abs {
                    parts.push(format!("|Δ| ≤ {a:e}"));
                }
                if let Some(r) = b.rel {
                    parts.push(format!("|Δ|/|ref| ≤ {r:e}"));
                }
                f.write_str(&parts.join(" and "))?;
                if let Some(d) = b.decade_s {
                    write!(f, ", ×10 per {d} s")?;
                }
                Ok(())
            }
        }
    }
}

/// An `[ensemble]`, resolved: its members and one seed-mean check per engine and metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Ensemble {
    pub members: Vec<String>,
    pub checks: Vec<Tolerance>,
}
