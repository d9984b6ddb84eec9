//! Hertz rules in a LIGGGHTS deck: `model hertz tangential history` (docs/hertz.md).
//!
//! The deck is the linear one with its law rewritten: the same atom types, walls, integrator
//! and trace, and in place of the k_n/k_t/γ matrices the materials' `youngsModulus` and
//! `poissonsRatio` per type with `coefficientRestitution` and `coefficientFriction` per type
//! pair, from which LIGGGHTS mixes Y*, G* and β itself (`global_properties.cpp`) exactly as the
//! core does. A plane's type gets E = 1e150 and ν = 0: its compliance (1 − 0²)/1e150 is far
//! below the last bit of the sphere's, so LIGGGHTS' mixed Y* and G* are the rigid-plane ones to
//! the bit. Each rewrite must find its line exactly once, so a change to the linear deck
//! cannot leave a linear law behind in a Hertz deck.

use super::deck;
use super::plan::{Plan, Quantity};
use super::ENGINE;
use crate::adapters::{num, Generated};
use crate::contact::Damping;
use crate::contact::DampingSource;
use crate::error::{Error, Result};
use crate::scene::Setup;
use std::fmt::Write as _;

/// A plane's Young's modulus: rigid, see the module's note.
const RIGID_YOUNG: f64 = 1e150;

pub(super) fn any(setup: &Setup) -> bool {
    setup.rules.iter().any(|r| r.hertz.is_some())
}

fn unsupported(setup: &Setup, why: impl Into<String>) -> Error {
    Error::Unsupported {
        engine: ENGINE.into(),
        case: setup.name.clone(),
        why: why.into(),
    }
}

/// What of a Hertz scene LIGGGHTS can express, or why not.
fn supported(setup: &Setup) -> Result<()> {
    if setup.rules.iter().any(|r| r.hertz.is_none()) {
        return Err(unsupported(
            setup,
            "the scene mixes Hertz and linear rules; one LIGGGHTS pair style has one model",
        ));
    }
    if setup
        .rules
        .windows(2)
        .any(|w| w[0].no_tension != w[1].no_tension)
    {
        return Err(unsupported(
            setup,
            "the Hertz rules differ in `no_tension`; the deck sets one limitForce for them all",
        ));
    }
    if !setup.stages.is_empty() {
        return Err(unsupported(
            setup,
            "a staged Hertz scene (mesh walls) is not mapped yet",
        ));
    }
    for (i, r) in setup.rules.iter().enumerate() {
        let h = r.hertz.expect("checked above");
        match h.source {
            DampingSource::None => {}
            DampingSource::LiggghtsRestitution { e } if e > 0.05 => {}
            DampingSource::LiggghtsRestitution { e } => {
                return Err(unsupported(
                    setup,
                    format!(
                        "contacts[{i}]: LIGGGHTS requires 0.05 < coefficientRestitution ≤ 1, the \
                         scene gives e = {}",
                        num(e)
                    ),
                ))
            }
            DampingSource::YadeRestitution { .. } => {
                return Err(unsupported(
                    setup,
                    format!(
                        "contacts[{i}]: YADE's `en` (Thornton's fit); LIGGGHTS maps a \
                         restitution coefficient its own way (rule = \"liggghts\")"
                    ),
                ))
            }
            DampingSource::Beta => {
                return Err(unsupported(
                    setup,
                    format!(
                        "contacts[{i}]: YADE's betan/betas; LIGGGHTS takes a restitution \
                         coefficient (damping = {{ model = \"restitution\", e, rule = \
                         \"liggghts\" }})"
                    ),
                ))
            }
        }
    }
    if let Some(m) = setup
        .materials
        .iter()
        .find(|m| m.elastic.is_some_and(|(_, nu)| nu < 0.0))
    {
        return Err(unsupported(
            setup,
            format!(
                "material `{}` has ν < 0; LIGGGHTS requires 0 ≤ poissonsRatio ≤ 0.5",
                m.name
            ),
        ));
    }
    Ok(())
}

/// The scene as the linear deck builder sees it: the Hertz rules' linear stand-ins without
/// their dashpots. The linear law's refusals of a tangential dashpot and of a tensile tail under
/// a slider are about the core's linear slider, which tests spring plus dashpot against μ·f_n;
/// the Hertz law does what LIGGGHTS does (the spring alone against μ·|f_n|, the dashpot only
/// while sticking), and the dashpots are LIGGGHTS' own, from coefficientRestitution.
fn skeleton(setup: &Setup) -> Setup {
    let mut s = setup.clone();
    for r in &mut s.rules {
        r.damping = Damping::None;
        if let Some(t) = &mut r.tangential {
            t.cs = 0.0;
        }
    }
    s
}

/// The linear plan with the columns a Hertz deck cannot fill: the deck's elastic energies are
/// ½k_n·δ² (walls in the deck, pairs in the parser), not 2/5·k·δ^{5/2}.
pub(super) fn plan(setup: &Setup) -> Result<Plan> {
    supported(setup)?;
    let mut p = deck::plan_linear(&skeleton(setup))?;
    p.thermo
        .retain(|(_, q)| !matches!(q, Quantity::WallElastic(_)));
    for name in ["e_el_normal", "e_total"] {
        if !p.omitted.iter().any(|o| o == name) {
            p.omitted.push(name.into());
        }
    }
    p.columns.retain(|c| !p.omitted.contains(&c.0));
    for row in &mut p.kn {
        row.iter_mut().for_each(|k| *k = 0.0);
    }
    p.declared.push(
        "the LIGGGHTS trace has no e_el_normal (nor e_total) for a Hertz rule: the deck's energy \
         expression is the linear ½k_n·δ² and is not rewritten yet"
            .into(),
    );
    Ok(p)
}

/// `text` with `old` replaced by `new`, which must occur `count` times.
fn rewrite(text: &mut String, old: &str, new: &str, count: usize) {
    let found = text.matches(old).count();
    assert_eq!(
        found, count,
        "the linear deck changed: `{old}` occurs {found} times, the Hertz rewrite expects {count}"
    );
    *text = text.replace(old, new);
}

pub(super) fn render(setup: &Setup, plan: &Plan) -> Generated {
    let mut g = deck::render_linear(&skeleton(setup), plan);
    let text = &mut g.files[0].1;
    let nt = plan.types.len();
    let rule = |i: usize, j: usize| {
        let (a, b) = (&plan.types[i], &plan.types[j]);
        if a.plane && b.plane {
            return None;
        }
        setup.rule(a.material, b.material).and_then(|r| r.hertz)
    };

    let mut props = String::new();
    props.push_str(
        "# Hertz: LIGGGHTS mixes Y*, G* (Mindlin's) and β = ln e/√(ln²e + π²) from these; a \
         plane's\n# type is rigid (E = 1e150, ν = 0: its compliance is below the last bit of any \
         sphere's)\nhard_particles  yes\n",
    );
    let per_type = |f: &dyn Fn(usize) -> f64| -> String {
        (0..nt).map(|i| format!(" {}", num(f(i)))).collect()
    };
    let elastic = |i: usize| {
        let t = &plan.types[i];
        if t.plane {
            (RIGID_YOUNG, 0.0)
        } else {
            setup.materials[t.material]
                .elastic
                .expect("validation: a sphere material under a Hertz rule is elastic")
        }
    };
    let _ = writeln!(
        props,
        "fix             p_E all property/global youngsModulus peratomtype{}",
        per_type(&|i| elastic(i).0)
    );
    let _ = writeln!(
        props,
        "fix             p_nu all property/global poissonsRatio peratomtype{}",
        per_type(&|i| elastic(i).1)
    );
    let matrix = |f: &dyn Fn(usize, usize) -> f64| -> Vec<Vec<f64>> {
        (0..nt)
            .map(|i| (0..nt).map(|j| f(i, j)).collect())
            .collect()
    };
    // Type pairs that never touch get the neutral e = 1 (LIGGGHTS checks every entry).
    let restitution = matrix(&|i, j| match rule(i, j).map(|h| h.source) {
        Some(DampingSource::LiggghtsRestitution { e }) => e,
        _ => 1.0,
    });
    let friction = matrix(&|i, j| rule(i, j).and_then(|h| h.mu).unwrap_or(0.0));
    for (id, name, m) in [
        ("p_e", "coefficientRestitution", &restitution),
        ("p_mu", "coefficientFriction", &friction),
    ] {
        let _ = write!(
            props,
            "fix             {id} all property/global {name} peratomtypepair {nt}"
        );
        for row in m {
            props.push_str(" &\n   ");
            for v in row {
                props.push(' ');
                props.push_str(&num(*v));
            }
        }
        props.push('\n');
    }
    let start = text
        .find("fix p_kn all property/global kn peratomtypepair")
        .expect("the linear deck writes the kn matrix");
    let end = text[start..]
        .find("\n# ---- contact law ----")
        .map(|k| start + k)
        .expect("the linear deck has a contact-law section");
    text.replace_range(start..end, props.trim_end());

    let walls = plan.walls.len();
    rewrite(
        text,
        "model hooke/stiffness tangential history",
        "model hertz tangential history",
        1 + walls,
    );
    rewrite(
        text,
        " absolute_damping on tangential_damping off limitForce",
        " tangential_damping on limitForce",
        1 + walls,
    );
    rewrite(
        text,
        "#   normal law     pair_style gran / fix wall/gran model hooke/stiffness: f_n = k_n·δ + c_n·δ̇\n",
        "#   normal law     pair_style gran / fix wall/gran model hertz: f_n = 4/3·Y*·√(R*δ)·δ + γ_n·δ̇,\n\
         #                  γ_n = −2√(5/6)·β·√(m*·2Y*√(R*δ)), Y* and β mixed by LIGGGHTS from the\n\
         #                  properties below (the core's E* and ζ_n = −√(5/6)·β); THE LINES ON THE\n\
         #                  LINEAR LAW THAT FOLLOW DO NOT APPLY to this deck:\n",
        1,
    );
    rewrite(
        text,
        "#                  no tangential slot; tangential_damping off, gammat_abs 0 (no c_s)\n",
        "#                  no tangential slot; here k_t = 8G*√(R*δ) and tangential_damping on:\n\
         #                  γ_t = −2√(5/6)·β·√(m*·k_t) while sticking\n",
        1,
    );
    // The rules as the linear stand-ins describe them would mislead: each Hertz rule instead.
    let head = "# Contact rules of the scene:\n";
    if let Some(at) = text.find(head) {
        let from = at + head.len();
        let mut to = from;
        while text[to..].starts_with("#   types") {
            to += text[to..].find('\n').map_or(text.len() - to, |k| k + 1);
        }
        let lines: String = crate::contact::describe(&setup.rules)
            .iter()
            .map(|l| format!("#   {}\n", crate::adapters::quote::liggghts_comment(l)))
            .collect();
        text.replace_range(from..to, &lines);
    }
    g
}
