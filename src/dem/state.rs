//! What a contact law reads and writes, shared by the linear law ([`super::law`]) and the
//! Hertz–Mindlin law ([`super::hertz`]): the contact's geometry and kinematics, its typed
//! history, the step's conventions, the response, and the bookkeeping both laws do alike.

use super::energy::ContactEnergy;
use crate::contact::PairParams;
use crate::scene::{HistoryUpdate, MindlinSpring, RollingHistory};
use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// Where and how deep two bodies touch. `n` points from a to b; the contact point lies at
/// `x_a + arm_a·n` and `x_b − arm_b·n`.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub n: V3,
    pub delta: f64,
    pub arm_a: f64,
    pub arm_b: f64,
}

/// Velocities at the contact: `v_rel` is the contact-point velocity of b relative to a.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    pub v_rel: V3,
    pub w_a: V3,
    pub w_b: V3,
    /// The relative spin of a on b that loads the rolling spring: ω_a − ω_b, except on a plane
    /// under the `omega-arm-ratio` convention.
    pub w_roll: V3,
    /// The relative contact-point velocity the dashpots see: `v_rel` itself (the half-step
    /// velocity) under the default scheme, the predicted synchronous velocity at t_{n+1} under
    /// the accurate one (docs/physics.md, "The accurate scheme"). The springs' increments and
    /// the work bookkeeping stay on `v_rel`, the velocity that moved the positions.
    pub v_damp: V3,
}

/// A spring with a slider: its elongation, and the values of the previous step that the
/// trapezoidal work needs.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct SpringHistory {
    /// Elongation (m for the tangential spring, rad for the rolling one); force = −k·s.
    pub s: V3,
    /// Force (torque) the slot applied at the previous step.
    pub f_prev: V3,
    /// Its dashpot part.
    pub dash_prev: V3,
    /// Elastic energy at the previous step.
    pub e_prev: f64,
}

/// Typed per-contact history: a slot that is absent has none. The rolling spring's lives out of
/// line: every contact is read and written every step, and an inline empty slot would still be
/// carried through the cache by every contact of a scene without rolling resistance (most).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct History {
    /// Dissipative part of the normal force at the previous step (total minus elastic).
    pub normal_diss_prev: f64,
    /// Normal force at the previous step, and the normal force's work on the contact over its
    /// life, trapezoidal in the half-step approach speed (for a plane exactly, for a pair to the
    /// turn of the normal, the work velocity Verlet's kicks do), in all and counting only the
    /// steps that loaded it: a damped contact that ends below zero has given the bodies more
    /// than it took from them (guard `contact-gain`).
    pub fn_prev: f64,
    pub work: f64,
    pub work_in: f64,
    /// The normal and the lever arms at the previous step (the contact point is at arm_a·n
    /// from a and −arm_b·n from b): the previous forces did their work there, along the
    /// previous normal and on the previous tangent plane.
    pub n_prev: V3,
    pub arm_a_prev: f64,
    pub arm_b_prev: f64,
    pub tangential: Option<SpringHistory>,
    pub rolling: Option<Box<SpringHistory>>,
}

impl History {
    pub fn new(p: &PairParams, n: V3) -> History {
        let fresh = SpringHistory::default();
        History {
            normal_diss_prev: 0.0,
            fn_prev: 0.0,
            work: 0.0,
            work_in: 0.0,
            n_prev: n,
            arm_a_prev: 0.0,
            arm_b_prev: 0.0,
            tangential: p.tangential.map(|_| fresh),
            rolling: p.rolling.map(|_| Box::new(fresh)),
        }
    }
}

/// What a contact does to its two bodies this step.
#[derive(Debug, Default, Clone, Copy)]
pub struct Response {
    /// Force on b (a receives its opposite).
    pub force_b: V3,
    pub torque_a: V3,
    pub torque_b: V3,
    /// Normal force magnitude (≥ 0 when clamped).
    pub fn_: f64,
    /// Overlap over the smaller radius, and the cosine of the normal's turn since the previous
    /// step (1 for a new contact or a plane), for the guards; filled in by the world.
    pub overlap: f64,
    pub turn: f64,
    pub energy: ContactEnergy,
}

/// A force and torques that act in one half kick only (the accurate scheme's correction of
/// the trapezoid over a step in which a contact starts, ends, clamps or re-engages).
#[derive(Debug, Default, Clone, Copy)]
pub struct Kick {
    pub force_b: V3,
    pub torque_a: V3,
    pub torque_b: V3,
}

/// Per-step switches of the law.
#[derive(Debug, Clone, Copy)]
pub struct StepContext {
    pub dt: f64,
    /// Time over which dissipation is integrated: dt, or 0 at the set-up evaluation (no motion
    /// has happened yet).
    pub work_dt: f64,
    /// False at the set-up evaluation under the LIGGGHTS convention: the tangential increment
    /// is neither applied nor stored, the rolling increment applied but not stored (LIGGGHTS'
    /// `shearupdate = 0` guards the one; `epsd2` always adds the other, into a history that the
    /// set-up pass does not keep).
    pub update_history: bool,
    pub history: HistoryUpdate,
    pub rolling_history: RollingHistory,
    pub mindlin: MindlinSpring,
}

/// Carries a history vector from the previous normal `n_prev` into the current tangent plane.
/// (The previous normal is the contact's, [`History::n_prev`]: one copy serves both springs.)
#[inline(always)]
pub(super) fn follow_normal(
    h: &mut SpringHistory,
    n_prev: V3,
    n: V3,
    k: &Kinematics,
    ctx: &StepContext,
) {
    match ctx.history {
        HistoryUpdate::Project => h.s -= n * h.s.dot(&n),
        HistoryUpdate::Rotate => {
            // First-order rotation taking the old normal onto the new one, then the twist by
            // the mean spin about the *old* normal, as YADE's ScGeom does: measured on
            // rolling-pair, the new normal's twist leaves YADE by 5e-11 relative at step 1 (the
            // two differ wherever the normal turns about an axis with a spin component along it).
            let tilt = n_prev.cross(&n);
            h.s -= h.s.cross(&tilt);
            let twist = n_prev * (0.5 * (k.w_a + k.w_b).dot(&n_prev) * ctx.dt);
            h.s -= h.s.cross(&twist);
        }
    }
}

/// Trapezoidal dissipation of a spring–slider slot: what its work did not put into the spring.
/// Each end of the trapezoid is the power its force delivers through this step's half-step
/// velocities, which is the work the kicks do: the previous force at its own contact point
/// (`rate_prev`), the new one at the new (`rate`).
#[inline(always)]
pub(super) fn spring_dissipation(
    h: &SpringHistory,
    f_new: V3,
    e_new: f64,
    rate_prev: V3,
    rate: V3,
    work_dt: f64,
) -> f64 {
    // Written as the old single-rate trapezoid plus the old end's rate difference, so that a
    // slot whose contact point did not move (the rolling one) books the same bits as before.
    -0.5 * (h.f_prev + f_new).dot(&rate) * work_dt
        - 0.5 * h.f_prev.dot(&(rate_prev - rate)) * work_dt
        - (e_new - h.e_prev)
}

/// What a tangential spring–slider books once its force `ft` (of which `dash` is the dashpot's
/// part, zero unless `damped`) and its elongation are settled, alike in both laws: its energy
/// terms, its history for the next step, and the torques of `ft` on a and on b. `ks` is the
/// spring's stiffness at this step, `v_prev` and `vt` the rates at the previous and the new
/// contact point ([`spring_dissipation`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the slot's values, each used once; a struct would only rename them
pub(super) fn settle_tangential(
    th: &mut SpringHistory,
    ks: f64,
    ft: V3,
    (dash, damped): (V3, bool),
    (v_prev, vt): (V3, V3),
    g: &Geometry,
    work_dt: f64,
    energy: &mut ContactEnergy,
) -> (V3, V3) {
    let e_new = 0.5 * ks * th.s.norm_squared();
    let total = spring_dissipation(th, ft, e_new, v_prev, vt, work_dt);
    let by_dashpot = if damped {
        -0.5 * (th.dash_prev.dot(&v_prev) + dash.dot(&vt)) * work_dt
    } else {
        0.0
    };
    energy.el_tangential = e_new;
    energy.diss_tangential_dashpot = by_dashpot;
    energy.diss_tangential_slip = total - by_dashpot;
    th.f_prev = ft;
    th.dash_prev = dash;
    th.e_prev = e_new;
    ((g.arm_a * g.n).cross(&(-ft)), (-g.arm_b * g.n).cross(&ft))
}

/// The relative velocity of the previous step's contact point under this step's velocities:
/// the previous tangential force lies in the previous tangent plane, so projecting the
/// velocity on the new one (or moving its levers to the new overlap) drops work of order
/// |f_t|·(turn or arm change per step), O(dt²) per step and O(dt) over a contact: the energy
/// balance of a sliding contact was first order in dt until this (docs/physics.md).
#[inline(always)]
pub(super) fn previous_point_velocity(h: &History, g: &Geometry, k: &Kinematics) -> V3 {
    let (lever_a, lever_b) = (g.arm_a * g.n, -g.arm_b * g.n);
    let (prev_a, prev_b) = (h.arm_a_prev * h.n_prev, -h.arm_b_prev * h.n_prev);
    k.v_rel + k.w_b.cross(&(prev_b - lever_b)) - k.w_a.cross(&(prev_a - lever_a))
}
