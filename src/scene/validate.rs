//! Scene validation: from the file as written to a [`Setup`] the engines can trust.

use super::bodies::material_pairs;
use super::checker::{need_fields, Checker};
use super::format::UntilSpec;
use super::format::*;
use super::grid;
use super::resolve;
use super::setup::*;
use super::stability::{PairClass, Stability};
use super::text::{shown, Num};
use crate::contact::{ContactRule, Damping, Rolling, Tangential};
use crate::error::SceneError;
use nalgebra::Vector3;
use std::collections::HashMap;
use std::path::Path;

/// Why dt is checked the way it is; repeated in docs/physics.md ("Stable step").
pub const CRITICAL_STEP_SAFETY_NOTE: &str =
    "dt must be below the stable step: the smallest limit of the single-contact modes (normal, \
     tangential, rolling, their coupling, the damped dashpot, over the lightest pair of each \
     rule) and of the contacts present at t = 0 assembled; a packing that densifies during the \
     run is stiffer still (docs/physics.md, Stable time step)";

/// Largest number of steps a scene may ask for; beyond this a typo in dt or duration is likelier
/// than intent, and the run would not finish in a CI job anyway.
const MAX_STEPS: f64 = 1e10;

/// Most materials a scene may define: the rule table is dense, one entry per pair (16 MB here).
pub const MAX_MATERIALS: usize = 1000;

/// Most planes a scene may hold: a box needs six; 1,000 planes against the largest grid the
/// default memory limit admits (7e5 spheres) is 7e8 tests per step.
pub const MAX_PLANES: usize = 1000;

/// Most names a message lists (the defined materials after an unknown one).
const MAX_LISTED: usize = 8;

/// What needs the checks: `--dt` is held to them as `time.dt` is, and the warnings are theirs.
impl Setup {
    /// Rebuilds the time settings for another absolute step (the `--dt` flag), with the same
    /// checks as the scene's own `time.dt`.
    pub fn with_dt(mut self, dt: f64) -> Result<Setup, SceneError> {
        let c = Checker { file: &self.source };
        check_dt(&c, "--dt", dt, &self.stability, self.stable_step)?;
        self.steps = steps_for(&c, self.duration, dt)?;
        self.dt = dt;
        Ok(self)
    }

    /// What `check` and `run` warn about before a run: dt above the stable step's margin or
    /// above the densest packing's bound, and positions that lose digits far from the origin.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(why) = self.stability.refusal(self.dt) {
            // Only reachable with checks.stable_step = "warn": said first, and loudly.
            out.push(format!(
                "ABOVE THE STABLE STEP, accepted because checks.stable_step = \"warn\": {why}"
            ));
        }
        out.extend(self.stability.warnings(self.dt));
        out.extend(super::precision::warnings(self));
        out
    }
}

fn check_dt(
    c: &Checker,
    field: &str,
    dt: f64,
    st: &Stability,
    policy: OnViolation,
) -> Result<(), SceneError> {
    c.positive(field, dt, "s")?;
    match (st.refusal(dt), policy) {
        (Some(why), OnViolation::Error) => Err(c.err(
            field,
            format!(
                "{why} (checks.stable_step = \"warn\" accepts it, to watch the run-time guards)"
            ),
        )),
        _ => Ok(()),
    }
}

fn steps_for(c: &Checker, duration: f64, dt: f64) -> Result<u64, SceneError> {
    let n = (duration / dt).round();
    if n > MAX_STEPS {
        return Err(c.err(
            "time.duration",
            format!("duration/dt = {n:.3e} steps exceeds the limit of {MAX_STEPS:.0e}"),
        ));
    }
    Ok(n.max(1.0) as u64)
}

pub(super) fn validate(
    f: SceneFile,
    path: &Path,
    limits: &crate::resources::Limits,
) -> Result<Setup, SceneError> {
    let c = Checker { file: path };
    check_version(&c, &f)?;
    c.name("name", &f.name)?;
    let gravity = c.vec3("gravity", f.gravity)?;
    let mats = materials(&c, &f)?;
    let mut table = contact_rules(&c, &f, &mats)?;
    // Spheres: the explicit list, then the packing's, then the grids' (the order of the
    // field paths an overlap error names).
    let mut bodies = Bodies::default();
    explicit_spheres(&c, &f, &mats, &mut bodies)?;
    packed_spheres(&c, &f, path, limits, &mats, &mut bodies)?;
    grid_spheres(&c, &f, limits, &mats, &mut bodies)?;
    let planes = planes(&c, &f, &mats)?;
    let classes = pair_classes(&c, &mats.list, &bodies.spheres, &planes, &table.index)?;
    let guards = guard_thresholds(&c, &f.checks)?;
    check_initial_overlaps(&c, &f, &bodies, &planes)?;
    super::hertz::finish(
        &c,
        &mut table.rules,
        &table.index,
        &mats.list,
        &bodies.spheres,
        &planes,
        gravity,
        f.time.duration,
    )?;
    // Time: the stable step of every mode, from the rules' lightest pairs and the contacts at
    // t = 0.
    let stability = super::stability::estimate(&super::stability::Input {
        spheres: &bodies.spheres,
        planes: &planes,
        rules: &table.rules,
        rule_index: &table.index,
        conventions: f.conventions,
        classes: &classes,
    });
    let (dt, steps) = time_steps(&c, &f, &stability)?;
    let track = tracks(&c, &f, &bodies)?;
    let summary = summary(&c, &f, &bodies, &planes, &track, &table)?;
    resolve::check_format(&c, &f.tolerances)?;
    let specimen = specimen(&c, &f, &planes)?;
    check_ensemble(&c, &f)?;
    check_servo(&c, &f)?;
    let stages = stages(&c, &f, &mats, &table, &planes, specimen.as_ref())?;
    let summary = biaxial_summary(&c, &f, summary, specimen.as_ref(), &stages)?;

    let materials = mats.into_list();
    let mut setup = Setup {
        name: f.name.clone(),
        description: f.description.clone(),
        source: path.to_path_buf(),
        gravity,
        dt,
        steps,
        dt_critical: stability.critical,
        contact_duration: stability.contact_duration,
        stability,
        output_every: f.output.every,
        conventions: f.conventions,
        integrator: f.integrator.scheme,
        materials,
        rules: table.rules,
        rule_index: table.index,
        spheres: bodies.spheres,
        planes,
        track,
        summary,
        specimen,
        servo: f.servo.clone(),
        stages,
        guards,
        tolerances: Vec::new(),
        ensemble: None,
        duration: f.time.duration,
        stable_step: f.checks.stable_step,
    };
    // Last: the names a tolerance may use are the finished scene's metrics and columns.
    setup.tolerances = resolve::resolve(&f.tolerances, &setup, path)?;
    setup.ensemble = match &f.ensemble {
        Some(en) => Some(resolve::resolve_ensemble(en, &setup, path)?),
        None => None,
    };
    Ok(setup)
}

fn check_version(c: &Checker, f: &SceneFile) -> Result<(), SceneError> {
    if f.version != 1 {
        return Err(c.err(
            "version",
            format!(
                "unsupported scene version {}; this crossdem reads version 1",
                f.version
            ),
        ));
    }
    Ok(())
}

/// The scene's materials and the name → index map every later section resolves through.
struct Materials<'f> {
    list: Vec<Material>,
    index: HashMap<&'f str, usize>,
}

impl Materials<'_> {
    fn find(&self, c: &Checker, field: String, name: &str) -> Result<usize, SceneError> {
        self.index.get(name).copied().ok_or_else(|| {
            c.err(
                field,
                format!(
                    "unknown material {}; defined: {}",
                    shown(name),
                    listed(self.list.iter().map(|m| m.name.as_str()))
                ),
            )
        })
    }

    /// Ends the borrow of the scene file, which the [`Setup`] then takes.
    fn into_list(self) -> Vec<Material> {
        self.list
    }
}

fn materials<'f>(c: &Checker, f: &'f SceneFile) -> Result<Materials<'f>, SceneError> {
    if f.materials.len() > MAX_MATERIALS {
        return Err(c.err(
            "materials",
            format!(
                "{} materials; allowed up to {MAX_MATERIALS} (the rule table holds one entry per \
                 pair of materials: 1e5 materials asked for 160 GB)",
                f.materials.len()
            ),
        ));
    }
    let mut index: HashMap<&str, usize> = HashMap::new();
    let mut list = Vec::new();
    for (i, m) in f.materials.iter().enumerate() {
        c.name(&format!("materials[{i}].name"), &m.name)?;
        if index.insert(m.name.as_str(), i).is_some() {
            return Err(c.err(
                format!("materials[{i}].name"),
                format!("duplicate material name {}", shown(&m.name)),
            ));
        }
        if let Some(d) = m.density {
            c.positive(&format!("materials[{i}].density"), d, "kg/m³")?;
        }
        list.push(Material {
            name: m.name.clone(),
            density: m.density,
            elastic: super::hertz::elastic(c, i, m)?,
        });
    }
    Ok(Materials { list, index })
}

/// The contact rules and, per pair of materials, which one applies.
struct RuleTable {
    rules: Vec<ContactRule>,
    /// `index[a][b]`: the rule for materials a and b, if any.
    index: Vec<Vec<Option<usize>>>,
}

fn contact_rules(c: &Checker, f: &SceneFile, mats: &Materials) -> Result<RuleTable, SceneError> {
    let nm = mats.list.len();
    let mut index = vec![vec![None; nm]; nm];
    let mut rules = Vec::new();
    for (i, r) in f.contacts.iter().enumerate() {
        let p = format!("contacts[{i}]");
        let a = mats.find(c, format!("{p}.between[0]"), &r.between[0])?;
        let b = mats.find(c, format!("{p}.between[1]"), &r.between[1])?;
        if index[a][b].is_some() {
            return Err(c.err(
                format!("{p}.between"),
                format!(
                    "a rule between {} and {} is already defined; one rule per pair",
                    shown(&r.between[0]),
                    shown(&r.between[1])
                ),
            ));
        }
        let rule = match r.normal {
            NormalSpec::Hertz => {
                super::hertz::rule(c, &p, r, &mats.list[a], &mats.list[b], f.integrator.scheme)?
            }
            NormalSpec::Linear { .. } => contact_rule(c, &p, r)?,
        };
        index[a][b] = Some(rules.len());
        index[b][a] = Some(rules.len());
        rules.push(rule);
    }
    Ok(RuleTable { rules, index })
}

/// One linear `[[contacts]]` entry's laws (a Hertz one is `super::hertz::rule`'s); `p` is its
/// field path.
fn contact_rule(c: &Checker, p: &str, r: &ContactRuleSpec) -> Result<ContactRule, SceneError> {
    let kn = match r.normal {
        NormalSpec::Linear { kn } => c.positive(&format!("{p}.normal.kn"), kn, "N/m")?,
        NormalSpec::Hertz => return Err(c.err(format!("{p}.normal"), "a Hertz rule here")),
    };
    let damping = match r.damping {
        DampingSpec::None => Damping::None,
        DampingSpec::Ratio { zeta } => {
            let field = format!("{p}.damping.zeta");
            if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
                return Err(c.err(
                    field,
                    format!(
                        "damping ratio must be in [0, 1) (under-damped, the regime the \
                         analytic solution and both reference engines cover), got {}",
                        Num(zeta)
                    ),
                ));
            }
            Damping::Ratio { zeta }
        }
        DampingSpec::Absolute { cn } => Damping::Absolute {
            cn: c.non_negative(&format!("{p}.damping.cn"), cn, "N·s/m")?,
        },
        DampingSpec::Restitution { .. } | DampingSpec::Beta { .. } => {
            return Err(super::hertz::hertz_only(
                c,
                format!("{p}.damping.model"),
                "damping from restitution or YADE's β",
            ))
        }
    };
    let tangential = match r.tangential {
        TangentialSpec::None => None,
        TangentialSpec::Spring { ks, cs, mu } => Some(Tangential {
            ks: c.positive(&format!("{p}.tangential.ks"), ks, "N/m")?,
            cs: c.non_negative(&format!("{p}.tangential.cs"), cs, "N·s/m")?,
            mu: c.non_negative(&format!("{p}.tangential.mu"), mu, "")?,
        }),
        TangentialSpec::Mindlin { .. } => {
            return Err(super::hertz::hertz_only(
                c,
                format!("{p}.tangential.model"),
                "the Mindlin tangential slot",
            ))
        }
    };
    let rolling = match r.rolling {
        RollingSpec::None => None,
        RollingSpec::SpringSlider { kr, mu_r } => {
            if let Some(kr) = kr {
                c.positive(&format!("{p}.rolling.kr"), kr, "N·m/rad")?;
            } else if tangential.is_none() {
                return Err(c.err(
                    format!("{p}.rolling.kr"),
                    "k_r defaults to k_s·R*², but this rule has no tangential spring: give \
                     kr > 0 explicitly or add a tangential slot",
                ));
            }
            Some(Rolling {
                kr,
                mu_r: c.non_negative(&format!("{p}.rolling.mu_r"), mu_r, "")?,
            })
        }
    };
    Ok(ContactRule {
        kn,
        damping,
        tangential,
        rolling,
        no_tension: r.no_tension,
        hertz: None,
    })
}

/// The spheres as they are read, with what later sections look them up by.
#[derive(Default)]
struct Bodies {
    spheres: Vec<Sphere>,
    /// Body name → sphere index.
    names: HashMap<String, usize>,
    /// The packing file's line of each packed sphere, in order: an overlap error names it.
    packed_lines: Vec<usize>,
}

/// A sphere's mass: its own, or ρ·4/3·π·r³ from its material. `radius_field` is blamed when
/// that over- or underflows (a finite positive density and radius do not make a representable
/// mass: r = 1e110 m gives ∞, r = 1e-120 m gives 0).
fn mass_of(
    c: &Checker,
    materials: &[Material],
    field: &str,
    radius_field: &str,
    mat: usize,
    radius: f64,
    mass: Option<f64>,
) -> Result<f64, SceneError> {
    match mass {
        Some(m) => c.positive(&format!("{field}.mass"), m, "kg"),
        None => match materials[mat].density {
            Some(rho) => {
                let m = rho * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
                if m.is_finite() && m > 0.0 {
                    Ok(m)
                } else {
                    Err(c.err(
                        radius_field,
                        format!(
                            "the mass ρ·4/3·π·r³ = {} kg (ρ = {} kg/m³, r = {} m) is not \
                             a finite number > 0 kg; choose a radius and density whose mass is \
                             representable",
                            Num(m),
                            Num(rho),
                            Num(radius)
                        ),
                    ))
                }
            }
            None => Err(c.err(
                format!("{field}.mass"),
                format!(
                    "material {} has no density, so the sphere needs an explicit mass > 0 kg",
                    shown(&materials[mat].name)
                ),
            )),
        },
    }
}

fn explicit_spheres(
    c: &Checker,
    f: &SceneFile,
    mats: &Materials,
    bodies: &mut Bodies,
) -> Result<(), SceneError> {
    for (i, s) in f.spheres.iter().enumerate() {
        let p = format!("spheres[{i}]");
        let material = mats.find(c, format!("{p}.material"), &s.material)?;
        let radius = c.positive(&format!("{p}.radius"), s.radius, "m")?;
        let mass = mass_of(
            c,
            &mats.list,
            &p,
            &format!("{p}.radius"),
            material,
            radius,
            s.mass,
        )?;
        if let Some(n) = &s.name {
            c.name(&format!("{p}.name"), n)?;
            if bodies
                .names
                .insert(n.clone(), bodies.spheres.len())
                .is_some()
            {
                return Err(c.err(
                    format!("{p}.name"),
                    format!("duplicate body name {}", shown(n)),
                ));
            }
        }
        let velocity = c.vec3(&format!("{p}.velocity"), s.velocity)?;
        let spin = c.vec3(&format!("{p}.spin"), s.spin)?;
        if s.fixed && (velocity != Vector3::zeros() || spin != Vector3::zeros()) {
            return Err(c.err(
                format!("{p}.fixed"),
                "a fixed sphere does not move: give it no velocity and no spin",
            ));
        }
        bodies.spheres.push(Sphere {
            name: s.name.clone(),
            material,
            radius,
            mass,
            position: c.vec3(&format!("{p}.position"), s.position)?,
            velocity,
            spin,
            fixed: s.fixed,
        });
    }
    Ok(())
}

/// The packing's spheres, each error naming the packing file and its line.
fn packed_spheres(
    c: &Checker,
    f: &SceneFile,
    path: &Path,
    limits: &crate::resources::Limits,
    mats: &Materials,
    bodies: &mut Bodies,
) -> Result<(), SceneError> {
    let Some(pk) = &f.packing else {
        return Ok(());
    };
    let materials = &mats.list;
    let file = super::packing::resolve(path, &pk.file);
    let packed =
        super::packing::read(&file, pk, crate::resources::max_spheres(limits)).map_err(|e| {
            // A packing that cannot be read is the scene's field too: say which.
            // The path is the scene's text: escaped, so that a refusal stays one line.
            let shown_file = shown(&file.display().to_string());
            if e.field == "packing.types" || e.field == "packing.material" {
                c.err(e.field, format!("{} ({shown_file})", e.message))
            } else if e.field == "(file)" {
                // Missing, unreadable or too large: the scene's `packing.file` names it.
                c.err("packing.file", format!("{shown_file}: {}", e.message))
            } else {
                e
            }
        })?;
    let pc = Checker { file: &file };
    let formula = |rho: f64, r: f64| rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    for s in packed {
        let p = format!("line {}", s.line);
        let material = mats
            .index
            .get(s.material.as_str())
            .copied()
            .ok_or_else(|| {
                pc.err(
                    format!("{p}, material"),
                    format!(
                        "unknown material {}; the scene defines: {}",
                        shown(&s.material),
                        listed(f.materials.iter().map(|m| m.name.as_str()))
                    ),
                )
            })?;
        let radius = pc.positive(&format!("{p}, radius"), s.radius, "m")?;
        let mass = match (s.mass, s.density, materials[material].density) {
            (Some(m), _, _) => pc.positive(&format!("{p}, mass"), m, "kg")?,
            (None, Some(rho), Some(rho_m)) if rho != rho_m => {
                return Err(pc.err(
                    format!("{p}, density"),
                    format!(
                        "{} kg/m³ is not the density {} kg/m³ of material {}: give the \
                         material no density to keep each atom's own",
                        Num(rho),
                        Num(rho_m),
                        shown(&materials[material].name)
                    ),
                ))
            }
            (None, Some(rho), _) | (None, None, Some(rho)) => {
                let rho = pc.positive(&format!("{p}, density"), rho, "kg/m³")?;
                pc.positive(&format!("{p}, radius"), formula(rho, radius), "kg of mass")?
            }
            (None, None, None) => {
                return Err(c.err(
                    "packing.material",
                    format!(
                        "material {} has no density and the packing format carries no \
                         mass: give the material a density",
                        shown(&materials[material].name)
                    ),
                ))
            }
        };
        if let Some(n) = &s.name {
            pc.name(&format!("{p}, name"), n)?;
            if bodies
                .names
                .insert(n.clone(), bodies.spheres.len())
                .is_some()
            {
                return Err(pc.err(
                    format!("{p}, name"),
                    format!("duplicate body name {}", shown(n)),
                ));
            }
        }
        if s.fixed && (s.velocity != Vector3::zeros() || s.spin != Vector3::zeros()) {
            return Err(pc.err(
                format!("{p}, fixed"),
                "a fixed sphere does not move: give it no velocity and no spin",
            ));
        }
        bodies.packed_lines.push(s.line);
        bodies.spheres.push(Sphere {
            name: s.name,
            material,
            radius,
            mass,
            position: s.position,
            velocity: s.velocity,
            spin: s.spin,
            fixed: s.fixed,
        });
    }
    Ok(())
}

/// The grids' members; every grid's size is checked before the first one is generated.
fn grid_spheres(
    c: &Checker,
    f: &SceneFile,
    limits: &crate::resources::Limits,
    mats: &Materials,
    bodies: &mut Bodies,
) -> Result<(), SceneError> {
    for (i, g) in f.grids.iter().enumerate() {
        for (k, n) in g.counts.iter().enumerate() {
            if *n == 0 {
                return Err(c.err(format!("grids[{i}].counts[{k}]"), "must be ≥ 1"));
            }
        }
        if let Some(e) = sphere_count_error(c, f, bodies.spheres.len(), i, limits) {
            return Err(e);
        }
    }
    for (i, g) in f.grids.iter().enumerate() {
        let p = format!("grids[{i}]");
        let material = mats.find(c, format!("{p}.material"), &g.material)?;
        let (rmin, rmax) = grid_geometry(c, f, &p, g)?;
        if mats.list[material].density.is_none() {
            return Err(c.err(
                format!("{p}.material"),
                format!(
                    "material {} has no density; grid spheres take m = ρ·4/3·π·r³, so give \
                     the material a density > 0 kg/m³",
                    shown(&mats.list[material].name)
                ),
            ));
        }
        // The mass grows with r, so the extreme radii bound every member's.
        let rmax_field = format!("{p}.radius_max");
        let mass = |field: &str, r: f64| mass_of(c, &mats.list, &p, field, material, r, None);
        mass(&format!("{p}.radius_min"), rmin)?;
        mass(&rmax_field, rmax)?;
        let velocity = c.vec3(&format!("{p}.velocity"), g.velocity)?;
        for (pos, radius) in grid::generate(g) {
            bodies.spheres.push(Sphere {
                name: None,
                material,
                radius,
                mass: mass(&rmax_field, radius)?,
                position: Vector3::from(pos),
                velocity,
                spin: Vector3::zeros(),
                fixed: false,
            });
        }
    }
    Ok(())
}

/// Grid `p`'s origin, spacing, radii and jitter; returns (radius_min, radius_max).
fn grid_geometry(
    c: &Checker,
    f: &SceneFile,
    p: &str,
    g: &GridSpec,
) -> Result<(f64, f64), SceneError> {
    c.vec3(&format!("{p}.origin"), g.origin)?;
    c.positive(&format!("{p}.spacing"), g.spacing, "m")?;
    let rmin = c.positive(&format!("{p}.radius_min"), g.radius_min, "m")?;
    let rmax = c.positive(&format!("{p}.radius_max"), g.radius_max, "m")?;
    if rmax < rmin {
        return Err(c.err(
            format!("{p}.radius_max"),
            format!("must be ≥ radius_min = {} m, got {}", Num(rmin), Num(rmax)),
        ));
    }
    // Neighbours may start overlapping by what the initial-overlap check allows (a
    // prestressed packing), and by no more: that check then measures each pair.
    let tol = f.checks.initial_overlap_tolerance;
    let least = 2.0 * rmax - tol.max(0.0) * rmin;
    if g.spacing < least {
        return Err(c.err(
            format!("{p}.spacing"),
            format!(
                "spacing {} m is below the largest diameter {} m by more than \
                 checks.initial_overlap_tolerance = {} of radius_min allows: neighbours \
                 would overlap; allowed spacing ≥ 2·radius_max − \
                 initial_overlap_tolerance·radius_min = {} m",
                Num(g.spacing),
                Num(2.0 * rmax),
                Num(tol),
                Num(least)
            ),
        ));
    }
    if !(0.0..=1.0).contains(&g.jitter) {
        return Err(c.err(
            format!("{p}.jitter"),
            format!(
                "must be in [0, 1] (a fraction of the offset that keeps neighbours apart), got {}",
                Num(g.jitter)
            ),
        ));
    }
    if g.jitter > 0.0 && g.spacing <= 2.0 * rmax {
        return Err(c.err(
            format!("{p}.jitter"),
            format!(
                "a grid whose neighbours touch (spacing {} m ≤ 2·radius_max = {} m) has no \
                 room to jitter: give a spacing above 2·radius_max, or jitter = 0",
                Num(g.spacing),
                Num(2.0 * rmax)
            ),
        ));
    }
    // Member centres run from the origin to origin + (counts − 1)·spacing; both ends finite
    // means every centre is (a jitter moves them by less than the spacing).
    for k in 0..3 {
        let far = g.origin[k] + (g.counts[k] - 1) as f64 * g.spacing;
        if !far.is_finite() {
            return Err(c.err(
                format!("{p}.spacing"),
                format!(
                    "the last centre along axis {k}, origin[{k}] + (counts[{k}] − 1)·spacing, \
                     is {}: it must be a finite number",
                    Num(far)
                ),
            ));
        }
    }
    Ok((rmin, rmax))
}

/// Every sphere is tested against every plane (here for initial penetration, in the core for
/// contact), so their number is bounded like the materials'.
fn planes(c: &Checker, f: &SceneFile, mats: &Materials) -> Result<Vec<Plane>, SceneError> {
    if f.planes.len() > MAX_PLANES {
        return Err(c.err(
            "planes",
            format!(
                "{} planes; allowed up to {MAX_PLANES} (each sphere is tested against each plane)",
                f.planes.len()
            ),
        ));
    }
    let mut planes: Vec<Plane> = Vec::new();
    for (i, pl) in f.planes.iter().enumerate() {
        let p = format!("planes[{i}]");
        c.name(&format!("{p}.name"), &pl.name)?;
        if planes.iter().any(|q| q.name == pl.name) {
            return Err(c.err(
                format!("{p}.name"),
                format!("duplicate plane name {}", shown(&pl.name)),
            ));
        }
        let material = mats.find(c, format!("{p}.material"), &pl.material)?;
        let normal = c.vec3(&format!("{p}.normal"), pl.normal)?;
        let len = normal.norm();
        if len <= 1e-12 || !len.is_finite() {
            return Err(c.err(
                format!("{p}.normal"),
                "must be a non-zero vector (it is normalised; its direction is the side spheres live on)",
            ));
        }
        planes.push(Plane {
            name: pl.name.clone(),
            material,
            point: c.vec3(&format!("{p}.point"), pl.point)?,
            normal: normal / len,
        });
    }
    Ok(planes)
}

/// The lightest pair of each rule, for the single-contact modes of the stable step. Every pair
/// of materials that can touch needs a rule: checked here so that no contact is silently
/// ignored mid-run (YADE's missing-functor trap).
fn pair_classes(
    c: &Checker,
    materials: &[Material],
    spheres: &[Sphere],
    planes: &[Plane],
    rule_index: &[Vec<Option<usize>>],
) -> Result<Vec<PairClass>, SceneError> {
    let nm = materials.len();
    let mut lightest = vec![(f64::INFINITY, f64::INFINITY); nm]; // two lightest masses
    for s in spheres {
        let l = &mut lightest[s.material];
        if s.mass < l.0 {
            l.1 = l.0;
            l.0 = s.mass;
        } else if s.mass < l.1 {
            l.1 = s.mass;
        }
    }
    let min_radius = |mat: usize| {
        spheres
            .iter()
            .filter(|s| s.material == mat)
            .map(|s| s.radius)
            .fold(f64::INFINITY, f64::min)
    };
    let mut classes: Vec<PairClass> = Vec::new();
    // One class per pair of materials: planes of one material give the same modes.
    let mut plane_pairs = std::collections::HashSet::new();
    for MaterialPair { a, b, plane } in material_pairs(nm, spheres, planes) {
        let (an, bn) = (&materials[a].name, &materials[b].name);
        // Material names passed `check_name`: short, nothing to escape.
        let (field, kind) = match plane {
            None => ("contacts".to_string(), "sphere–sphere".to_string()),
            Some(i) => (
                format!("planes[{i}].material"),
                format!("sphere–plane `{}`", planes[i].name),
            ),
        };
        let k = rule_index[a][b].ok_or_else(|| {
            c.err(
                field,
                format!(
                    "no contact rule between materials `{an}` and `{bn}` ({kind}); add a \
                     [[contacts]] entry with between = [\"{an}\", \"{bn}\"]"
                ),
            )
        })?;
        if plane.is_some() && !plane_pairs.insert((a, b)) {
            continue;
        }
        let (m_a, m_b, r) = match plane {
            None if a == b => (lightest[a].0, Some(lightest[a].1), min_radius(a)),
            None => (
                lightest[a].0,
                Some(lightest[b].0),
                min_radius(a).min(min_radius(b)),
            ),
            Some(_) => (lightest[a].0, None, min_radius(a)),
        };
        classes.push(PairClass {
            rule: k,
            label: format!("contacts[{k}] `{an}`–`{bn}`, {kind}"),
            m_a,
            m_b,
            r,
        });
    }
    Ok(classes)
}

/// Initial overlaps beyond the tolerance, sphere–sphere then sphere–plane.
fn check_initial_overlaps(
    c: &Checker,
    f: &SceneFile,
    bodies: &Bodies,
    planes: &[Plane],
) -> Result<(), SceneError> {
    let tol = f.checks.initial_overlap_tolerance;
    if !(tol.is_finite() && (0.0..0.5).contains(&tol)) {
        return Err(c.err(
            "checks.initial_overlap_tolerance",
            format!(
                "must be in [0, 0.5) (a fraction of the smaller radius), got {}",
                Num(tol)
            ),
        ));
    }
    let spheres = &bodies.spheres;
    let packed_lines = &bodies.packed_lines;
    let positions: Vec<Vector3<f64>> = spheres.iter().map(|s| s.position).collect();
    let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
    for (i, j) in crate::pairs::overlapping_pairs(&positions, &radii) {
        let d = (positions[j] - positions[i]).norm();
        let delta = radii[i] + radii[j] - d;
        let rmin = radii[i].min(radii[j]);
        if delta > tol * rmin {
            return Err(c.err(
                sphere_field(f, packed_lines, i),
                format!(
                    "sphere {i} overlaps sphere {j} by {delta:.6e} m ({:.3e} of the smaller \
                     radius) at t = 0; allowed up to checks.initial_overlap_tolerance = {}",
                    delta / rmin,
                    Num(tol)
                ),
            ));
        }
    }
    for pl in planes {
        for (i, s) in spheres.iter().enumerate() {
            let delta = s.radius - (s.position - pl.point).dot(&pl.normal);
            if delta > tol * s.radius {
                return Err(c.err(
                    sphere_field(f, packed_lines, i),
                    format!(
                        "sphere {i} penetrates plane `{}` by {delta:.6e} m at t = 0; allowed up \
                         to checks.initial_overlap_tolerance = {} of its radius",
                        pl.name,
                        Num(tol)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// dt (given, or a fraction of the critical step) checked against the stable step, and the
/// number of steps it takes to cover the duration.
fn time_steps(c: &Checker, f: &SceneFile, stability: &Stability) -> Result<(f64, u64), SceneError> {
    let (dt, dt_field) = match (f.time.dt, f.time.dt_fraction) {
        (Some(dt), None) => (dt, "time.dt"),
        (None, Some(frac)) => {
            if !(frac.is_finite() && frac > 0.0 && frac < 1.0) {
                return Err(c.err(
                    "time.dt_fraction",
                    format!(
                        "must be in (0, 1), a fraction of the critical step; got {}",
                        Num(frac)
                    ),
                ));
            }
            if !stability.critical.is_finite() {
                return Err(c.err(
                    "time.dt_fraction",
                    "no contact can form in this scene, so there is no critical step; give time.dt",
                ));
            }
            (frac * stability.critical, "time.dt_fraction")
        }
        _ => {
            return Err(c.err(
                "time",
                "give exactly one of `dt` (s) and `dt_fraction` (of the critical step)",
            ))
        }
    };
    check_dt(c, dt_field, dt, stability, f.checks.stable_step)?;
    c.positive("time.duration", f.time.duration, "s")?;
    let steps = steps_for(c, f.time.duration, dt)?;
    Ok((dt, steps))
}

/// `[output]`: the step interval and the tracked bodies.
fn tracks(c: &Checker, f: &SceneFile, bodies: &Bodies) -> Result<Vec<Track>, SceneError> {
    if f.output.every == 0 {
        return Err(c.err("output.every", "must be ≥ 1 step"));
    }
    let mut track = Vec::new();
    for (i, t) in f.output.track.iter().enumerate() {
        let body = bodies.names.get(&t.body).copied().ok_or_else(|| {
            c.err(
                format!("output.track[{i}].body"),
                format!("no sphere is named {}", shown(&t.body)),
            )
        })?;
        if t.fields.is_empty() {
            return Err(c.err(
                format!("output.track[{i}].fields"),
                "must list at least one of x, y, z, vx, vy, vz, wx, wy, wz",
            ));
        }
        // A trace names its columns `body.field`: a second entry for a body, or a field listed
        // twice, would write two columns of one name, which no comparison could tell apart.
        if let Some(j) = track.iter().position(|k: &Track| k.body == body) {
            return Err(c.err(
                format!("output.track[{i}].body"),
                format!(
                    "{} is tracked already by output.track[{j}]; list all its fields there",
                    shown(&t.body)
                ),
            ));
        }
        if let Some((k, fld)) = t
            .fields
            .iter()
            .enumerate()
            .find(|&(k, fld)| t.fields[..k].contains(fld))
        {
            return Err(c.err(
                format!("output.track[{i}].fields[{k}]"),
                format!("`{}` is listed twice; each field at most once", fld.name()),
            ));
        }
        track.push(Track {
            body,
            name: t.body.clone(),
            fields: t.fields.clone(),
        });
    }
    Ok(track)
}

/// `[summary]` with its names resolved; a biaxial one waits for the stages
/// ([`biaxial_summary`]).
fn summary(
    c: &Checker,
    f: &SceneFile,
    bodies: &Bodies,
    planes: &[Plane],
    track: &[Track],
    table: &RuleTable,
) -> Result<Option<ResolvedSummary>, SceneError> {
    let names = &bodies.names;
    let plane_named = |plane: &str| {
        planes.iter().find(|p| p.name == plane).ok_or_else(|| {
            c.err(
                "summary.plane",
                format!("no plane is named {}", shown(plane)),
            )
        })
    };
    Ok(match &f.summary {
        None => None,
        Some(SummarySpec::Drop { body, plane }) => {
            let b = names.get(body).copied().ok_or_else(|| {
                c.err(
                    "summary.body",
                    format!("no sphere is named {}", shown(body)),
                )
            })?;
            let p = plane_named(plane)?;
            // The summary reads heights from the body's z: the plane must be horizontal.
            if p.normal != Vector3::z() {
                return Err(c.err(
                    "summary.plane",
                    "a drop summary needs a plane with normal [0, 0, 1]",
                ));
            }
            let plane_z = p.point.z;
            let tr = track.iter().find(|t| t.body == b);
            if !tr.is_some_and(|t| t.fields.contains(&Field::Z) && t.fields.contains(&Field::Vz)) {
                return Err(c.err(
                    "summary.body",
                    format!(
                        "a drop summary needs {} tracked with fields z and vz in output.track",
                        shown(body)
                    ),
                ));
            }
            Some(ResolvedSummary::Drop {
                body: body.clone(),
                plane: plane.clone(),
                radius: bodies.spheres[b].radius,
                plane_z,
            })
        }
        Some(SummarySpec::Stack { body }) => {
            let b = names.get(body).copied().ok_or_else(|| {
                c.err(
                    "summary.body",
                    format!("no sphere is named {}", shown(body)),
                )
            })?;
            if !track
                .iter()
                .any(|t| t.body == b && t.fields.contains(&Field::Z))
            {
                return Err(c.err(
                    "summary.body",
                    format!(
                        "a stack summary needs {} tracked with field z in output.track",
                        shown(body)
                    ),
                ));
            }
            Some(ResolvedSummary::Stack { body: body.clone() })
        }
        Some(SummarySpec::Impact { a, b }) => {
            if f.output.every != 1 {
                return Err(c.err(
                    "output.every",
                    "an impact summary integrates the contact force of every step: set 1",
                ));
            }
            use Field::{Fx, Fy, Fz, X, Y, Z};
            need_fields(c, names, track, a, &[X, Y, Z], "summary.a")?;
            need_fields(c, names, track, b, &[X, Y, Z, Fx, Fy, Fz], "summary.b")?;
            Some(ResolvedSummary::Impact {
                a: a.clone(),
                b: b.clone(),
            })
        }
        Some(SummarySpec::Collision { a, b }) => Some(super::hertz::collision(
            c,
            names,
            track,
            &bodies.spheres,
            a,
            b,
        )?),
        Some(SummarySpec::Rolling { body, plane }) => {
            need_fields(c, names, track, body, &[Field::Vx], "summary.body")?;
            plane_named(plane)?;
            Some(ResolvedSummary::Rolling {
                body: body.clone(),
                plane: plane.clone(),
            })
        }
        Some(SummarySpec::Biaxial) => None, // resolved with the stages
        Some(SummarySpec::Sweep { plane }) => {
            let p = plane_named(plane)?;
            if p.normal != Vector3::z() {
                return Err(c.err(
                    "summary.plane",
                    "a sweep summary needs a plane with normal [0, 0, 1]",
                ));
            }
            let mut mu = Vec::new();
            let mut spin_radius = Vec::new();
            for t in track {
                need_fields(c, names, track, &t.name, &[Field::Vx, Field::Vz], "summary")?;
                let spins = track
                    .iter()
                    .any(|u| u.body == t.body && u.fields.contains(&Field::Wy));
                spin_radius.push(spins.then_some(bodies.spheres[t.body].radius));
                let m = bodies.spheres[t.body].material;
                let rule = table.index[m][p.material].map(|i| &table.rules[i]);
                let Some(tg) = rule.and_then(|r| r.tangential) else {
                    return Err(c.err(
                        "summary.plane",
                        format!(
                            "{} has no tangential slot on {}",
                            shown(&t.name),
                            shown(plane)
                        ),
                    ));
                };
                mu.push((t.name.clone(), tg.mu));
            }
            Some(ResolvedSummary::Sweep {
                plane: plane.clone(),
                mu,
                spin_radius,
            })
        }
    })
}

/// `[specimen]`: six of the planes, each facing into the box, low below high on each axis.
fn specimen(c: &Checker, f: &SceneFile, planes: &[Plane]) -> Result<Option<Specimen>, SceneError> {
    let Some(sp) = &f.specimen else {
        return Ok(None);
    };
    let mut walls = [[0usize; 2]; 3];
    for (k, (axis, pair)) in [("x", &sp.x), ("y", &sp.y), ("z", &sp.z)]
        .iter()
        .enumerate()
    {
        for (side, name) in pair.iter().enumerate() {
            let field = format!("specimen.{axis}[{side}]");
            let i = planes
                .iter()
                .position(|p| &p.name == name)
                .ok_or_else(|| c.err(&field, format!("no plane is named {}", shown(name))))?;
            let mut want = Vector3::zeros();
            want[k] = if side == 0 { 1.0 } else { -1.0 };
            if planes[i].normal != want {
                return Err(c.err(
                    &field,
                    format!(
                        "plane {} must face into the box: normal [{}, {}, {}]",
                        shown(name),
                        want.x,
                        want.y,
                        want.z
                    ),
                ));
            }
            walls[k][side] = i;
        }
        let (lo, hi) = (planes[walls[k][0]].point[k], planes[walls[k][1]].point[k]);
        if lo >= hi {
            return Err(c.err(
                format!("specimen.{axis}"),
                format!(
                    "the low plane ({} m) must lie below the high one ({} m)",
                    Num(lo),
                    Num(hi)
                ),
            ));
        }
    }
    Ok(Some(Specimen { walls }))
}

/// `[ensemble]`'s own fields; its metrics are resolved with the tolerances, last.
fn check_ensemble(c: &Checker, f: &SceneFile) -> Result<(), SceneError> {
    let Some(en) = &f.ensemble else {
        return Ok(());
    };
    for (i, m) in en.members.iter().enumerate() {
        c.name(&format!("ensemble.members[{i}]"), m)?;
    }
    // Two faults, two messages: "got 3" beside a list of three read as a contradiction when
    // the fault was the missing name.
    if en.members.len() < 3 {
        return Err(c.err(
            "ensemble.members",
            format!(
                "an ensemble needs at least 3 member cases (this one, {}, among them); got {}",
                shown(&f.name),
                en.members.len()
            ),
        ));
    }
    if !en.members.contains(&f.name) {
        return Err(c.err(
            "ensemble.members",
            format!(
                "the members must include this scene's own name {}; got {}",
                shown(&f.name),
                listed(en.members.iter().map(String::as_str))
            ),
        ));
    }
    if en.metrics.is_empty() {
        return Err(c.err("ensemble.metrics", "name at least one summary metric"));
    }
    if let Some(e) = en
        .against
        .iter()
        .find(|e| !["yade", "liggghts"].contains(&e.as_str()))
    {
        return Err(c.err(
            "ensemble.against",
            format!("unknown engine {}; allowed: yade, liggghts", shown(e)),
        ));
    }
    if !(en.sigmas > 0.0 && en.sigmas.is_finite()) {
        return Err(c.err(
            "ensemble.sigmas",
            format!("must be a finite number > 0, got {}", Num(en.sigmas)),
        ));
    }
    if !(0.0..1.0).contains(&en.floor_rel) {
        return Err(c.err(
            "ensemble.floor_rel",
            format!("must be in [0, 1), got {}", Num(en.floor_rel)),
        ));
    }
    Ok(())
}

fn check_servo(c: &Checker, f: &SceneFile) -> Result<(), SceneError> {
    if let Some(sv) = &f.servo {
        if !(sv.gain > 0.0 && sv.gain <= 1.0) {
            return Err(c.err(
                "servo.gain",
                format!(
                    "must be in (0, 1], the fraction of the force error removed per step; got {}",
                    Num(sv.gain)
                ),
            ));
        }
        c.positive("servo.max_speed", sv.max_speed, "m/s")?;
    }
    Ok(())
}

fn stages(
    c: &Checker,
    f: &SceneFile,
    mats: &Materials,
    table: &RuleTable,
    planes: &[Plane],
    specimen: Option<&Specimen>,
) -> Result<Vec<Stage>, SceneError> {
    let mut stages = Vec::new();
    for (i, st) in f.stages.iter().enumerate() {
        let p = format!("stages[{i}]");
        c.name(&format!("{p}.name"), &st.name)?;
        let Some(sp) = specimen else {
            return Err(c.err(
                p.clone(),
                "stages need a [specimen] (their stresses and strains are the box's)",
            ));
        };
        let controls = stage_controls(c, f, &p, st, sp, planes)?;
        let u = &st.until;
        stage_until(c, &p, u, &controls)?;
        let friction = stage_friction(c, &p, st, mats, table)?;
        stages.push(Stage {
            name: st.name.clone(),
            controls,
            strain_origin: st.strain_origin,
            friction,
            until: *u,
        });
    }
    Ok(stages)
}

/// Stage `p`'s wall controls, one slot per plane; only the specimen's planes can be
/// controlled.
fn stage_controls(
    c: &Checker,
    f: &SceneFile,
    p: &str,
    st: &StageSpec,
    sp: &Specimen,
    planes: &[Plane],
) -> Result<Vec<Option<WallControl>>, SceneError> {
    let in_box: Vec<usize> = sp.walls.iter().flatten().copied().collect();
    let mut controls = vec![None; planes.len()];
    for (name, w) in &st.walls {
        // The key names a plane and becomes part of the field path: a name first.
        c.name(&format!("{p}.walls"), name)?;
        let field = format!("{p}.walls.{name}");
        let k = planes
            .iter()
            .position(|q| &q.name == name)
            .ok_or_else(|| c.err(&field, format!("no plane is named {}", shown(name))))?;
        if !in_box.contains(&k) {
            return Err(c.err(&field, "only the specimen's planes can be controlled"));
        }
        controls[k] = Some(match (w.stress, w.velocity) {
            (Some(sg), None) => {
                if f.servo.is_none() {
                    return Err(c.err(&field, "a stress-controlled wall needs a [servo] section"));
                }
                WallControl::Stress(c.positive(&format!("{field}.stress"), sg, "Pa")?)
            }
            (None, Some(v)) if v.is_finite() => WallControl::Velocity(v),
            (None, Some(v)) => {
                return Err(c.err(
                    format!("{field}.velocity"),
                    format!("must be finite m/s, got {}", Num(v)),
                ))
            }
            _ => {
                return Err(c.err(
                    &field,
                    "give exactly one of `stress` (Pa) and `velocity` (m/s)",
                ))
            }
        });
    }
    Ok(controls)
}

/// Stage `p`'s end conditions.
fn stage_until(
    c: &Checker,
    p: &str,
    u: &UntilSpec,
    controls: &[Option<WallControl>],
) -> Result<(), SceneError> {
    c.positive(&format!("{p}.until.max_time"), u.max_time, "s")?;
    if let Some(x) = u.stress_tolerance {
        c.positive(&format!("{p}.until.stress_tolerance"), x, "")?;
        if !controls
            .iter()
            .any(|c| matches!(c, Some(WallControl::Stress(_))))
        {
            return Err(c.err(
                format!("{p}.until.stress_tolerance"),
                "no wall of this stage is stress-controlled",
            ));
        }
    }
    if let Some(x) = u.mean_speed_below {
        c.positive(&format!("{p}.until.mean_speed_below"), x, "m/s")?;
    }
    if let Some(x) = u.axial_strain {
        if !(x.is_finite() && x.abs() < 1.0) {
            return Err(c.err(
                format!("{p}.until.axial_strain"),
                format!("must be a strain in (−1, 1), got {}", Num(x)),
            ));
        }
    }
    Ok(())
}

/// Stage `p`'s friction overrides: (rule index, μ), at most one per rule.
fn stage_friction(
    c: &Checker,
    p: &str,
    st: &StageSpec,
    mats: &Materials,
    table: &RuleTable,
) -> Result<Vec<(usize, f64)>, SceneError> {
    let mut friction: Vec<(usize, f64)> = Vec::new();
    for (j, o) in st.contacts.iter().enumerate() {
        let q = format!("{p}.contacts[{j}]");
        let a = mats.find(c, format!("{q}.between[0]"), &o.between[0])?;
        let b = mats.find(c, format!("{q}.between[1]"), &o.between[1])?;
        let Some(r) = table.index[a][b] else {
            return Err(c.err(
                format!("{q}.between"),
                format!(
                    "no contact rule between {} and {} to change",
                    shown(&o.between[0]),
                    shown(&o.between[1])
                ),
            ));
        };
        if table.rules[r].tangential.is_none() {
            return Err(c.err(
                format!("{q}.mu"),
                "the rule has no tangential slot, so no friction coefficient to change",
            ));
        }
        let mu = c.non_negative(&format!("{q}.mu"), o.mu, "")?;
        if friction.iter().any(|(k, _)| *k == r) {
            return Err(c.err(
                format!("{q}.between"),
                "this rule is already changed by an earlier entry of this stage",
            ));
        }
        friction.push((r, mu));
    }
    Ok(friction)
}

/// A biaxial summary reads σ3 from the last stage's low x wall.
fn biaxial_summary(
    c: &Checker,
    f: &SceneFile,
    summary: Option<ResolvedSummary>,
    specimen: Option<&Specimen>,
    stages: &[Stage],
) -> Result<Option<ResolvedSummary>, SceneError> {
    match (&f.summary, specimen, stages.last()) {
        (Some(SummarySpec::Biaxial), Some(sp), Some(last)) => match last.controls[sp.walls[0][0]] {
            Some(WallControl::Stress(sigma3)) => Ok(Some(ResolvedSummary::Biaxial { sigma3 })),
            _ => Err(c.err(
                "summary.kind",
                "a biaxial summary needs the last stage to hold the low x wall at a stress",
            )),
        },
        (Some(SummarySpec::Biaxial), _, _) => Err(c.err(
            "summary.kind",
            "a biaxial summary needs a [specimen] and at least one stage",
        )),
        _ => Ok(summary),
    }
}

/// The `[checks]` thresholds of the run-time guards, each within the range where it means
/// something.
fn guard_thresholds(c: &Checker, k: &ChecksSpec) -> Result<Thresholds, SceneError> {
    let range = |key: &str, v: f64, lo: f64, hi: f64, lo_open: bool, what: &str| {
        let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
        if ok {
            Ok(v)
        } else {
            let open = if lo_open { "(" } else { "[" };
            Err(c.err(
                format!("checks.{key}"),
                format!("must be in {open}{lo}, {hi}] ({what}), got {}", Num(v)),
            ))
        }
    };
    Ok(Thresholds {
        on_violation: k.on_violation,
        max_energy_growth: range(
            "max_energy_growth",
            k.max_energy_growth,
            0.0,
            1e12,
            true,
            "a multiple of the largest kinetic + elastic energy seen",
        )?,
        // 2 is the overlap of two equal spheres whose centres coincide: above it the guard
        // could never fire, and the tunnelling guard takes over from 1 for a plane.
        max_overlap: range(
            "max_overlap",
            k.max_overlap,
            0.0,
            2.0,
            true,
            "a fraction of the smaller radius",
        )?,
        max_contact_gain: range(
            "max_contact_gain",
            k.max_contact_gain,
            0.0,
            1e12,
            false,
            "a fraction of the work a damped contact received",
        )?,
        min_steps_per_contact: range(
            "min_steps_per_contact",
            k.min_steps_per_contact,
            0.0,
            1e6,
            false,
            "steps per contact duration π·√(m*/k_n); 0 does not check",
        )?,
    })
}

/// The error for grid `i` if it brings the scene past what `limits` allow: counted over the
/// explicit spheres and every grid up to `i` before any grid is generated, in checked arithmetic
/// (a wrapped product would pass a plain comparison), and held against the memory estimate of
/// [`crate::resources::check_spheres`]: a 1e9-sphere grid aborted `check` on allocation.
fn sphere_count_error(
    c: &Checker,
    f: &SceneFile,
    before: usize,
    i: usize,
    limits: &crate::resources::Limits,
) -> Option<SceneError> {
    let total = f.grids[..=i].iter().try_fold(before, |acc, g| {
        g.counts
            .iter()
            .try_fold(1usize, |n, k| n.checked_mul(*k))
            .and_then(|n| n.checked_add(acc))
    });
    let g = &f.grids[i];
    let why = match total {
        None => "their number overflows a 64-bit count".to_string(),
        Some(t) => crate::resources::check_spheres(t as f64, limits).err()?,
    };
    Some(c.err(
        format!("grids[{i}].counts"),
        format!(
            "{} × {} × {} spheres is too many for this scene: {why}",
            g.counts[0], g.counts[1], g.counts[2]
        ),
    ))
}

/// Names for a message, in backticks, at most [`MAX_LISTED`] of them.
fn listed<'a>(names: impl ExactSizeIterator<Item = &'a str>) -> String {
    let n = names.len();
    let mut out: Vec<String> = names.take(MAX_LISTED).map(shown).collect();
    if n > MAX_LISTED {
        out.push(format!("… ({n} in all)"));
    }
    out.join(", ")
}

/// The field path of sphere `i`: explicit spheres come first, then the packing's (by their
/// line in its file), then grid members.
fn sphere_field(f: &SceneFile, packed_lines: &[usize], i: usize) -> String {
    if i < f.spheres.len() {
        return format!("spheres[{i}].position");
    }
    let mut k = i - f.spheres.len();
    if let Some(line) = packed_lines.get(k) {
        return format!("packing.file (line {line})");
    }
    k -= packed_lines.len();
    for (g, grid) in f.grids.iter().enumerate() {
        let n: usize = grid.counts.iter().product();
        if k < n {
            return format!("grids[{g}] (member {k})");
        }
        k -= n;
    }
    "spheres".into()
}
