//! The bodies of a validated scene and what names them: materials, spheres, planes, the
//! tracked output, the specimen box and its loading stages, the resolved summary. Plain data,
//! beneath everything that reads a scene (the stable-step estimate among them).

use super::format::{Field, UntilSpec};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    pub density: Option<f64>,
    /// (E, ν) for Hertz rules.
    pub elastic: Option<(f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct Sphere {
    pub name: Option<String>,
    pub material: usize,
    pub radius: f64,
    pub mass: f64,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub spin: Vector3<f64>,
    /// Held in place (see `SphereSpec::fixed`).
    pub fixed: bool,
}

impl Sphere {
    /// Moment of inertia of a solid sphere, 2/5·m·r².
    pub fn inertia(&self) -> f64 {
        0.4 * self.mass * self.radius * self.radius
    }
}

#[derive(Debug, Clone)]
pub struct Plane {
    pub name: String,
    pub material: usize,
    pub point: Vector3<f64>,
    /// Unit normal, pointing to the side where spheres live.
    pub normal: Vector3<f64>,
}

#[derive(Debug, Clone)]
pub struct Track {
    pub body: usize,
    pub name: String,
    pub fields: Vec<Field>,
}

/// The summary spec with names resolved to indices and the geometry it needs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ResolvedSummary {
    Drop {
        body: String,
        plane: String,
        radius: f64,
        /// Height of the (horizontal) plane: heights, overlaps and apexes are measured from it,
        /// not from z = 0, so a scene moved up by 1e4 m summarises like the original.
        #[serde(default)]
        plane_z: f64,
    },
    Stack {
        body: String,
    },
    Impact {
        a: String,
        b: String,
    },
    Collision {
        a: String,
        b: String,
        /// The two radii: the overlap is r_a + r_b − |x_b − x_a|.
        radii: (f64, f64),
    },
    Rolling {
        body: String,
        plane: String,
    },
    Sweep {
        plane: String,
        /// Friction coefficient of each tracked body on the plane, in track order.
        mu: Vec<(String, f64)>,
        /// The radius of each body of `mu` that is tracked with wy, for the rebound spin and
        /// the contact-point recoil angle; None where wy is not tracked.
        spin_radius: Vec<Option<f64>>,
    },
    Biaxial {
        /// The lateral stress the last stage holds the x walls at, Pa.
        sigma3: f64,
    },
}

/// Six planes bounding a box: `walls[k] = [low, high]` plane indices along axis k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specimen {
    pub walls: [[usize; 2]; 3],
}

impl Specimen {
    /// The axis whose walls plane `p` is one of.
    pub fn axis_of(&self, p: usize) -> Option<usize> {
        (0..3).find(|&k| self.walls[k].contains(&p))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallControl {
    /// Servo-controlled to this normal stress, Pa.
    Stress(f64),
    /// Moving inward at this speed, m/s.
    Velocity(f64),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub name: String,
    /// Per plane: its control, or `None` (held still).
    pub controls: Vec<Option<WallControl>>,
    pub strain_origin: bool,
    /// (rule index, μ): the stage's friction overrides, at most one per rule.
    pub friction: Vec<(usize, f64)>,
    pub until: UntilSpec,
}

/// A pair of materials whose bodies can touch in the scene: two spheres (of one material, only
/// where it has two), or a sphere and a plane (`plane`, whose material is `b`). Every such pair
/// needs a contact rule, and these are the only pairs an engine's mapping has to cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MaterialPair {
    pub a: usize,
    pub b: usize,
    pub plane: Option<usize>,
}

/// Every [`MaterialPair`] of the scene: the sphere–sphere pairs by (a, b), then per plane the
/// sphere materials that can meet it. The one enumeration validation (a rule for each), the
/// stable step (its lightest pairs) and the adapters (what to map) share.
pub fn material_pairs(
    n_materials: usize,
    spheres: &[Sphere],
    planes: &[Plane],
) -> Vec<MaterialPair> {
    let mut count = vec![0usize; n_materials];
    for s in spheres {
        count[s.material] += 1;
    }
    let mut out = Vec::new();
    for a in 0..n_materials {
        for b in a..n_materials {
            if count[a] > 0 && count[b] > 0 && (a != b || count[a] >= 2) {
                out.push(MaterialPair { a, b, plane: None });
            }
        }
    }
    for (i, pl) in planes.iter().enumerate() {
        for (a, _) in count.iter().enumerate().filter(|(_, &n)| n > 0) {
            out.push(MaterialPair {
                a,
                b: pl.material,
                plane: Some(i),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(material: usize) -> Sphere {
        Sphere {
            name: None,
            material,
            radius: 0.1,
            mass: 1.0,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            spin: Vector3::zeros(),
            fixed: false,
        }
    }

    /// A lone sphere of a material meets no sphere of its own material; a material without
    /// spheres meets nothing; every plane meets every material that has spheres.
    #[test]
    fn pairs_that_can_touch() {
        let spheres = [sphere(0), sphere(1), sphere(1)];
        let plane = Plane {
            name: "floor".into(),
            material: 2,
            point: Vector3::zeros(),
            normal: Vector3::z(),
        };
        let pairs: Vec<_> = material_pairs(4, &spheres, &[plane])
            .into_iter()
            .map(|p| (p.a, p.b, p.plane))
            .collect();
        assert_eq!(
            pairs,
            [(0, 1, None), (1, 1, None), (0, 2, Some(0)), (1, 2, Some(0))]
        );
    }
}
