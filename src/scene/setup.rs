//! A validated scene, [`Setup`]: what every engine consumes. Built by [`super::validate`];
//! nothing here checks anything.

pub use super::bodies::{
    Material, MaterialPair, Plane, ResolvedSummary, Specimen, Sphere, Stage, Track, WallControl,
};
use super::format::{
    Conventions, Integrator, OnViolation, ServoSpec, DEFAULT_MAX_CONTACT_GAIN,
    DEFAULT_MAX_ENERGY_GROWTH, DEFAULT_MAX_OVERLAP, DEFAULT_MIN_STEPS_PER_CONTACT,
};
use super::stability::Stability;
use super::tolerance::{Ensemble, Tolerance};
use crate::contact::ContactRule;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A validated scene.
#[derive(Debug, Clone)]
pub struct Setup {
    pub name: String,
    pub description: String,
    pub source: PathBuf,
    pub gravity: Vector3<f64>,
    pub dt: f64,
    pub steps: u64,
    /// Critical step of the stiffest single contact the scene can form (∞ if none can form).
    pub dt_critical: f64,
    /// π·√(m*/k_n) of the same pair: the shortest contact duration.
    pub contact_duration: f64,
    /// Every mode's limit on dt, the stable step and the binding mode (see [`super::stability`]).
    pub stability: Stability,
    pub output_every: usize,
    pub conventions: Conventions,
    /// The core's contact integration (`[integrator] scheme`); engines run only the default.
    pub integrator: Integrator,
    pub materials: Vec<Material>,
    pub rules: Vec<ContactRule>,
    /// `rule_index[a][b]`: the rule for materials a and b, if any.
    pub rule_index: Vec<Vec<Option<usize>>>,
    pub spheres: Vec<Sphere>,
    pub planes: Vec<Plane>,
    pub track: Vec<Track>,
    pub summary: Option<ResolvedSummary>,
    /// The box whose stresses and strains the trace reports.
    pub specimen: Option<Specimen>,
    pub servo: Option<ServoSpec>,
    pub stages: Vec<Stage>,
    /// The run-time guards' thresholds (`[checks]`), the same for every engine.
    pub guards: Thresholds,
    /// The `[[tolerances]]`, resolved: what `verify` checks.
    pub tolerances: Vec<Tolerance>,
    /// The `[ensemble]`, resolved.
    pub ensemble: Option<Ensemble>,
    /// `time.duration`, s: what `--dt` divides into steps.
    pub duration: f64,
    /// `checks.stable_step`: what a dt above the stable step does, for `--dt` too.
    pub stable_step: OnViolation,
}

impl Setup {
    /// Whether any stage changes a contact parameter (only then does a stage change touch
    /// the contacts).
    pub fn staged_parameters(&self) -> bool {
        self.stages.iter().any(|s| !s.friction.is_empty())
    }

    /// The Coulomb coefficient of each rule during stage `k` (`None` for a rule without a
    /// tangential slot).
    pub fn stage_friction(&self, k: usize) -> Vec<Option<f64>> {
        let over = self.stages.get(k).map_or(&[][..], |s| &s.friction[..]);
        self.rules
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let base = r.tangential.map(|t| t.mu)?;
                Some(over.iter().find(|(j, _)| *j == i).map_or(base, |o| o.1))
            })
            .collect()
    }

    /// The pairs of materials whose bodies can touch ([`super::bodies::material_pairs`]).
    pub fn material_pairs(&self) -> Vec<MaterialPair> {
        super::bodies::material_pairs(self.materials.len(), &self.spheres, &self.planes)
    }

    pub fn rule(&self, ma: usize, mb: usize) -> Option<&ContactRule> {
        self.rule_index[ma][mb].map(|i| &self.rules[i])
    }

    pub fn sphere_by_name(&self, name: &str) -> Option<usize> {
        self.spheres
            .iter()
            .position(|s| s.name.as_deref() == Some(name))
    }
}

/// The thresholds of a scene's guards (`[checks]`), validated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    pub on_violation: OnViolation,
    pub max_energy_growth: f64,
    pub max_overlap: f64,
    pub max_contact_gain: f64,
    pub min_steps_per_contact: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            on_violation: OnViolation::Error,
            max_energy_growth: DEFAULT_MAX_ENERGY_GROWTH,
            max_overlap: DEFAULT_MAX_OVERLAP,
            max_contact_gain: DEFAULT_MAX_CONTACT_GAIN,
            min_steps_per_contact: DEFAULT_MIN_STEPS_PER_CONTACT,
        }
    }
}

/// A body a guard names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    Sphere(usize),
    Plane(usize),
}

impl Body {
    /// "sphere 3 (`ball`)", "plane 0 (`floor`)": how every message names a body.
    pub fn describe(self, setup: &Setup) -> String {
        match self {
            Body::Sphere(i) => match setup.spheres.get(i).and_then(|s| s.name.as_deref()) {
                Some(n) => format!("sphere {i} (`{n}`)"),
                None => format!("sphere {i}"),
            },
            Body::Plane(p) => match setup.planes.get(p) {
                Some(pl) => format!("plane {p} (`{}`)", pl.name),
                None => format!("plane {p}"),
            },
        }
    }
}
