//! What the deck and the reading of its output share: the [`Plan`] (atom types, walls, thermo
//! columns, declared approximations), the files a run writes, and the small formulas both the
//! plain and the staged deck write. Beneath `deck`, `staged` and `hertz`, so that none of them
//! reaches up into another for a shared type.

use crate::adapters::num;
use crate::scene::{Field, Setup};
use std::fmt::Write as _;

/// The deck, the packing it reads, and the files its run writes.
pub const DECK: &str = "deck.in";
pub const PACKING: &str = "packing.data";
pub const THERMO: &str = "thermo.txt";
pub const PAIRS: &str = "pairs.txt";
/// `crossdem diff` only: every sphere–sphere contact every step (`compute pair/gran/local`),
/// every mesh-wall contact (`compute wall/gran/local`, staged decks), and per primitive wall
/// every sphere's overlap and stored wall force (`wall_<id>.txt`).
pub const CONTACTS: &str = "contacts.txt";
pub const WALL_CONTACTS: &str = "wall_contacts.txt";
/// `run --vtk` only: every sphere's radius, position, velocity and spin on each thermo row.
pub const PARTICLES: &str = "particles.txt";
pub const LOG: &str = "log.lammps";

/// Most atom types a deck may use. Every property is a types × types matrix, and a damping
/// ratio makes each distinct sphere mass its own type (c_n = 2ζ√(m*·k_n) per type pair): a
/// packing of random radii would need thousands. Beyond this it is refused instead.
pub const MAX_TYPES: usize = 64;

/// One LIGGGHTS atom type: the spheres of one material (of one mass, when a damping ratio needs
/// the mass per type pair), or the material of planes.
#[derive(Debug, Clone, PartialEq)]
pub struct AtomType {
    pub material: usize,
    /// The mass every sphere of this type has, if they share one.
    pub mass: Option<f64>,
    pub plane: bool,
}

/// A plane as a primitive wall fix.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    pub plane: usize,
    /// Fix ID (`w1`, `w2`, …); its stored force is `f_force_<id>`.
    pub id: String,
    /// 0, 1, 2 for x, y, z.
    pub axis: usize,
    /// +1 when the normal is +axis (spheres above the plane), −1 when it is −axis.
    pub sense: f64,
    pub position: f64,
    /// 1-based atom type of the plane's material.
    pub atom_type: usize,
    pub limit_force: bool,
}

impl Wall {
    /// δ = r − (x − p)·n as a LIGGGHTS atom-style expression, written exactly as the core
    /// evaluates it for an axis-aligned normal: (x − p)·n = ±(x − p).
    pub(super) fn overlap(&self) -> String {
        let c = ["x", "y", "z"][self.axis];
        let d = if self.position == 0.0 {
            c.to_string()
        } else {
            format!("({c}-{})", num(self.position))
        };
        if self.sense > 0.0 {
            format!("(r-{d})")
        } else {
            format!("(r+{d})")
        }
    }
}

/// What one thermo column holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Quantity {
    Step,
    /// A tracked field; the index is the core's trace column.
    Field(usize),
    /// Σ over atoms of the wall's stored force along its axis.
    WallForce(usize),
    /// Number of spheres with δ > 0 against the wall.
    WallContacts(usize),
    /// A core column, by index, computed whole by the deck (staged specimens).
    Direct(usize),
    /// Σ ½·k_n·δ² against the wall.
    WallElastic(usize),
    KinTrans,
    KinRot,
    Pot,
}

/// Everything the deck and the parser share.
#[derive(Debug, Clone)]
pub struct Plan {
    pub types: Vec<AtomType>,
    /// 1-based atom type of each sphere (atom ID = index + 1).
    pub sphere_type: Vec<usize>,
    pub walls: Vec<Wall>,
    /// `kn[i][j]` for 0-based types, the pair elastic energy of dumped overlaps.
    pub kn: Vec<Vec<f64>>,
    pub thermo: Vec<(String, Quantity)>,
    /// Whether sphere–sphere overlaps are dumped (two or more spheres).
    pub pair_dump: bool,
    /// The trace columns this engine produces: the core's, less `omitted`, in the core's order.
    pub columns: Vec<(String, String)>,
    pub omitted: Vec<String>,
    pub declared: Vec<String>,
    pub limit_pair: bool,
    pub rolling: bool,
    pub every: usize,
    pub steps: u64,
    /// Loading stages: mesh walls and `run` chunks (see [`super::staged`]).
    pub staged: bool,
    /// Every contact every step (`crossdem diff`, [`crate::adapters::AdapterOptions::contacts`]);
    /// false for every other run, whose deck is then the one it always was.
    pub contacts: bool,
    /// Every sphere on every thermo row (`run --vtk`,
    /// [`crate::adapters::AdapterOptions::particles`]); false otherwise, as `contacts`.
    pub particles: bool,
}

impl Plan {
    /// Values per entry of the diff-mode `pair/gran/local` and `wall/gran/local` computes (`id
    /// force_normal force_tangential history delta`): 3 IDs, 3 + 3 forces, the history (the
    /// tangential spring's 3, and 3 more with epsd2 rolling), δ last.
    pub fn contact_fields(&self) -> usize {
        3 + 3 + 3 + 3 + if self.rolling { 3 } else { 0 } + 1
    }
}

/// The per-contact computes and dumps of a diff-mode deck (see [`CONTACTS`]).
pub fn contact_output(plan: &Plan, pairs: bool, mesh_walls: bool) -> String {
    let n = plan.contact_fields();
    let cols = |c: &str| {
        (1..=n)
            .map(|k| format!("c_{c}[{k}]"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let format = (0..n).map(|_| "%.17g").collect::<Vec<_>>().join(" ");
    let mut s = String::new();
    s.push_str(
        "# ---- crossdem diff: every contact every step; per entry the IDs, the normal and\n",
    );
    s.push_str("# tangential force on the first, the history, δ ----\n");
    if pairs {
        let _ = writeln!(
            s,
            "dump            dcp all local 1 {CONTACTS} {}",
            cols("pgl")
        );
        let _ = writeln!(s, "dump_modify     dcp format \"{format}\"");
    }
    if mesh_walls {
        let _ = writeln!(
            s,
            "compute         wgl all wall/gran/local id force_normal force_tangential history delta"
        );
        let _ = writeln!(
            s,
            "dump            dcw all local 1 {WALL_CONTACTS} {}",
            cols("wgl")
        );
        let _ = writeln!(s, "dump_modify     dcw format \"{format}\"");
    }
    if !mesh_walls {
        for w in &plan.walls {
            let _ = writeln!(s, "variable        dc{} atom {}", w.id, w.overlap());
            let _ = writeln!(
                s,
                "dump            dc{} all custom 1 wall_{}.txt id v_dc{} f_force_{}[1] f_force_{}[2] f_force_{}[3]",
                w.id, w.id, w.id, w.id, w.id, w.id
            );
            let _ = writeln!(
                s,
                "dump_modify     dc{} format \"%d %.17g %.17g %.17g %.17g\" sort id",
                w.id
            );
        }
    }
    s
}

/// Values per atom of the [`PARTICLES`] dump: ID, radius, position, velocity, spin.
pub const PARTICLE_FIELDS: usize = 11;

/// The per-atom dump of a `run --vtk` deck ([`PARTICLES`]): written on the steps the thermo
/// rows have, every `every` and the last (a dump's own `every` would miss a last step that is
/// not a multiple; `v_pnext` is the plain pair dump's schedule, which a staged deck's chunks
/// keep too, since they stop at multiples of `every` or at the last step). Sorted by ID, so a
/// block under MPI is in the scene's order too, and %.17g, so every double reads back exactly.
pub fn particle_output(plan: &Plan) -> String {
    let (e, n) = (plan.every, plan.steps);
    let mut s = String::new();
    s.push_str("# ---- crossdem run --vtk: every sphere on each thermo row ----\n");
    let _ = writeln!(
        s,
        "variable        pnext equal (floor(step/{e})+1)*{e}*((floor(step/{e})+1)*{e}<{n})+{n}*((floor(step/{e})+1)*{e}>={n})*(step<{n})+(step+{e})*(step>={n})"
    );
    let _ = writeln!(
        s,
        "dump            dp all custom 1 {PARTICLES} id radius x y z vx vy vz omegax omegay omegaz"
    );
    let format = (1..PARTICLE_FIELDS)
        .map(|_| "%.17g")
        .collect::<Vec<_>>()
        .join(" ");
    let _ = writeln!(
        s,
        "dump_modify     dp every v_pnext first yes sort id format \"%d {format}\""
    );
    s
}

pub fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

/// A tracked field of sphere `body` as an equal-style formula.
pub fn tracked(setup: &Setup, body: usize, f: Field) -> String {
    let id = body + 1;
    // LIGGGHTS' per-atom force includes fix gravity's m·g; the column is the contact force
    // alone.
    let k = match f {
        Field::Fx => 0,
        Field::Fy => 1,
        Field::Fz => 2,
        _ => 3,
    };
    let minus_weight = if k < 3 && setup.gravity[k] != 0.0 {
        format!("-mass[{id}]*({})", num(setup.gravity[k]))
    } else {
        String::new()
    };
    format!("{}[{id}]{minus_weight}", field_var(f))
}

fn field_var(f: Field) -> &'static str {
    match f {
        Field::X => "x",
        Field::Y => "y",
        Field::Z => "z",
        Field::Vx => "vx",
        Field::Vy => "vy",
        Field::Vz => "vz",
        Field::Wx => "omegax",
        Field::Wy => "omegay",
        Field::Wz => "omegaz",
        Field::Fx => "fx",
        Field::Fy => "fy",
        Field::Fz => "fz",
    }
}

/// `fix p_mu`, the Coulomb coefficient of each type pair, with `mu[r]` for rule r (a rule
/// without a tangential slot, and two planes, get 0): the scene's, or a stage's
/// ([`Setup::stage_friction`]).
pub(crate) fn friction_matrix(setup: &Setup, plan: &Plan, mu: &[Option<f64>], out: &mut String) {
    let nt = plan.types.len();
    let of = |i: usize, j: usize| {
        let (a, b) = (&plan.types[i], &plan.types[j]);
        if a.plane && b.plane {
            return 0.0;
        }
        setup.rule_index[a.material][b.material]
            .and_then(|r| mu[r])
            .unwrap_or(0.0)
    };
    let m: Vec<Vec<f64>> = (0..nt)
        .map(|i| (0..nt).map(|j| of(i, j)).collect())
        .collect();
    matrix(out, "p_mu", "coefficientFriction", &m);
}

/// A `fix property/global … peratomtypepair` with one matrix row per continuation line.
pub(crate) fn matrix(out: &mut String, id: &str, name: &str, m: &[Vec<f64>]) {
    let n = m.len();
    let _ = write!(
        out,
        "fix {id} all property/global {name} peratomtypepair {n}"
    );
    for row in m {
        out.push_str(" &\n   ");
        for v in row {
            out.push(' ');
            out.push_str(&num(*v));
        }
    }
    out.push('\n');
}
