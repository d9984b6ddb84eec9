//! `crossdem verify`: every case's declared tolerances, checked.
//!
//! This first version holds the core to the exact solutions and to its own energy bounds; the
//! reference engines join as adapters land (issues 3–5).

use crate::analytic::drop::{stack_e0, DropSolution};
use crate::cases;
use crate::error::Result;
use crate::run::{self, drop_params, RunOptions};
use crate::scene::{ResolvedSummary, Setup};
use crate::summary::Summary;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub case: String,
    pub metric: String,
    /// "crossdem" for a bound, "crossdem vs analytic" for a comparison.
    pub pair: String,
    pub value: Option<f64>,
    pub reference: Option<f64>,
    pub difference: Option<f64>,
    pub tolerance: String,
    pub pass: bool,
    pub reason: String,
}

/// Exact metric values for a scene, where physics gives them.
pub fn analytic_metrics(setup: &Setup) -> Option<BTreeMap<String, f64>> {
    if let Ok(p) = drop_params(setup) {
        let sol = DropSolution::solve(p, setup.steps as f64 * setup.dt).ok()?;
        return Some(sol.metrics());
    }
    if let Some(ResolvedSummary::Stack { .. }) = &setup.summary {
        let g = -setup.gravity.z;
        let m: Vec<f64> = setup.spheres.iter().map(|s| s.mass).collect();
        let z: Vec<f64> = setup.spheres.iter().map(|s| s.position.z).collect();
        return Some(BTreeMap::from([("e0".to_string(), stack_e0(&m, &z, g))]));
    }
    None
}

pub fn check_case(setup: &Setup, core: &Summary) -> Vec<Check> {
    let exact = analytic_metrics(setup);
    let mut out = Vec::new();
    for t in &setup.file.tolerances {
        let value = core.metrics.get(&t.metric).copied().flatten();
        let mut c = Check {
            case: setup.name.clone(),
            metric: t.metric.clone(),
            pair: "crossdem".into(),
            value,
            reference: None,
            difference: None,
            tolerance: String::new(),
            pass: false,
            reason: t.reason.clone(),
        };
        if let Some(max) = t.max {
            c.tolerance = format!("≤ {max:e}");
            c.pass = value.is_some_and(|v| v <= max);
        } else if let Some(against) = &t.against {
            c.pair = format!("crossdem vs {against}");
            let reference = match against.as_str() {
                "analytic" => exact.as_ref().and_then(|m| m.get(&t.metric).copied()),
                _ => None,
            };
            c.reference = reference;
            let mut parts = Vec::new();
            if let Some(a) = t.abs {
                parts.push(format!("|Δ| ≤ {a:e}"));
            }
            if let Some(r) = t.rel {
                parts.push(format!("|Δ|/|ref| ≤ {r:e}"));
            }
            c.tolerance = parts.join(" and ");
            if let (Some(v), Some(r)) = (value, reference) {
                let d = (v - r).abs();
                c.difference = Some(d);
                c.pass = t.abs.is_none_or(|a| d <= a) && t.rel.is_none_or(|rel| d <= rel * r.abs());
            }
        }
        out.push(c);
    }
    out
}

/// Runs the named cases (all canonical ones if empty) and checks them; writes each run's
/// outputs under `out/<case>/` and the checks to `out/verify.json`.
pub fn verify(names: &[String], out: &Path, opts: &RunOptions) -> Result<Vec<Check>> {
    let names: Vec<String> = if names.is_empty() {
        cases::CANONICAL
            .iter()
            .map(|c| c.name.to_string())
            .collect()
    } else {
        names.to_vec()
    };
    let mut checks = Vec::new();
    for name in &names {
        let setup = cases::load(name)?;
        let dir = out.join(&setup.name);
        let (trace, summary) = run::run_core(&setup, opts)?;
        run::write_outputs(&dir, &trace, &summary)?;
        if drop_params(&setup).is_ok() {
            let (atrace, asummary) = run::run_analytic(&setup)?;
            run::write_outputs(&dir, &atrace, &asummary)?;
        }
        checks.extend(check_case(&setup, &summary));
    }
    let json = serde_json::to_string_pretty(&checks).expect("checks serialise");
    crate::trace::write_atomic(&out.join("verify.json"), format!("{json}\n").as_bytes())?;
    Ok(checks)
}
