//! Hertz–Mindlin contacts: f_n = 4/3·E*·√R*·δ^{3/2}, k_t = 8·G*·√(R*·δ), dashpots that are
//! damping ratios of the tangent stiffnesses, a Coulomb slider (docs/hertz.md).
//!
//! The law runs the linear law's sequence (geometry → normal → damping → clamp → tangential)
//! with the stiffnesses evaluated at the current overlap; the one new question, what the
//! tangential spring does when its stiffness changes without slip, is the `mindlin_spring`
//! convention, because the two engines answer it differently.

use super::energy::ContactEnergy;
use super::state::{
    follow_normal, previous_point_velocity, settle_tangential, Geometry, History, Kinematics,
    Response, StepContext,
};
use crate::contact::PairParams;
use crate::scene::MindlinSpring;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// The Hertz–Mindlin law; `law::evaluate` hands [`PairLaw::Hertz`] contacts here. Kept out of
/// line so that the linear law's loop does not carry its code.
#[inline(never)]
pub(super) fn evaluate(
    g: &Geometry,
    k: &Kinematics,
    p: &PairParams,
    h: &mut History,
    ctx: &StepContext,
) -> Response {
    let n = g.n;
    let n_prev = h.n_prev;
    let mut energy = ContactEnergy::default();

    // A contact exists while δ > 0; the clamp only keeps √δ real at a touching start.
    let delta = g.delta.max(0.0);
    let root = delta.sqrt();
    let quarter = root.sqrt();
    let f_el = p.kn * delta * root;
    energy.el_normal = 0.4 * f_el * delta;

    let delta_dot = -k.v_rel.dot(&n);
    let v_prev = previous_point_velocity(h, g, k);
    let delta_dot_prev = -v_prev.dot(&h.n_prev);
    let mut fn_ = f_el;
    if let Some(c) = p.cn {
        fn_ += c * quarter * -k.v_damp.dot(&n);
    }
    if p.no_tension && fn_ < 0.0 {
        fn_ = 0.0;
    }
    if p.cn.is_some() {
        // The linear law's trapezoids (law::evaluate), unchanged: they book work, whatever
        // the spring.
        let diss = fn_ - f_el;
        energy.diss_normal = 0.5 * (h.normal_diss_prev + diss) * delta_dot * ctx.work_dt
            + 0.5 * h.normal_diss_prev * (delta_dot_prev - delta_dot) * ctx.work_dt;
        h.normal_diss_prev = diss;
        let w = 0.5 * (h.fn_prev + fn_) * delta_dot * ctx.work_dt
            + 0.5 * h.fn_prev * (delta_dot_prev - delta_dot) * ctx.work_dt;
        h.work += w;
        h.work_in += w.max(0.0);
        h.fn_prev = fn_;
    }

    let mut force_b = n * fn_;
    let mut torque_a = V3::zeros();
    let mut torque_b = V3::zeros();

    if let (Some(t), Some(th)) = (p.tangential, h.tangential.as_mut()) {
        let ks = t.ks * root;
        if ctx.mindlin == MindlinSpring::Incremental {
            // The force is the history: carry it to the new stiffness, s·k_prev/k_now, with
            // k_prev = 2·E_prev/|s|² (the spring's energy at the previous step is ½k_prev|s|²).
            let s2 = th.s.norm_squared();
            if s2 > 0.0 && ks > 0.0 {
                th.s *= 2.0 * th.e_prev / (s2 * ks);
            }
        }
        follow_normal(th, n_prev, n, k, ctx);
        let vt = k.v_rel - n * k.v_rel.dot(&n);
        if ctx.update_history {
            th.s += vt * ctx.dt;
        }
        // Both engines decide sliding on the spring alone and add the dashpot only while the
        // contact sticks (LIGGGHTS `tangential_model_history.h`, YADE's Mindlin law), and
        // LIGGGHTS caps at μ·|f_n|, so a contact in its tensile tail slides under a cap too.
        let cs = t.cs * quarter;
        let damped = cs != 0.0;
        let mut ft = -ks * th.s;
        let cap = t.mu * fn_.abs();
        let norm = ft.norm();
        let mut dash = V3::zeros();
        if norm > cap {
            ft *= cap / norm;
            th.s = if ks > 0.0 { -ft / ks } else { V3::zeros() };
        } else if damped {
            dash = -cs * (k.v_damp - n * k.v_damp.dot(&n));
            ft += dash;
        }
        // What the spring's energy did that its force's work did not (the stiffness changing
        // under a held elongation or force) lands in the slip term with the slider's: the two
        // engines' springs are not potentials of δ, and the balance stays closed this way.
        let (ta, tb) = settle_tangential(
            th,
            ks,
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
