//! The reference of a Hertz normal impact (Chung & Ooi tests 1–3, docs/hertz.md): a sphere on
//! a rigid plane or two spheres head-on, no gravity, relative approach speed v.
//!
//! Elastic, it is closed-form: δ_max = (15·m*·v²/(16·E*·√R*))^{2/5} from the energy balance,
//! F_max = 4/3·E*·√R*·δ_max^{3/2}, and t_c = 2·(δ_max/v)·∫₀¹ dx/√(1 − x^{5/2}) =
//! 2·(δ_max/v)·(2/5)·B(2/5, 1/2) ≈ 2.9432·δ_max/v (Chung & Ooi quote 2.87·(m*²/(R*E*²v))^{1/5},
//! the same number). With a dashpot c_n = c·δ^{1/4} there is none, so the one-degree-of-freedom
//! equation m*·δ̈ = −k·δ^{3/2} − c·δ^{1/4}·δ̇ (clamped at f ≥ 0 under `no_tension`) is integrated
//! by RK4 at 1/200,000 of the elastic duration (under the clamp the contact ends where the force
//! does, while δ > 0, as the summaries time it): its error, O(h⁴) per unit time away from δ = 0
//! and O(h^{5/4}) at the ends where δ^{1/4} is not smooth, is below 1e-9 of every metric (the
//! elastic case run through it agrees with the closed form to 3e-11, test below).

use crate::contact::max_overlap;

/// ∫₀¹ dx/√(1 − x^{5/2}) = (2/5)·Γ(2/5)·Γ(1/2)/Γ(9/10).
pub const DURATION_INTEGRAL: f64 = 1.471_637_592_162_352_3;

/// The impulse-weighted mean overlap of an elastic Hertz impact over its largest,
/// ⟨δ⟩_J/δ_max = ∫f·δ dt/(∫f dt·δ_max) = (5/4)·∫₀¹ x^{5/2}/√(1 − x^{5/2}) dx = ½·B(7/5, 1/2):
/// where the friction impulse acts on average, and so how much shorter than R its torque arm is.
pub const IMPULSE_MEAN_OVERLAP: f64 = 0.817_576_440_090_196;

/// The metrics of one normal impact, named as the drop and collision summaries name them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    pub max_overlap: f64,
    pub peak_force: f64,
    pub contact_duration: f64,
    pub restitution: f64,
}

/// The impact of reduced mass `m`, effective radius `r`, modulus `e_star` at speed `v`, with
/// the normal dashpot c_n = `c`·δ^{1/4} (0 for none).
pub fn impact(e_star: f64, r: f64, m: f64, v: f64, c: f64, no_tension: bool) -> Impact {
    let k = 4.0 / 3.0 * e_star * r.sqrt();
    let d = max_overlap(e_star, r, m, v);
    if c == 0.0 {
        return Impact {
            max_overlap: d,
            peak_force: k * d.powf(1.5),
            contact_duration: 2.0 * DURATION_INTEGRAL * d / v,
            restitution: 1.0,
        };
    }
    let unclamped = |x: f64, u: f64| {
        let x = x.max(0.0);
        k * x * x.sqrt() + c * x.sqrt().sqrt() * u
    };
    let force = |x: f64, u: f64| {
        let f = unclamped(x, u);
        if no_tension {
            f.max(0.0)
        } else {
            f
        }
    };
    let rhs = |x: f64, u: f64| (u, -force(x, u) / m);
    let h = 2.0 * DURATION_INTEGRAL * d / v / 200_000.0;
    let (mut x, mut u, mut t) = (0.0f64, v, 0.0f64);
    let (mut x_max, mut f_max) = (0.0f64, 0.0f64);
    loop {
        let (k1x, k1u) = rhs(x, u);
        let (k2x, k2u) = rhs(x + 0.5 * h * k1x, u + 0.5 * h * k1u);
        let (k3x, k3u) = rhs(x + 0.5 * h * k2x, u + 0.5 * h * k2u);
        let (k4x, k4u) = rhs(x + h * k3x, u + h * k3u);
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let un = u + h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u);
        let (f0, f1) = (unclamped(x, u), unclamped(xn, un));
        if no_tension && t > 0.0 && f0 > 0.0 && f1 <= 0.0 {
            // The clamp takes over on the way out: from here no force acts, the sphere leaves
            // at this speed, and the contact's force (which the summaries time) has ended while
            // δ > 0. The end is placed by linear interpolation of the force within the step.
            let s = f0 / (f0 - f1);
            return Impact {
                max_overlap: x_max,
                peak_force: f_max,
                contact_duration: t + s * h,
                restitution: -(u + s * (un - u)) / v,
            };
        }
        if xn <= 0.0 {
            // The last step crosses δ = 0: the cubic Hermite interpolant's root, by bisection.
            let (x0, u0, x1, u1) = (x, u, xn, un);
            let p = |s: f64| {
                let (s2, s3) = (s * s, s * s * s);
                (2.0 * s3 - 3.0 * s2 + 1.0) * x0
                    + (s3 - 2.0 * s2 + s) * h * u0
                    + (-2.0 * s3 + 3.0 * s2) * x1
                    + (s3 - s2) * h * u1
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if p(mid) > 0.0 {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let s = 0.5 * (lo + hi);
            return Impact {
                max_overlap: x_max,
                peak_force: f_max,
                contact_duration: t + s * h,
                restitution: -(u0 + s * (u1 - u0)) / v,
            };
        }
        x = xn;
        u = un;
        t += h;
        x_max = x_max.max(x);
        f_max = f_max.max(force(x, u));
    }
}

/// The reference metrics of a Hertz scene that is one normal impact: a `drop` summary without
/// gravity (a sphere moving straight at its plane) or a `collision` summary (two spheres
/// closing along their line of centres). `None` for any other scene.
pub fn metrics(setup: &crate::scene::Setup) -> Option<std::collections::BTreeMap<String, f64>> {
    use crate::contact::{reduced_mass, rolling_radius};
    use crate::scene::ResolvedSummary;
    if setup.gravity != nalgebra::Vector3::zeros() {
        return None;
    }
    // Head-on: the relative velocity along the line of approach, nothing across it.
    let head_on = |v_rel: nalgebra::Vector3<f64>, n: nalgebra::Vector3<f64>| {
        let v = -v_rel.dot(&n);
        ((v_rel + n * v).norm() <= 1e-12 * v.abs() && v > 0.0).then_some(v)
    };
    let (rule, m, r, v, names): (_, f64, f64, f64, [&str; 4]) = match setup.summary.as_ref()? {
        ResolvedSummary::Drop { body, plane, .. } => {
            let s = &setup.spheres[setup.sphere_by_name(body)?];
            let p = setup.planes.iter().find(|p| &p.name == plane)?;
            let v = head_on(s.velocity, p.normal)?;
            let names = [
                "max_overlap_1",
                "peak_force_1",
                "contact_duration_1",
                "restitution_1",
            ];
            let m = reduced_mass(s.mass, None);
            (setup.rule(s.material, p.material)?, m, s.radius, v, names)
        }
        ResolvedSummary::Collision { a, b, .. } => {
            let (sa, sb) = (
                &setup.spheres[setup.sphere_by_name(a)?],
                &setup.spheres[setup.sphere_by_name(b)?],
            );
            let n = (sb.position - sa.position).normalize();
            let v = head_on(sb.velocity - sa.velocity, n)?;
            let names = [
                "max_overlap",
                "peak_force",
                "contact_duration",
                "restitution",
            ];
            let m = reduced_mass(sa.mass, Some(sb.mass));
            let r = rolling_radius(sa.radius, Some(sb.radius));
            (setup.rule(sa.material, sb.material)?, m, r, v, names)
        }
        ResolvedSummary::Sweep { mu, .. } => return sweep(setup, mu),
        _ => return None,
    };
    let h = rule.hertz?;
    let c = h.pair(m, r, rule.no_tension).cn.unwrap_or(0.0);
    let i = impact(h.e_star, r, m, v, c, rule.no_tension);
    Some(
        names
            .iter()
            .zip([
                i.max_overlap,
                i.peak_force,
                i.contact_duration,
                i.restitution,
            ])
            .map(|(k, x)| (k.to_string(), x))
            .collect(),
    )
}

/// The sweep summary's exact values for elastic Hertz spheres on their plane (Chung & Ooi test
/// 5): in gross sliding J_t = μ·J_n step by step, so v_t' meets the rigid-body rule exactly
/// (`sliding_rule_max_err` 0), but the friction acts at the contact point, R − δ/2 (or R − δ,
/// `wall_torque_arm`) from the centre, and the spin it gives falls short of the rigid sphere's
/// (5/2)·μ·(1 + e)·v_n by that arm's mean shortening over the impulse, a = ⟨δ⟩_J/2 (or ⟨δ⟩_J):
/// the normalised spin and ψ₂ both miss their limits by (5/2)·(1 + e)·a/R, 5·a/R at e = 1.
/// Only an undamped contact has the closed form (and e = 1 for the summary's own e).
fn sweep(
    setup: &crate::scene::Setup,
    mu: &[(String, f64)],
) -> Option<std::collections::BTreeMap<String, f64>> {
    use crate::scene::{ResolvedSummary, WallTorqueArm};
    let Some(ResolvedSummary::Sweep { plane, .. }) = setup.summary.as_ref() else {
        return None;
    };
    let p = setup.planes.iter().find(|p| &p.name == plane)?;
    let (mut count, mut miss) = (0.0, 0.0f64);
    for (body, mu) in mu {
        let s = &setup.spheres[setup.sphere_by_name(body)?];
        let h = setup.rule(s.material, p.material)?.hertz?;
        if h.zeta_n != 0.0 || h.zeta_t != 0.0 || s.spin != nalgebra::Vector3::zeros() {
            return None;
        }
        let (vt, vn) = (s.velocity.x, -s.velocity.z);
        if vn <= 0.0 || s.velocity.y != 0.0 {
            return None;
        }
        if vt > 1.1 * 3.5 * mu * 2.0 * vn {
            count += 1.0;
            let mean = IMPULSE_MEAN_OVERLAP * max_overlap(h.e_star, s.radius, s.mass, vn);
            let a = match setup.conventions.wall_torque_arm {
                WallTorqueArm::RMinusHalfDelta => 0.5 * mean,
                WallTorqueArm::RMinusDelta => mean,
            };
            miss = miss.max(5.0 * a / s.radius);
        }
    }
    let mut m = std::collections::BTreeMap::from([
        ("sliding_count".to_string(), count),
        ("sliding_rule_max_err".to_string(), 0.0),
    ]);
    if count > 0.0 {
        m.insert("sliding_spin_max_err".into(), miss);
        m.insert("sliding_psi2_max_err".into(), miss);
    }
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ⟨δ⟩_J/δ_max by quadrature, x^{5/2} = 1 − w² taking the end singularity out:
    /// (5/4)·∫₀¹ x^{5/2}/√(1 − x^{5/2}) dx = (5/4)·(4/5)·∫₀¹ (1 − w²)^{2/5} dw.
    #[test]
    fn impulse_mean_overlap_is_half_the_beta_function() {
        let n = 200_000;
        let q: f64 = (0..n)
            .map(|k| (1.0 - ((k as f64 + 0.5) / n as f64).powi(2)).powf(0.4))
            .sum::<f64>()
            / n as f64;
        // The midpoint rule errs by 3e-9 at n = 2e5 on the (1 − w)^{2/5} end.
        assert!((q - IMPULSE_MEAN_OVERLAP).abs() < 1e-8, "{q}");
    }

    /// Glass on glass, Chung & Ooi test 1 (docs/chung-ooi.md §2): 274.1 µm, 10.70 kN, 40.34 µs.
    #[test]
    fn test_one_glass_matches_the_published_hertz_values() {
        let (r, rho) = (0.01, 2800.0);
        let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let i = impact(25e9, 0.5 * r, 0.5 * m, 20.0, 0.0, true);
        assert!((i.max_overlap / 274.1e-6 - 1.0).abs() < 2e-4, "{i:?}");
        assert!((i.peak_force / 10.70e3 - 1.0).abs() < 5e-4, "{i:?}");
        assert!((i.contact_duration / 40.34e-6 - 1.0).abs() < 2e-4, "{i:?}");
    }

    /// The integrator at c → 0 against the closed form: the ODE path's own error.
    #[test]
    fn the_integrated_impact_converges_to_the_closed_form() {
        let exact = impact(1e9, 0.01, 1e-3, 1.0, 0.0, false);
        let tiny = impact(1e9, 0.01, 1e-3, 1.0, 1e-300, false);
        for (a, b) in [
            (exact.max_overlap, tiny.max_overlap),
            (exact.peak_force, tiny.peak_force),
            (exact.contact_duration, tiny.contact_duration),
            (exact.restitution, tiny.restitution),
        ] {
            assert!((a / b - 1.0).abs() < 1e-9, "{exact:?} {tiny:?}");
        }
    }
}
