//! Scene → LIGGGHTS input deck and packing data file.
//!
//! The generator first builds a [`Plan`] (atom types, property matrices, walls, thermo columns,
//! declared approximations), which both the deck and the trace parser read, so that the deck
//! and the reading of its output cannot drift apart.

use super::ENGINE;
use crate::adapters::quote::{liggghts_comment, shell_word};
use crate::adapters::{num, Generated};
use crate::contact::{reduced_mass, ContactRule, Damping};
use crate::error::{Error, Result};
use crate::scene::{
    HistoryAtStep0, HistoryUpdate, RollingHistory, Setup, WallRollingSpin, WallTorqueArm,
};
use std::fmt::Write as _;

use super::plan::{
    contact_output, friction_matrix, matrix, on_off, tracked, AtomType, Plan, Quantity, Wall, DECK,
    LOG, MAX_TYPES, PACKING, PAIRS, THERMO,
};

fn unsupported(setup: &Setup, why: impl Into<String>) -> Error {
    Error::Unsupported {
        engine: ENGINE.into(),
        case: setup.name.clone(),
        why: why.into(),
    }
}

fn axis_of(n: &nalgebra::Vector3<f64>) -> Option<(usize, f64)> {
    (0..3).find_map(|k| {
        let others_zero = (0..3).all(|j| j == k || n[j] == 0.0);
        (others_zero && n[k].abs() == 1.0).then(|| (k, n[k].signum()))
    })
}

/// `limitForce` for a group of rules that share one pair style or wall fix, or why no single
/// value reproduces them. Without a dashpot f_n = k_n·δ > 0 whenever a contact exists, so
/// only damped rules decide; undamped ones follow the scene where they agree.
fn limit_force(rules: &[(String, ContactRule)], what: &str) -> std::result::Result<bool, String> {
    let damped: Vec<&(String, ContactRule)> = rules
        .iter()
        .filter(|r| r.1.damping != Damping::None)
        .collect();
    if let Some(first) = damped.first() {
        if let Some(other) = damped.iter().find(|r| r.1.no_tension != first.1.no_tension) {
            return Err(format!(
                "rules {} and {} differ in `no_tension` and both have a dashpot, but LIGGGHTS' \
                 limitForce is one switch for {what}",
                first.0, other.0
            ));
        }
        return Ok(first.1.no_tension);
    }
    // All undamped: follow the scene where every rule disables the clamp (it cannot matter).
    Ok(rules.is_empty() || rules.iter().any(|r| r.1.no_tension))
}

/// [`super::plan`] of a scene whose rules are linear (and the skeleton of a Hertz scene's).
pub(super) fn plan_linear(setup: &Setup) -> Result<Plan> {
    let names: Vec<&str> = setup.materials.iter().map(|m| m.name.as_str()).collect();
    let staged = !setup.stages.is_empty();
    let axes = check_scene(setup, staged)?;
    let acting = acting_rules(setup, &names);
    check_rules(setup, &acting.all)?;
    let has_tangential = acting.all.iter().any(|r| r.1.tangential.is_some());
    let has_rolling = acting.all.iter().any(|r| r.1.rolling.is_some());
    let has_damping = acting.all.iter().any(|r| r.1.damping != Damping::None);

    let limit_pair = limit_force(
        &acting
            .pairs
            .iter()
            .map(|(a, b, r)| (label(&names, *a, *b), *r))
            .collect::<Vec<_>>(),
        "all sphere–sphere contacts (pair_style)",
    )
    .map_err(|e| unsupported(setup, e))?;
    let (types, sphere_type) = atom_types(setup, &acting)?;
    let walls = walls(setup, &names, &axes, &acting, &types, staged)?;
    let mut declared = Vec::new();
    declare_conventions(setup, &mut declared, &acting, has_tangential, has_rolling)?;
    if let Some(names) = super::staged::friction_lowered(setup) {
        declared.push(format!(
            "stage(s) {names} lower friction: LIGGGHTS 3.8.0 reads the new coefficientFriction \
             only at a run's set-up, which re-evaluates the forces of t_n with it, so a spring \
             beyond the new cone is capped for the stage's first half-kick, where the core \
             kicks with the old cone's force (docs/engines.md#per-stage-friction)"
        ));
    }
    let (columns, omitted) = trace_columns(
        setup,
        &mut declared,
        staged,
        has_damping,
        has_tangential,
        has_rolling,
    );
    let thermo = if staged {
        super::staged::thermo(setup, &columns)
    } else {
        thermo(setup, &columns, &walls)
    };

    // Normal stiffness per type pair (also what the parser weighs dumped overlaps with).
    let nt = types.len();
    let kn: Vec<Vec<f64>> = (0..nt)
        .map(|i| {
            (0..nt)
                .map(|j| type_rule(setup, &types, i, j).map_or(0.0, |r| r.kn))
                .collect()
        })
        .collect();

    Ok(Plan {
        types,
        sphere_type,
        walls,
        kn,
        thermo,
        pair_dump: !staged && setup.spheres.len() >= 2,
        columns,
        omitted,
        declared,
        limit_pair,
        rolling: has_rolling,
        every: setup.output_every,
        steps: setup.steps,
        staged,
        contacts: false,
        particles: false,
    })
}

/// A rule's pair of materials, for messages.
fn label(names: &[&str], a: usize, b: usize) -> String {
    format!("`{}`–`{}`", names[a], names[b])
}

/// What no deck can hold; the planes' (axis, sense), all axis-aligned (primitive walls).
fn check_scene(setup: &Setup, staged: bool) -> Result<Vec<(usize, f64)>> {
    if setup.spheres.is_empty() {
        return Err(unsupported(
            setup,
            "the scene has no spheres; a LIGGGHTS deck needs at least one atom",
        ));
    }
    if staged && setup.spheres.iter().any(|s| s.fixed) {
        return Err(unsupported(
            setup,
            "fixed spheres in a staged scene: the staged deck integrates every atom",
        ));
    }

    if setup.spheres.iter().any(|s| s.fixed)
        && setup
            .rules
            .iter()
            .any(|r| matches!(r.damping, Damping::Ratio { .. }))
    {
        return Err(unsupported(
            setup,
            "a damping ratio in a scene with fixed spheres: their contacts take the other \
             sphere's mass as reduced mass, which the per-type gamman_abs matrix built from the \
             atoms' masses does not (give the damping as `absolute`)",
        ));
    }

    let mut axes = Vec::new();
    for p in &setup.planes {
        match axis_of(&p.normal) {
            Some(a) => axes.push(a),
            None => {
                return Err(unsupported(
                    setup,
                    format!(
                        "plane `{}` has normal ({}, {}, {}), not along an axis; the generator maps \
                         planes onto LIGGGHTS primitive walls (xplane, yplane, zplane), which are",
                        p.name,
                        num(p.normal.x),
                        num(p.normal.y),
                        num(p.normal.z)
                    ),
                ))
            }
        }
    }
    Ok(axes)
}

/// The rules that can act.
struct ActingRules {
    /// Sphere–sphere: (material a ≤ b, rule).
    pairs: Vec<(usize, usize, ContactRule)>,
    /// Per plane: (sphere material, rule).
    walls: Vec<Vec<(usize, ContactRule)>>,
    /// Both, labelled for messages; `true` for a sphere–plane rule.
    all: Vec<(String, ContactRule, bool)>,
}

fn acting_rules(setup: &Setup, names: &[&str]) -> ActingRules {
    let nm = names.len();
    let mut count = vec![0usize; nm];
    for s in &setup.spheres {
        count[s.material] += 1;
    }
    let mut pairs: Vec<(usize, usize, ContactRule)> = Vec::new();
    for a in 0..nm {
        for b in a..nm {
            if count[a] == 0 || count[b] == 0 || (a == b && count[a] < 2) {
                continue;
            }
            if let Some(r) = setup.rule(a, b) {
                pairs.push((a, b, *r));
            }
        }
    }
    let mut walls: Vec<Vec<(usize, ContactRule)>> = Vec::new();
    for p in &setup.planes {
        let mut v = Vec::new();
        for (a, &c) in count.iter().enumerate() {
            if c > 0 {
                if let Some(r) = setup.rule(a, p.material) {
                    v.push((a, *r));
                }
            }
        }
        walls.push(v);
    }
    let all: Vec<(String, ContactRule, bool)> = pairs
        .iter()
        .map(|(a, b, r)| (label(names, *a, *b), *r, false))
        .chain(setup.planes.iter().enumerate().flat_map(|(i, p)| {
            walls[i]
                .iter()
                .map(move |(a, r)| (label(names, *a, p.material), *r, true))
        }))
        .collect();
    ActingRules { pairs, walls, all }
}

/// The rules LIGGGHTS' granular models cannot reproduce.
fn check_rules(setup: &Setup, all_rules: &[(String, ContactRule, bool)]) -> Result<()> {
    for (l, r, wall) in all_rules {
        if let Some(t) = r.tangential {
            if t.cs > 0.0 {
                return Err(unsupported(
                    setup,
                    format!(
                        "rule {l} has a tangential dashpot (c_s = {}); LIGGGHTS decides sliding on \
                         the spring force alone (k_t·|ξ| > μ·f_n) and adds the dashpot only while \
                         sticking, where the core tests spring plus dashpot against the cap",
                        num(t.cs)
                    ),
                ));
            }
        }
        if (r.tangential.is_some() || r.rolling.is_some())
            && !r.no_tension
            && r.damping != Damping::None
        {
            return Err(unsupported(
                setup,
                format!(
                    "rule {l} has a dashpot without the no-tension clamp and a tangential or \
                     rolling slider; LIGGGHTS caps those at μ·|f_n|, the core at μ·f_n, which \
                     differ while the unclamped f_n is negative"
                ),
            ));
        }
        if let Some(ro) = r.rolling {
            if let Some(kr) = ro.kr {
                return Err(unsupported(
                    setup,
                    format!(
                        "rule {l} gives k_r = {} explicitly; LIGGGHTS' epsd2 rolling model has \
                         k_r = k_t·R*² only (leave `kr` out to use that default)",
                        num(kr)
                    ),
                ));
            }
        }
        if *wall
            && (r.tangential.is_some() || r.rolling.is_some())
            && setup.conventions.wall_torque_arm == WallTorqueArm::RMinusDelta
        {
            return Err(unsupported(
                setup,
                format!(
                    "rule {l} acts tangentially on a plane and the scene asks for the torque arm \
                     R − δ (YADE's Wall); LIGGGHTS' primitive walls use R − δ/2 (set \
                     conventions.wall_torque_arm = \"r-minus-half-delta\")"
                ),
            ));
        }
    }
    Ok(())
}

/// Atom types: sphere materials, split by mass where a damping ratio needs m* per type pair,
/// then one per plane material; and the 1-based type of each sphere.
fn atom_types(setup: &Setup, acting: &ActingRules) -> Result<(Vec<AtomType>, Vec<usize>)> {
    let nm = setup.materials.len();
    let ratio_material: Vec<bool> =
        (0..nm)
            .map(|m| {
                acting.pairs.iter().any(|(a, b, r)| {
                    (*a == m || *b == m) && matches!(r.damping, Damping::Ratio { .. })
                }) || acting
                    .walls
                    .iter()
                    .flatten()
                    .any(|(a, r)| *a == m && matches!(r.damping, Damping::Ratio { .. }))
            })
            .collect();
    // One type per (material, mass where a damping ratio needs it), found through a map so that
    // the plan stays linear in the number of spheres (a linear scan of the types made 1e5
    // spheres of distinct masses take 5 s before the refusal below).
    let mut types: Vec<AtomType> = Vec::new();
    let mut type_of: std::collections::HashMap<(usize, Option<u64>), usize> =
        std::collections::HashMap::new();
    let mut sphere_type = Vec::with_capacity(setup.spheres.len());
    // Per type: the mass all its spheres share so far, or None once two differ.
    let mut shared_mass: Vec<Option<f64>> = Vec::new();
    for s in &setup.spheres {
        let key_mass = if ratio_material[s.material] {
            Some(s.mass)
        } else {
            None
        };
        let ty = *type_of
            .entry((s.material, key_mass.map(f64::to_bits)))
            .or_insert_with(|| {
                types.push(AtomType {
                    material: s.material,
                    mass: key_mass,
                    plane: false,
                });
                shared_mass.push(Some(s.mass));
                types.len() - 1
            });
        if shared_mass[ty].is_some_and(|m| m.to_bits() != s.mass.to_bits()) {
            shared_mass[ty] = None;
        }
        sphere_type.push(ty + 1);
    }
    // Types that do not need a mass still record it when all their spheres share one.
    for (t, m) in types.iter_mut().zip(&shared_mass) {
        if t.mass.is_none() {
            t.mass = *m;
        }
    }
    let sphere_types = types.len();
    for p in &setup.planes {
        if !types.iter().any(|t| t.plane && t.material == p.material) {
            types.push(AtomType {
                material: p.material,
                mass: None,
                plane: true,
            });
        }
    }
    if types.len() > MAX_TYPES {
        return Err(unsupported(
            setup,
            format!(
                "the scene needs {} LIGGGHTS atom types ({} sphere classes{}), more than the \
                 {MAX_TYPES} this generator writes property matrices for",
                types.len(),
                sphere_types,
                if ratio_material.iter().any(|&b| b) {
                    ": a damping ratio gives c_n = 2ζ√(m*·k_n) per type pair, so every distinct \
                     sphere mass of a damped material is its own type"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok((types, sphere_type))
}

/// One primitive wall fix per plane, each with the limitForce its rules agree on.
fn walls(
    setup: &Setup,
    names: &[&str],
    axes: &[(usize, f64)],
    acting: &ActingRules,
    types: &[AtomType],
    staged: bool,
) -> Result<Vec<Wall>> {
    let plane_type = |mat: usize| {
        types
            .iter()
            .position(|t| t.plane && t.material == mat)
            .expect("every plane material has a type")
            + 1
    };
    let mut walls = Vec::new();
    for (i, p) in setup.planes.iter().enumerate() {
        let (axis, sense) = axes[i];
        let rules: Vec<(String, ContactRule)> = acting.walls[i]
            .iter()
            .map(|(a, r)| (label(names, *a, p.material), *r))
            .collect();
        let limit = limit_force(&rules, &format!("plane `{}` (one fix wall/gran)", p.name))
            .map_err(|e| unsupported(setup, e))?;
        walls.push(Wall {
            plane: i,
            id: format!("w{}", i + 1),
            axis,
            sense,
            position: p.point[axis],
            atom_type: plane_type(p.material),
            limit_force: limit,
        });
    }

    if staged && walls.iter().any(|w| w.limit_force != walls[0].limit_force) {
        return Err(unsupported(
            setup,
            "planes with and without the no-tension clamp in a staged scene: LIGGGHTS allows one \
             mesh wall fix, with one limitForce setting",
        ));
    }
    Ok(walls)
}

/// The approximations the scene's conventions and initial state make in LIGGGHTS.
fn declare_conventions(
    setup: &Setup,
    declared: &mut Vec<String>,
    acting: &ActingRules,
    has_tangential: bool,
    has_rolling: bool,
) -> Result<()> {
    if has_tangential && setup.conventions.tangential_history == HistoryUpdate::Rotate {
        declared.push(
            "the scene rotates the tangential history with the contact frame (YADE's convention); \
             LIGGGHTS projects it onto the new tangent plane, which agrees to ~1e-9 relative \
             once contact normals turn (docs/engines.md#5-what-cannot-be-made-identical)"
                .into(),
        );
    }
    if has_rolling && setup.conventions.rolling_history == RollingHistory::AsTangential {
        declared.push(
            "LIGGGHTS' epsd2 rolling model stores the rolling torque and never turns it with the \
             contact normal; the scene turns it as the tangential history (conventions.\
             rolling_history = \"keep\" follows LIGGGHTS); they agree to ~1e-9 relative once \
             contact normals turn (docs/engines.md §5)"
                .into(),
        );
    }
    if setup.conventions.wall_rolling_spin == WallRollingSpin::Omega
        && acting
            .walls
            .iter()
            .flatten()
            .any(|(_, r)| r.rolling.is_some())
    {
        declared.push(
            "on a plane LIGGGHTS feeds ω·(R − δ/2)/(R − δ) into the rolling spring, the scene ω \
             (conventions.wall_rolling_spin = \"omega-arm-ratio\" follows LIGGGHTS): the \
             rolling spring of a sphere–plane contact is loaded δ/(2R) relatively faster (the \
             cap μ_r·R·f_n is the same)"
                .into(),
        );
    }
    declared.extend(crate::adapters::touch_at_zero_declared(
        setup,
        super::conventions(setup.conventions).touch_at_zero,
    ));
    if (has_tangential || has_rolling)
        && setup.conventions.history_at_step0 == HistoryAtStep0::Store
    {
        let w0 = crate::dem::World::new(setup)?;
        if w0.contact_count() > 0 {
            declared.push(
                "contacts exist at t = 0 and the scene stores spring history in the set-up force \
                 evaluation (YADE's convention); LIGGGHTS' set-up step does not \
                 (shearupdate = 0), so those springs start one increment apart"
                    .into(),
            );
        }
    }
    Ok(())
}

/// Trace columns: the core's, less what LIGGGHTS cannot report faithfully (those returned
/// second, and declared).
fn trace_columns(
    setup: &Setup,
    declared: &mut Vec<String>,
    staged: bool,
    has_damping: bool,
    has_tangential: bool,
    has_rolling: bool,
) -> (Vec<(String, String)>, Vec<String>) {
    let core_cols = crate::scene::columns::columns(setup);
    let mut omitted: Vec<String> = core_cols
        .iter()
        .map(|c| c.0.clone())
        .filter(|n| n.starts_with("e_diss_") || n == "e_el_tangential" || n == "e_el_rolling")
        .collect();
    if !omitted.is_empty() {
        omitted.push("e_total".into());
        let mut why = Vec::new();
        if has_damping || has_tangential || has_rolling {
            why.push(
                "LIGGGHTS-PUBLIC 3.8.0 does not integrate dashpot or slider work (its \
                 computeDissipatedEnergy setting only stores forces for a `fix \
                 calculate/dissipated_energy` it does not ship)",
            );
        }
        match (has_tangential, has_rolling) {
            (true, true) => {
                why.push("the tangential and rolling spring energies are not read back")
            }
            (true, false) => why.push("the tangential spring energy is not read back"),
            (false, true) => why.push("the rolling spring energy is not read back"),
            (false, false) => {}
        }
        declared.push(format!(
            "the LIGGGHTS trace has no {} column: {}; without them no e_total either",
            omitted
                .iter()
                .filter(|n| *n != "e_total")
                .map(|n| n.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            why.join("; ")
        ));
    }
    if staged {
        omitted = core_cols
            .iter()
            .map(|c| c.0.clone())
            .filter(|n| {
                !crate::adapters::staged_columns(setup)
                    .iter()
                    .any(|k| k.0 == *n)
            })
            .collect();
        declared.retain(|d| !d.starts_with("the LIGGGHTS trace has no"));
        declared.push(format!(
            "the LIGGGHTS trace has no {} column: {}",
            omitted.join(", "),
            crate::adapters::STAGED_OMITTED_WHY
        ));
    }
    let columns: Vec<(String, String)> = core_cols
        .iter()
        .filter(|c| !omitted.contains(&c.0))
        .cloned()
        .collect();
    (columns, omitted)
}

/// The thermo columns of a plain deck: tracked fields, the walls' force, contact count and
/// elastic energy, then the kinetic and potential energies.
fn thermo(setup: &Setup, columns: &[(String, String)], walls: &[Wall]) -> Vec<(String, Quantity)> {
    let mut thermo = vec![("step".to_string(), Quantity::Step)];
    for t in &setup.track {
        for f in &t.fields {
            let col = columns
                .iter()
                .position(|c| c.0 == format!("{}.{}", t.name, f.name()))
                .expect("tracked fields are core columns");
            thermo.push((format!("v_t{col}"), Quantity::Field(col)));
        }
    }
    for w in walls {
        thermo.push((format!("c_f{}", w.id), Quantity::WallForce(w.plane)));
    }
    for w in walls {
        thermo.push((format!("c_n{}", w.id), Quantity::WallContacts(w.plane)));
    }
    for w in walls {
        thermo.push((format!("c_e{}", w.id), Quantity::WallElastic(w.plane)));
    }
    thermo.push(("c_ke".into(), Quantity::KinTrans));
    thermo.push(("c_rot".into(), Quantity::KinRot));
    thermo.push(("c_pe".into(), Quantity::Pot));
    thermo
}

/// The rule acting between two 0-based atom types, if such a contact can form.
fn type_rule<'a>(
    setup: &'a Setup,
    types: &[AtomType],
    i: usize,
    j: usize,
) -> Option<&'a ContactRule> {
    let (a, b) = (&types[i], &types[j]);
    if a.plane && b.plane {
        return None;
    }
    setup.rule(a.material, b.material)
}

/// c_n of a type pair, by the core's own mixing (bit for bit what the core uses).
fn type_cn(setup: &Setup, types: &[AtomType], i: usize, j: usize) -> f64 {
    let Some(r) = type_rule(setup, types, i, j) else {
        return 0.0;
    };
    let (a, b) = (&types[i], &types[j]);
    let m_eff = match (a.plane, b.plane) {
        (false, false) => match (a.mass, b.mass) {
            (Some(x), Some(y)) => Some(reduced_mass(x, Some(y))),
            _ => None,
        },
        (false, true) => a.mass.map(|m| reduced_mass(m, None)),
        (true, false) => b.mass.map(|m| reduced_mass(m, None)),
        (true, true) => None,
    };
    match r.damping {
        Damping::None => 0.0,
        Damping::Absolute { cn } => cn,
        Damping::Ratio { .. } => r
            .mix(m_eff.expect("ratio-damped types carry one mass"), 0.0)
            .cn
            .unwrap_or(0.0),
    }
}

fn describe_rule(r: &ContactRule, m_eff: Option<f64>) -> String {
    let c = match r.damping {
        Damping::None => "no dashpot".to_string(),
        Damping::Ratio { zeta } => match m_eff {
            Some(m) => format!(
                "c_n = 2ζ√(m*·k_n) = {} N·s/m (ζ = {}, m* = {} kg)",
                num(r.mix(m, 0.0).cn.unwrap_or(0.0)),
                num(zeta),
                num(m)
            ),
            None => format!("c_n = 2ζ√(m*·k_n) per type pair (ζ = {})", num(zeta)),
        },
        Damping::Absolute { cn } => format!("c_n = {} N·s/m", num(cn)),
    };
    let t = match r.tangential {
        None => "no tangential spring".to_string(),
        Some(t) => format!("k_t = {} N/m, μ = {}", num(t.ks), num(t.mu)),
    };
    let ro = match r.rolling {
        None => "no rolling resistance".to_string(),
        Some(ro) => format!("rolling μ_r = {} (k_r = k_t·R*²)", num(ro.mu_r)),
    };
    format!(
        "k_n = {} N/m, {c}, {t}, {ro}, {}",
        num(r.kn),
        if r.no_tension {
            "no-tension clamp"
        } else {
            "no clamp"
        }
    )
}

/// [`super::render`] of a linear scene (and the skeleton a Hertz deck is rewritten from).
pub(super) fn render_linear(setup: &Setup, plan: &Plan) -> Generated {
    // Names appear in comments only, and only through `liggghts_comment`.
    let names: Vec<String> = setup
        .materials
        .iter()
        .map(|m| liggghts_comment(&m.name))
        .collect();
    let mut s = String::new();
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    render_header(setup, plan, &names, &mut s);
    render_particles(setup, plan, &mut s);
    let model = render_contact_law(setup, plan, &mut s);
    if plan.staged {
        line!("");
        gravity(setup, &mut s);
        super::staged::render(setup, plan, &model, &mut s);
        let mut files = vec![(DECK.into(), s), (PACKING.into(), packing(setup, plan))];
        for w in &plan.walls {
            files.push((super::staged::stl_name(w), super::staged::stl(setup, w)));
        }
        return Generated {
            files,
            declared: plan.declared.clone(),
            columns: plan.columns.clone(),
        };
    }
    render_walls(setup, plan, &model, &mut s);
    render_trace(setup, plan, &mut s);
    line!("");
    line!("run             {}", setup.steps);

    Generated {
        files: vec![(DECK.into(), s), (PACKING.into(), packing(setup, plan))],
        declared: plan.declared.clone(),
        columns: plan.columns.clone(),
    }
}

/// The comment block: how to run the deck, what maps to what, the rules, the omitted columns
/// and the declared approximations.
fn render_header(setup: &Setup, plan: &Plan, names: &[String], s: &mut String) {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    // Not the scene file's path: the files (and their hash, which says whether a stored
    // reference is stale) depend on what the scene says, not on where it lies.
    line!(
        "# LIGGGHTS input deck for crossdem scene `{}`",
        liggghts_comment(&setup.name)
    );
    line!(
        "# Generated by crossdem {}; do not edit, regenerate with",
        env!("CARGO_PKG_VERSION")
    );
    line!(
        "#   crossdem generate {} --engine liggghts --out DIR",
        liggghts_comment(&shell_word(&setup.name))
    );
    line!("#");
    line!("# Run it as crossdem does, in a directory that holds {PACKING}:");
    let screen = if plan.staged {
        "/dev/null" // LIGGGHTS 3.8.0's STL reader segfaults without a screen
    } else {
        "none"
    };
    line!("#   liggghts -in {DECK} -log {LOG} -screen {screen}");
    line!("#   mpirun -np N liggghts -in {DECK} -log {LOG} -screen {screen}      (N MPI ranks)");
    line!(
        "# It writes {THERMO} (one row per output step, step 0 included, at %.17g) and, with two"
    );
    line!("# or more spheres, {PAIRS} (sphere–sphere overlaps); crossdem reads them back into the");
    line!("# core's trace columns.");
    line!("#");
    line!("# What maps to what:");
    line!("#   spheres        {PACKING} (read_data): atom ID = sphere index + 1, diameter 2r, position,");
    line!("#                  velocity, spin; then each mass set explicitly (the core's ρ·4/3·π·r³ or");
    line!("#                  the scene's mass: LIGGGHTS' own 4π/3·r³·ρ may differ by 1 ulp)");
    let type_desc = type_descriptions(plan, names);
    line!("#   atom types     {}", type_desc.join("; "));
    line!("#   normal law     pair_style gran / fix wall/gran model hooke/stiffness: f_n = k_n·δ + c_n·δ̇");
    line!("#                  with k_n = kn and c_n = gamman_abs of the type pair (absolute_damping on;");
    line!(
        "#                  a damping ratio is turned into c_n = 2ζ√(m*·k_n) per type pair, m* the"
    );
    line!("#                  reduced mass, the sphere's mass against a plane)");
    line!(
        "#   no tension     limitForce: when on, f_n is clamped at ≥ 0 (Iwashita–Oda's no-tension joint);"
    );
    line!("#                  LIGGGHTS' default is off, so it is set on the pair style and on every wall");
    line!("#                  fix, as the scene's `no_tension` says");
    line!("#   sub-models     cohesion off, surface default: named although they are LIGGGHTS' defaults");
    line!(
        "#   tangential     tangential history: incremental spring kt projected onto the tangent"
    );
    line!("#                  plane, Coulomb cap coefficientFriction·f_n; kt = 0, μ = 0 where a rule has");
    line!("#                  no tangential slot; tangential_damping off, gammat_abs 0 (no c_s)");
    if plan.rolling {
        line!("#   rolling        rolling_friction epsd2: k_r = kt·R*², cap coefficientRollingFriction·R*·f_n");
    } else {
        line!("#   rolling        rolling_friction off: no rule has rolling resistance");
    }
    line!("#   planes         one fix wall/gran primitive per plane (axis-aligned); torque arm R − δ/2;");
    line!("#                  store_force yes exposes each wall's force per atom as f_force_<wall ID>");
    line!("#   gravity        one fix gravity per non-zero component (each component exact)");
    line!("#   integrator     fix nve/sphere: velocity Verlet with x, v, f at the same t_n (the core's)");
    line!("#   trace          t = step·dt; tracked fields from equal-style variables; <plane>.fn = Σ of");
    line!(
        "#                  the wall's stored force along the normal; contacts = pairs dumped with"
    );
    line!("#                  δ > 0 plus spheres with δ > 0 against each plane; e_kin_trans = compute ke,");
    line!("#                  e_kin_rot = compute erotate/sphere, e_pot = Σ −m·g·x, e_el_normal = Σ ½·k_n·δ²");
    line!("#                  (planes here, sphere pairs summed by crossdem from {PAIRS}). Every thermo");
    line!(
        "#                  column is a self-contained formula: a variable that references another"
    );
    line!("#                  v_ variable would see it rounded to %.15g.");
    line!("#");
    line!("# Contact rules of the scene:");
    rule_comments(setup, plan, names, s);
    if !plan.omitted.is_empty() {
        line!("#");
        line!(
            "# Not in the LIGGGHTS trace: {}",
            liggghts_comment(&plan.omitted.join(", "))
        );
    }
    for d in &plan.declared {
        line!("# DECLARED APPROXIMATION: {}", liggghts_comment(d));
    }
    line!("");
}

/// Names each atom type for the header.
fn type_descriptions(plan: &Plan, names: &[String]) -> Vec<String> {
    let mut type_desc = Vec::new();
    for (i, t) in plan.types.iter().enumerate() {
        type_desc.push(if t.plane {
            format!("{} = plane material `{}`", i + 1, names[t.material])
        } else {
            match (
                t.mass,
                plan.types
                    .iter()
                    .filter(|u| !u.plane && u.material == t.material)
                    .count()
                    > 1,
            ) {
                (Some(m), true) => format!(
                    "{} = spheres of material `{}` with m = {} kg",
                    i + 1,
                    names[t.material],
                    num(m)
                ),
                _ => format!("{} = spheres of material `{}`", i + 1, names[t.material]),
            }
        });
    }
    type_desc
}

/// One comment per distinct rule between the atom types that can touch.
fn rule_comments(setup: &Setup, plan: &Plan, names: &[String], s: &mut String) {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    let nt = plan.types.len();
    let mut seen = Vec::new();
    for i in 0..nt {
        for j in i..nt {
            if let Some(r) = type_rule(setup, &plan.types, i, j) {
                let (a, b) = (&plan.types[i], &plan.types[j]);
                let of_type = |t: usize| plan.sphere_type.iter().filter(|&&u| u == t + 1).count();
                // Planes come last, so `a` is a sphere type; a like pair needs two spheres.
                if a.plane || (i == j && of_type(i) < 2) {
                    continue;
                }
                let m_eff = match (a.mass, b.plane, b.mass) {
                    (Some(x), true, _) => Some(reduced_mass(x, None)),
                    (Some(x), false, Some(y)) => Some(reduced_mass(x, Some(y))),
                    _ => None,
                };
                let text = format!(
                    "#   types {}–{} ({}, `{}`–`{}`): {}",
                    i + 1,
                    j + 1,
                    if b.plane {
                        "sphere–plane"
                    } else {
                        "sphere–sphere"
                    },
                    names[a.material],
                    names[b.material],
                    describe_rule(r, m_eff)
                );
                if !seen.contains(&text) {
                    seen.push(text.clone());
                    line!("{text}");
                }
            }
        }
    }
}

fn render_particles(setup: &Setup, plan: &Plan, s: &mut String) {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    // ---- domain and particles ----
    line!("# ---- domain and particles ----");
    line!("units           si");
    line!("atom_style      sphere");
    line!("atom_modify     map array");
    if plan.staged {
        line!("# fixed: the data file's box holds the specimen and its overhanging wall meshes");
        line!("boundary        f f f");
    } else {
        line!("# shrink-wrapped with the data file's box as minimum: no sphere is ever lost");
        line!("boundary        m m m");
    }
    line!("newton          off");
    line!("communicate     single vel yes");
    line!("read_data       {PACKING}");
    line!("# masses last: `set diameter` or `density` would recompute them");
    let mut i = 0;
    let sp = &setup.spheres;
    while i < sp.len() {
        let mut j = i;
        while j + 1 < sp.len() && sp[j + 1].mass.to_bits() == sp[i].mass.to_bits() {
            j += 1;
        }
        if i == j {
            line!("set             atom {} mass {}", i + 1, num(sp[i].mass));
        } else {
            line!(
                "set             atom {}*{} mass {}",
                i + 1,
                j + 1,
                num(sp[i].mass)
            );
        }
        i = j + 1;
    }
    let rmin = sp.iter().map(|s| s.radius).fold(f64::INFINITY, f64::min);
    let skin = if rmin.is_finite() { 0.2 * rmin } else { 0.1 };
    line!("# skin 0.2·r_min; rebuild whenever any sphere moved half of it");
    line!("neighbor        {} bin", num(skin));
    line!("neigh_modify    delay 0 every 1 check yes");
    line!("");
}

/// The property matrices and the pair style; returns the model keywords the wall fixes
/// repeat.
fn render_contact_law(setup: &Setup, plan: &Plan, s: &mut String) -> String {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    let nt = plan.types.len();
    // ---- contact properties ----
    line!(
        "# ---- contact properties, one matrix per property over atom types {} ----",
        if nt == 1 {
            "1".to_string()
        } else {
            format!("1..{nt}")
        }
    );
    let mat = |f: &dyn Fn(usize, usize) -> f64| -> Vec<Vec<f64>> {
        (0..nt)
            .map(|i| (0..nt).map(|j| f(i, j)).collect())
            .collect()
    };
    let rule = |i: usize, j: usize| type_rule(setup, &plan.types, i, j);
    matrix(s, "p_kn", "kn", &plan.kn);
    matrix(
        s,
        "p_kt",
        "kt",
        &mat(&|i, j| rule(i, j).and_then(|r| r.tangential).map_or(0.0, |t| t.ks)),
    );
    matrix(
        s,
        "p_gn",
        "gamman_abs",
        &mat(&|i, j| type_cn(setup, &plan.types, i, j)),
    );
    matrix(s, "p_gt", "gammat_abs", &mat(&|_, _| 0.0));
    // The rules' own μ; a stage's replaces it through the same matrix (staged.rs).
    let mu: Vec<Option<f64>> = setup
        .rules
        .iter()
        .map(|r| r.tangential.map(|t| t.mu))
        .collect();
    friction_matrix(setup, plan, &mu, s);
    if plan.rolling {
        matrix(
            s,
            "p_mur",
            "coefficientRollingFriction",
            &mat(&|i, j| rule(i, j).and_then(|r| r.rolling).map_or(0.0, |r| r.mu_r)),
        );
    }
    // Every sub-model named (LIGGGHTS' keyword order: model, tangential, cohesion, rolling
    // friction, surface); the settings follow.
    let model = format!(
        "model hooke/stiffness tangential history cohesion off rolling_friction {} surface default",
        if plan.rolling { "epsd2" } else { "off" }
    );
    line!("");
    line!("# ---- contact law ----");
    line!(
        "pair_style      gran {model} absolute_damping on tangential_damping off limitForce {}",
        on_off(plan.limit_pair)
    );
    line!("pair_coeff      * *");
    line!("timestep        {}", num(setup.dt));
    model
}

/// The primitive wall fixes, gravity and the integrator of a plain deck.
fn render_walls(setup: &Setup, plan: &Plan, model: &str, s: &mut String) {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    line!("");
    line!("# ---- planes: store_force before the model settings (LIGGGHTS' keyword order) ----");
    let axis = ["xplane", "yplane", "zplane"];
    for w in &plan.walls {
        let p = &setup.planes[w.plane];
        line!(
            "# plane `{}`: point {} on axis {}, normal {}{}",
            liggghts_comment(&p.name),
            num(w.position),
            ["x", "y", "z"][w.axis],
            if w.sense > 0.0 { "+" } else { "−" },
            ["x", "y", "z"][w.axis]
        );
        line!(
            "fix             {} all wall/gran {model} primitive type {} {} {} store_force yes absolute_damping on tangential_damping off limitForce {}",
            w.id,
            w.atom_type,
            axis[w.axis],
            num(w.position),
            on_off(w.limit_force)
        );
    }
    gravity(setup, s);
    let fixed: Vec<String> = (0..setup.spheres.len())
        .filter(|&i| setup.spheres[i].fixed)
        .map(|i| (i + 1).to_string())
        .collect();
    if fixed.is_empty() {
        line!("fix             integr all nve/sphere");
    } else {
        // Fixed spheres are atoms outside the integrated group: forces (and gravity) reach
        // them, but nothing moves them.
        line!("group           held id {}", fixed.join(" "));
        line!("group           mobile subtract all held");
        line!("fix             integr mobile nve/sphere");
    }
    line!("");
}

/// The computes, variables, thermo columns and dumps the trace is read from.
fn render_trace(setup: &Setup, plan: &Plan, s: &mut String) {
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(s, $($a)*); }};
    }

    // ---- output ----
    line!("# ---- trace ----");
    let g = setup.gravity;
    line!("compute         ke all ke");
    line!("compute         rot all erotate/sphere");
    let mut pot = Vec::new();
    for (k, c) in ["x", "y", "z"].iter().enumerate() {
        if g[k] != 0.0 {
            pot.push(format!("{}*{c}", num(g[k])));
        }
    }
    if pot.is_empty() {
        line!("variable        pe atom 0.0");
    } else {
        line!("variable        pe atom -mass*({})", pot.join("+"));
    }
    line!("compute         pe all reduce sum v_pe");
    for w in &plan.walls {
        let d = w.overlap();
        line!(
            "compute         f{} all reduce sum f_force_{}[{}]",
            w.id,
            w.id,
            w.axis + 1
        );
        line!("variable        n{} atom {d}>0", w.id);
        line!("compute         n{} all reduce sum v_n{}", w.id, w.id);
        // k_n by sphere type against this plane: a sum of (type==T) factors when they differ.
        let kns: Vec<(usize, f64)> = (0..plan.sphere_type.len())
            .map(|i| plan.sphere_type[i])
            .fold(Vec::new(), |mut v, t| {
                if !v.iter().any(|(u, _)| *u == t) {
                    v.push((t, plan.kn[t - 1][w.atom_type - 1]));
                }
                v
            });
        let k = if kns.iter().all(|(_, k)| *k == kns[0].1) {
            num(kns.first().map_or(0.0, |x| x.1))
        } else {
            format!(
                "({})",
                kns.iter()
                    .map(|(t, k)| format!("{}*(type=={t})", num(*k)))
                    .collect::<Vec<_>>()
                    .join("+")
            )
        };
        line!("variable        e{} atom 0.5*{k}*{d}*{d}*({d}>0)", w.id);
        line!("compute         e{} all reduce sum v_e{}", w.id, w.id);
    }
    for t in &setup.track {
        for f in &t.fields {
            let col = plan
                .columns
                .iter()
                .position(|c| c.0 == format!("{}.{}", t.name, f.name()))
                .expect("tracked fields are columns");
            line!(
                "variable        t{col} equal {}   # {}",
                tracked(setup, t.body, *f),
                liggghts_comment(&plan.columns[col].0)
            );
        }
    }
    let cols: Vec<&str> = plan.thermo.iter().map(|c| c.0.as_str()).collect();
    line!("thermo_style    custom {}", cols.join(" "));
    line!("thermo_modify   format float %.17g norm no lost error flush no");
    line!("thermo          {}", plan.every);
    line!("thermo_log      {THERMO}");
    // A pair style allows one pair/gran/local compute: diff's asks for more, so the pair dump
    // reads its δ where that one puts it.
    let delta_col = if plan.contacts {
        line!(
            "compute         pgl all pair/gran/local id force_normal force_tangential history delta"
        );
        plan.contact_fields()
    } else if plan.pair_dump {
        line!("compute         pgl all pair/gran/local id delta");
        4
    } else {
        4
    };
    if plan.pair_dump {
        line!("# columns: atom IDs, periodic flag (unused), δ");
        if plan.every > 1 && !plan.steps.is_multiple_of(plan.every as u64) {
            line!(
                "dump            dl all local {} {PAIRS} c_pgl[1] c_pgl[2] c_pgl[{delta_col}]",
                plan.every
            );
            let e = plan.every;
            let n = plan.steps;
            line!(
                "variable        dnext equal (floor(step/{e})+1)*{e}*((floor(step/{e})+1)*{e}<{n})+{n}*((floor(step/{e})+1)*{e}>={n})*(step<{n})+(step+{e})*(step>={n})"
            );
            line!("dump_modify     dl every v_dnext first yes format \"%.0f %.0f %.17g\"");
        } else {
            line!(
                "dump            dl all local {} {PAIRS} c_pgl[1] c_pgl[2] c_pgl[{delta_col}]",
                plan.every
            );
            line!("dump_modify     dl format \"%.0f %.0f %.17g\"");
        }
    }
    if plan.contacts {
        s.push_str(&contact_output(plan, true, false));
    }
    if plan.particles {
        s.push_str(&super::plan::particle_output(plan));
    }
}

/// One fix gravity per non-zero component (each component exact).
fn gravity(setup: &Setup, s: &mut String) {
    let g = setup.gravity;
    for (k, c) in ["x", "y", "z"].iter().enumerate() {
        if g[k] != 0.0 {
            let v: Vec<&str> = (0..3)
                .map(|j| {
                    if j != k {
                        "0.0"
                    } else if g[k] > 0.0 {
                        "1.0"
                    } else {
                        "-1.0"
                    }
                })
                .collect();
            let _ = writeln!(
                s,
                "fix             g{c} all gravity {} vector {}",
                num(g[k].abs()),
                v.join(" ")
            );
        }
    }
}

/// The `read_data` file: box, atoms (ID, type, diameter, density, position), velocities and
/// spins, every number in shortest round-trip form.
fn packing(setup: &Setup, plan: &Plan) -> String {
    let mut s = String::new();
    // No name in the title: read_data skips the first line with one fgets of 256 bytes, so a
    // longer title would be read on as header lines. The data file carries generated text only.
    let _ = writeln!(
        s,
        "LIGGGHTS data file for {DECK} (written by crossdem {})",
        env!("CARGO_PKG_VERSION")
    );
    s.push('\n');
    let (lo, hi) = if plan.staged {
        super::staged::domain(setup)
    } else {
        super::staged::bounds(setup)
    };
    let rmax = setup.spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
    let _ = writeln!(s, "{} atoms", setup.spheres.len());
    let _ = writeln!(s, "{} atom types", plan.types.len());
    s.push('\n');
    for (k, c) in ["x", "y", "z"].iter().enumerate() {
        // The staged domain is fixed and has its margin; otherwise the largest radius, at
        // least 1 % of the extent (shrink-wrapping grows it).
        let m = if plan.staged {
            0.0
        } else {
            rmax.max(0.01 * (hi[k] - lo[k]))
        };
        let _ = writeln!(s, "{} {} {c}lo {c}hi", num(lo[k] - m), num(hi[k] + m));
    }
    s.push_str("\nAtoms\n\n");
    for (i, sp) in setup.spheres.iter().enumerate() {
        let rho = setup.materials[sp.material]
            .density
            .unwrap_or_else(|| sp.mass / (4.0 / 3.0 * std::f64::consts::PI * sp.radius.powi(3)));
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} {}",
            i + 1,
            plan.sphere_type[i],
            num(2.0 * sp.radius),
            num(rho),
            num(sp.position.x),
            num(sp.position.y),
            num(sp.position.z)
        );
    }
    s.push_str("\nVelocities\n\n");
    for (i, sp) in setup.spheres.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} {}",
            i + 1,
            num(sp.velocity.x),
            num(sp.velocity.y),
            num(sp.velocity.z),
            num(sp.spin.x),
            num(sp.spin.y),
            num(sp.spin.z)
        );
    }
    s
}
