//! The trace's columns: which a scene's run writes, named and with their units. Every engine
//! writes the same ones, and a tolerance may name only these, so the schema lives with the scene
//! rather than in any one runner.

use super::setup::Setup;
use crate::contact::Damping;

/// Which slots exist anywhere in the scene decides which energy columns the trace has: a slot
/// that no rule uses adds no column.
pub(crate) struct EnergyColumns {
    damping: bool,
    tangential: bool,
    tangential_dashpot: bool,
    rolling: bool,
    walls: bool,
}

impl EnergyColumns {
    pub(crate) fn of(setup: &Setup) -> EnergyColumns {
        let r = &setup.rules;
        EnergyColumns {
            damping: r.iter().any(|r| r.damping != Damping::None),
            tangential: r.iter().any(|r| r.tangential.is_some()),
            tangential_dashpot: r.iter().any(|r| r.tangential.is_some_and(|t| t.cs > 0.0)),
            rolling: r.iter().any(|r| r.rolling.is_some()),
            walls: !setup.stages.is_empty(),
        }
    }

    pub(crate) fn names(&self) -> Vec<&'static str> {
        let mut v = vec!["e_kin_trans", "e_kin_rot", "e_pot", "e_el_normal"];
        if self.tangential {
            v.push("e_el_tangential");
        }
        if self.rolling {
            v.push("e_el_rolling");
        }
        if self.damping {
            v.push("e_diss_normal");
        }
        if self.tangential_dashpot {
            v.push("e_diss_tangential_dashpot");
        }
        if self.tangential {
            v.push("e_diss_tangential_slip");
        }
        if self.rolling {
            v.push("e_diss_rolling");
        }
        if self.walls {
            v.push("e_wall_work");
        }
        v.push("e_total");
        v
    }
}

/// The trace columns of a scene, shared by every engine that runs it.
pub fn columns(setup: &Setup) -> Vec<(String, String)> {
    let mut c = vec![("t".to_string(), "s".to_string())];
    for t in &setup.track {
        for f in &t.fields {
            c.push((format!("{}.{}", t.name, f.name()), f.unit().to_string()));
        }
    }
    for p in &setup.planes {
        c.push((format!("{}.fn", p.name), "N".into()));
    }
    c.push(("contacts".into(), "-".into()));
    if setup.specimen.is_some() {
        c.extend(
            SPECIMEN_COLUMNS
                .iter()
                .map(|(n, u)| (n.to_string(), u.to_string())),
        );
    }
    for n in EnergyColumns::of(setup).names() {
        c.push((n.into(), "J".into()));
    }
    c
}

/// The specimen's columns (a scene with a `[specimen]`): wall stresses per axis (mean of the two
/// walls, compression positive), σ1 = σ_zz (axial), σ3 = σ_xx (lateral), their ratio, ε11, the
/// box, void ratio, mean speed, coordination, the Love–Weber diagonal and the stage index.
const SPECIMEN_COLUMNS: &[(&str, &str)] = &[
    ("sigma_xx", "Pa"),
    ("sigma_yy", "Pa"),
    ("sigma_zz", "Pa"),
    ("stress_ratio", "-"),
    ("eps11", "-"),
    ("box_x", "m"),
    ("box_y", "m"),
    ("box_z", "m"),
    ("void_ratio", "-"),
    ("mean_speed", "m/s"),
    ("coordination", "-"),
    ("lw_xx", "Pa"),
    ("lw_yy", "Pa"),
    ("lw_zz", "Pa"),
    ("stage", "-"),
];
