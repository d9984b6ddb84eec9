//! Hertz rules in a YADE script: `FrictMat`, `Ip2_FrictMat_FrictMat_MindlinPhys` and
//! `Law2_ScGeom_MindlinPhys_Mindlin` (docs/hertz.md, "YADE").
//!
//! The script is the linear one with its law rewritten, so that no linear scene's script (and
//! no stored reference's hash) changes. Sphere pairs are YADE's own: its Ip2 mixes E*, Mindlin's
//! G* and R* from the materials and radii as the core does. A plane is not: YADE gives a Wall or
//! Box contact R* = r/2 (both `refR` are the sphere's radius) and mixes in the wall material's
//! E, and no wall material can undo the factor √2. So every sphere–plane interaction is created
//! before the run with the rigid-plane kno = 4/3·E*·√r and kso = 8·G*·√r written into it, and
//! `neverErase` keeps it (and those values) through the gaps between contacts; YADE would start
//! a new contact from zero shear, so a small runner zeroes the shear of every separated pair.

use super::{exact_angle, min_values, unsupported, MaterialValues};
use crate::contact::DampingSource;
use crate::contact::{ContactRule, Damping};
use crate::error::Result;
use crate::scene::Setup;

/// What the script needs of the Hertz rules, decided before it is written.
#[derive(Debug, Clone)]
pub(super) struct Mindlin {
    /// `FrictMat(young, poisson)` per material; a plane's material is a placeholder (its
    /// contacts get the rigid values written in).
    pub young: Vec<f64>,
    pub poisson: Vec<f64>,
    /// The Ip2's damping (one for every damped rule).
    pub damping: Option<Ip2Damping>,
    /// (sphere index, plane index, kno, kso) of every sphere–plane pair a Hertz rule joins.
    pub rigid: Vec<(usize, usize, f64, f64)>,
}

/// How the Ip2 is given the damping: the ratios, or YADE's `en`, from which it computes
/// Thornton's β itself (so every run checks the core's fit against YADE's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Ip2Damping {
    Beta { betan: f64, betas: f64 },
    En(f64),
}

pub(super) fn any(setup: &Setup) -> bool {
    setup.rules.iter().any(|r| r.hertz.is_some())
}

/// What of a Hertz scene YADE's Mindlin law can run exactly, and its values; the declared
/// approximations are pushed onto `declared`.
pub(super) fn plan(
    setup: &Setup,
    names: &[String],
    pairs: &[super::TouchingPair],
    declared: &mut Vec<String>,
) -> Result<(Mindlin, Vec<MaterialValues>)> {
    if setup.rules.iter().any(|r| r.hertz.is_none()) {
        return Err(unsupported(
            setup,
            "the scene mixes Hertz and linear rules; the script has one InteractionLoop law",
        ));
    }
    if !setup.stages.is_empty() {
        return Err(unsupported(
            setup,
            "a staged Hertz scene is not mapped onto YADE yet",
        ));
    }
    let mut beta: Option<Ip2Damping> = None;
    for (a, b, r, _, _) in pairs {
        let pair = format!("`{}`–`{}`", names[*a], names[*b]);
        let h = r.hertz.expect("checked above");
        let damped = r.damping != Damping::None || h.zeta_t > 0.0;
        if damped && !r.no_tension {
            return Err(unsupported(
                setup,
                format!(
                    "rule {pair} has a dashpot without the no-tension clamp; YADE's Mindlin law \
                     clamps its viscous part so that f_n ≥ 0 (set no_tension = true)"
                ),
            ));
        }
        if damped && setup.spheres.iter().any(|s| s.fixed) {
            return Err(unsupported(
                setup,
                format!(
                    "rule {pair} is damped in a scene with fixed spheres: YADE's Mindlin law \
                     takes the moving sphere's mass as m̄ there, which the core does not"
                ),
            ));
        }
        if damped {
            let this = match h.source {
                DampingSource::YadeRestitution { e } => Ip2Damping::En(e),
                _ => Ip2Damping::Beta {
                    betan: h.zeta_n,
                    betas: h.zeta_t,
                },
            };
            match beta {
                Some(b) if b != this => {
                    return Err(unsupported(
                        setup,
                        "the Hertz rules have different damping ratios; the script gives the \
                         Ip2 one betan and one betas",
                    ))
                }
                _ => beta = Some(this),
            }
        }
        if r.tangential.is_some()
            && setup.conventions.tangential_history == crate::scene::HistoryUpdate::Project
        {
            declared.push(format!(
                "rule {pair}: YADE rotates the tangential history with the contact frame; the \
                 scene asks for projection (LIGGGHTS')"
            ));
        }
    }
    // Undamped rules among damped ones would need a MatchMaker per material pair.
    if beta.is_some() && pairs.iter().any(|p| p.2.damping == Damping::None) {
        return Err(unsupported(
            setup,
            "some Hertz rules are damped and some not; the script gives the Ip2 one betan",
        ));
    }
    let phi = min_values(
        names.len(),
        &pairs
            .iter()
            .map(|(a, b, r, _, _)| (*a, *b, r.tangential.map_or(0.0, |t| exact_angle(t.mu))))
            .collect::<Vec<_>>(),
        "friction angle",
        names,
    )
    .map_err(|e| unsupported(setup, e))?;
    // Placeholder elastic data on plane materials: the rigid values replace what Ip2 mixes.
    let (young, poisson): (Vec<f64>, Vec<f64>) = setup
        .materials
        .iter()
        .map(|m| m.elastic.unwrap_or((1.0, 0.0)))
        .unzip();
    let mut rigid = Vec::new();
    for (i, s) in setup.spheres.iter().enumerate() {
        for (k, p) in setup.planes.iter().enumerate() {
            let Some(h) = setup.rule(s.material, p.material).and_then(|r| r.hertz) else {
                continue;
            };
            // The core's own coefficients for this pair (R* = r against a plane).
            let c = h.pair(s.mass, s.radius, true);
            rigid.push((i, k, c.kn, 8.0 * h.g_star * s.radius.sqrt()));
        }
    }
    if !rigid.is_empty() {
        declared.push(
            "each sphere–plane interaction is created before the run with the rigid-plane kno \
             and kso written in (YADE's own Ip2 would take R* = r/2 and the wall's modulus) and \
             kept by neverErase; a separated pair's shear is zeroed, as a new YADE contact's is"
                .into(),
        );
    }
    let mats = phi
        .into_iter()
        .map(|friction_angle| MaterialValues {
            kn: 0.0,
            cn: 0.0,
            ks: 0.0,
            cs: 0.0,
            friction_angle,
        })
        .collect();
    Ok((
        Mindlin {
            young,
            poisson,
            damping: beta,
            rigid,
        },
        mats,
    ))
}

/// The scene's constants of the Mindlin law: materials, the Ip2's damping, the rigid planes.
pub(super) fn render_materials(
    m: &Mindlin,
    rules: &[ContactRule],
    mats: &[MaterialValues],
    names: &[String],
    s: &mut String,
) {
    let r = super::real;
    super::line(
        s,
        "# The Hertz rules (the core's values, which YADE's Ip2 mixes alike):",
    );
    for d in crate::contact::describe(rules) {
        super::line(s, &format!("#   {}", super::python_comment(&d)));
    }
    super::line(s, "MATERIAL_KIND = 'mindlin'");
    super::line(
        s,
        "MATERIALS = [  # in the scene's order: packing.csv and PLANES give the index",
    );
    for (i, v) in mats.iter().enumerate() {
        super::line(
            s,
            &format!(
                "    dict(young={}, poisson={}, frictionAngle={}),  # {}",
                r(m.young[i]),
                r(m.poisson[i]),
                r(v.friction_angle),
                super::python_comment(&names[i])
            ),
        );
    }
    super::line(s, "]");
    let damping = match m.damping {
        None => String::new(),
        Some(Ip2Damping::Beta { betan, betas }) => {
            format!("betan={}, betas={}", r(betan), r(betas))
        }
        // es defaults to en, as the scene's rule has it.
        Some(Ip2Damping::En(e)) => format!("en={}", r(e)),
    };
    super::line(
        s,
        &format!(
            "MINDLIN = dict({damping})  # c = 2β·√(m̄·k), k the tangent stiffness, while δ > 0"
        ),
    );
    super::line(
        s,
        "RIGID = [  # sphere index, plane index, kno = 4/3·E*·√r, kso = 8·G*·√r of a rigid plane",
    );
    for (i, k, kno, kso) in &m.rigid {
        super::line(s, &format!("    ({i}, {k}, {}, {}),", r(*kno), r(*kso)));
    }
    super::line(s, "]");
}

/// `text` with `old` replaced by `new`, which must occur `count` times.
fn rewrite(text: &mut String, old: &str, new: &str, count: usize) {
    let found = text.matches(old).count();
    assert_eq!(
        found, count,
        "the linear script changed: `{old}` occurs {found} times, the Mindlin rewrite expects \
         {count}"
    );
    *text = text.replace(old, new);
}

/// body.py with the Mindlin law in place of ViscEl's.
pub(super) fn body(linear: &str) -> String {
    let mut t = linear.to_string();
    rewrite(
        &mut t,
        "if MATERIAL_KIND == 'viscel':",
        "if MATERIAL_KIND == 'mindlin':",
        2,
    );
    rewrite(
        &mut t,
        "        mat = ViscElMat(kn=p['kn'], cn=p['cn'], ks=p['ks'], cs=p['cs'],\n                        frictionAngle=p['frictionAngle'], density=real('1'))\n",
        "        mat = FrictMat(young=p['young'], poisson=p['poisson'],\n                       frictionAngle=p['frictionAngle'], density=real('1'))\n",
        1,
    );
    rewrite(
        &mut t,
        "        [Ip2_ViscElMat_ViscElMat_ViscElPhys()],\n        [Law2_ScGeom_ViscElPhys_Basic()])\n",
        "        [Ip2_FrictMat_FrictMat_MindlinPhys(**MINDLIN)],\n        [Law2_ScGeom_MindlinPhys_Mindlin(neverErase=True)])\n",
        1,
    );
    rewrite(&mut t, "O.dt = DT\n", RIGID_PLANES, 1);
    // The spring's force and energy are Hertz's; a separated (kept) pair has none.
    rewrite(
        &mut t,
        "        el += i.phys.kn * d * d / 2\n",
        "        spring = i.phys.kno * d ** real('1.5') if d > 0 else real('0')\n        el += real('0.4') * spring * d\n",
        1,
    );
    rewrite(
        &mut t,
        "            et += i.phys.shearForce.squaredNorm() / (2 * i.phys.ks)\n",
        "            et += i.phys.shearElastic.squaredNorm() / (2 * i.phys.ks)\n",
        1,
    );
    rewrite(
        &mut t,
        "            dis = fn - i.phys.kn * d\n",
        "            dis = fn - spring\n",
        1,
    );
    t
}

/// `crossdem diff`'s recorder with the kept, separated pairs left out: the core's contact
/// ends at δ = 0.
pub(super) fn contact_recorder(script: &mut String) {
    rewrite(
        script,
        "        if not i.isReal:\n            continue\n        ends =",
        "        if not i.isReal or i.geom.penetrationDepth < 0:\n            continue\n        ends =",
        1,
    );
}

const RIGID_PLANES: &str = r#"O.dt = DT

# Rigid planes: YADE's Ip2 gives a Wall or Box contact R* = r/2 and the wall's modulus, so each
# sphere-plane interaction is made now and given the rigid values; neverErase keeps it (and any
# separated sphere pair) between contacts, and forget() zeroes a separated pair's shear, as a
# new YADE contact starts with none.
for sphere, plane, kno, kso in RIGID:
    made = utils.createInteraction(spheres[sphere], planes[plane])
    made.phys.kno = kno
    made.phys.kso = kso


def forget():
    for i in O.interactions:
        if i.isReal and i.geom.penetrationDepth < 0:
            i.phys.shearElastic = Vector3(0, 0, 0)


if HAS_TANGENTIAL:
    O.engines = O.engines[:3] + [PyRunner(command='forget()', iterPeriod=1)] + O.engines[3:]
"#;
