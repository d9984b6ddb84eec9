//! Exact solutions: the drop on a linear spring–dashpot wall, the Hertz normal impact, and the
//! stack's initial energy.
pub mod drop;
pub mod hertz;

use crate::engine::EngineId;
use crate::error::{Error, Result, SceneError};
use crate::scene::{ResolvedSummary, Setup};
use drop::{stack_e0, DropParams, DropSolution};
use std::collections::BTreeMap;

/// Exact metric values for a scene, where physics gives them.
pub fn metrics(setup: &Setup) -> Option<BTreeMap<String, f64>> {
    if let Some(m) = crate::analytic::hertz::metrics(setup) {
        return Some(m);
    }
    if let Ok(p) = drop_params(setup) {
        let sol = DropSolution::solve(p, setup.steps as f64 * setup.dt).ok()?;
        return Some(sol.metrics());
    }
    if let Some(ResolvedSummary::Impact { a, b }) = &setup.summary {
        let (a, b) = (setup.sphere_by_name(a)?, setup.sphere_by_name(b)?);
        let rule = setup.rule(setup.spheres[a].material, setup.spheres[b].material)?;
        // Gross sliding: the slider holds |f_t| = μ·f_n at every step.
        let mu = rule.tangential?.mu;
        return Some(BTreeMap::from([("impulse_ratio".to_string(), mu)]));
    }
    if let Some(ResolvedSummary::Rolling { body, plane }) = &setup.summary {
        return rolling_constant_torque(setup, body, plane);
    }
    if let Some(ResolvedSummary::Stack { .. }) = &setup.summary {
        let g = -setup.gravity.z;
        let m: Vec<f64> = setup.spheres.iter().map(|s| s.mass).collect();
        let z: Vec<f64> = setup.spheres.iter().map(|s| s.position.z).collect();
        return Some(BTreeMap::from([("e0".to_string(), stack_e0(&m, &z, g))]));
    }
    None
}

/// A sphere rolling on a plane at its static overlap δs, the rolling moment at its cap
/// μ_r·R·m·g throughout: rolling without slip about the contact point at r_c from the centre
/// (R − δs/2, or R − δs with that torque-arm convention),
/// a = −μ_r·R·m·g·r_c/(I + m·r_c²), and it stops at T = v0/|a|.
fn rolling_constant_torque(
    setup: &Setup,
    body: &str,
    plane: &str,
) -> Option<BTreeMap<String, f64>> {
    let s = &setup.spheres[setup.sphere_by_name(body)?];
    let p = setup.planes.iter().find(|p| p.name == plane)?;
    let rule = setup.rule(s.material, p.material)?;
    let mu_r = rule.rolling?.mu_r;
    let g = -setup.gravity.dot(&p.normal);
    let (m, r) = (s.mass, s.radius);
    let ds = m * g / rule.kn;
    let rc = match setup.conventions.wall_torque_arm {
        crate::scene::WallTorqueArm::RMinusHalfDelta => r - 0.5 * ds,
        crate::scene::WallTorqueArm::RMinusDelta => r - ds,
    };
    let a = -mu_r * r * m * g * rc / (s.inertia() + m * rc * rc);
    let v0 = s.velocity.x;
    Some(BTreeMap::from([
        ("deceleration".to_string(), a),
        ("stop_time".to_string(), -v0 / a),
        ("stop_time_trend".to_string(), -v0 / a),
    ]))
}

/// The drop parameters of a scene, if it is a single sphere dropped straight down on a
/// horizontal plane under gravity: the setting the exact solution covers.
pub fn drop_params(setup: &Setup) -> Result<DropParams> {
    let unsupported = |why: &str| {
        Error::Analytic(format!(
            "scene `{}`: {why}; the exact drop solution needs one sphere falling straight down \
             on one horizontal plane at z = 0 under gravity along −z",
            setup.name
        ))
    };
    let [s] = setup.spheres.as_slice() else {
        return Err(unsupported("not exactly one sphere"));
    };
    let [p] = setup.planes.as_slice() else {
        return Err(unsupported("not exactly one plane"));
    };
    if p.normal != nalgebra::Vector3::z() || p.point.z != 0.0 {
        return Err(unsupported("the plane is not z = 0 with normal +z"));
    }
    if setup.gravity.x != 0.0 || setup.gravity.y != 0.0 || setup.gravity.z >= 0.0 {
        return Err(unsupported("gravity is not along −z"));
    }
    if s.velocity.x != 0.0 || s.velocity.y != 0.0 || s.spin != nalgebra::Vector3::zeros() {
        return Err(unsupported("the sphere moves sideways or spins"));
    }
    let rule = setup
        .rule(s.material, p.material)
        .ok_or_else(|| unsupported("no sphere–plane rule"))?;
    if rule.hertz.is_some() {
        return Err(unsupported(
            "the rule is Hertzian (src/analytic/hertz.rs has its reference)",
        ));
    }
    let cn = rule.damping.cn(s.mass, rule.kn).unwrap_or(0.0);
    Ok(DropParams {
        mass: s.mass,
        radius: s.radius,
        z0: s.position.z,
        v0: s.velocity.z,
        kn: rule.kn,
        cn,
        g: -setup.gravity.z,
        no_tension: rule.no_tension,
    })
}

/// A tolerance that compares with the exact solution where the scene has none, or on a metric
/// it does not give, is a scene error at `check`, not a `None` at `verify`: the field, and what
/// the exact solution of this scene gives.
pub fn refuse_uncovered(setup: &Setup) -> std::result::Result<(), SceneError> {
    let named = |t: &crate::scene::Tolerance| {
        t.of == EngineId::Analytic || t.against == Some(EngineId::Analytic)
    };
    if !setup.tolerances.iter().any(named) {
        return Ok(());
    }
    let exact = metrics(setup).unwrap_or_default();
    let trace = drop_params(setup).is_ok();
    for (i, t) in setup.tolerances.iter().enumerate() {
        if !named(t) {
            continue;
        }
        let gives = || {
            if exact.is_empty() {
                "no exact metric: it covers a sphere dropped on a plane, the Hertz impact, the \
                 rolling sphere at its moment cap, the gross-sliding impact and the stack's \
                 initial energy"
                    .to_string()
            } else {
                let names: Vec<String> = exact.keys().map(|k| format!("`{k}`")).collect();
                format!("only {}", names.join(", "))
            }
        };
        let refused = match (t.metric(), t.column()) {
            (Some(m), _) if !exact.contains_key(m) => Some(format!(
                "the exact solution of this scene gives {} (metric `{m}` asked)",
                gives()
            )),
            (_, Some((c, _))) if !trace => Some(format!(
                "the exact solution has a trace only for a sphere dropped on a plane (column \
                 `{c}` asked); this scene's gives {}",
                gives()
            )),
            _ => None,
        };
        if let Some(message) = refused {
            return Err(SceneError {
                file: setup.source.clone(),
                field: format!("tolerances[{i}].against"),
                message,
            });
        }
    }
    Ok(())
}
