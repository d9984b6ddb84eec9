//! Resolving a scene's `[[tolerances]]` and `[ensemble]` into [`Tolerance`]s.
//!
//! Names are checked here against what the scene's run will produce (its summary kind's
//! metrics, its trace columns), so that a misspelt name is refused by `crossdem check` with the
//! names it could have been, instead of failing `verify` with nothing to compare.

use super::checker::Checker;
use super::columns::columns;
use super::format::{EnsembleSpec, OrderSpec, ToleranceSpec};
use super::setup::{ResolvedSummary, Setup};
use super::text::{shown, Num};
use super::tolerance::{Criterion, Ensemble, Ladder, Subject, Tolerance};
use crate::compare::Bound;
use crate::engine::{EngineId, External};
use crate::error::SceneError;
use std::path::Path;

/// Most names a "known names" message lists: a drop summary has 20 metrics, a grid's trace may
/// have thousands of columns.
const MAX_KNOWN: usize = 40;
/// And at most this many characters of them.
const MAX_KNOWN_CHARS: usize = 360;

fn known(names: &[String]) -> String {
    // Bounded in characters too, so that the whole message stays one short line whatever the
    // names' lengths (a scene's column names come from its bodies).
    let mut out: Vec<String> = Vec::new();
    let mut len = 0;
    for n in names.iter().take(MAX_KNOWN) {
        let s = shown(n);
        if len + s.len() > MAX_KNOWN_CHARS {
            break;
        }
        len += s.len() + 2;
        out.push(s);
    }
    if out.len() < names.len() {
        out.push(format!("… ({} in all)", names.len()));
    }
    out.join(", ")
}

/// The metrics the summary of `kind` can give (`crate::summary::summarize`; its tests hold
/// the two together).
pub fn metric_names(summary: Option<&ResolvedSummary>) -> Vec<String> {
    let mut m = vec!["energy_max_rel_dev".to_string()];
    let more: &[&str] = match summary {
        None => &[],
        Some(ResolvedSummary::Stack { .. }) => &["e0", "top_z_min", "top_z_max"],
        Some(ResolvedSummary::Drop { .. }) => &[
            "contact_start_1",
            "contact_end_1",
            "contact_duration_1",
            "restitution_1",
            "apex_1",
            "apex_time_1",
            "contact_start_2",
            "contact_end_2",
            "contact_duration_2",
            "restitution_2",
            "apex_2",
            "apex_time_2",
            "max_overlap_1",
            "peak_force_1",
            "rest_z",
            "steps_to_rest",
        ],
        Some(ResolvedSummary::Impact { .. }) => {
            &["normal_impulse", "tangential_impulse", "impulse_ratio"]
        }
        Some(ResolvedSummary::Collision { .. }) => &[
            "contact_duration",
            "max_overlap",
            "peak_force",
            "restitution",
        ],
        Some(ResolvedSummary::Rolling { .. }) => &[
            "stop_time",
            "deceleration",
            "stop_time_trend",
            "oscillation_amplitude",
        ],
        Some(ResolvedSummary::Sweep { .. }) => &[
            "sliding_count",
            "sliding_rule_max_err",
            "sliding_spin_max_err",
            "sliding_psi2_max_err",
        ],
        Some(ResolvedSummary::Biaxial { .. }) => &[
            "peak_ratio",
            "strain_at_peak",
            "mean_ratio_10_15",
            "e_start",
            "e_min",
            "strain_at_e_min",
            "e_end",
            "e_min_minus_e_start",
            "e_min_minus_e_end",
            "residual_over_peak",
            "strain_end",
            "sigma3_max_dev",
            "love_weber_dev_consolidated",
        ],
    };
    m.extend(more.iter().map(|s| s.to_string()));
    m
}

/// The summary kind's name, for messages.
fn kind(summary: &ResolvedSummary) -> &'static str {
    match summary {
        ResolvedSummary::Drop { .. } => "the drop",
        ResolvedSummary::Stack { .. } => "the stack",
        ResolvedSummary::Impact { .. } => "the impact",
        ResolvedSummary::Collision { .. } => "the collision",
        ResolvedSummary::Rolling { .. } => "the rolling",
        ResolvedSummary::Sweep { .. } => "the sweep",
        ResolvedSummary::Biaxial { .. } => "the biaxial",
    }
}

/// What resolution checks names against: the run's metrics and columns.
struct Names<'a> {
    file: &'a Path,
    summary: Option<&'a ResolvedSummary>,
    metrics: Vec<String>,
    columns: Vec<String>,
}

impl Names<'_> {
    fn err(&self, field: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    fn metric(&self, field: &str, m: &str) -> Result<String, SceneError> {
        if self.metrics.iter().any(|k| k == m) {
            return Ok(m.to_string());
        }
        let gives = match self.summary {
            None => format!(
                "without a [summary] a run gives only {}",
                known(&self.metrics)
            ),
            Some(k) => format!("{} summary gives {}", kind(k), known(&self.metrics)),
        };
        Err(self.err(field, format!("unknown metric {}: {gives}", shown(m))))
    }

    fn column(&self, field: &str, q: &str) -> Result<String, SceneError> {
        if self.columns.iter().any(|k| k == q) {
            return Ok(q.to_string());
        }
        Err(self.err(
            field,
            format!(
                "unknown quantity {}: the scene's trace has the columns {}",
                shown(q),
                known(&self.columns)
            ),
        ))
    }

    fn engine(
        &self,
        field: &str,
        name: &str,
        allowed: &[EngineId],
    ) -> Result<EngineId, SceneError> {
        match name.parse::<EngineId>() {
            Ok(e) if allowed.contains(&e) => Ok(e),
            _ => Err(self.err(
                field,
                format!(
                    "unknown engine {}; one of {}",
                    shown(name),
                    EngineId::listed(allowed)
                ),
            )),
        }
    }
}

/// The form of every `[[tolerances]]` entry (which fields go together, numbers in range, a
/// reason given); the names are checked by [`resolve`], once the scene is validated.
pub(super) fn check_format(c: &Checker, specs: &[ToleranceSpec]) -> Result<(), SceneError> {
    for (i, t) in specs.iter().enumerate() {
        let p = format!("tolerances[{i}]");
        if let Some(o) = &t.order {
            check_order(c, &p, t, o)?;
            continue;
        }
        match (&t.metric, &t.quantity) {
            (Some(m), None) if m.trim().is_empty() => {
                return Err(c.err(
                    format!("{p}.metric"),
                    "must not be empty; name a metric of the case's summary",
                ))
            }
            (Some(_), None) => {}
            (None, Some(q)) => {
                if q.trim().is_empty() {
                    return Err(c.err(
                        format!("{p}.quantity"),
                        "must not be empty; name a trace column",
                    ));
                }
                if t.against.is_none() {
                    return Err(c.err(
                        format!("{p}.against"),
                        "a quantity is compared with another engine: give `against`",
                    ));
                }
            }
            _ => return Err(c.err(
                p.clone(),
                "give exactly one of `metric` (a summary value) and `quantity` (a trace column)",
            )),
        }
        if t.of.is_some() && t.against.as_deref() == Some("analytic") {
            return Err(c.err(
                format!("{p}.of"),
                "comparisons against `analytic` are made for crossdem only",
            ));
        }
        if let Some(d) = t.growth_decade_s {
            c.positive(&format!("{p}.growth_decade_s"), d, "s")?;
            if t.quantity.is_none() {
                return Err(c.err(
                    format!("{p}.growth_decade_s"),
                    "a growing bound applies to a quantity (a trace column), not a metric",
                ));
            }
        }
        if let Some([a, b]) = t.window {
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(c.err(
                    format!("{p}.window"),
                    format!(
                        "must be [t0, t1] with t0 ≤ t1, finite, in s; got [{}, {}]",
                        Num(a),
                        Num(b)
                    ),
                ));
            }
        }
        if t.reason.trim().is_empty() {
            return Err(c.err(
                format!("{p}.reason"),
                "every tolerance needs a written reason",
            ));
        }
        for (k, v) in [("abs", t.abs), ("rel", t.rel), ("max", t.max)] {
            if let Some(v) = v {
                c.non_negative(&format!("{p}.{k}"), v, "")?;
            }
        }
        match (&t.against, t.max) {
            (None, Some(_)) => {}
            (Some(_), None) => {
                if t.abs.is_none() && t.rel.is_none() {
                    return Err(c.err(format!("{p}.abs"), "a comparison needs `abs` and/or `rel`"));
                }
            }
            _ => {
                return Err(c.err(
                    p.to_string(),
                    "give either `max` (a bound on the metric) or `against` with `abs`/`rel`",
                ))
            }
        }
    }

    Ok(())
}

/// An `order` tolerance: a ladder of 2 to 16 positive dts, 1 to 64 phases, a finite expected
/// order and a positive `within`; no metric/quantity bound beside it.
fn check_order(c: &Checker, p: &str, t: &ToleranceSpec, o: &OrderSpec) -> Result<(), SceneError> {
    if t.metric.is_some()
        || t.quantity.is_some()
        || t.against.is_some()
        || t.of.is_some()
        || t.abs.is_some()
        || t.rel.is_some()
        || t.max.is_some()
    {
        return Err(c.err(
            p,
            "an `order` tolerance stands alone: give its metric inside it, and no \
             metric/quantity/against/of/abs/rel/max beside it",
        ));
    }
    if o.metric.trim().is_empty() {
        return Err(c.err(format!("{p}.order.metric"), "must not be empty"));
    }
    if !o.expected.is_finite() {
        return Err(c.err(format!("{p}.order.expected"), "must be a finite order"));
    }
    if !(o.within.is_finite() && o.within > 0.0) {
        return Err(c.err(format!("{p}.order.within"), "must be a finite number > 0"));
    }
    if !(2..=16).contains(&o.dts.len()) || o.dts.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(c.err(
            format!("{p}.order.dts"),
            "must list 2 to 16 time steps, each a finite number > 0 s",
        ));
    }
    if !(1..=64).contains(&o.phases) {
        return Err(c.err(format!("{p}.order.phases"), "must be in 1..=64"));
    }
    if let Some(d) = o.duration {
        c.positive(&format!("{p}.order.duration"), d, "s")?;
    }
    Ok(())
}

/// Every `[[tolerances]]` entry of `specs`, resolved against the validated scene.
pub(super) fn resolve(
    specs: &[ToleranceSpec],
    setup: &Setup,
    file: &Path,
) -> Result<Vec<Tolerance>, SceneError> {
    let names = Names::of(setup, file);
    specs
        .iter()
        .enumerate()
        .map(|(i, t)| names.tolerance(&format!("tolerances[{i}]"), t))
        .collect()
}

/// The `[ensemble]`, its metrics checked like a tolerance's.
pub(super) fn resolve_ensemble(
    en: &EnsembleSpec,
    setup: &Setup,
    file: &Path,
) -> Result<Ensemble, SceneError> {
    let names = Names::of(setup, file);
    let mut checks = Vec::new();
    for (i, a) in en.against.iter().enumerate() {
        let allowed = External::ALL.map(EngineId::External);
        let of = names.engine(&format!("ensemble.against[{i}]"), a, &allowed)?;
        for (k, m) in en.metrics.iter().enumerate() {
            checks.push(Tolerance {
                subject: Subject::Metric(names.metric(&format!("ensemble.metrics[{k}]"), m)?),
                criterion: Criterion::SeedMeans {
                    sigmas: en.sigmas,
                    floor_rel: en.floor_rel,
                },
                of,
                against: Some(EngineId::Crossdem),
                expected_disagreement: false,
                reason: en.reason.clone(),
            });
        }
    }
    Ok(Ensemble {
        members: en.members.clone(),
        checks,
    })
}

impl<'a> Names<'a> {
    fn of(setup: &'a Setup, file: &'a Path) -> Names<'a> {
        Names {
            file,
            summary: setup.summary.as_ref(),
            metrics: metric_names(setup.summary.as_ref()),
            columns: columns(setup).into_iter().map(|(n, _)| n).collect(),
        }
    }

    fn tolerance(&self, p: &str, t: &ToleranceSpec) -> Result<Tolerance, SceneError> {
        let mut out = Tolerance {
            subject: Subject::Metric(String::new()),
            criterion: Criterion::Max(0.0),
            of: EngineId::Crossdem,
            against: None,
            expected_disagreement: t.expected_disagreement,
            reason: t.reason.clone(),
        };
        if let Some(o) = &t.order {
            return self.order(p, o, out);
        }
        out.subject = match (&t.metric, &t.quantity) {
            (Some(m), _) => Subject::Metric(self.metric(&format!("{p}.metric"), m)?),
            (None, Some(q)) => Subject::Column {
                name: self.column(&format!("{p}.quantity"), q)?,
                window: t.window.map(|[a, b]| (a, b)),
            },
            (None, None) => unreachable!("the format checks give one of metric and quantity"),
        };
        let sides: Vec<EngineId> = EngineId::ALL
            .into_iter()
            .filter(|e| *e != EngineId::Analytic)
            .collect();
        if let Some(of) = &t.of {
            out.of = self.engine(&format!("{p}.of"), of, &sides)?;
        }
        match (&t.against, t.max) {
            (None, Some(max)) => out.criterion = Criterion::Max(max),
            (Some(a), _) => {
                out.against = Some(self.engine(&format!("{p}.against"), a, &EngineId::ALL)?);
                out.criterion = Criterion::Within(Bound {
                    abs: t.abs,
                    rel: t.rel,
                    decade_s: t.growth_decade_s,
                });
            }
            (None, None) => unreachable!("the format checks give max or against"),
        }
        Ok(out)
    }

    fn order(&self, p: &str, o: &OrderSpec, mut out: Tolerance) -> Result<Tolerance, SceneError> {
        out.subject = Subject::Metric(self.metric(&format!("{p}.order.metric"), &o.metric)?);
        if let Some(e) = &o.engine {
            let allowed = [
                EngineId::Crossdem,
                EngineId::External(External::Yade),
                EngineId::External(External::Liggghts),
            ];
            out.of = self.engine(&format!("{p}.order.engine"), e, &allowed)?;
        }
        out.criterion = Criterion::Order(Ladder {
            expected: o.expected,
            within: o.within,
            dts: o.dts.clone(),
            phases: o.phases,
            duration: o.duration,
        });
        Ok(out)
    }
}
