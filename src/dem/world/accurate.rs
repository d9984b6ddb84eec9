//! The accurate scheme's law: the dashpots on the predicted synchronous velocity and the
//! in-step corrections of the trapezoid, with the kicks they add.

use super::*;

/// a·x + b·y on each part of a force-and-torques triple.
pub(super) fn combine(a: f64, x: &Kick, b: f64, y: &Kick) -> Kick {
    Kick {
        force_b: a * x.force_b + b * y.force_b,
        torque_a: a * x.torque_a + b * y.torque_a,
        torque_b: a * x.torque_b + b * y.torque_b,
    }
}

pub(super) fn kick_of(r: &Response) -> Kick {
    Kick {
        force_b: r.force_b,
        torque_a: r.torque_a,
        torque_b: r.torque_b,
    }
}

/// Adds a contact's correction to its bodies' (a plane's goes nowhere; a receives −force_b).
pub(super) fn add_kick(
    force: &mut [V3],
    torque: &mut [V3],
    wall: bool,
    a: usize,
    b: usize,
    k: &Kick,
) {
    force[b] += k.force_b;
    torque[b] += k.torque_b;
    if !wall {
        force[a] -= k.force_b;
        torque[a] += k.torque_a;
    }
}

/// The half-step approach speed δ̇ and tangential slip rate: the rates that move the positions,
/// against which the dissipated work is booked.
pub(super) fn rates(g: &Geometry, k: &Kinematics) -> (f64, V3) {
    let dd = -k.v_rel.dot(&g.n);
    (dd, k.v_rel - g.n * k.v_rel.dot(&g.n))
}

pub(super) fn tangential_part(k: &Kick, n: V3) -> V3 {
    k.force_b - n * k.force_b.dot(&n)
}

/// The law under the accurate scheme: the dashpots on the predicted synchronous velocity (in
/// `k.v_damp`), and the trapezoid of the step corrected when the contact started inside it, or
/// the no-tension clamp released or re-engaged inside it; the correction is returned beside the response
/// (closing half kick only) and its dissipated work in `r.energy`.
pub(super) fn evaluate_accurate(
    c: &mut Contact,
    g: &Geometry,
    k: &Kinematics,
    ctx: &StepContext,
) -> Response {
    let p = c.params;
    let (dd, vt) = rates(g, k);
    let dd_sync = -k.v_damp.dot(&g.n);
    let prev = c.edge.as_deref().copied().unwrap_or_default();
    let h = 0.5 * ctx.dt;
    let (mut r, kick, kick_dash) = if prev.fresh {
        // The gap closed at t_n + φ·dt: the bodies drifted at the half-step velocity, so the
        // contact has existed for s = 1 − φ = δ_{n+1}/(δ̇·dt) of the step. Its springs load
        // over that time only; its force rose from R_c (at δ = 0: the dashpot alone) to
        // R_{n+1}, ∫ = s·dt/2·(R_c + R_{n+1}), where the trapezoid gives dt/2·(0 + R_{n+1}).
        let s = if dd > 0.0 {
            (g.delta / (dd * ctx.dt)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let ctx_s = StepContext {
            dt: s * ctx.dt,
            ..*ctx
        };
        let r = law::evaluate(g, k, &p, &mut c.history, &ctx_s);
        let g0 = Geometry { delta: 0.0, ..*g };
        let mut h0 = History::new(&p, g.n);
        let ctx0 = StepContext {
            update_history: false,
            work_dt: 0.0,
            ..*ctx
        };
        let rc = law::evaluate(&g0, k, &p, &mut h0, &ctx0);
        let kick = combine(s, &kick_of(&rc), s - 1.0, &kick_of(&r));
        let diss = r.fn_ - p.kn * g.delta;
        (r, kick, s * (rc.fn_ + diss) - diss)
    } else {
        let r = law::evaluate(g, k, &p, &mut c.history, ctx);
        let f_free = p.kn * g.delta + p.cn.unwrap_or(0.0) * dd_sync;
        if p.no_tension && ctx.work_dt > 0.0 && (prev.f_free > 0.0) != (f_free > 0.0) {
            // The clamp released (or re-engaged) at φ of the step, where k_n·δ + c_n·δ̇ crossed
            // zero; there the force is zero and the dashpot holds −k_n·δ_e.
            let phi = (prev.f_free / (prev.f_free - f_free)).clamp(0.0, 1.0);
            let delta_e = prev.delta + phi * (g.delta - prev.delta);
            let d_e = -p.kn * delta_e;
            let diss = r.fn_ - p.kn * g.delta;
            // Over the part of the step the clamp holds, the force is zero but the dashpot's
            // share is still −k_n·δ (it eats the spring, which the accounting books as
            // dissipated), so both parts of the step enter the dashpot's sum; the total force
            // is zero on the clamped part (R_e = 0 at the switch).
            let now = kick_of(&r);
            let kick = combine(phi - 1.0, &prev.r, -phi, &now);
            let exact = phi * (prev.diss + d_e) + (1.0 - phi) * (d_e + diss);
            (r, kick, exact - (prev.diss + diss))
        } else {
            (r, Kick::default(), 0.0)
        }
    };
    if ctx.work_dt > 0.0 {
        r.energy.diss_normal += h * kick_dash * dd;
        if p.tangential.is_some() {
            r.energy.diss_tangential_slip -= h * tangential_part(&kick, g.n).dot(&vt);
        }
        if p.cn.is_some() {
            let w = h * kick.force_b.dot(&g.n) * dd;
            c.history.work += w;
            c.history.work_in += w.max(0.0);
        }
    }
    if let Some(e) = c.edge.as_deref_mut() {
        *e = Edge::of(g, &p, dd_sync, &r, kick);
    }
    r
}
