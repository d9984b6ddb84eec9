//! Validation of Hertz rules and of the elastic data they need (docs/hertz.md).
//!
//! A Hertz rule is resolved in two passes: [`rule`] mixes E* and G* and turns the damping into
//! ratios while the rules are read; [`finish`], once the bodies are known, checks which
//! materials are spheres and which are planes (a plane is rigid, so its material carries no
//! elastic data) and linearises each rule at the largest overlap the scene can reach, for the
//! stable step and the guards.

use super::bodies::{Material, Plane, ResolvedSummary, Sphere, Track};
use super::checker::{need_fields, Checker};
use super::format::{
    ContactRuleSpec, DampingSpec, Integrator, MaterialSpec, RestitutionRule, RollingSpec,
    TangentialSpec,
};
use super::text::{shown, Num};
use crate::contact::{
    liggghts_zeta, max_overlap, mix_elastic, thornton_beta, DampingSource, Hertz,
};
use crate::contact::{ContactRule, Damping};
use crate::error::SceneError;
use nalgebra::Vector3;

/// `young` and `poisson` of material `i`: both or neither.
pub(super) fn elastic(
    c: &Checker,
    i: usize,
    m: &MaterialSpec,
) -> Result<Option<(f64, f64)>, SceneError> {
    let p = format!("materials[{i}]");
    match (m.young, m.poisson) {
        (None, None) => Ok(None),
        (Some(e), Some(nu)) => {
            let e = c.positive(&format!("{p}.young"), e, "Pa")?;
            if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                return Err(c.err(
                    format!("{p}.poisson"),
                    format!(
                        "Poisson's ratio must be in (−1, 0.5) (a stable isotropic solid), got {}",
                        Num(nu)
                    ),
                ));
            }
            Ok(Some((e, nu)))
        }
        (Some(_), None) => Err(c.err(
            format!("{p}.poisson"),
            "`young` needs `poisson` too: Hertz–Mindlin mixes E/(1−ν²) and E/(2(1+ν)(2−ν))",
        )),
        (None, Some(_)) => Err(c.err(
            format!("{p}.young"),
            "`poisson` needs `young` too: Hertz–Mindlin mixes E/(1−ν²) and E/(2(1+ν)(2−ν))",
        )),
    }
}

/// A slot that only a Hertz rule has, met in a linear rule.
pub(super) fn hertz_only(c: &Checker, field: String, what: &str) -> SceneError {
    c.err(
        field,
        format!("{what} belongs to a Hertz rule: use `normal = {{ model = \"hertz\" }}`"),
    )
}

/// A Hertz rule as read; its linear stand-in (`kn`, `damping`, `tangential`) is filled in by
/// [`finish`].
pub(super) fn rule(
    c: &Checker,
    p: &str,
    r: &ContactRuleSpec,
    a: &Material,
    b: &Material,
    integrator: Integrator,
) -> Result<ContactRule, SceneError> {
    if integrator != Integrator::Default {
        return Err(c.err(
            "integrator.scheme",
            "the accurate scheme integrates the linear law exactly over a step; a Hertz rule \
             runs under `default` only",
        ));
    }
    let (e_star, g_star) = match (a.elastic, b.elastic) {
        (Some(ea), eb) => mix_elastic(ea, eb),
        (None, Some(eb)) => mix_elastic(eb, None),
        (None, None) => {
            return Err(c.err(
                format!("{p}.normal"),
                format!(
                    "a Hertz rule needs `young` and `poisson` on the sphere material(s); {} and \
                     {} have none",
                    shown(&a.name),
                    shown(&b.name)
                ),
            ))
        }
    };
    let ratio = |field: &str, z: f64| -> Result<f64, SceneError> {
        if z.is_finite() && (0.0..1.0).contains(&z) {
            Ok(z)
        } else {
            Err(c.err(
                format!("{p}.damping.{field}"),
                format!(
                    "a damping ratio must be in [0, 1) (under-damped, the regime both engines \
                     cover), got {}",
                    Num(z)
                ),
            ))
        }
    };
    let source = match r.damping {
        DampingSpec::None => DampingSource::None,
        DampingSpec::Restitution {
            e,
            rule: RestitutionRule::Liggghts,
        } => DampingSource::LiggghtsRestitution { e },
        DampingSpec::Restitution {
            e,
            rule: RestitutionRule::YadeThornton,
        } => DampingSource::YadeRestitution { e },
        _ => DampingSource::Beta,
    };
    let (zeta_n, zeta_t) =
        match r.damping {
            DampingSpec::None => (0.0, 0.0),
            DampingSpec::Restitution { e, rule } => {
                if !(e.is_finite() && e > 0.0 && e <= 1.0) {
                    return Err(c.err(
                        format!("{p}.damping.e"),
                        format!(
                            "a coefficient of restitution must be in (0, 1], got {}",
                            Num(e)
                        ),
                    ));
                }
                match rule {
                    RestitutionRule::Liggghts => {
                        let z = liggghts_zeta(e);
                        (z, z)
                    }
                    RestitutionRule::YadeThornton => {
                        let b = thornton_beta(e);
                        (ratio("e", b)?, b)
                    }
                }
            }
            DampingSpec::Beta { betan, betas } => {
                let n = ratio("betan", betan)?;
                (n, ratio("betas", betas.unwrap_or(betan))?)
            }
            DampingSpec::Ratio { .. } | DampingSpec::Absolute { .. } => return Err(c.err(
                format!("{p}.damping.model"),
                "a Hertz rule's dashpot depends on the overlap: give `restitution` (e, rule) or \
                 `beta` (betan, betas)",
            )),
        };
    let mu =
        match r.tangential {
            TangentialSpec::None => None,
            TangentialSpec::Mindlin { mu } => {
                Some(c.non_negative(&format!("{p}.tangential.mu"), mu, "")?)
            }
            TangentialSpec::Spring { .. } => return Err(c.err(
                format!("{p}.tangential.model"),
                "a Hertz rule's tangential slot is `mindlin` (k_t = 8G*√(R*δ)), not a constant \
                 spring",
            )),
        };
    if !matches!(r.rolling, RollingSpec::None) {
        return Err(c.err(
            format!("{p}.rolling"),
            "rolling resistance is not defined for Hertz rules yet; use `model = \"none\"`",
        ));
    }
    Ok(ContactRule {
        kn: 0.0,
        damping: Damping::None,
        tangential: None,
        rolling: None,
        no_tension: r.no_tension,
        hertz: Some(Hertz {
            e_star,
            g_star,
            zeta_n,
            zeta_t,
            mu,
            design: None,
            source,
        }),
    })
}

/// The fastest relative normal speed any contact of the scene can see: twice the largest body
/// speed v_max = max|v|, plus what gravity can add over the run, |g|·T (each body's speed stays
/// below its start plus |g|·T when contacts only dissipate or exchange energy, and two bodies
/// close at most at the sum). Crude on purpose: the stable step goes as v^(−1/10), so a bound
/// 10× too high costs a fifth of the step.
fn speed_bound(spheres: &[Sphere], gravity: Vector3<f64>, duration: f64) -> f64 {
    let v_max = spheres
        .iter()
        .map(|s| s.velocity.norm())
        .fold(0.0, f64::max);
    2.0 * (v_max + gravity.norm() * duration)
}

/// Checks the Hertz rules against the bodies and linearises each at the largest overlap it can
/// reach (docs/hertz.md, "Stable step"): with the heaviest sphere of its materials as m*, the
/// largest radius as R* and [`speed_bound`] as the impact speed, δ_max from the elastic energy
/// balance and k_n = 2E*√(R*δ_max), k_t = 8G*√(R*δ_max), upper bounds for every pair of the rule.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
    c: &Checker,
    rules: &mut [ContactRule],
    rule_index: &[Vec<Option<usize>>],
    materials: &[Material],
    spheres: &[Sphere],
    planes: &[Plane],
    gravity: Vector3<f64>,
    duration: f64,
) -> Result<(), SceneError> {
    if rules.iter().all(|r| r.hertz.is_none()) {
        return Ok(());
    }
    let v = speed_bound(spheres, gravity, duration);
    for (i, s) in spheres.iter().enumerate() {
        let hertz_rule = rule_index[s.material]
            .iter()
            .flatten()
            .any(|&k| rules[k].hertz.is_some());
        if hertz_rule && materials[s.material].elastic.is_none() {
            return Err(c.err(
                format!("materials[{}].young", s.material),
                format!(
                    "sphere {i} of material {} meets a Hertz rule: its material needs `young` \
                     and `poisson`",
                    shown(&materials[s.material].name)
                ),
            ));
        }
    }
    for pl in planes {
        let hertz_rule = rule_index[pl.material]
            .iter()
            .flatten()
            .any(|&k| rules[k].hertz.is_some());
        if hertz_rule && materials[pl.material].elastic.is_some() {
            return Err(c.err(
                format!("materials[{}].young", pl.material),
                format!(
                    "plane `{}` is rigid under a Hertz rule (E* and G* come from the sphere \
                     alone), so its material {} takes no `young`/`poisson`",
                    pl.name,
                    shown(&materials[pl.material].name)
                ),
            ));
        }
    }
    let pairs = rule_index.iter().enumerate().flat_map(|(a, row)| {
        row.iter()
            .enumerate()
            .filter_map(move |(b, k)| k.filter(|_| b >= a).map(|k| (a, b, k)))
    });
    for (a, b, k) in pairs {
        let Some(h) = rules[k].hertz else { continue };
        let of = |m: usize| spheres.iter().filter(move |s| s.material == m);
        let m_max = of(a).chain(of(b)).map(|s| s.mass).fold(0.0, f64::max);
        let r_max = of(a).chain(of(b)).map(|s| s.radius).fold(0.0, f64::max);
        if m_max == 0.0 || v == 0.0 {
            // No sphere of the rule, or nothing moves: keep a finite, harmless stand-in.
            rules[k].kn = f64::MIN_POSITIVE;
            continue;
        }
        let delta = max_overlap(h.e_star, r_max, m_max, v);
        let (kn, damping, tangential) = h.linearised(m_max, r_max, delta);
        rules[k].hertz = Some(Hertz {
            design: Some(crate::contact::Design {
                speed: v,
                mass: m_max,
                radius: r_max,
                overlap: delta,
            }),
            ..h
        });
        rules[k].kn = kn;
        rules[k].damping = damping;
        rules[k].tangential = tangential;
    }
    Ok(())
}

/// The `collision` summary: both bodies tracked with positions and velocities, b's contact
/// force too, each a sphere.
pub(super) fn collision(
    c: &Checker,
    names: &std::collections::HashMap<String, usize>,
    track: &[Track],
    spheres: &[Sphere],
    a: &str,
    b: &str,
) -> Result<ResolvedSummary, SceneError> {
    use super::format::Field::*;
    let motion = [X, Y, Z, Vx, Vy, Vz];
    need_fields(c, names, track, a, &motion, "summary.a")?;
    need_fields(
        c,
        names,
        track,
        b,
        &[X, Y, Z, Vx, Vy, Vz, Fx, Fy, Fz],
        "summary.b",
    )?;
    let radius = |n: &str| names.get(n).map(|&i| spheres[i].radius);
    match (radius(a), radius(b)) {
        (Some(ra), Some(rb)) => Ok(ResolvedSummary::Collision {
            a: a.to_string(),
            b: b.to_string(),
            radii: (ra, rb),
        }),
        _ => Err(c.err("summary", "a collision summary needs two named spheres")),
    }
}
