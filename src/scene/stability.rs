//! The stable time step of the core's integrator, as named modes: each mode is a way the scene
//! can oscillate, with the largest step at which the core's velocity Verlet keeps it bounded.
//! The smallest limit is the stable step and its mode the binding one; validation refuses a dt
//! at or above it, `check` prints every mode, and every summary records it. Derivations and the
//! measured numbers: docs/physics.md, "Stable time step".
//!
//! Modes:
//! - single contact, undamped (one per slot, the lightest pair of each rule; the legacy
//!   "critical step" that `time.dt_fraction` is a fraction of): normal ω² = k_n/m*, tangential
//!   with rotation ω² = k_s/(2/7·m*), rolling ω² = k_r/(2/5·m*·R²), and, where a rule has both
//!   a tangential and a rolling spring, the two coupled through the sphere's rotation, which is
//!   stiffer than either alone on a plane;
//! - single contact, damped: the dashpot is evaluated on the half-step velocity, which moves the
//!   limit on ω·dt from 2 to 2/(ζ + √(1 + ζ²)) ([`damped_bound`]);
//! - coordination: the highest frequency of the stiffness assembled over the contacts present at
//!   t = 0, by Lanczos on the sparse operator, with the damping ratio of its top mode;
//! - and, warning-level only, a bound for the densest packing the radii allow
//!   ([`Densest`]): configurations change during a run.

use super::bodies::{Plane, Sphere};
use super::format::{Conventions, WallRollingSpin, WallTorqueArm};
use super::grid::SplitMix64;
use super::text::Num;
use crate::contact::{reduced_mass, rolling_radius, ContactRule, Damping};
use nalgebra::{Matrix4, SymmetricEigen, Vector3};

type V3 = Vector3<f64>;

/// From this fraction of the stable step on, `check` and `run` warn. The linear analysis is
/// exact for a persistent contact, but a bounce is not one: a contact starts and ends inside a
/// step (the dashpot's onset impulse, the clamp), and there is no sharp edge below the limit.
/// Measured on drop-damped with ζ = 0.05, 0.2, 0.5, 0.8, 0.999 (dt scanned from 0.3 of the stable
/// step in steps of 0.005): the first rebound that gained energy (restitution above 1, with a
/// dashpot) came at 0.565, 0.785, 0.855, 0.875 and 0.93 of the stable step; 0.5 is the round
/// fraction below the earliest, where velocity Verlet's energy error in an undamped binding
/// mode ([`energy_error`]) is 33 %. Contacts that open and close every few steps gain energy
/// even below it (test `chattering_contacts_gain_energy_below_the_stable_step`): no margin on
/// a linear limit covers them.
pub const WARN_FRACTION: f64 = 0.5;

/// Two surfaces closer than this fraction of their radii at t = 0 count as a contact of the
/// assembled estimate: a packing built touching (stack9, a lattice) closes them in its first
/// steps. The same scale as the default `checks.initial_overlap_tolerance`.
pub const TOUCH_TOLERANCE: f64 = 1e-6;

/// Lanczos stops when the residual bound of its top Ritz pair, ‖A·y − θ·y‖, falls below this
/// fraction of θ: there is then an eigenvalue within 1e-4·θ of θ (ω to 5e-5).
pub const LANCZOS_TOLERANCE: f64 = 1e-4;

/// Lanczos gives up after this many matrix–vector products (each is one pass over the contacts,
/// as cheap as a step's force evaluation); the estimate is then θ + residual, still capped by the
/// rigorous element bound, and `check` says it did not converge.
pub const LANCZOS_MAX_ITERATIONS: usize = 300;

/// What one estimate may spend, in vector entries touched: each Lanczos iteration costs two
/// products (the second pass regenerates the basis) of about one contact pass plus a few
/// passes over the 6·N unknowns. 2e7 keeps `check` well under a second on any scene the
/// resource bounds admit (a 450,000-sphere lattice took 35 s at 300 iterations); a scene that
/// gets fewer iterations than it needs takes the rigorous element bound instead, which can only
/// lower its stable step.
pub const LANCZOS_WORK: usize = 20_000_000;

/// The assembled λ is raised by this fraction before it limits dt (ω by half of it), for the
/// error of an extremal eigenvalue found from one start vector. The stopping rule puts θ within
/// 1e-4·θ of an eigenvalue; over 200 seeded random packings of 8–80 spheres (unit test
/// `lanczos_matches_a_dense_eigensolver`) θ was at most 6e-8 below the dense eigensolver's
/// λ_max and θ + residual never below it. 1e-3 is far above both and costs 5e-4 of the step.
pub const ASSEMBLED_MARGIN: f64 = 1e-3;

/// The bound on ω·dt of velocity Verlet with a dashpot of damping ratio ζ evaluated on the
/// half-step velocity v(n+½): 2/(ζ + √(1 + ζ²)) = 2(√(1 + ζ²) − ζ), 2 for ζ = 0.
///
/// Written as a leapfrog on (x_n, v_{n−½}) with a = ω·dt, one step is
/// v_{n+½} = (1 − 2ζa)·v_{n−½} − ω²·dt·x_n, x_{n+1} = x_n + dt·v_{n+½}, whose matrix has
/// trace 2 − a² − 2ζa and determinant 1 − 2ζa. Both roots lie inside the unit circle (Jury)
/// iff |det| < 1 and |trace| < 1 + det: 0 < ζa < 1 and a² + 4ζa − 4 < 0, and the second, the
/// root −1 crossing, binds first: a < 2(√(1 + ζ²) − ζ). Checked against the core's own
/// integrator in `damped_bound_matches_the_core_integrator`.
pub fn damped_bound(zeta: f64) -> f64 {
    // The quotient form keeps its digits where √(1 + ζ²) − ζ would cancel.
    2.0 / (zeta + (1.0 + zeta * zeta).sqrt())
}

/// Velocity Verlet's relative energy error in a mode at a = ω·dt: it conserves
/// ½v² + ½ω²x²·(1 − a²/4) exactly, so the true energy swings by up to (a/2)²/(1 − (a/2)²).
pub fn energy_error(a: f64) -> f64 {
    let q = 0.25 * a * a;
    if q >= 1.0 {
        f64::INFINITY
    } else {
        q / (1.0 - q)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ModeKind {
    Normal,
    Tangential,
    Rolling,
    TangentialRolling,
    DampedNormal,
    DampedTangential,
    Coordination,
}

impl ModeKind {
    pub fn name(self) -> &'static str {
        match self {
            ModeKind::Normal => "normal",
            ModeKind::Tangential => "tangential",
            ModeKind::Rolling => "rolling",
            ModeKind::TangentialRolling => "tangential + rolling",
            ModeKind::DampedNormal => "damped normal",
            ModeKind::DampedTangential => "damped tangential",
            ModeKind::Coordination => "coordination",
        }
    }

    /// The modes of one undamped contact, whose minimum is the legacy critical step.
    pub fn is_critical(self) -> bool {
        matches!(
            self,
            ModeKind::Normal | ModeKind::Tangential | ModeKind::Rolling
        )
    }
}

/// One mode and its limit on dt.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub kind: ModeKind,
    /// Its angular frequency, rad/s.
    pub omega: f64,
    /// The damping ratio it sees (0 undamped).
    pub zeta: f64,
    /// The bound on ω·dt: 2 undamped, [`damped_bound`] damped.
    pub bound: f64,
    /// bound/ω, s.
    pub limit: f64,
    /// What forms it: the rule and pair, or the contacts at t = 0.
    pub source: String,
}

impl Mode {
    fn new(kind: ModeKind, omega2: f64, zeta: f64, source: String) -> Mode {
        let omega = omega2.sqrt();
        let bound = damped_bound(zeta);
        Mode {
            kind,
            omega,
            zeta,
            bound,
            limit: bound / omega,
            source,
        }
    }

    /// "ζ = 0.999: dt·ω < 0.829" or "dt·ω < 2".
    pub fn bound_text(&self) -> String {
        if self.zeta > 0.0 {
            format!("ζ = {}: dt·ω < {}", short(self.zeta), short(self.bound))
        } else {
            format!("dt·ω < {}", short(self.bound))
        }
    }
}

/// The lightest pair of one rule, as validation finds it: the masses of the two lightest
/// spheres of the material (or the lightest of each), the smallest radius; `m_b` is `None` for
/// a sphere–plane pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairClass {
    /// Index into the rules, the same as into the scene's `[[contacts]]`.
    pub rule: usize,
    /// "contacts[0] `ball`–`wall`, sphere–plane `floor`".
    pub label: String,
    pub m_a: f64,
    pub m_b: Option<f64>,
    pub r: f64,
}

/// What the estimate reads from a validated scene.
pub struct Input<'a> {
    pub spheres: &'a [Sphere],
    pub planes: &'a [Plane],
    pub rules: &'a [ContactRule],
    pub rule_index: &'a [Vec<Option<usize>>],
    pub conventions: Conventions,
    pub classes: &'a [PairClass],
}

/// The highest mode of the stiffness assembled over the contacts present at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembled {
    /// Contacts (sphere–sphere and sphere–plane) within [`TOUCH_TOLERANCE`] at t = 0.
    pub contacts: usize,
    /// The largest Ritz value θ, (rad/s)².
    pub ritz: f64,
    /// ‖A·y − θ·y‖ of its Ritz vector: an eigenvalue lies within this of θ.
    pub residual: f64,
    pub iterations: usize,
    pub converged: bool,
    /// The rigorous element bound on λ_max for the same contacts ([`element_bound`]).
    pub upper: f64,
    /// The λ that limits dt: (θ + residual)·(1 + [`ASSEMBLED_MARGIN`]), at most `upper`.
    pub lambda: f64,
    /// Damping ratio of the top Ritz vector, yᵀC̃y / (2ω·yᵀy).
    pub zeta: f64,
}

/// The warning-level figure for a packing denser than the one at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Densest {
    /// The most contacts any sphere can have at once (kissing bound plus planes).
    pub contacts_per_sphere: usize,
    /// The bound on ω_max, rad/s.
    pub omega: f64,
    /// The damping ratio its mode would have if the damping scales with frequency as in a
    /// uniform packing (an estimate, not a bound).
    pub zeta: f64,
    /// damped_bound(ζ)/ω, s.
    pub limit: f64,
}

/// Every mode of a scene and what follows from them.
#[derive(Debug, Clone, PartialEq)]
pub struct Stability {
    /// One entry per kind present (the smallest limit over the rules), in [`ModeKind`] order.
    pub modes: Vec<Mode>,
    /// The legacy critical step: the smallest limit among the undamped single-contact normal,
    /// tangential and rolling modes (∞ if no contact can form); `time.dt_fraction` is a fraction
    /// of it.
    pub critical: f64,
    /// π·√(m*/k_n) of the lightest pair: the shortest contact duration.
    pub contact_duration: f64,
    pub assembled: Option<Assembled>,
    pub densest: Option<Densest>,
}

impl Stability {
    /// The binding mode: the smallest limit, the first in [`ModeKind`] order among equals (so
    /// that a coupled or assembled mode that only repeats a single-contact one in its last
    /// digits does not take its name).
    pub fn binding(&self) -> Option<&Mode> {
        let min = self
            .modes
            .iter()
            .map(|m| m.limit)
            .fold(f64::INFINITY, f64::min);
        self.modes.iter().find(|m| m.limit <= min * (1.0 + 1e-9))
    }

    /// The largest dt the core integrates stably (∞ if no contact can form).
    pub fn stable_step(&self) -> f64 {
        self.modes
            .iter()
            .map(|m| m.limit)
            .fold(f64::INFINITY, f64::min)
    }

    /// Why `dt` is refused, if it is: at or above the stable step.
    pub fn refusal(&self, dt: f64) -> Option<String> {
        let m = self.binding()?;
        let stable = self.stable_step();
        if dt < stable {
            return None;
        }
        let what = if m.kind.is_critical() && self.critical <= stable * (1.0 + 1e-9) {
            format!(
                "is not below the critical step {stable:.6e} s, the stable step of the {} mode",
                m.kind.name()
            )
        } else {
            format!(
                "is not below the stable step {stable:.6e} s of the {} mode",
                m.kind.name()
            )
        };
        let crit = if self.critical > stable * (1.0 + 1e-9) {
            format!(
                "; the single-contact critical step is {:.6e} s, of which time.dt_fraction is a \
                 fraction",
                self.critical
            )
        } else {
            String::new()
        };
        Some(format!(
            "dt = {} s {what} ({}, ω = {:.4e} rad/s, {}); allowed range 0 < dt < {stable:.6e} \
             s{crit} (docs/physics.md, Stable time step)",
            Num(dt),
            m.bound_text(),
            m.omega,
            m.source
        ))
    }

    /// What `check` and `run` warn about for this dt (the stable step's margin and the densest
    /// packing), one line each.
    pub fn warnings(&self, dt: f64) -> Vec<String> {
        let mut out = Vec::new();
        let stable = self.stable_step();
        if let Some(m) = self.binding() {
            if dt >= WARN_FRACTION * stable && dt < stable {
                let a = m.omega * dt;
                out.push(format!(
                    "dt = {} s is {:.3} of the stable step {stable:.4e} s of the {} mode ({}), \
                     above the margin of {WARN_FRACTION}: an energy error of order {:.0} % in \
                     that mode (velocity Verlet's (ω·dt/2)²/(1 − (ω·dt/2)²) at ω·dt = {:.3}), \
                     half a period of it spanning {:.1} steps, and a damped rebound can gain \
                     energy (restitution above 1 measured from 0.565 of the stable step on)",
                    Num(dt),
                    dt / stable,
                    m.kind.name(),
                    m.bound_text(),
                    100.0 * energy_error(a),
                    a,
                    std::f64::consts::PI / a
                ));
            }
        }
        if let Some(d) = &self.densest {
            if dt >= d.limit && dt < stable {
                out.push(format!(
                    "if the packing densifies to {} contacts per sphere (the most its radii \
                     allow), the stable step may fall to {:.4e} s (bound, ω ≤ {:.4e} rad/s), \
                     below dt = {} s: a run that packs this densely can go unstable",
                    d.contacts_per_sphere,
                    d.limit,
                    d.omega,
                    Num(dt)
                ));
            }
        }
        out
    }
}

/// A number with three significant digits, trailing zeros dropped.
pub fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if !(-3..=5).contains(&e) {
        return format!("{x:.2e}");
    }
    let decimals = (2 - e).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The scene's modes.
pub fn estimate(input: &Input) -> Stability {
    let mut modes: Vec<Mode> = Vec::new();
    let mut keep = |m: Mode| match modes.iter_mut().find(|o| o.kind == m.kind) {
        Some(o) if m.limit < o.limit => *o = m,
        Some(_) => {}
        None => modes.push(m),
    };
    let mut critical = f64::INFINITY;
    let mut contact_duration = f64::INFINITY;
    for c in input.classes {
        let rule = &input.rules[c.rule];
        let (m_eff, r_star) = match c.m_b {
            Some(mb) => (reduced_mass(c.m_a, Some(mb)), 0.5 * c.r),
            None => (c.m_a, c.r),
        };
        let src = |what: &str| format!("{what}, {}", c.label);
        // The legacy critical step, computed exactly as before this module (dt_fraction scenes
        // keep their dt to the bit): 2/√ω² of each slot with m*, 2/7·m* and 2/5·m*·r².
        let normal2 = rule.kn / m_eff;
        keep(Mode::new(
            ModeKind::Normal,
            normal2,
            0.0,
            src("ω² = k_n/m*"),
        ));
        let mut omega2 = normal2;
        if let Some(t) = rule.tangential {
            let w2 = t.ks / (2.0 / 7.0 * m_eff);
            omega2 = omega2.max(w2);
            keep(Mode::new(
                ModeKind::Tangential,
                w2,
                0.0,
                src("ω² = k_s/(2/7·m*)"),
            ));
            if t.cs > 0.0 {
                let m_t = 2.0 / 7.0 * m_eff;
                keep(Mode::new(
                    ModeKind::DampedTangential,
                    w2,
                    t.cs / (2.0 * (t.ks * m_t).sqrt()),
                    src("ζ = c_s/(2√(k_s·2/7·m*))"),
                ));
            }
        }
        let kr = rule.rolling.map(|r| {
            r.kr.unwrap_or_else(|| rule.tangential.map_or(0.0, |t| t.ks) * r_star * r_star)
        });
        if let Some(kr) = kr {
            let w2 = kr / (0.4 * m_eff * c.r * c.r);
            omega2 = omega2.max(w2);
            keep(Mode::new(
                ModeKind::Rolling,
                w2,
                0.0,
                src("ω² = k_r/(2/5·m*·R²)"),
            ));
        }
        critical = critical.min(2.0 / omega2.sqrt());
        contact_duration = contact_duration.min(std::f64::consts::PI * (m_eff / rule.kn).sqrt());
        if let (Some(t), Some(kr)) = (rule.tangential, kr) {
            let side = |m: f64| Side {
                inv_m: 1.0 / m,
                inv_i: 1.0 / (0.4 * m * c.r * c.r),
                arm: c.r,
            };
            let w2 = tangential_rolling_omega2(t.ks, kr, c.m_b.map(side), side(c.m_a));
            keep(Mode::new(
                ModeKind::TangentialRolling,
                w2,
                0.0,
                src("k_s and k_r through the rotation"),
            ));
        }
        let zeta = match rule.damping {
            Damping::None => 0.0,
            Damping::Ratio { zeta } => zeta,
            Damping::Absolute { cn } => cn / (2.0 * (m_eff * rule.kn).sqrt()),
        };
        if zeta > 0.0 {
            keep(Mode::new(
                ModeKind::DampedNormal,
                normal2,
                zeta,
                src("ω² = k_n/m*"),
            ));
        }
    }
    let links = links_at_t0(input);
    let assembled = assemble(input, &links);
    if let Some(a) = &assembled {
        keep(Mode::new(
            ModeKind::Coordination,
            a.lambda,
            a.zeta,
            format!(
                "the {} contact(s) present at t = 0, assembled (Lanczos, {} iterations)",
                a.contacts, a.iterations
            ),
        ));
    }
    modes.sort_by_key(|m| m.kind);
    let densest = densest(input, &modes);
    Stability {
        modes,
        critical,
        contact_duration,
        assembled,
        densest,
    }
}

/// One body's side of a contact for the small exact eigenproblems.
#[derive(Debug, Clone, Copy)]
struct Side {
    inv_m: f64,
    inv_i: f64,
    arm: f64,
}

/// ω² of a tangential spring k_s and a rolling spring k_r acting together on one tangent
/// direction: the contact-point slip d = u_b − u_a − arm_b·θ_b − arm_a·θ_a loads k_s, the
/// relative rotation θ_a − θ_b loads k_r; `a` is `None` for a plane.
fn tangential_rolling_omega2(ks: f64, kr: f64, a: Option<Side>, b: Side) -> f64 {
    match a {
        None => wall_lambda(0.0, ks, kr, b),
        Some(a) => {
            // Dofs (u_a, θ_a, u_b, θ_b), mass-normalised.
            let bs = [
                -(a.inv_m.sqrt()),
                -a.arm * a.inv_i.sqrt(),
                b.inv_m.sqrt(),
                -b.arm * b.inv_i.sqrt(),
            ];
            let br = [0.0, a.inv_i.sqrt(), 0.0, -(b.inv_i.sqrt())];
            let m = Matrix4::from_fn(|i, j| ks * bs[i] * bs[j] + kr * br[i] * br[j]);
            SymmetricEigen::new(m).eigenvalues.max()
        }
    }
}

/// The largest ω² of one body against an immovable one through springs k_n, k_s, k_r: the
/// normal mode k_n/m, and in each tangent direction the 2×2 of slip u + arm·θ and rotation θ.
fn wall_lambda(kn: f64, ks: f64, kr: f64, s: Side) -> f64 {
    let a = ks * s.inv_m;
    let c = (ks * s.arm * s.arm + kr) * s.inv_i;
    let b2 = ks * ks * s.arm * s.arm * s.inv_m * s.inv_i;
    let h = 0.5 * (a - c);
    let tr = 0.5 * (a + c) + (h * h + b2).sqrt();
    (kn * s.inv_m).max(tr)
}

/// A contact of the assembled operator. Ends are compact dof blocks; `None` is a plane or a
/// fixed sphere, which does not move.
#[derive(Debug, Clone)]
struct Link {
    a: Option<usize>,
    b: Option<usize>,
    /// Unit normal from a to b.
    n: V3,
    arm_a: f64,
    arm_b: f64,
    kn: f64,
    ks: f64,
    kr: f64,
    cn: f64,
    cs: f64,
}

/// The contacts at t = 0 and the free spheres they involve: (links, sphere of each block).
fn links_at_t0(input: &Input) -> (Vec<Link>, Vec<usize>) {
    let s = input.spheres;
    let pos: Vec<V3> = s.iter().map(|s| s.position).collect();
    // The cell list finds d < r_a + r_b; inflated radii admit the touching ones.
    let inflated: Vec<f64> = s
        .iter()
        .map(|s| s.radius * (1.0 + TOUCH_TOLERANCE))
        .collect();
    let mut pairs = Vec::new();
    crate::pairs::touching_pairs(&pos, &inflated, &mut pairs);
    let mut block = vec![usize::MAX; s.len()];
    let mut owner = Vec::new();
    let mut block_of = |i: usize, owner: &mut Vec<usize>| -> Option<usize> {
        if s[i].fixed {
            return None;
        }
        if block[i] == usize::MAX {
            block[i] = owner.len();
            owner.push(i);
        }
        Some(block[i])
    };
    let mut links = Vec::new();
    for (i, j) in pairs {
        let (i, j) = (i as usize, j as usize);
        let Some(rule) = input.rule_index[s[i].material][s[j].material].map(|k| &input.rules[k])
        else {
            continue;
        };
        if s[i].fixed && s[j].fixed {
            continue;
        }
        let d = pos[j] - pos[i];
        let dist = d.norm();
        if dist == 0.0 {
            continue;
        }
        let delta = (s[i].radius + s[j].radius - dist).max(0.0);
        // The core's pair mass: against a fixed sphere, the other's mass.
        let m_eff = match (s[i].fixed, s[j].fixed) {
            (false, true) => s[i].mass,
            (true, false) => s[j].mass,
            _ => reduced_mass(s[i].mass, Some(s[j].mass)),
        };
        let p = rule.mix(m_eff, rolling_radius(s[i].radius, Some(s[j].radius)));
        links.push(Link {
            a: block_of(i, &mut owner),
            b: block_of(j, &mut owner),
            n: d / dist,
            arm_a: s[i].radius - 0.5 * delta,
            arm_b: s[j].radius - 0.5 * delta,
            kn: p.kn,
            ks: p.tangential.map_or(0.0, |t| t.ks),
            kr: p.rolling.map_or(0.0, |r| r.kr),
            cn: p.cn.unwrap_or(0.0),
            cs: p.tangential.map_or(0.0, |t| t.cs),
        });
    }
    for pl in input.planes {
        for (i, sp) in s.iter().enumerate() {
            if sp.fixed {
                continue;
            }
            let gap = (sp.position - pl.point).dot(&pl.normal) - sp.radius;
            if gap >= TOUCH_TOLERANCE * sp.radius {
                continue;
            }
            let Some(rule) = input.rule_index[sp.material][pl.material].map(|k| &input.rules[k])
            else {
                continue;
            };
            let delta = (-gap).max(0.0);
            let r = sp.radius;
            let arm = match input.conventions.wall_torque_arm {
                WallTorqueArm::RMinusHalfDelta => r - 0.5 * delta,
                WallTorqueArm::RMinusDelta => r - delta,
            };
            // The torque of the rolling spring is k_r times a rotation that the convention may
            // scale: an effective k_r·γ on the sphere's own rotation.
            let gamma = match input.conventions.wall_rolling_spin {
                WallRollingSpin::Omega => 1.0,
                WallRollingSpin::OmegaArmRatio => (r - 0.5 * delta) / (r - delta),
            };
            let p = rule.mix(sp.mass, rolling_radius(r, None));
            links.push(Link {
                a: None,
                b: block_of(i, &mut owner),
                n: pl.normal,
                arm_a: 0.0,
                arm_b: arm,
                kn: p.kn,
                ks: p.tangential.map_or(0.0, |t| t.ks),
                kr: p.rolling.map_or(0.0, |r| r.kr) * gamma,
                cn: p.cn.unwrap_or(0.0),
                cs: p.tangential.map_or(0.0, |t| t.cs),
            });
        }
    }
    (links, owner)
}

/// M^{-1/2}·K·M^{-1/2}·y (or the damping matrix's, with `damping`) over the links: K is the
/// Hessian of Σ ½k_n(n·d)² + ½k_s|P_t d|² + ½k_r|P_t(θ_a − θ_b)|², d the contact-point
/// displacement of b relative to a, P_t the projection on the tangent plane.
fn apply(links: &[Link], scale: &[(f64, f64)], y: &[f64], out: &mut [f64], damping: bool) {
    out.iter_mut().for_each(|v| *v = 0.0);
    let get = |k: Option<usize>| -> (V3, V3) {
        match k {
            None => (V3::zeros(), V3::zeros()),
            Some(k) => {
                let (sm, si) = scale[k];
                let o = 6 * k;
                (
                    V3::new(y[o], y[o + 1], y[o + 2]) * sm,
                    V3::new(y[o + 3], y[o + 4], y[o + 5]) * si,
                )
            }
        }
    };
    let mut put = |k: Option<usize>, gu: V3, gt: V3| {
        if let Some(k) = k {
            let (sm, si) = scale[k];
            let o = 6 * k;
            for c in 0..3 {
                out[o + c] += gu[c] * sm;
                out[o + 3 + c] += gt[c] * si;
            }
        }
    };
    for l in links {
        let (kn, ks, kr) = if damping {
            (l.cn, l.cs, 0.0)
        } else {
            (l.kn, l.ks, l.kr)
        };
        let (ua, ta) = get(l.a);
        let (ub, tb) = get(l.b);
        let n = l.n;
        let d = ub - ua + l.arm_b * n.cross(&tb) + l.arm_a * n.cross(&ta);
        let dn = n.dot(&d);
        let g = n * (kn * dn) + (d - n * dn) * ks;
        let rho = ta - tb;
        let h = (rho - n * n.dot(&rho)) * kr;
        let gxn = g.cross(&n);
        put(l.a, -g, gxn * l.arm_a + h);
        put(l.b, g, gxn * l.arm_b - h);
    }
}

/// The rigorous upper bound on λ_max of the assembled operator: split each body's mass and
/// inertia equally among its n_i contacts, so that M = Σ_c M_c; then
/// uᵀKu/uᵀMu ≤ max_c λ_max(K_c, M_c) (the element eigenvalue theorem), and each contact's
/// λ_max(K_c, M_c) ≤ s_c·max over its moving ends of that end against an immovable partner
/// ([`wall_lambda`]), s_c = 2 when both ends move (|x − y|² ≤ 2|x|² + 2|y|²), 1 otherwise.
fn element_bound(links: &[Link], owner: &[usize], spheres: &[Sphere]) -> f64 {
    let mut count = vec![0usize; owner.len()];
    for l in links {
        for k in [l.a, l.b].into_iter().flatten() {
            count[k] += 1;
        }
    }
    let side = |k: usize, arm: f64| {
        let s = &spheres[owner[k]];
        let n = count[k] as f64;
        Side {
            inv_m: n / s.mass,
            inv_i: n / s.inertia(),
            arm,
        }
    };
    let mut upper: f64 = 0.0;
    for l in links {
        let ends = [(l.a, l.arm_a), (l.b, l.arm_b)];
        let moving = ends.iter().filter(|(k, _)| k.is_some()).count() as f64;
        for (k, arm) in ends {
            if let Some(k) = k {
                upper = upper.max(moving * wall_lambda(l.kn, l.ks, l.kr, side(k, arm)));
            }
        }
    }
    upper
}

fn assemble(input: &Input, (links, owner): &(Vec<Link>, Vec<usize>)) -> Option<Assembled> {
    if links.is_empty() || owner.is_empty() {
        return None;
    }
    let s = input.spheres;
    let scale: Vec<(f64, f64)> = owner
        .iter()
        .map(|&i| (1.0 / s[i].mass.sqrt(), 1.0 / s[i].inertia().sqrt()))
        .collect();
    let n = 6 * owner.len();
    let op = |y: &[f64], out: &mut [f64]| apply(links, &scale, y, out, false);
    let budget = (LANCZOS_WORK / (4 * (links.len() + n))).clamp(2, LANCZOS_MAX_ITERATIONS);
    let l = lanczos(n, op, LANCZOS_TOLERANCE, budget);
    let upper = element_bound(links, owner, s);
    let lambda = if !l.converged && budget < LANCZOS_MAX_ITERATIONS {
        // Cut short by the work budget, far from convergence: θ + residual of a few
        // iterations says little, the element bound is rigorous.
        upper
    } else {
        ((l.theta + l.residual) * (1.0 + ASSEMBLED_MARGIN)).min(upper)
    };
    let mut cy = vec![0.0; n];
    apply(links, &scale, &l.vector, &mut cy, true);
    let yy: f64 = l.vector.iter().map(|v| v * v).sum();
    let ycy: f64 = l.vector.iter().zip(&cy).map(|(a, b)| a * b).sum();
    let omega = lambda.sqrt();
    let zeta = if yy > 0.0 && omega > 0.0 {
        ycy / (2.0 * omega * yy)
    } else {
        0.0
    };
    Some(Assembled {
        contacts: links.len(),
        ritz: l.theta,
        residual: l.residual,
        iterations: l.iterations,
        converged: l.converged,
        upper,
        lambda,
        zeta,
    })
}

/// The largest eigenvalue of a symmetric operator and its Ritz vector.
#[derive(Debug, Clone)]
pub struct Lanczos {
    pub theta: f64,
    pub residual: f64,
    pub iterations: usize,
    pub converged: bool,
    pub vector: Vec<f64>,
}

/// Lanczos without reorthogonalisation (three vectors, linear in n per iteration): loss of
/// orthogonality only repeats converged Ritz values, it never lifts the largest above λ_max.
/// The start vector is seeded, so the estimate is the same on every run. Stops when the top
/// Ritz pair's residual β_j·|s_j| ≤ `tol`·θ or after `max_iter` products; a second pass
/// regenerates the same basis to form the Ritz vector.
pub fn lanczos(n: usize, op: impl Fn(&[f64], &mut [f64]), tol: f64, max_iter: usize) -> Lanczos {
    let mut rng = SplitMix64::new(0x1A2C_2005_57AB_1E13);
    let start: Vec<f64> = (0..n).map(|_| rng.next_f64() - 0.5).collect();
    let norm = start.iter().map(|v| v * v).sum::<f64>().sqrt();
    let start: Vec<f64> = start.iter().map(|v| v / norm).collect();

    // One Lanczos step from (q_prev, q, β_prev): returns α, β and leaves w = β·q_next.
    let step = |q_prev: &[f64], q: &[f64], beta_prev: f64, w: &mut Vec<f64>| -> (f64, f64) {
        op(q, w);
        for (wi, pi) in w.iter_mut().zip(q_prev) {
            *wi -= beta_prev * pi;
        }
        let alpha: f64 = w.iter().zip(q).map(|(a, b)| a * b).sum();
        for (wi, qi) in w.iter_mut().zip(q) {
            *wi -= alpha * qi;
        }
        let beta = w.iter().map(|v| v * v).sum::<f64>().sqrt();
        (alpha, beta)
    };

    let mut alphas = Vec::new();
    let mut betas: Vec<f64> = Vec::new();
    let (mut theta, mut residual, mut s) = (0.0, f64::INFINITY, vec![1.0]);
    let mut converged = false;
    let mut q_prev = vec![0.0; n];
    let mut q = start.clone();
    let mut w = vec![0.0; n];
    let mut beta_prev = 0.0;
    for _ in 0..max_iter.max(1) {
        let (alpha, beta) = step(&q_prev, &q, beta_prev, &mut w);
        alphas.push(alpha);
        theta = tridiagonal_max(&alphas, &betas);
        s = tridiagonal_vector(&alphas, &betas, theta);
        residual = beta * s.last().map_or(0.0, |v| v.abs());
        // An invariant subspace (β ≈ 0) is exact: its Ritz values are eigenvalues.
        if residual <= tol * theta.abs() || beta <= 1e-14 * theta.abs() {
            converged = true;
            break;
        }
        betas.push(beta);
        std::mem::swap(&mut q_prev, &mut q);
        for (qi, wi) in q.iter_mut().zip(&w) {
            *qi = wi / beta;
        }
        beta_prev = beta;
    }
    let iterations = alphas.len();

    // Second pass: the same basis again, accumulated with the Ritz coefficients.
    let mut vector = vec![0.0; n];
    let mut q_prev = vec![0.0; n];
    let mut q = start;
    let mut beta_prev = 0.0;
    for (j, sj) in s.iter().enumerate() {
        for (v, qi) in vector.iter_mut().zip(&q) {
            *v += sj * qi;
        }
        if j + 1 == s.len() {
            break;
        }
        // The same arithmetic as the first pass, so the same β and basis vector.
        let (_, beta) = step(&q_prev, &q, beta_prev, &mut w);
        std::mem::swap(&mut q_prev, &mut q);
        for (qi, wi) in q.iter_mut().zip(&w) {
            *qi = wi / beta;
        }
        beta_prev = beta;
    }
    Lanczos {
        theta,
        residual,
        iterations,
        converged,
        vector,
    }
}

/// Eigenvalues of the symmetric tridiagonal T (diagonal `a`, off-diagonal `b`) below x, by the
/// signs of its LDLᵀ pivots (Sturm).
fn count_below(a: &[f64], b: &[f64], x: f64) -> usize {
    let mut count = 0;
    let mut d = 1.0;
    for i in 0..a.len() {
        let off = if i == 0 { 0.0 } else { b[i - 1] * b[i - 1] };
        d = a[i] - x - if i == 0 { 0.0 } else { off / d };
        if d == 0.0 {
            d = -f64::EPSILON * (a[i].abs() + x.abs()).max(f64::MIN_POSITIVE);
        }
        if d < 0.0 {
            count += 1;
        }
    }
    count
}

/// The largest eigenvalue of T by bisection inside its Gershgorin interval.
fn tridiagonal_max(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    let off = |i: usize| {
        (if i > 0 { b[i - 1].abs() } else { 0.0 }) + if i < n - 1 { b[i].abs() } else { 0.0 }
    };
    let mut lo = (0..n).map(|i| a[i] - off(i)).fold(f64::INFINITY, f64::min);
    let mut hi = (0..n)
        .map(|i| a[i] + off(i))
        .fold(f64::NEG_INFINITY, f64::max);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if count_below(a, b, mid) == n {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The unit eigenvector of T for its largest eigenvalue `theta`, by inverse iteration with a
/// shift σ just above it: σI − T is then positive definite, so elimination without pivoting
/// (Thomas) is stable, and its smallest eigenvalue, 1e-10 of T's scale, makes three steps
/// plenty.
fn tridiagonal_vector(a: &[f64], b: &[f64], theta: f64) -> Vec<f64> {
    let n = a.len();
    if n == 1 {
        return vec![1.0];
    }
    let scale = a.iter().chain(b).fold(0.0f64, |m, v| m.max(v.abs()));
    let sigma = theta + 1e-10 * scale.max(f64::MIN_POSITIVE);
    let mut x = vec![1.0; n];
    for _ in 0..3 {
        x = solve_shifted(a, b, sigma, &x);
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        x.iter_mut().for_each(|v| *v /= norm);
    }
    x
}

/// Solves (σI − T)·x = rhs for a positive definite σI − T (Thomas algorithm).
fn solve_shifted(a: &[f64], b: &[f64], sigma: f64, rhs: &[f64]) -> Vec<f64> {
    let n = a.len();
    let mut d = vec![0.0; n];
    let mut y = rhs.to_vec();
    for i in 0..n {
        let mut di = sigma - a[i];
        if i > 0 {
            // Off-diagonal of σI − T is −b; the pivot update is d_i − b²/d_{i−1}.
            let l = -b[i - 1] / d[i - 1];
            di -= l * -b[i - 1];
            y[i] -= l * y[i - 1];
        }
        d[i] = di.max(f64::MIN_POSITIVE);
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut v = y[i];
        if i + 1 < n {
            v += b[i] * x[i + 1];
        }
        x[i] = v / d[i];
    }
    x
}

/// The most spheres of radius `r` that can touch one of radius `big` at once: their contact caps
/// on the big sphere, of half-angle α with sin α = r/(big + r), do not overlap, so
/// n ≤ 4π/(2π(1 − cos α)). It gives 14 for equal spheres (the truth is 12) and 4 for the
/// tetrahedral hole's ratio 0.225, where 4 is exact.
pub fn kissing_bound(big: f64, r: f64) -> usize {
    let sin = r / (big + r);
    let cos = (1.0 - sin * sin).max(0.0).sqrt();
    let n = 2.0 / (1.0 - cos);
    // Rounded down after a tolerance, so that the exact cases (2/(1 − cos) an integer in exact
    // arithmetic) are not lost to round-off.
    (n * (1.0 + 1e-12)).floor().min(1e6) as usize
}

/// The bound for the densest packing: each sphere with as many contacts as its radius admits
/// (kissing bound against the smallest partner, plus every plane it has a rule with), its mass
/// and inertia split among them, and [`element_bound`]'s argument over every contact it could
/// form; its damping ratio scaled from the stiffest damped single contact as ζ·ω_D/ω.
fn densest(input: &Input, modes: &[Mode]) -> Option<Densest> {
    let s = input.spheres;
    let nm = input.rule_index.len();
    let mut present = vec![false; nm];
    let mut r_min = vec![f64::INFINITY; nm];
    let mut r_max = vec![0.0f64; nm];
    let mut count = vec![0usize; nm];
    for sp in s {
        present[sp.material] = true;
        count[sp.material] += 1;
        r_min[sp.material] = r_min[sp.material].min(sp.radius);
        r_max[sp.material] = r_max[sp.material].max(sp.radius);
    }
    // Per material: its sphere partners (material, rule) and its plane rules.
    let partners: Vec<Vec<(usize, usize)>> = (0..nm)
        .map(|a| {
            (0..nm)
                .filter(|&b| present[b] && (a != b || count[a] > 1))
                .filter_map(|b| input.rule_index[a][b].map(|k| (b, k)))
                .collect()
        })
        .collect();
    let plane_rules: Vec<Vec<usize>> = (0..nm)
        .map(|a| {
            input
                .planes
                .iter()
                .filter_map(|p| input.rule_index[a][p.material])
                .collect()
        })
        .collect();
    let mut lambda: f64 = 0.0;
    let mut most = 0usize;
    for sp in s.iter().filter(|sp| !sp.fixed) {
        let a = sp.material;
        let r_partner = partners[a]
            .iter()
            .map(|&(b, _)| r_min[b])
            .fold(f64::INFINITY, f64::min);
        let n_spheres = if r_partner.is_finite() {
            kissing_bound(sp.radius, r_partner)
        } else {
            0
        };
        let n = n_spheres + plane_rules[a].len();
        if n == 0 {
            continue;
        }
        most = most.max(n);
        let side = Side {
            inv_m: n as f64 / sp.mass,
            inv_i: n as f64 / sp.inertia(),
            arm: sp.radius,
        };
        let kr_of = |rule: &ContactRule, r_star: f64| {
            rule.rolling.map_or(0.0, |r| {
                r.kr.unwrap_or_else(|| rule.tangential.map_or(0.0, |t| t.ks) * r_star * r_star)
            })
        };
        let ks_of = |rule: &ContactRule| rule.tangential.map_or(0.0, |t| t.ks);
        for &(b, k) in &partners[a] {
            let rule = &input.rules[k];
            // k_r = k_s·R*² grows with the partner's radius: the largest one bounds it.
            let r_star = rolling_radius(sp.radius, Some(r_max[b]));
            lambda = lambda.max(2.0 * wall_lambda(rule.kn, ks_of(rule), kr_of(rule, r_star), side));
        }
        for &k in &plane_rules[a] {
            let rule = &input.rules[k];
            let gamma = match input.conventions.wall_rolling_spin {
                WallRollingSpin::Omega => 1.0,
                // (R − δ/2)/(R − δ) at an overlap of a tenth of the radius.
                WallRollingSpin::OmegaArmRatio => 0.95 / 0.9,
            };
            let kr = kr_of(rule, sp.radius) * gamma;
            lambda = lambda.max(wall_lambda(rule.kn, ks_of(rule), kr, side));
        }
    }
    // With at most one contact per sphere the single-contact modes say it all.
    if lambda <= 0.0 || most < 2 {
        return None;
    }
    let omega = lambda.sqrt();
    // ζ of a mode grows with its frequency when the damping is proportional to the stiffness:
    // ζ_D = ζ_1·ω_D/ω_1, from the damped single contact whose ζ/ω is largest.
    let zeta = modes
        .iter()
        .filter(|m| matches!(m.kind, ModeKind::DampedNormal | ModeKind::DampedTangential))
        .map(|m| m.zeta / m.omega * omega)
        .fold(0.0, f64::max);
    Some(Densest {
        contacts_per_sphere: most,
        omega,
        zeta,
        limit: damped_bound(zeta) / omega,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::World;
    use crate::scene::{self, Setup};
    use nalgebra::DMatrix;
    use std::fmt::Write;
    use std::path::Path;

    fn setup(text: &str) -> Setup {
        scene::parse(text, Path::new("test.toml")).unwrap_or_else(|e| panic!("{e}"))
    }

    fn input(s: &Setup) -> Input<'_> {
        Input {
            spheres: &s.spheres,
            planes: &s.planes,
            rules: &s.rules,
            rule_index: &s.rule_index,
            conventions: s.conventions,
            classes: &[],
        }
    }

    /// The spectral radius of the one-dof step matrix of `damped_bound`'s derivation.
    fn spectral_radius(a: f64, zeta: f64) -> f64 {
        let tr = 2.0 - a * a - 2.0 * zeta * a;
        let det = 1.0 - 2.0 * zeta * a;
        let disc = tr * tr - 4.0 * det;
        if disc >= 0.0 {
            let s = disc.sqrt();
            (0.5 * (tr + s)).abs().max((0.5 * (tr - s)).abs())
        } else {
            det.abs().sqrt()
        }
    }

    #[test]
    fn damped_bound_is_where_the_step_matrix_leaves_the_unit_circle() {
        assert_eq!(damped_bound(0.0), 2.0);
        assert!((damped_bound(0.999) - 0.829).abs() < 5e-4);
        for zeta in [0.0, 0.01, 0.05, 0.3, 0.5, 0.7, 0.9, 0.999] {
            // Bisection on a for the spectral radius crossing 1.
            let (mut lo, mut hi) = (1e-3, 2.5);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if spectral_radius(mid, zeta) <= 1.0 + 1e-15 {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let formula = 2.0 * ((1.0 + zeta * zeta).sqrt() - zeta);
            assert!(
                (lo - damped_bound(zeta)).abs() < 1e-7
                    && (formula - damped_bound(zeta)).abs() < 1e-12,
                "ζ = {zeta}: bisected {lo}, formula {}",
                damped_bound(zeta)
            );
        }
    }

    /// A ball resting on a plane at its static overlap, nudged by 1e-6 of it: one persistent
    /// spring–dashpot (no clamp, so the contact stays linear) integrated by the core.
    fn resting_ball(zeta: f64) -> (Setup, f64, f64) {
        let text = format!(
            r#"
version = 1
name = "one-contact"
gravity = [0.0, 0.0, -9.81]
[time]
dt = 1e-6
duration = 1.0
[checks]
initial_overlap_tolerance = 0.01
[[materials]]
name = "ball"
density = 2600.0
[[materials]]
name = "wall"
[[contacts]]
between = ["ball", "wall"]
normal = {{ model = "linear", kn = 1e7 }}
damping = {{ model = "ratio", zeta = {zeta} }}
no_tension = false
[[spheres]]
name = "ball"
material = "ball"
radius = 0.5
position = [0.0, 0.0, {z}]
[[planes]]
name = "floor"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"#,
            z = 0.5 - 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.125 * 9.81 / 1e7 * (1.0 - 1e-6)
        );
        let s = setup(&text);
        let m = s.spheres[0].mass;
        let z_rest = 0.5 - m * 9.81 / 1e7;
        (s, (1e7 / m).sqrt(), z_rest)
    }

    /// The largest |z − z_rest| over `steps`, over the initial offset. Velocity Verlet without
    /// damping conserves ½v² + ½ω²x²(1 − (ω·dt/2)²), so from rest at the offset |x| never
    /// exceeds it below the bound; a dashpot only shrinks it.
    fn growth(s: &Setup, dt: f64, z_rest: f64, steps: usize) -> f64 {
        let mut s = s.clone();
        s.dt = dt;
        let x0 = (s.spheres[0].position.z - z_rest).abs();
        let mut w = World::new(&s).unwrap();
        let mut max = 0.0f64;
        for _ in 0..steps {
            if w.step().is_err() {
                return f64::INFINITY;
            }
            max = max.max((w.sphere(0).position.z - z_rest).abs());
        }
        max / x0
    }

    /// The core's own integrator on one spring–dashpot, 0.2 % on either side of the bound:
    /// bounded by its start below it, grown a thousandfold above it, for damping ratios from 0
    /// to 0.999.
    #[test]
    fn damped_bound_matches_the_core_integrator() {
        for zeta in [0.0, 0.05, 0.3, 0.7, 0.999] {
            let (s, omega, z_rest) = resting_ball(zeta);
            let limit = damped_bound(zeta) / omega;
            let below = growth(&s, limit * (1.0 - 2e-3), z_rest, 20_000);
            let above = growth(&s, limit * (1.0 + 2e-3), z_rest, 20_000);
            eprintln!(
                "ζ = {zeta}: dt·ω < {:.6}; largest |z − z_rest| over its start: {below:.6} at \
                 −0.2 %, {above:.3e} at +0.2 %",
                damped_bound(zeta)
            );
            // Round-off of positions near 0.5 m (1e-16) against the 1.3e-9 m offset: 1e-5.
            assert!(
                below <= 1.0 + 1e-4,
                "ζ = {zeta}: grows below the bound ({below})"
            );
            assert!(
                above >= 1e3,
                "ζ = {zeta}: bounded above the bound ({above})"
            );
        }
    }

    /// Each single-contact mode against its closed form: a ball on a plane and a pair of
    /// equal balls under one rule with every slot on.
    #[test]
    fn single_contact_modes_match_their_closed_forms() {
        let (kn, ks, cs, zeta, r) = (1e7, 2e6, 300.0, 0.2, 0.5);
        let rule = format!(
            "normal = {{ model = \"linear\", kn = {kn:?} }}\n\
             damping = {{ model = \"ratio\", zeta = {zeta:?} }}\n\
             tangential = {{ model = \"spring\", ks = {ks:?}, cs = {cs:?}, mu = 0.5 }}\n\
             rolling = {{ model = \"spring-slider\", mu_r = 0.1 }}"
        );
        let omega = |s: &Setup, k: ModeKind| {
            let m = s.stability.modes.iter().find(|m| m.kind == k);
            m.unwrap_or_else(|| panic!("no {k:?}")).clone()
        };
        let close = |a: f64, b: f64, what: &str| {
            assert!((a / b - 1.0).abs() < 1e-12, "{what}: {a} vs {b}");
        };
        // A ball on a plane: m* = m, R* = R, k_r = k_s·R².
        let plane = setup(&packing(
            &[(V3::new(0.0, 0.0, 2.0), r, false)],
            &[(0.0, 1.0)],
            &rule,
            "",
        ));
        let m = plane.spheres[0].mass;
        close(
            omega(&plane, ModeKind::Normal).omega,
            (kn / m).sqrt(),
            "normal",
        );
        close(
            omega(&plane, ModeKind::Tangential).omega,
            (3.5 * ks / m).sqrt(),
            "tangential",
        );
        close(
            omega(&plane, ModeKind::Rolling).omega,
            (ks * r * r / (0.4 * m * r * r)).sqrt(),
            "rolling",
        );
        // In (u, R·θ): M = diag(m, 2/5·m), K = k_s·[[1, 1], [1, 2]]: λ = (k_s/m)·(3 + √6.5).
        close(
            omega(&plane, ModeKind::TangentialRolling).omega,
            (ks / m * (3.0 + 6.5f64.sqrt())).sqrt(),
            "tangential + rolling",
        );
        let d = omega(&plane, ModeKind::DampedNormal);
        close(d.zeta, zeta, "ζ");
        close(
            d.limit,
            damped_bound(zeta) / (kn / m).sqrt(),
            "damped normal",
        );
        let t = omega(&plane, ModeKind::DampedTangential);
        close(t.zeta, cs / (2.0 * (ks * 2.0 / 7.0 * m).sqrt()), "ζ_t");
        close(
            plane.dt_critical,
            2.0 / (3.5 * ks / m).max(kn / m).sqrt(),
            "critical",
        );
        // Two equal balls: m* = m/2, R* = R/2; the coupled mode only repeats the tangential one.
        let pair = setup(&packing(
            &[
                (V3::new(0.0, 0.0, 2.0), r, false),
                (V3::new(0.0, 0.0, 4.0), r, false),
            ],
            &[],
            &rule,
            "",
        ));
        let ms = 0.5 * m;
        close(
            omega(&pair, ModeKind::Normal).omega,
            (kn / ms).sqrt(),
            "pair normal",
        );
        close(
            omega(&pair, ModeKind::Tangential).omega,
            (3.5 * ks / ms).sqrt(),
            "pair tangential",
        );
        let kr = ks * 0.25 * r * r;
        close(
            omega(&pair, ModeKind::Rolling).omega,
            (kr / (0.4 * ms * r * r)).sqrt(),
            "pair rolling",
        );
        assert!(
            (omega(&pair, ModeKind::TangentialRolling).omega
                / omega(&pair, ModeKind::Tangential).omega
                - 1.0)
                .abs()
                < 1e-9
        );
        assert_eq!(
            pair.stability.binding().unwrap().kind,
            ModeKind::DampedNormal
        );
    }

    #[test]
    fn kissing_bound_of_equal_spheres_and_of_the_tetrahedral_hole() {
        assert_eq!(kissing_bound(1.0, 1.0), 14);
        assert_eq!(kissing_bound(0.2247, 1.0), 4);
        assert!(kissing_bound(1.0, 0.6) > 14);
    }

    /// The tridiagonal eigensolver against nalgebra's on random matrices.
    #[test]
    fn tridiagonal_largest_eigenvalue_and_vector() {
        let mut rng = SplitMix64::new(5);
        for n in [1, 2, 3, 10, 40] {
            let a: Vec<f64> = (0..n).map(|_| rng.next_f64() * 10.0 - 3.0).collect();
            let b: Vec<f64> = (0..n.max(1) - 1)
                .map(|_| rng.next_f64() * 4.0 - 2.0)
                .collect();
            let t = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    a[i]
                } else if i + 1 == j {
                    b[i]
                } else if j + 1 == i {
                    b[j]
                } else {
                    0.0
                }
            });
            let dense = SymmetricEigen::new(t.clone()).eigenvalues.max();
            let theta = tridiagonal_max(&a, &b);
            assert!(
                (theta - dense).abs() < 1e-12 * dense.abs().max(1.0),
                "n = {n}"
            );
            let s = nalgebra::DVector::from_vec(tridiagonal_vector(&a, &b, theta));
            let r = (&t * &s - &s * theta).norm();
            assert!(r < 1e-9 * theta.abs().max(1.0), "n = {n}: residual {r:e}");
        }
    }

    /// A scene of explicit spheres (position, radius, fixed) and z-planes under one rule.
    fn packing(
        spheres: &[(V3, f64, bool)],
        planes: &[(f64, f64)],
        rule: &str,
        extra: &str,
    ) -> String {
        let mut t = format!(
            "version = 1\nname = \"p\"\n[time]\ndt = 1e-7\nduration = 1e-6\n{extra}\n\
             [checks]\ninitial_overlap_tolerance = 0.49\n\
             [[materials]]\nname = \"g\"\ndensity = 2600.0\n[[materials]]\nname = \"w\"\n\
             [[contacts]]\nbetween = [\"g\", \"g\"]\n{rule}\n\
             [[contacts]]\nbetween = [\"g\", \"w\"]\n{rule}\n"
        );
        for (p, r, fixed) in spheres {
            writeln!(
                t,
                "[[spheres]]\nmaterial = \"g\"\nradius = {r:?}\nposition = [{:?}, {:?}, {:?}]\nfixed = {fixed}",
                p.x, p.y, p.z
            )
            .unwrap();
        }
        for (i, (z, nz)) in planes.iter().enumerate() {
            writeln!(
                t,
                "[[planes]]\nname = \"p{i}\"\nmaterial = \"w\"\npoint = [0.0, 0.0, {z:?}]\nnormal = [0.0, 0.0, {nz:?}]"
            )
            .unwrap();
        }
        t
    }

    /// The assembled operator as a dense matrix, column by column.
    fn dense(links: &[Link], scale: &[(f64, f64)]) -> DMatrix<f64> {
        let n = 6 * scale.len();
        let mut m = DMatrix::zeros(n, n);
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
        for j in 0..n {
            e[j] = 1.0;
            apply(links, scale, &e, &mut col, false);
            e[j] = 0.0;
            for i in 0..n {
                m[(i, j)] = col[i];
            }
        }
        m
    }

    /// Lanczos' θ + residual against a dense eigensolver on 200 seeded random packings (8–60
    /// spheres, jittered, radii 0.4–0.6 m, some fixed, a floor and a ceiling, every slot on in
    /// some), and the element and densest-packing bounds above the dense λ_max.
    #[test]
    fn lanczos_matches_a_dense_eigensolver() {
        let rules = [
            "normal = { model = \"linear\", kn = 1e7 }",
            "normal = { model = \"linear\", kn = 1e7 }\ntangential = { model = \"spring\", ks = 2.5e6, mu = 0.5 }",
            "normal = { model = \"linear\", kn = 1e7 }\ndamping = { model = \"ratio\", zeta = 0.3 }\ntangential = { model = \"spring\", ks = 8e6, cs = 100.0, mu = 0.5 }\nrolling = { model = \"spring-slider\", mu_r = 0.1 }",
            "normal = { model = \"linear\", kn = 1e7 }\ntangential = { model = \"spring\", ks = 2e6, mu = 0.5 }\nrolling = { model = \"spring-slider\", kr = 3e6, mu_r = 0.1 }",
        ];
        let conventions = [
            "",
            "[conventions]\nwall_torque_arm = \"r-minus-delta\"\nwall_rolling_spin = \"omega-arm-ratio\"",
        ];
        let mut rng = SplitMix64::new(13);
        // (λ_max − θ)/λ_max and (λ_max − θ − residual)/λ_max, their largest over the trials.
        let mut ritz_short = f64::NEG_INFINITY;
        let mut worst_short = f64::NEG_INFINITY;
        let mut worst_gap = f64::INFINITY;
        let mut max_iter = 0;
        for trial in 0..200 {
            let (nx, ny, nz) = (
                2 + (rng.next_u64() % 3) as usize,
                2 + (rng.next_u64() % 3) as usize,
                2 + (rng.next_u64() % 4) as usize,
            );
            let mut spheres = Vec::new();
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let jitter = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64())
                            .map(|v| (v - 0.5) * 0.1);
                        let p = V3::new(i as f64, j as f64, 0.55 + k as f64) + jitter;
                        let r = 0.4 + 0.2 * rng.next_f64();
                        spheres.push((p, r, rng.next_f64() < 0.05));
                    }
                }
            }
            let planes = [(0.0, 1.0), (nz as f64 + 0.1, -1.0)];
            let rule = rules[trial % rules.len()];
            let text = packing(&spheres, &planes, rule, conventions[(trial / 4) % 2]);
            let s = setup(&text);
            let inp = input(&s);
            let (links, owner) = links_at_t0(&inp);
            if owner.is_empty() {
                continue;
            }
            let scale: Vec<(f64, f64)> = owner
                .iter()
                .map(|&i| {
                    (
                        1.0 / s.spheres[i].mass.sqrt(),
                        1.0 / s.spheres[i].inertia().sqrt(),
                    )
                })
                .collect();
            let m = dense(&links, &scale);
            let asym = (&m - m.transpose()).abs().max();
            assert!(asym <= 1e-9 * m.abs().max(), "trial {trial}: not symmetric");
            let exact = SymmetricEigen::new(m).eigenvalues.max();
            let op = |y: &[f64], out: &mut [f64]| apply(&links, &scale, y, out, false);
            let l = lanczos(
                6 * owner.len(),
                op,
                LANCZOS_TOLERANCE,
                LANCZOS_MAX_ITERATIONS,
            );
            assert!(
                l.converged,
                "trial {trial}: not converged in {}",
                l.iterations
            );
            max_iter = max_iter.max(l.iterations);
            assert!(
                l.theta <= exact * (1.0 + 1e-12),
                "trial {trial}: Ritz value above λ_max"
            );
            ritz_short = ritz_short.max((exact - l.theta) / exact);
            worst_short = worst_short.max((exact - (l.theta + l.residual)) / exact);
            let upper = element_bound(&links, &owner, &s.spheres);
            worst_gap = worst_gap.min(upper / exact);
            assert!(
                upper >= exact * (1.0 - 1e-12),
                "trial {trial}: element bound below λ_max"
            );
            let st = &s.stability;
            let d = st.densest.as_ref().expect("several contacts per sphere");
            assert!(
                d.omega * d.omega >= exact * (1.0 - 1e-12),
                "trial {trial}: densest bound below λ_max"
            );
        }
        eprintln!(
            "Lanczos: θ at most {ritz_short:.2e} below λ_max, θ + residual at most \
             {worst_short:.2e} below it (relative; negative: above), ≤ {max_iter} iterations; \
             element bound ≥ {worst_gap:.3} × λ_max"
        );
        assert!(worst_short < 0.1 * ASSEMBLED_MARGIN, "{worst_short:e}");
    }

    /// A simple-cubic lattice of L³ spheres between six walls, every contact compressed by
    /// 2e-4 of the radius (a static equilibrium, so the dynamics is the linear one), started with
    /// random velocities of 1e-9 m/s.
    fn lattice(l: usize, rule: &str) -> Setup {
        lattice_with(l, rule, 1e-4, 1e-9)
    }

    /// [`lattice`] with overlap `d0` and random velocities up to `v0`.
    fn lattice_with(l: usize, rule: &str, d0: f64, v0: f64) -> Setup {
        let r = 0.5;
        let s = 2.0 * r - d0;
        let first = r - d0;
        let far = first + (l - 1) as f64 * s + r - d0;
        let mut rng = SplitMix64::new(21);
        let mut t = format!(
            "version = 1\nname = \"lattice\"\n[time]\ndt = 1e-6\nduration = 1.0\n\
             [checks]\ninitial_overlap_tolerance = 0.01\n\
             [[materials]]\nname = \"g\"\ndensity = 2600.0\n[[materials]]\nname = \"w\"\n\
             [[contacts]]\nbetween = [\"g\", \"g\"]\n{rule}\n\
             [[contacts]]\nbetween = [\"g\", \"w\"]\n{rule}\n"
        );
        for k in 0..l {
            for j in 0..l {
                for i in 0..l {
                    let v: Vec<f64> = (0..3).map(|_| (rng.next_f64() - 0.5) * 2.0 * v0).collect();
                    writeln!(
                        t,
                        "[[spheres]]\nmaterial = \"g\"\nradius = {r:?}\n\
                         position = [{:?}, {:?}, {:?}]\nvelocity = [{:?}, {:?}, {:?}]",
                        first + i as f64 * s,
                        first + j as f64 * s,
                        first + k as f64 * s,
                        v[0],
                        v[1],
                        v[2]
                    )
                    .unwrap();
                }
            }
        }
        for (axis, n) in [(0, 1.0), (1, 1.0), (2, 1.0)] {
            for (side, at) in [(0, 0.0), (1, far)] {
                let mut p = [0.0; 3];
                p[axis] = at;
                let mut nv = [0.0; 3];
                nv[axis] = if side == 0 { n } else { -n };
                writeln!(
                    t,
                    "[[planes]]\nname = \"w{axis}{side}\"\nmaterial = \"w\"\n\
                     point = [{:?}, {:?}, {:?}]\nnormal = [{:?}, {:?}, {:?}]",
                    p[0], p[1], p[2], nv[0], nv[1], nv[2]
                )
                .unwrap();
            }
        }
        setup(&t)
    }

    /// Whether the kinetic energy exceeds a million times its start within `steps`. Below the
    /// limit the energy only moves between modes (velocity Verlet's swing in the top mode,
    /// which holds a small share of it, is bounded); above it the top mode grows until the
    /// contacts open, at 1e14 times the start.
    fn grows(s: &Setup, dt: f64, steps: usize) -> bool {
        let mut s = s.clone();
        s.dt = dt;
        let mut w = World::new(&s).unwrap();
        let kin = |w: &mut World| {
            let e = w.energy();
            e.kin_trans + e.kin_rot
        };
        let k0 = kin(&mut w);
        for _ in 0..steps {
            if w.step().is_err() {
                return true;
            }
            // A NaN energy is growth too.
            let k = kin(&mut w);
            if k.is_nan() || k > 1e6 * k0 {
                return true;
            }
        }
        false
    }

    /// The smallest dt/critical at which the lattice's energy grows, bisected to 1e-5.
    fn bisect(s: &Setup, steps: usize) -> f64 {
        let (mut lo, mut hi) = (0.3, 1.0);
        while hi - lo > 1e-5 {
            let mid = 0.5 * (lo + hi);
            if grows(s, mid * s.dt_critical, steps) {
                hi = mid
            } else {
                lo = mid
            }
        }
        0.5 * (lo + hi)
    }

    /// The simple-cubic lattice's assembled estimate against the core: the frictionless one
    /// has the chain's exact ω² = (4k/m)·sin²(Lπ/(2(L+1))) (0.7071 of the single-contact step
    /// as L grows), and the estimate sits within its margin below the bisected instability;
    /// with friction and rolling springs, and with a dashpot, the same within 1 %.
    #[test]
    fn lattice_coordination_matches_the_bisected_instability() {
        let l = 6;
        let frictionless = "normal = { model = \"linear\", kn = 1e7 }";
        let s = lattice(l, frictionless);
        let co = s
            .stability
            .modes
            .iter()
            .find(|m| m.kind == ModeKind::Coordination)
            .unwrap();
        let m = s.spheres[0].mass;
        let chain = (4.0 * 1e7 / m).sqrt()
            * (l as f64 * std::f64::consts::PI / (2.0 * (l + 1) as f64)).sin();
        let estimate = co.limit / s.dt_critical;
        let exact = 2.0 / chain / s.dt_critical;
        let measured = bisect(&s, 3000);
        eprintln!(
            "frictionless L = {l}: assembled {estimate:.5}, chain exact {exact:.5}, bisected \
             {measured:.5} of the single-contact step (∞ lattice: {:.5})",
            0.5f64.sqrt()
        );
        assert!(
            (estimate / exact - 1.0).abs() < ASSEMBLED_MARGIN,
            "{estimate} vs {exact}"
        );
        assert!(estimate <= measured && measured <= estimate * (1.0 + 2e-3));
        assert_eq!(s.stability.binding().unwrap().kind, ModeKind::Coordination);

        for (what, rule) in [
            (
                "friction + rolling",
                "normal = { model = \"linear\", kn = 1e7 }\ntangential = { model = \"spring\", ks = 2.5e6, mu = 1e3 }\nrolling = { model = \"spring-slider\", mu_r = 1e3 }",
            ),
            (
                "ζ = 0.3",
                "normal = { model = \"linear\", kn = 1e7 }\ndamping = { model = \"ratio\", zeta = 0.3 }\nno_tension = false",
            ),
        ] {
            let s = lattice(l, rule);
            let b = s.stability.binding().unwrap();
            let estimate = s.stability.stable_step() / s.dt_critical;
            let measured = bisect(&s, 3000);
            eprintln!(
                "{what} L = {l}: binding {} ({}), estimate {estimate:.5}, bisected {measured:.5} \
                 of the single-contact step",
                b.kind.name(),
                b.bound_text()
            );
            assert!(
                (measured / estimate - 1.0).abs() < 1e-2,
                "{what}: {estimate} vs {measured}"
            );
        }
    }

    /// What the stable step does not cover: the same lattice touching (no preload) with random
    /// velocities of 1e-3 m/s, whose contacts open and close every few steps. Each start or end
    /// inside a step changes the energy by k·v²·dt²·φ(1−φ)/2 (φ its sub-step phase, docs/cases.md's
    /// stack9), in proportion to the energy, and here the changes add up to a gain that grows
    /// with (ω·dt)²: over 3000 steps ×1.00 at 0.05 of the single-contact step, ×1.01 at 0.1,
    /// ×1.41 at 0.3, ×3.1 at 0.4, ×14 at 0.5 and ×10¹¹ at 0.6 (0.83 of this lattice's stable
    /// step). A run-time energy guard is what stops such a run; here the two ends are pinned.
    #[test]
    fn chattering_contacts_gain_energy_below_the_stable_step() {
        let s = lattice_with(6, "normal = { model = \"linear\", kn = 1e7 }", 0.0, 1e-3);
        let gain = |f: f64| {
            let mut s = s.clone();
            s.dt = f * s.dt_critical;
            let mut w = World::new(&s).unwrap();
            let e0 = w.energy().total();
            for _ in 0..3000 {
                if w.step().is_err() {
                    return f64::INFINITY;
                }
            }
            w.energy().total() / e0
        };
        let stable = s.stability.stable_step() / s.dt_critical;
        let (low, high) = (gain(0.1), gain(0.6));
        eprintln!(
            "touching lattice: ×{low:.3} at 0.1, ×{high:.2e} at 0.6 (stable step {stable:.4})"
        );
        assert!(low < 1.05, "{low}");
        assert!(high > 1e6 && 0.6 < stable, "{high}");
    }
}
