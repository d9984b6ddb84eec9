//! Contact laws: one readable sequence per contact, geometry → normal → damping → clamp →
//! tangential → rolling, each slot taking explicit values from the one before.

use super::energy::ContactEnergy;
use super::model::{PairLaw, PairParams};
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

#[inline(always)]
pub fn evaluate(
    g: &Geometry,
    k: &Kinematics,
    p: &PairParams,
    h: &mut History,
    ctx: &StepContext,
) -> Response {
    if p.law == PairLaw::Hertz {
        return super::hertz::evaluate(g, k, p, h, ctx);
    }
    let n = g.n;
    let n_prev = h.n_prev;
    let mut energy = ContactEnergy::default();

    // Normal spring.
    let f_el = p.kn * g.delta;
    energy.el_normal = 0.5 * p.kn * g.delta * g.delta;

    // Damping, then the no-tension clamp; the dashpot is credited with whatever the total
    // differs from the spring, so a clamped dashpot dissipates exactly the spring force it eats.
    let delta_dot = -k.v_rel.dot(&n);
    // The previous normal force's approach speed: along its own normal, at its own contact
    // point (the same bookkeeping error as the slider's, `previous_point_velocity`).
    let v_prev = previous_point_velocity(h, g, k);
    let delta_dot_prev = -v_prev.dot(&h.n_prev);
    let mut fn_ = f_el;
    if let Some(cn) = p.cn {
        fn_ += cn * -k.v_damp.dot(&n);
    }
    // Without a dashpot f_el > 0 whenever the contact exists, so only damped contacts clamp.
    if p.no_tension && fn_ < 0.0 {
        fn_ = 0.0;
    }
    if p.cn.is_some() {
        let diss = fn_ - f_el;
        // The single-rate trapezoid plus the old end's correction, which is exactly zero when
        // the normal did not turn (a plane), so those contacts book the same bits as before.
        energy.diss_normal = 0.5 * (h.normal_diss_prev + diss) * delta_dot * ctx.work_dt
            + 0.5 * h.normal_diss_prev * (delta_dot_prev - delta_dot) * ctx.work_dt;
        h.normal_diss_prev = diss;
    }
    // The contact-gain guard judges damped contacts only (an undamped one's net work is the
    // integrator's O(dt²) error, which the energy guard watches), so only they pay for it.
    if p.cn.is_some() {
        let w = 0.5 * (h.fn_prev + fn_) * delta_dot * ctx.work_dt
            + 0.5 * h.fn_prev * (delta_dot_prev - delta_dot) * ctx.work_dt;
        h.work += w;
        h.work_in += w.max(0.0);
        h.fn_prev = fn_;
    }

    let mut force_b = n * fn_;
    let mut torque_a = V3::zeros();
    let mut torque_b = V3::zeros();

    // Tangential spring, dashpot and Coulomb slider.
    if let (Some(t), Some(th)) = (p.tangential, h.tangential.as_mut()) {
        follow_normal(th, n_prev, n, k, ctx);
        let vt = k.v_rel - n * k.v_rel.dot(&n);
        if ctx.update_history {
            th.s += vt * ctx.dt;
        }
        // Without a tangential dashpot (most scenes) its terms are zero: skip them.
        let damped = t.cs != 0.0;
        let mut dash = if damped {
            -t.cs * (k.v_damp - n * k.v_damp.dot(&n))
        } else {
            V3::zeros()
        };
        let mut ft = -t.ks * th.s + dash;
        let cap = t.mu * fn_;
        let norm = ft.norm();
        if norm > cap {
            // Sliding: the force sits on the cone, the spring holds all of it, the dashpot idles.
            ft = if norm > 0.0 { ft * (cap / norm) } else { ft };
            th.s = -ft / t.ks;
            dash = V3::zeros();
        }
        let e_new = 0.5 * t.ks * th.s.norm_squared();
        let total = spring_dissipation(th, ft, e_new, v_prev, vt, ctx.work_dt);
        let by_dashpot = if damped {
            -0.5 * (th.dash_prev.dot(&v_prev) + dash.dot(&vt)) * ctx.work_dt
        } else {
            0.0
        };
        energy.el_tangential = e_new;
        energy.diss_tangential_dashpot = by_dashpot;
        energy.diss_tangential_slip = total - by_dashpot;
        th.f_prev = ft;
        th.dash_prev = dash;
        th.e_prev = e_new;
        force_b += ft;
        torque_b += (-g.arm_b * n).cross(&ft);
        torque_a += (g.arm_a * n).cross(&(-ft));
    }

    // Rolling spring and slider (Iwashita–Oda), acting on the relative rolling of a on b.
    if let (Some(r), Some(rh)) = (p.rolling, h.rolling.as_mut()) {
        if ctx.rolling_history == RollingHistory::AsTangential {
            follow_normal(rh, n_prev, n, k, ctx);
        }
        let wr = k.w_roll - n * k.w_roll.dot(&n);
        let mut s = rh.s + wr * ctx.dt;
        let mut m = -r.kr * s;
        let cap = r.cap_arm * fn_;
        let norm = m.norm();
        if norm > cap {
            m = if norm > 0.0 { m * (cap / norm) } else { m };
            s = -m / r.kr;
        }
        if ctx.update_history {
            rh.s = s;
        }
        // The moment's work is against the bodies' actual relative spin, whatever loaded it.
        let spin = k.w_a - k.w_b;
        let e_new = 0.5 * r.kr * s.norm_squared();
        energy.el_rolling = e_new;
        energy.diss_rolling = spring_dissipation(rh, m, e_new, spin, spin, ctx.work_dt);
        rh.f_prev = m;
        rh.e_prev = e_new;
        torque_a += m;
        torque_b -= m;
    }

    h.n_prev = n;
    h.arm_a_prev = g.arm_a;
    h.arm_b_prev = g.arm_b;

    Response {
        force_b,
        torque_a,
        torque_b,
        fn_,
        overlap: 0.0,
        turn: 1.0,
        energy,
    }
}

/// The normal force's work over a contact's whole life: net and received (J).
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct LifeWork {
    pub net: f64,
    pub received: f64,
}

/// The last half of the trapezoid for a contact that has just ended, and the spring energy that
/// vanished with it; `k` are the kinematics at the step where the bodies separated.
pub fn close(
    g: &Geometry,
    k: &Kinematics,
    h: &History,
    ctx: &StepContext,
) -> (ContactEnergy, LifeWork) {
    let mut e = ContactEnergy::default();
    let v_prev = previous_point_velocity(h, g, k);
    let delta_dot = -v_prev.dot(&h.n_prev);
    let last = 0.5 * h.fn_prev * delta_dot * ctx.work_dt;
    let life = LifeWork {
        net: h.work + last,
        received: h.work_in + last.max(0.0),
    };
    e.diss_normal = 0.5 * h.normal_diss_prev * delta_dot * ctx.work_dt;
    if let Some(th) = &h.tangential {
        let total = spring_dissipation(th, V3::zeros(), 0.0, v_prev, v_prev, ctx.work_dt);
        let by_dashpot = -0.5 * th.dash_prev.dot(&v_prev) * ctx.work_dt;
        e.diss_tangential_dashpot = by_dashpot;
        e.diss_tangential_slip = total - by_dashpot;
    }
    if let Some(rh) = &h.rolling {
        let spin = k.w_a - k.w_b;
        e.diss_rolling = spring_dissipation(rh, V3::zeros(), 0.0, spin, spin, ctx.work_dt);
    }
    (e, life)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::model::Tangential;

    /// One sliding contact, two evaluations, the normal turned by θ between them: the slot's
    /// booked dissipation plus its spring energy change equals minus the work its force and
    /// torques do through the kicks, ½(P_n + P_{n+1})·dt with each P at the point and in the
    /// plane where that force acted (docs/physics.md, "Energy with friction").
    #[test]
    fn sliding_dissipation_is_the_work_of_the_kicks_across_a_turn() {
        let p = PairParams {
            law: crate::dem::model::PairLaw::Linear,
            kn: 1e7,
            cn: None,
            no_tension: true,
            tangential: Some(Tangential {
                ks: 2.857e6,
                cs: 0.0,
                mu: 0.3,
            }),
            rolling: None,
        };
        let (r, dt) = (0.5, 1e-5);
        let ctx = StepContext {
            dt,
            work_dt: dt,
            update_history: true,
            history: HistoryUpdate::Project,
            rolling_history: RollingHistory::AsTangential,
            mindlin: MindlinSpring::Total,
        };
        let geometry = |theta: f64, delta: f64| Geometry {
            n: V3::new(theta.cos(), theta.sin(), 0.0),
            delta,
            arm_a: r - 0.5 * delta,
            arm_b: r - 0.5 * delta,
        };
        // Body velocities (half-step) and spins: b approaches a fast and slides across.
        let (va, vb) = (V3::new(0.1, -0.2, 0.0), V3::new(-1.0, 3.0, 0.0));
        let (wa, wb) = (V3::new(0.0, 0.0, 0.7), V3::new(0.0, 0.0, -1.3));
        let kin = |g: &Geometry| {
            let v_rel = vb + wb.cross(&(-g.arm_b * g.n)) - va - wa.cross(&(g.arm_a * g.n));
            Kinematics {
                v_rel,
                w_a: wa,
                w_b: wb,
                w_roll: wa - wb,
                v_damp: v_rel,
            }
        };
        let mut h = History::new(&p, V3::x());
        // Loaded past the cap (k_s·|s| = 2.9e4 N > μ·f_n = 1.2e4 N): the contact slides.
        h.tangential.as_mut().unwrap().s = V3::new(0.0, 0.01, 0.0);
        let g0 = geometry(0.0, 4e-3);
        let r0 = evaluate(&g0, &kin(&g0), &p, &mut h, &ctx);
        let e0 = r0.energy.el_tangential;
        // θ = 3e-5 rad, as oblique-slide turns in one step of 1e-5 s.
        let g1 = geometry(3e-5, 4e-3 + 1e-5);
        let r1 = evaluate(&g1, &kin(&g1), &p, &mut h, &ctx);
        let power = |g: &Geometry, resp: &Response| {
            let ft = resp.force_b - g.n * resp.fn_;
            let ta = (g.arm_a * g.n).cross(&(-ft));
            let tb = (-g.arm_b * g.n).cross(&ft);
            ft.dot(&(vb - va)) + ta.dot(&wa) + tb.dot(&wb)
        };
        let work = 0.5 * (power(&g0, &r0) + power(&g1, &r1)) * dt;
        let booked = r1.energy.diss_tangential_slip + r1.energy.diss_tangential_dashpot;
        let by_hand = -work - (r1.energy.el_tangential - e0);
        assert!(
            // Round-off of a few products of 1e4 N by 1 m/s (measured equal to the last bit).
            (booked - by_hand).abs() <= 1e-12 * by_hand.abs(),
            "booked {booked:e} J, by hand {by_hand:e} J"
        );
        // The old booking projected the old force's velocity on the new plane: it missed
        // f_t,n·n_{n+1}·v_n·dt/2 ≈ |f_t|·θ·v_n·dt/2, 7e-6 of the step's dissipation here, and
        // of one sign while the spheres approach (the contact lasts 2,600 such steps).
        let ft0 = r0.force_b - g0.n * r0.fn_;
        let missed = 0.5 * ft0.dot(&g1.n) * kin(&g1).v_rel.dot(&g1.n) * dt;
        eprintln!(
            "booked {booked:e} J, by hand {by_hand:e} J, the old booking missed {missed:e} J"
        );
        assert!(
            missed.abs() > 1e-6 * by_hand.abs(),
            "{missed:e} vs {by_hand:e}"
        );
    }
}
