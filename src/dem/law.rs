//! Contact laws: one readable sequence per contact, geometry → normal → damping → clamp →
//! tangential → rolling, each slot taking explicit values from the one before.

use super::energy::ContactEnergy;
use super::state::{follow_normal, previous_point_velocity, settle_tangential, spring_dissipation};
pub use super::state::{Geometry, History, Kick, Kinematics, Response, SpringHistory, StepContext};
use crate::contact::{PairLaw, PairParams};
use crate::scene::RollingHistory;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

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
    // The slots a contact has, as constants, for the shapes most scenes run: each is the
    // general law below with the branches it would skip at run time removed at compile time,
    // so that the loop does not carry (nor keep registers for) the absent slots' code. The
    // same operations run in the same order either way, so the results are the same bits.
    // (normal dashpot, tangential slot without its dashpot, rolling slot)
    let undamped = |t: crate::contact::Tangential| t.cs == 0.0;
    match (
        p.cn.is_some(),
        p.tangential.map(undamped),
        p.rolling.is_some(),
    ) {
        (false, None, false) => linear::<false, false, false, false>(g, k, p, h, ctx),
        (false, Some(true), false) => linear::<false, true, false, false>(g, k, p, h, ctx),
        (true, Some(true), false) => linear::<true, true, false, false>(g, k, p, h, ctx),
        _ => linear::<true, true, true, true>(g, k, p, h, ctx),
    }
}

/// The linear law. Each constant says whether the contact may have that part (the normal
/// dashpot, the tangential slot, the rolling slot, the tangential dashpot); where it may, the
/// contact's parameters decide, as they do with all four true.
#[inline(always)]
fn linear<const CN: bool, const TANGENTIAL: bool, const ROLLING: bool, const CS: bool>(
    g: &Geometry,
    k: &Kinematics,
    p: &PairParams,
    h: &mut History,
    ctx: &StepContext,
) -> Response {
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
    let cn = if CN { p.cn } else { None };
    if let Some(cn) = cn {
        fn_ += cn * -k.v_damp.dot(&n);
    }
    // Without a dashpot f_el > 0 whenever the contact exists, so only damped contacts clamp.
    if p.no_tension && fn_ < 0.0 {
        fn_ = 0.0;
    }
    if cn.is_some() {
        let diss = fn_ - f_el;
        // The single-rate trapezoid plus the old end's correction, which is exactly zero when
        // the normal did not turn (a plane), so those contacts book the same bits as before.
        energy.diss_normal = 0.5 * (h.normal_diss_prev + diss) * delta_dot * ctx.work_dt
            + 0.5 * h.normal_diss_prev * (delta_dot_prev - delta_dot) * ctx.work_dt;
        h.normal_diss_prev = diss;
    }
    // The contact-gain guard judges damped contacts only (an undamped one's net work is the
    // integrator's O(dt²) error, which the energy guard watches), so only they pay for it.
    if cn.is_some() {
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
    let tangential = if TANGENTIAL { p.tangential } else { None };
    if let (Some(t), Some(th)) = (tangential, h.tangential.as_mut()) {
        follow_normal(th, n_prev, n, k, ctx);
        let vt = k.v_rel - n * k.v_rel.dot(&n);
        if ctx.update_history {
            th.s += vt * ctx.dt;
        }
        // Without a tangential dashpot (most scenes) its terms are zero: skip them.
        let damped = CS && t.cs != 0.0;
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
        let (ta, tb) = settle_tangential(
            th,
            t.ks,
            ft,
            (dash, damped),
            (v_prev, vt),
            g,
            ctx.work_dt,
            &mut energy,
        );
        force_b += ft;
        torque_b += tb;
        torque_a += ta;
    }

    // Rolling spring and slider (Iwashita–Oda), acting on the relative rolling of a on b.
    let rolling = if ROLLING { p.rolling } else { None };
    if let (Some(r), Some(rh)) = (rolling, h.rolling.as_mut()) {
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
    use crate::contact::Tangential;
    use crate::scene::{HistoryUpdate, MindlinSpring};

    /// Every shape the dispatch specialises gives the general law's bits: the same contact, the
    /// same kinematics, 40 evaluations each (sticking, then sliding as the tangential
    /// displacement grows; the normal turning and the overlap changing every step), under both
    /// history conventions.
    #[test]
    fn specialised_shapes_are_the_general_law_bit_for_bit() {
        let tangential = Some(Tangential {
            ks: 2.5e6,
            cs: 0.0,
            mu: 0.4,
        });
        let shapes = [(None, None), (None, tangential), (Some(3.0e2), tangential)];
        for history in [HistoryUpdate::Project, HistoryUpdate::Rotate] {
            for (cn, tangential) in shapes {
                let p = PairParams {
                    law: crate::contact::PairLaw::Linear,
                    kn: 1e7,
                    cn,
                    no_tension: true,
                    tangential,
                    rolling: None,
                };
                let ctx = StepContext {
                    dt: 1e-5,
                    work_dt: 1e-5,
                    update_history: true,
                    history,
                    rolling_history: RollingHistory::AsTangential,
                    mindlin: MindlinSpring::Total,
                };
                let (mut h_fast, mut h_general) =
                    (History::new(&p, V3::x()), History::new(&p, V3::x()));
                let mut slid = false;
                for step in 0..40 {
                    let s = step as f64;
                    let theta = 1e-3 * s;
                    let delta = 1e-3 * (1.0 + 0.1 * (0.3 * s).sin());
                    let g = Geometry {
                        n: V3::new(theta.cos(), theta.sin(), 0.01 * theta),
                        delta,
                        arm_a: 0.5 - 0.5 * delta,
                        arm_b: 0.4 - 0.5 * delta,
                    };
                    let v_rel = V3::new(-0.2, 3.0 + 0.5 * s, -0.1);
                    let k = Kinematics {
                        v_rel,
                        w_a: V3::new(0.1, -0.7, 0.2),
                        w_b: V3::new(-0.3, 0.2, 1.1),
                        w_roll: V3::new(0.4, -0.9, -0.9),
                        v_damp: v_rel,
                    };
                    let fast = evaluate(&g, &k, &p, &mut h_fast, &ctx);
                    let general =
                        linear::<true, true, true, true>(&g, &k, &p, &mut h_general, &ctx);
                    let bits = |r: &Response| {
                        let e = &r.energy;
                        [r.force_b, r.torque_a, r.torque_b]
                            .iter()
                            .flat_map(|v| v.iter().copied())
                            .chain([r.fn_, e.el_normal, e.el_tangential, e.el_rolling])
                            .chain([e.diss_normal, e.diss_tangential_dashpot])
                            .chain([e.diss_tangential_slip, e.diss_rolling])
                            .map(f64::to_bits)
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(
                        bits(&fast),
                        bits(&general),
                        "{cn:?} {history:?} step {step}"
                    );
                    assert_eq!(h_fast, h_general, "{cn:?} {history:?} step {step}");
                    let ft = (fast.force_b - g.n * fast.fn_).norm();
                    slid |= ft > 0.0 && (ft - 0.4 * fast.fn_).abs() <= 1e-9 * ft;
                }
                assert_eq!(slid, tangential.is_some(), "{cn:?} {history:?}: slid");
            }
        }
    }

    /// One sliding contact, two evaluations, the normal turned by θ between them: the slot's
    /// booked dissipation plus its spring energy change equals minus the work its force and
    /// torques do through the kicks, ½(P_n + P_{n+1})·dt with each P at the point and in the
    /// plane where that force acted (docs/physics.md, "Energy with friction").
    #[test]
    fn sliding_dissipation_is_the_work_of_the_kicks_across_a_turn() {
        let p = PairParams {
            law: crate::contact::PairLaw::Linear,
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
