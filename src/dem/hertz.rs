//! Hertz–Mindlin contacts: f_n = 4/3·E*·√R*·δ^{3/2}, k_t = 8·G*·√(R*·δ), dashpots that are
//! damping ratios of the tangent stiffnesses, a Coulomb slider (docs/hertz.md).
//!
//! The law runs the linear law's sequence (geometry → normal → damping → clamp → tangential)
//! with the stiffnesses evaluated at the current overlap; the one new question, what the
//! tangential spring does when its stiffness changes without slip, is the `mindlin_spring`
//! convention, because the two engines answer it differently.

use super::energy::ContactEnergy;
use super::law::{
    follow_normal, previous_point_velocity, spring_dissipation, Geometry, History, Kinematics,
    Response, StepContext,
};
use super::model::{Damping, PairLaw, PairParams, Tangential};
use crate::scene::MindlinSpring;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// One Hertz rule: the mixed elastic constants and the damping ratios of its dashpots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    /// 1/E* = (1−ν_a²)/E_a + (1−ν_b²)/E_b; against a rigid plane only the sphere's term.
    pub e_star: f64,
    /// 1/G* = (2−ν_a)/G_a + (2−ν_b)/G_b, G = E/(2(1+ν)) (Mindlin's, as both engines mix it).
    pub g_star: f64,
    /// c_n = 2ζ_n·√(m*·S_n), S_n = dF/dδ = 2E*√(R*δ), the normal tangent stiffness.
    pub zeta_n: f64,
    /// c_t = 2ζ_t·√(m*·k_t), while the contact sticks.
    pub zeta_t: f64,
    /// Coulomb coefficient of the Mindlin slot; `None` without a tangential slot.
    pub mu: Option<f64>,
    /// Where the rule's linear stand-in was taken (`None` while no sphere can meet it).
    pub design: Option<Design>,
    /// What the scene gave for the damping, which an engine may only express in its own form.
    pub source: DampingSource,
}

/// The scene's damping slot of a Hertz rule, as written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingSource {
    None,
    /// `{ model = "restitution", e, rule = "liggghts" }`.
    LiggghtsRestitution {
        e: f64,
    },
    /// `{ model = "beta", betan, betas }`.
    Beta,
}

/// The bounds a Hertz rule is linearised at, for the stable step and the guards: the impact
/// speed, the heaviest sphere and the largest radius of its materials, and the overlap they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    pub speed: f64,
    pub mass: f64,
    pub radius: f64,
    pub overlap: f64,
}

/// One line per Hertz rule of a scene: its moduli and where it was linearised (`crossdem check`).
pub fn describe(rules: &[super::model::ContactRule]) -> Vec<String> {
    rules
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let h = r.hertz?;
            let at =
                match h.design {
                    Some(d) => format!(
                    "linearised at δ_max = {:.4e} m (impact speed ≤ {:.4e} m/s, m* ≤ {:.4e} kg, \
                     R* ≤ {:.4e} m): k_n = 2E*√(R*δ) = {:.4e} N/m{}",
                    d.overlap,
                    d.speed,
                    d.mass,
                    d.radius,
                    r.kn,
                    r.tangential
                        .map_or(String::new(), |t| format!(", k_t = 8G*√(R*δ) = {:.4e} N/m", t.ks))
                ),
                    None => "no sphere can meet it".to_string(),
                };
            Some(format!(
                "contacts[{i}]: E* = {:.6e} Pa, G* = {:.6e} Pa, ζ_n = {:.6}, ζ_t = {:.6}; {at}",
                h.e_star, h.g_star, h.zeta_n, h.zeta_t
            ))
        })
        .collect()
}

/// Both engines' mixing of two elastic materials: (E*, G*); `None` for a rigid side.
pub fn mix_elastic(a: (f64, f64), b: Option<(f64, f64)>) -> (f64, f64) {
    let shear = |(e, nu): (f64, f64)| e / (2.0 * (1.0 + nu));
    let compliance = |(e, nu): (f64, f64)| (1.0 - nu * nu) / e;
    let shear_compliance = |m: (f64, f64)| (2.0 - m.1) / shear(m);
    match b {
        Some(b) => (
            1.0 / (compliance(a) + compliance(b)),
            1.0 / (shear_compliance(a) + shear_compliance(b)),
        ),
        None => (1.0 / compliance(a), 1.0 / shear_compliance(a)),
    }
}

/// LIGGGHTS' damping ratio for a restitution coefficient e: its γ_n = −2√(5/6)·β·√(S_n·m*)
/// with β = ln e/√(ln²e + π²) is c_n = 2ζ·√(m*·S_n) with ζ = −√(5/6)·β (the same ζ for the
/// tangential dashpot, with k_t for S_n).
pub fn liggghts_zeta(e: f64) -> f64 {
    let l = e.ln();
    -(5.0f64 / 6.0).sqrt() * l / (l * l + std::f64::consts::PI.powi(2)).sqrt()
}

/// The largest overlap an elastic impact at relative normal speed v reaches, from
/// ½m*v² = 2/5·k·δ^{5/2}, k = 4/3·E*√R*.
pub fn max_overlap(e_star: f64, r_star: f64, m_star: f64, v: f64) -> f64 {
    (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4)
}

impl Hertz {
    /// The coefficients of one pair (see [`PairParams`] for what each field holds under
    /// [`PairLaw::Hertz`]), m* its reduced mass and R* its effective radius.
    pub fn pair(&self, m_eff: f64, r_eff: f64, no_tension: bool) -> PairParams {
        let sr = r_eff.sqrt();
        let sn = 2.0 * self.e_star * sr;
        let st = 8.0 * self.g_star * sr;
        PairParams {
            law: PairLaw::Hertz,
            kn: 4.0 / 3.0 * self.e_star * sr,
            cn: (self.zeta_n > 0.0).then(|| 2.0 * self.zeta_n * (m_eff * sn).sqrt()),
            no_tension,
            tangential: self.mu.map(|mu| Tangential {
                ks: st,
                cs: 2.0 * self.zeta_t * (m_eff * st).sqrt(),
                mu,
            }),
            rolling: None,
        }
    }

    /// The linear rule a Hertz rule looks like at overlap δ: the tangent stiffnesses 2E*√(R*δ)
    /// and 8G*√(R*δ), the damping ratios unchanged (they are ratios of exactly these). The
    /// stable step and the guards judge a Hertz rule by this at its largest overlap.
    pub fn linearised(
        &self,
        m_eff: f64,
        r_eff: f64,
        delta: f64,
    ) -> (f64, Damping, Option<Tangential>) {
        let s = (r_eff * delta).sqrt();
        let kn = 2.0 * self.e_star * s;
        let damping = if self.zeta_n > 0.0 {
            Damping::Ratio { zeta: self.zeta_n }
        } else {
            Damping::None
        };
        let tangential = self.mu.map(|mu| {
            let ks = 8.0 * self.g_star * s;
            Tangential {
                ks,
                cs: 2.0 * self.zeta_t * (m_eff * ks).sqrt(),
                mu,
            }
        });
        (kn, damping, tangential)
    }
}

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
        let e_new = 0.5 * ks * th.s.norm_squared();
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Glass on glass (Chung & Ooi test 1): E* = 25 GPa exactly, and the rigid-plane limit.
    #[test]
    fn mixing_gives_the_benchmark_moduli() {
        let glass = (48e9, 0.2);
        let (e, g) = mix_elastic(glass, Some(glass));
        assert!((e / 25e9 - 1.0).abs() < 1e-15, "{e}");
        let shear = 48e9 / 2.4;
        assert!((g / (shear / (2.0 * 1.8)) - 1.0).abs() < 1e-15, "{g}");
        let (e, g) = mix_elastic(glass, None);
        assert!((e / (48e9 / 0.96) - 1.0).abs() < 1e-15, "{e}");
        assert!((g / (shear / 1.8) - 1.0).abs() < 1e-15, "{g}");
    }

    /// β(e = 0.5) = ln 0.5/√(ln²0.5 + π²) = −0.21545 (docs/chung-ooi.md §8), ζ = √(5/6)·|β|.
    #[test]
    fn liggghts_ratio_of_a_half() {
        let z = liggghts_zeta(0.5);
        assert!((z / (5.0f64 / 6.0).sqrt() - 0.215_45).abs() < 5e-6, "{z}");
        assert_eq!(liggghts_zeta(1.0), 0.0);
    }
}
