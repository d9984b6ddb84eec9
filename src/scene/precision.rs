//! Precision warnings: a position far from the origin keeps fewer of its digits for the contact
//! geometry. An overlap is a difference of coordinates, so it is resolved only to the spacing of
//! doubles at those coordinates, ε·|x| (ε = 2.2e-16), and the trajectory accumulates that
//! round-off step after step. Measured (docs/physics.md, "Precision far from the origin"):
//! drop-damped moved by X ends up off by 60–200 × ε·X in z over 8 s (1.3e-6 m and 1.1e-4 m/s
//! at X = 1e8 m, where ε·X leaves 4.8 digits of the static overlap).

use super::setup::{Body, Setup};

/// Fewer digits than this of the smallest contact scale is warned about. The accumulated
/// round-off measured is ≤ 200 ulp of the position (10^2.3), so 6 digits hold it below 2e-4 of
/// that scale: under the 3e-4 to which the drop cases check a restitution and a contact
/// duration (1e-5 s of 0.037 s). At 1e8 m (4.8 digits of the static overlap) it is 1e-3.
pub const MIN_DIGITS: f64 = 6.0;

/// The spacing of doubles relative to a magnitude, as this module counts it.
const EPS: f64 = f64::EPSILON;

/// One body whose position loses too many digits.
#[derive(Debug, Clone, PartialEq)]
pub struct Loss {
    /// "sphere `ball`", "sphere 17" or "plane `floor`".
    pub body: String,
    /// The magnitude that limits it, m.
    pub magnitude: f64,
    /// The contact scale it is compared with, and its name.
    pub scale: f64,
    pub scale_name: &'static str,
    /// log10(scale / (ε·magnitude)).
    pub digits: f64,
}

fn digits(scale: f64, magnitude: f64) -> f64 {
    if magnitude <= 0.0 {
        f64::INFINITY
    } else {
        (scale / (EPS * magnitude)).log10()
    }
}

/// The smallest contact scales of sphere i: its radius, its static overlap m·|g|/k_n under the
/// stiffest rule it can touch with, and, for a sphere that starts free, its overlap per step
/// |v0|·dt, which is its first contact's overlap at onset. A sphere that starts in contact (a
/// packing's, at rest but for the residual motion of its preparation) has no onset to resolve:
/// its force is k·δ of an overlap already there, so a tiny |v0|·dt is no contact scale of it.
fn scales(
    setup: &Setup,
    present: &[bool],
    touching: &[bool],
    i: usize,
) -> Vec<(&'static str, f64)> {
    let s = &setup.spheres[i];
    let mut out = vec![("radius", s.radius)];
    let g = setup.gravity.norm();
    if g > 0.0 && !s.fixed {
        let kn = setup.rule_index[s.material]
            .iter()
            .zip(present)
            .filter_map(|(k, &p)| k.filter(|_| p))
            .map(|k| setup.rules[k].kn)
            .fold(0.0, f64::max);
        if kn > 0.0 {
            out.push(("static overlap m·g/k_n", s.mass * g / kn));
        }
    }
    let v = s.velocity.norm();
    if v > 0.0 && !touching[i] {
        out.push(("overlap per step |v|·dt", v * setup.dt));
    }
    out
}

/// Every sphere and plane below [`MIN_DIGITS`], worst first.
pub fn losses(setup: &Setup) -> Vec<Loss> {
    let mut out = Vec::new();
    let name = |i: usize| Body::Sphere(i).describe(setup);
    // Materials something in the scene is made of: only their rules can form a contact.
    let mut present = vec![false; setup.materials.len()];
    for m in setup.spheres.iter().map(|s| s.material) {
        present[m] = true;
    }
    for m in setup.planes.iter().map(|p| p.material) {
        present[m] = true;
    }
    let pos: Vec<_> = setup.spheres.iter().map(|s| s.position).collect();
    let rad: Vec<_> = setup.spheres.iter().map(|s| s.radius).collect();
    let mut touching = vec![false; pos.len()];
    for (i, j) in crate::pairs::overlapping_pairs(&pos, &rad) {
        touching[i] = true;
        touching[j] = true;
    }
    for (i, s) in setup.spheres.iter().enumerate() {
        touching[i] |= setup
            .planes
            .iter()
            .any(|p| s.radius - (s.position - p.point).dot(&p.normal) > 0.0);
    }
    let mut smallest_radius = f64::INFINITY;
    for (i, s) in setup.spheres.iter().enumerate() {
        smallest_radius = smallest_radius.min(s.radius);
        let magnitude = s.position.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let worst = scales(setup, &present, &touching, i)
            .into_iter()
            .map(|(n, sc)| (n, sc, digits(sc, magnitude)))
            .min_by(|a, b| a.2.total_cmp(&b.2));
        if let Some((scale_name, scale, d)) = worst {
            if d < MIN_DIGITS {
                out.push(Loss {
                    body: name(i),
                    magnitude,
                    scale,
                    scale_name,
                    digits: d,
                });
            }
        }
    }
    // A plane's offset enters (x − p)·n through the components the normal weighs.
    for pl in &setup.planes {
        let magnitude: f64 = (0..3).map(|k| (pl.point[k] * pl.normal[k]).abs()).sum();
        let touching = setup
            .spheres
            .iter()
            .filter(|s| setup.rule_index[s.material][pl.material].is_some())
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min);
        let scale = touching.min(smallest_radius);
        if !scale.is_finite() {
            continue;
        }
        let d = digits(scale, magnitude);
        if d < MIN_DIGITS {
            out.push(Loss {
                body: format!("plane `{}`", pl.name),
                magnitude,
                scale,
                scale_name: "radius",
                digits: d,
            });
        }
    }
    out.sort_by(|a, b| a.digits.total_cmp(&b.digits));
    out
}

/// The warnings for `check` and `run`: the worst sphere, how many others, and every plane.
pub fn warnings(setup: &Setup) -> Vec<String> {
    let losses = losses(setup);
    let spheres = losses
        .iter()
        .filter(|l| l.body.starts_with("sphere"))
        .count();
    let mut out = Vec::new();
    let mut sphere_said = false;
    for l in &losses {
        let is_sphere = l.body.starts_with("sphere");
        if is_sphere && sphere_said {
            continue;
        }
        let others = if is_sphere && spheres > 1 {
            format!(" ({} more spheres lose digits too)", spheres - 1)
        } else {
            String::new()
        };
        sphere_said |= is_sphere;
        out.push(format!(
            "{} at {:.3e} m from the origin keeps {:.1} digits of its {} ({:.3e} m; doubles are \
             spaced {:.1e} m there), fewer than {MIN_DIGITS}: expect round-off of order {:.0e} m \
             in its trajectory (measured 60–200 × the spacing); move the scene's origin near \
             the bodies{others}",
            l.body,
            l.magnitude,
            l.digits,
            l.scale_name,
            l.scale,
            EPS * l.magnitude,
            200.0 * EPS * l.magnitude
        ));
    }
    out
}
