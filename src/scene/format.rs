//! The scene file as written by people: serde types mirroring the TOML one to one.
//!
//! Every struct denies unknown keys, so a misspelt option is an error instead of a silent default.
//! Defaults are documented on the field and in docs/scene-format.md.

use super::strict::{exact, exact_opt};
use serde::{Deserialize, Serialize};

pub use super::strict::Vec3;

fn zero3() -> Vec3 {
    Vec3::ZERO
}
fn one() -> usize {
    1
}
fn yes() -> bool {
    true
}
fn default_overlap_tolerance() -> f64 {
    1e-6
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Format version; only 1 exists.
    pub version: u32,
    /// Short identifier used in output folders and reports.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Gravitational acceleration in m/s²; default none.
    #[serde(default = "zero3")]
    pub gravity: Vec3,
    pub time: TimeSpec,
    #[serde(default)]
    pub conventions: Conventions,
    /// How the core integrates the contacts; `default` is the engines' scheme.
    #[serde(default)]
    pub integrator: IntegratorSpec,
    pub materials: Vec<MaterialSpec>,
    #[serde(default)]
    pub contacts: Vec<ContactRuleSpec>,
    #[serde(default)]
    pub spheres: Vec<SphereSpec>,
    /// Spheres read from a file (docs/scene-format.md, "Packings"), after `spheres`.
    #[serde(default)]
    pub packing: Option<super::packing::PackingSpec>,
    #[serde(default)]
    pub grids: Vec<GridSpec>,
    #[serde(default)]
    pub planes: Vec<PlaneSpec>,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub checks: ChecksSpec,
    /// Which scalar metrics the summary computes; none gives only run information.
    #[serde(default)]
    pub summary: Option<SummarySpec>,
    /// Acceptance checks that `crossdem verify` applies to this case.
    #[serde(default)]
    pub tolerances: Vec<ToleranceSpec>,
    /// The box of six planes whose stresses, strains and volume the trace reports.
    #[serde(default)]
    pub specimen: Option<SpecimenSpec>,
    /// The servo law of stress-controlled walls.
    #[serde(default)]
    pub servo: Option<ServoSpec>,
    /// Seed members whose summaries `verify` averages per engine and compares (chaotic cases).
    #[serde(default)]
    pub ensemble: Option<EnsembleSpec>,
    /// Loading stages, run in order; without any, every plane stays where it is for
    /// `time.duration`. With stages, `time.duration` caps the whole run.
    #[serde(default)]
    pub stages: Vec<StageSpec>,
}

/// A specimen: six axis-aligned planes, two per axis, facing each other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenSpec {
    /// The planes at the low and the high end of x, y and z, by name.
    #[serde(deserialize_with = "exact")]
    pub x: [String; 2],
    #[serde(deserialize_with = "exact")]
    pub y: [String; 2],
    #[serde(deserialize_with = "exact")]
    pub z: [String; 2],
}

/// The servo law (one for all stress-controlled walls): each step the wall moves inward at
/// v = gain·(σ_target − σ)·A/(max(n_c, 1)·(k_n·dt + c_n)), capped at ±max_speed: the speed
/// that would remove `gain` of the force error in one step through the wall's n_c contacts,
/// each answering the wall's motion with its spring (k_n·v·dt) and its dashpot (c_n·v; for a
/// damping ratio, c_n of the heaviest sphere, the stiffest answer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Fraction of the force error removed per step, in (0, 1].
    pub gain: f64,
    /// Largest wall speed, m/s.
    pub max_speed: f64,
}

/// An ensemble over seeds: `verify` takes each engine's mean of every metric over the member
/// cases it ran (n_a of them) and compares it with the core's mean over all n_b members, within
/// max(`sigmas`·s_p·√(1/n_a + 1/n_b), `floor_rel`·|core mean|), s_p the pooled sample standard
/// deviation of both engines' members: a two-sample test that two sets of chaotic runs are
/// draws of one distribution, never tighter than `floor_rel`. Members whose tolerances name no
/// other engine run in the core alone (the full specimen's extra seeds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSpec {
    /// Canonical case names, this one included, differing only in their seed.
    pub members: Vec<String>,
    /// Summary metrics compared.
    pub metrics: Vec<String>,
    /// Engines compared with the core: `yade`, `liggghts`.
    pub against: Vec<String>,
    #[serde(default = "three")]
    pub sigmas: f64,
    #[serde(default = "five_percent")]
    pub floor_rel: f64,
    pub reason: String,
}

fn three() -> f64 {
    3.0
}
fn five_percent() -> f64 {
    0.05
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    pub name: String,
    /// Plane name → its control in this stage; planes not listed are held still.
    #[serde(default)]
    pub walls: std::collections::BTreeMap<String, WallControlSpec>,
    /// Strains are measured from the start of this stage (default: from t = 0, or from the last
    /// earlier stage that set this).
    #[serde(default)]
    pub strain_origin: bool,
    /// Per-rule contact parameters of this stage only (e.g. μ = 0 while consolidating, so the
    /// specimen densifies); the other stages keep the rules' own.
    #[serde(default)]
    pub contacts: Vec<StageContactSpec>,
    pub until: UntilSpec,
}

/// A stage's override of one rule: the rule is named by its pair of materials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageContactSpec {
    #[serde(deserialize_with = "exact")]
    pub between: [String; 2],
    /// The Coulomb coefficient of the rule's tangential slot during the stage.
    pub mu: f64,
}

/// Exactly one of `stress` (Pa, servo-controlled) and `velocity` (m/s, prescribed; positive
/// moves the wall into the specimen).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallControlSpec {
    pub stress: Option<f64>,
    pub velocity: Option<f64>,
}

/// When a stage ends: when every condition given holds, or at `max_time` whatever holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UntilSpec {
    /// Every stress-controlled wall within this fraction of its target.
    pub stress_tolerance: Option<f64>,
    /// Mean particle speed below this, m/s.
    pub mean_speed_below: Option<f64>,
    /// Axial strain ε11 (along z, compression positive) reached.
    pub axial_strain: Option<f64>,
    /// Longest the stage may last, s.
    pub max_time: f64,
}

/// One acceptance check, on a summary metric (`metric`) or on a trace column compared row by
/// row (`quantity`, optionally over a time `window`). Either `max` (an upper bound on the metric
/// itself) or `against` with `abs` and/or `rel` (a bound on the difference to another engine;
/// for a quantity, `rel` is relative to the largest |value| of the other engine's column).
/// `reason` is mandatory: a tolerance without a written reason is not accepted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToleranceSpec {
    pub metric: Option<String>,
    pub quantity: Option<String>,
    /// [t0, t1] in s: compare the quantity only there (chaotic cases: the early window).
    #[serde(default, deserialize_with = "exact_opt")]
    pub window: Option<[f64; 2]>,
    /// The engine compared with: `analytic`, `yade`, `liggghts` (or `crossdem`).
    pub against: Option<String>,
    /// The engine on the other side of the comparison; default `crossdem`.
    pub of: Option<String>,
    pub abs: Option<f64>,
    pub rel: Option<f64>,
    pub max: Option<f64>,
    /// For a quantity: the bound grows ×10 every this many seconds (chaotic cases).
    pub growth_decade_s: Option<f64>,
    /// A known, explained disagreement: the check passes when the bound is *exceeded* and fails
    /// when the engines agree, so that the list of expected disagreements stays true.
    #[serde(default)]
    pub expected_disagreement: bool,
    /// A pinned order of convergence (`crossdem converge` on a short ladder), instead of a
    /// metric or quantity bound.
    pub order: Option<OrderSpec>,
    pub reason: String,
}

/// `order = { metric, expected, within, dts, phases, duration, engine }`: the metric's fitted
/// order over the ladder `dts` (K sub-step `phases`, runs `duration` s long) must be within
/// `within` of `expected`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrderSpec {
    pub metric: String,
    pub expected: f64,
    pub within: f64,
    pub dts: Vec<f64>,
    #[serde(default = "one")]
    pub phases: usize,
    pub duration: Option<f64>,
    /// crossdem (default), yade or liggghts.
    pub engine: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Absolute time step in s. Exactly one of `dt` and `dt_fraction` is given.
    pub dt: Option<f64>,
    /// Time step as a fraction of the critical step 2·√(m*/k_n) of the stiffest, lightest pair.
    pub dt_fraction: Option<f64>,
    /// Simulated time in s; the run takes round(duration/dt) steps.
    pub duration: f64,
}

/// Conventions on which YADE and LIGGGHTS differ; the core follows either
/// (docs/cases.md#the-contact-law), and `crossdem run --as ENGINE` / a tolerance's
/// `crossdem@ENGINE` side pick an engine's set.
/// Where the engines differ in a choice of discretisation the defaults follow LIGGGHTS, whose
/// integrator convention the core shares; for the rolling spring they are the plain physics
/// (relative spin ω, moment kept in the tangent plane), from which LIGGGHTS departs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conventions {
    /// How the tangential (and rolling) spring history follows a turning contact normal.
    #[serde(default)]
    pub tangential_history: HistoryUpdate,
    /// Lever arm of a sphere–plane contact force about the sphere centre.
    #[serde(default)]
    pub wall_torque_arm: WallTorqueArm,
    /// Whether the spring histories are incremented in the force evaluation at t = 0.
    #[serde(default)]
    pub history_at_step0: HistoryAtStep0,
    /// How the rolling spring follows a turning contact normal.
    #[serde(default)]
    pub rolling_history: RollingHistory,
    /// What relative spin a sphere–plane contact feeds into its rolling spring.
    #[serde(default)]
    pub wall_rolling_spin: WallRollingSpin,
    /// How a Hertz–Mindlin tangential spring answers its stiffness changing with the overlap.
    #[serde(default)]
    pub mindlin_spring: MindlinSpring,
    /// Whether a sphere exactly touching (δ = 0) another body is in contact.
    #[serde(default)]
    pub touch_at_zero: TouchAtZero,
}

/// The contact-detection rule at δ = 0. It decides nothing for the spring (k·0 = 0, and a
/// Hertz contact's stiffness and dashpot vanish with √δ) but a linear dashpot acts at once,
/// c_n·δ̇, and a contact that exists carries (and may start) spring history; so the rule is
/// seen where bodies start, end or pass a step exactly touching (a scene built on a grid).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TouchAtZero {
    /// A contact needs δ > 0 (LIGGGHTS' pair style: `rsq < radsum²`).
    #[default]
    None,
    /// Sphere–plane contacts exist at δ = 0, sphere pairs need δ > 0 (LIGGGHTS: its walls,
    /// primitive and mesh, test `deltan <= 0`; its pair style is strict).
    Planes,
    /// Every contact exists at δ = 0 (YADE: the interaction is made at δ = 0, for pairs and
    /// boxes alike; measured).
    All,
}

impl TouchAtZero {
    /// The name in scenes.
    pub fn name(self) -> &'static str {
        match self {
            TouchAtZero::None => "none",
            TouchAtZero::Planes => "planes",
            TouchAtZero::All => "all",
        }
    }

    /// Whether a sphere–plane contact at overlap δ exists.
    #[inline]
    pub fn plane_touches(self, delta: f64) -> bool {
        delta > 0.0 || (delta == 0.0 && self != TouchAtZero::None)
    }

    /// Whether spheres whose squared centre distance is `d2` and radii sum `r` touch.
    #[inline]
    pub fn pair_touches(self, d2: f64, r: f64) -> bool {
        let r2 = r * r;
        d2 < r2 || (d2 == r2 && self == TouchAtZero::All)
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MindlinSpring {
    /// The elongation is the history; f_t = −k_t(δ)·s, so the force follows the stiffness
    /// without any slip (LIGGGHTS `tangential history`).
    #[default]
    Total,
    /// The force is the history; only the new elongation is taken at the new stiffness,
    /// Δf_t = −k_t(δ)·v_t·dt (YADE `Law2_ScGeom_MindlinPhys_Mindlin`).
    Incremental,
}

/// `[integrator]`: the core's time integration of the contacts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSpec {
    #[serde(default)]
    pub scheme: Integrator,
}

/// The core's contact integration. `Default` is velocity Verlet with the dashpot on the
/// half-step velocity, bit-compatible with YADE and LIGGGHTS; the others are the core's own,
/// opt-in, and refused by the engine adapters (they cannot express them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    #[default]
    Default,
    /// Second order in dt for the linear spring–dashpot: the contact integrated exactly over
    /// the step, its onset located inside the step.
    Accurate,
}

impl Integrator {
    pub const ALL: [Integrator; 2] = [Integrator::Default, Integrator::Accurate];

    /// The name in scenes, `converge --variants` and reports.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Default => "default",
            Integrator::Accurate => "accurate",
        }
    }

    pub fn from_name(s: &str) -> Option<Integrator> {
        Integrator::ALL.into_iter().find(|i| i.name() == s)
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HistoryUpdate {
    /// Projected onto the new tangent plane each step (LIGGGHTS).
    #[default]
    Project,
    /// Rotated with the contact frame, first order, including the twist (YADE).
    Rotate,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallTorqueArm {
    /// R − δ/2 (LIGGGHTS walls, YADE `Box`/`Facet`).
    #[default]
    RMinusHalfDelta,
    /// R − δ (YADE `Wall`).
    RMinusDelta,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HistoryAtStep0 {
    /// The set-up force evaluation does not store history (LIGGGHTS `shearupdate = 0`).
    #[default]
    Skip,
    /// The first evaluation stores it like any other (YADE).
    Store,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollingHistory {
    /// Turned with the contact frame exactly as the tangential history is (projected or
    /// rotated), so the rolling moment stays in the tangent plane (YADE turns it, as `rotate`).
    /// The default, although LIGGGHTS does otherwise: a moment that keeps a normal part acts as
    /// an unintended twisting moment.
    #[default]
    AsTangential,
    /// Never turned: the stored moment keeps whatever normal component the turning normal gives
    /// it, and only the increment is taken in the tangent plane (LIGGGHTS' `epsd2`).
    Keep,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallRollingSpin {
    /// The sphere's spin ω (YADE `Box` and `Wall`).
    #[default]
    Omega,
    /// ω·(R − δ/2)/(R − δ): LIGGGHTS' surface model scales a wall contact's spin by the contact
    /// radius over the centre distance before the rolling model sees it, so its rolling spring
    /// loads δ/(2R) relatively faster.
    OmegaArmRatio,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    /// kg/m³; spheres of this material get m = ρ·4/3·π·r³ unless they give `mass`.
    /// Plane materials need none.
    pub density: Option<f64>,
    /// Young's modulus E, Pa: needed by a `hertz` rule's sphere materials (docs/hertz.md).
    pub young: Option<f64>,
    /// Poisson's ratio ν, in (−1, 0.5): needed with `young`.
    pub poisson: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactRuleSpec {
    /// The two materials this rule applies to (order irrelevant).
    #[serde(deserialize_with = "exact")]
    pub between: [String; 2],
    pub normal: NormalSpec,
    #[serde(default)]
    pub damping: DampingSpec,
    #[serde(default)]
    pub tangential: TangentialSpec,
    #[serde(default)]
    pub rolling: RollingSpec,
    /// Clamp the normal force at f_n ≥ 0 (Iwashita–Oda's no-tension joint); default true.
    #[serde(default = "yes")]
    pub no_tension: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NormalSpec {
    /// f_n = k_n·δ, k_n in N/m.
    Linear { kn: f64 },
    /// f_n = 4/3·E*·√R*·δ^{3/2}, E* mixed from the materials' `young` and `poisson`
    /// (docs/hertz.md).
    Hertz,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DampingSpec {
    #[default]
    None,
    /// c_n = 2ζ·√(m*·k_n), m* the reduced mass of the pair (the sphere's mass for a plane).
    Ratio { zeta: f64 },
    /// c_n in N·s/m, the same for every pair of this rule.
    Absolute { cn: f64 },
    /// Hertz rules only: a coefficient of restitution e in (0, 1], turned into damping ratios
    /// by one engine's definition (docs/hertz.md, "Damping").
    Restitution { e: f64, rule: RestitutionRule },
    /// Hertz rules only: YADE's `betan`/`betas`, damping ratios of the tangent stiffnesses
    /// (c = 2β·√(m*·S)); `betas` defaults to `betan`.
    Beta { betan: f64, betas: Option<f64> },
}

/// Which engine's map from a restitution coefficient to damping ratios a Hertz rule uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestitutionRule {
    /// LIGGGHTS `model hertz`: ζ_n = ζ_t = √(5/6)·|ln e|/√(ln²e + π²).
    Liggghts,
    /// YADE `Ip2_FrictMat_FrictMat_MindlinPhys(en=e)`: Thornton et al. (2013) Eq. B6, for both
    /// directions (YADE's `es` defaults to `en`).
    YadeThornton,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TangentialSpec {
    #[default]
    None,
    /// Incremental spring k_s (N/m), optional dashpot c_s (N·s/m, active while sticking) and a
    /// Coulomb slider |f_s| ≤ μ·f_n.
    Spring {
        ks: f64,
        #[serde(default)]
        cs: f64,
        mu: f64,
    },
    /// Hertz rules only: Mindlin's no-slip stiffness k_t = 8·G*·√(R*·δ), Coulomb slider μ.
    Mindlin { mu: f64 },
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RollingSpec {
    #[default]
    None,
    /// Iwashita–Oda spring–slider: M = −k_r·θ_r capped at μ_r·R*·f_n; k_r defaults to k_s·R*².
    SpringSlider { kr: Option<f64>, mu_r: f64 },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Optional name, used by `output.track` and `summary`.
    pub name: Option<String>,
    pub material: String,
    pub radius: f64,
    pub position: Vec3,
    #[serde(default = "zero3")]
    pub velocity: Vec3,
    /// Angular velocity in rad/s.
    #[serde(default = "zero3")]
    pub spin: Vec3,
    /// Overrides ρ·V when the case fixes the mass (stack9: m = 1361 kg).
    pub mass: Option<f64>,
    /// Held in place: it never moves, gravity does not act on it, and a contact with it has the
    /// other sphere's mass as its reduced mass (like a plane).
    #[serde(default)]
    pub fixed: bool,
}

/// A regular grid of spheres with radii drawn uniformly from [radius_min, radius_max] by a seeded
/// generator (SplitMix64, so a seed gives the same packing on every platform and version).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    pub material: String,
    /// Centre of the first sphere.
    pub origin: Vec3,
    #[serde(deserialize_with = "exact")]
    pub counts: [usize; 3],
    /// Centre-to-centre spacing in m.
    pub spacing: f64,
    pub radius_min: f64,
    pub radius_max: f64,
    pub seed: u64,
    #[serde(default = "zero3")]
    pub velocity: Vec3,
    /// Displaces each centre by a seeded uniform offset in [−a, a]³, a = jitter·(spacing −
    /// 2·radius_max)/(2√3): at 1 the largest that keeps every pair of neighbours apart, so a
    /// jittered grid still starts without a contact. 0 (default) is the regular grid.
    #[serde(default)]
    pub jitter: f64,
}

/// A fixed infinite plane; spheres live on the side the normal points to.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    pub name: String,
    pub material: String,
    pub point: Vec3,
    pub normal: Vec3,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write a trace row every this many steps (step 0 always).
    #[serde(default = "one")]
    pub every: usize,
    /// Bodies whose state goes into the trace.
    #[serde(default)]
    pub track: Vec<TrackSpec>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            every: 1,
            track: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    pub body: String,
    /// Any of x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz (contact force); default x, y, z, vx, vy, vz.
    #[serde(default = "default_fields")]
    pub fields: Vec<Field>,
}

fn default_fields() -> Vec<Field> {
    use Field::*;
    vec![X, Y, Z, Vx, Vy, Vz]
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Field {
    X,
    Y,
    Z,
    Vx,
    Vy,
    Vz,
    Wx,
    Wy,
    Wz,
    /// Contact force on the body (gravity not included).
    Fx,
    Fy,
    Fz,
}

impl Field {
    pub fn name(self) -> &'static str {
        use Field::*;
        match self {
            X => "x",
            Y => "y",
            Z => "z",
            Vx => "vx",
            Vy => "vy",
            Vz => "vz",
            Wx => "wx",
            Wy => "wy",
            Wz => "wz",
            Fx => "fx",
            Fy => "fy",
            Fz => "fz",
        }
    }
    pub fn unit(self) -> &'static str {
        use Field::*;
        match self {
            X | Y | Z => "m",
            Vx | Vy | Vz => "m/s",
            Wx | Wy | Wz => "rad/s",
            Fx | Fy | Fz => "N",
        }
    }
}

/// What a fired guard does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnViolation {
    /// Stop the run: exit 2, naming the guard.
    #[default]
    Error,
    /// One line on stderr per guard kind (its first occurrence); the run goes on and its
    /// summary records what fired.
    Warn,
}

/// Defaults of the thresholds; the measurements behind them are in docs/reliability.md.
pub const DEFAULT_MAX_ENERGY_GROWTH: f64 = 0.5;
pub const DEFAULT_MAX_OVERLAP: f64 = 1.0;
pub const DEFAULT_MAX_CONTACT_GAIN: f64 = 0.05;
pub const DEFAULT_MIN_STEPS_PER_CONTACT: f64 = 10.0;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksSpec {
    /// Largest initial overlap accepted, as a fraction of the smaller radius (default 1e-6:
    /// "exactly touching" up to round-off, as in stack9).
    #[serde(default = "default_overlap_tolerance")]
    pub initial_overlap_tolerance: f64,
    /// What a run-time guard that fires does (`crate::guards`): stop the run (exit 2) or warn
    /// once per guard and go on.
    #[serde(default)]
    pub on_violation: OnViolation,
    /// What a dt above the stable step (`crate::scene::stability`) does: refuse the scene (exit 2), or
    /// accept it with a warning so that the run-time guards, and the engines' own behaviour, can
    /// be watched at the extremes.
    #[serde(default)]
    pub stable_step: OnViolation,
    /// E_total − E_total(0) allowed, as a fraction of the largest E_kin + E_el seen so far.
    #[serde(default = "default_max_energy_growth")]
    pub max_energy_growth: f64,
    /// Largest overlap during the run, as a fraction of the smaller radius.
    #[serde(default = "default_max_overlap")]
    pub max_overlap: f64,
    /// Work a damped contact may give back beyond what it received, as a fraction of that.
    #[serde(default = "default_max_contact_gain")]
    pub max_contact_gain: f64,
    /// Fewest steps π·√(m*/k_n)/dt a contact that forms may span (0: not checked).
    #[serde(default = "default_min_steps_per_contact")]
    pub min_steps_per_contact: f64,
}

fn default_max_energy_growth() -> f64 {
    DEFAULT_MAX_ENERGY_GROWTH
}
fn default_max_overlap() -> f64 {
    DEFAULT_MAX_OVERLAP
}
fn default_max_contact_gain() -> f64 {
    DEFAULT_MAX_CONTACT_GAIN
}
fn default_min_steps_per_contact() -> f64 {
    DEFAULT_MIN_STEPS_PER_CONTACT
}

impl Default for ChecksSpec {
    fn default() -> Self {
        ChecksSpec {
            initial_overlap_tolerance: default_overlap_tolerance(),
            on_violation: Default::default(),
            stable_step: Default::default(),
            max_energy_growth: default_max_energy_growth(),
            max_overlap: default_max_overlap(),
            max_contact_gain: default_max_contact_gain(),
            min_steps_per_contact: default_min_steps_per_contact(),
        }
    }
}

/// Which case-specific metrics `summary.json` holds (see `summary`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SummarySpec {
    /// A ball bouncing on a plane: contact durations, restitutions, apexes, rest.
    Drop { body: String, plane: String },
    /// A column of spheres: energy conservation and the top ball's range.
    Stack { body: String },
    /// Two spheres colliding: normal and tangential impulse on `b`, integrated in the turning
    /// contact frame (needs output every step, a's and b's positions and b's contact force).
    Impact { a: String, b: String },
    /// Two spheres meeting head-on (a normal impact, Chung & Ooi test 1): along the line of
    /// centres, the contact's duration (overlap > 0), largest overlap, peak normal force and
    /// normal restitution (needs x, y, z, vx, vy, vz of both and fx, fy, fz of b).
    Collision { a: String, b: String },
    /// A sphere rolling on a plane against rolling resistance: its stopping time, the fitted
    /// deceleration and the oscillation riding on it (needs the body's vx).
    Rolling { body: String, plane: String },
    /// Spheres hitting a plane z = const at a range of incidence angles: the rebound tangential
    /// velocity against the rigid-body impulse formula in gross sliding (needs every tracked
    /// body's vx and vz).
    Sweep { plane: String },
    /// A box specimen loaded in stages, the last one the compression: its peak stress ratio,
    /// softening, void-ratio path, the servo's hold on σ3 and Love–Weber against the walls.
    Biaxial,
}

#[cfg(test)]
mod tests {
    /// serde's own `[T; N]` ignores extra elements (see `strict`), so every fixed-size array
    /// field here must be read by `exact` and every vector be a `Vec3`: a new field that forgets
    /// fails this test instead of accepting `[1, 2, 3, "junk"]`.
    #[test]
    fn every_fixed_size_array_is_read_strictly() {
        let src = include_str!("format.rs");
        let lines: Vec<&str> = src.lines().collect();
        let mut fields = 0;
        for (i, line) in lines.iter().enumerate() {
            let l = line.trim();
            if !(l.starts_with("pub ") && l.contains(": ") && l.ends_with(',')) {
                continue;
            }
            let ty = l.split_once(": ").map_or("", |(_, t)| t);
            assert!(!ty.contains("f64; 3]"), "line {}: use Vec3: {l}", i + 1);
            if ty.contains('[') && ty.contains(';') {
                fields += 1;
                let attr = lines[i - 1].trim();
                assert!(
                    attr.contains("deserialize_with = \"exact"),
                    "line {}: a fixed-size array without `deserialize_with = \"exact\"`: {l}",
                    i + 1
                );
            }
        }
        assert_eq!(
            fields, 7,
            "contacts' and stages' between, counts, window and specimen x, y, z"
        );
    }
}
