//! The LIGGGHTS side of a staged specimen (`[specimen]`, `[servo]`, `[[stages]]`): moving mesh
//! walls driven by the core's servo law, stage loops, and the specimen's trace columns.
//!
//! Why it is built this way (each point measured on LIGGGHTS 3.8.0):
//! * **Walls are meshes.** Primitive walls cannot move. Each plane is a two-triangle rectangle
//!   (`fix mesh/surface/stress`, an STL the generator writes) that overhangs the box by the box's
//!   largest edge on every side, so no sphere ever reaches a mesh edge and every contact is a
//!   face contact: the core's infinite plane. The mesh's force and its moved reference point
//!   (components 1–3 and 7–9 of the fix's vector) give the wall force and position.
//! * **The servo reads a snapshot.** `fix move/mesh … linear/variable` evaluates its velocity in
//!   `initial_integrate`, after other meshes (and possibly the atoms) have already moved. The
//!   deck therefore copies every wall's force, position and contact count at the end of each
//!   step into one `fix ave/time 1 1 1` vector (`f_snap`), and the velocity formulas read only
//!   that: the state of t_n, as the core's controller reads it.
//! * **Stages are loops of `run` chunks** of `output.every` steps; the end conditions are tested
//!   between chunks (`if … then "jump SELF …"`), where the core tests them too (at output rows).
//!   Splitting a run into `run N pre no post no` chunks was checked to leave the trajectory bit
//!   for bit unchanged (drop-damped in 100-step and oblique-stick in 10-step chunks). Each chunk
//!   prints a thermo row at its first step again; the parser keeps the last row per step, which
//!   carries the stage (and strain origin) that drives the next step, as the core's row does.
//! * **Every formula is written out in full**: an equal-style variable that reads another `v_`
//!   variable sees it rounded to %.15g. Only a `fix ave/time` passes a variable's double on
//!   exactly: the servo laws go through one (`f_servo`), because LIGGGHTS parses a formula at
//!   every evaluation and the movers' written-out laws cost half the deck's time.

use super::plan::{Plan, Quantity, Wall};
use crate::adapters::num;
use crate::adapters::quote::liggghts_comment;
use crate::scene::{Setup, WallControl};
use std::fmt::Write as _;

/// Where wall `w`'s values sit in the `f_snap` vector (1-based): force along the axis, position
/// along the axis, spheres with δ > 0.
fn snap_force(w: &Wall) -> String {
    format!("f_snap[{}]", 3 * w.plane + 1)
}
fn snap_pos(w: &Wall) -> String {
    format!("f_snap[{}]", 3 * w.plane + 2)
}
fn snap_count(w: &Wall) -> String {
    format!("f_snap[{}]", 3 * w.plane + 3)
}

/// Formulas over the snapshot, self-contained (no `v_` references).
struct Expr<'a> {
    setup: &'a Setup,
    plan: &'a Plan,
    sp: &'a crate::scene::Specimen,
}

impl Expr<'_> {
    fn wall(&self, plane: usize) -> &Wall {
        &self.plan.walls[plane]
    }
    /// The box's edge along axis k.
    fn extent(&self, k: usize) -> String {
        let [lo, hi] = self.sp.walls[k];
        format!("({}-{})", snap_pos(self.wall(hi)), snap_pos(self.wall(lo)))
    }
    /// The current area of a wall normal to axis k.
    fn area(&self, k: usize) -> String {
        format!(
            "({}*{})",
            self.extent((k + 1) % 3),
            self.extent((k + 2) % 3)
        )
    }
    /// The core's plane force: Σ f_n on the spheres along the plane's normal. The mesh's vector
    /// holds the force on the mesh, the reaction.
    fn plane_force(&self, plane: usize) -> String {
        let w = self.wall(plane);
        if w.sense > 0.0 {
            format!("(-{})", snap_force(w))
        } else {
            snap_force(w).to_string()
        }
    }
    fn stress(&self, plane: usize) -> String {
        let k = self.sp.axis_of(plane).expect("specimen wall");
        format!("({}/{})", self.plane_force(plane), self.area(k))
    }
    fn mean_stress(&self, k: usize) -> String {
        let [lo, hi] = self.sp.walls[k];
        format!("(0.5*({}+{}))", self.stress(lo), self.stress(hi))
    }
    fn volume(&self) -> String {
        format!("({}*{}*{})", self.extent(0), self.extent(1), self.extent(2))
    }
    /// The servo's unclamped inward speed, gain·(σ_t − σ)·A/(R·max(n_c, 1)).
    fn servo_raw(&self, plane: usize, target: f64, response: f64) -> String {
        let sv = self.setup.servo.as_ref().expect("validated: a servo");
        let k = self.sp.axis_of(plane).expect("specimen wall");
        let n = snap_count(self.wall(plane));
        format!(
            "({}*({}-{})*{}/({}*({n}+({n}<1))))",
            num(sv.gain),
            num(target),
            self.stress(plane),
            self.area(k),
            num(response)
        )
    }
    /// A speed clamped at ±max_speed; `raw` is read three times, so it should be short.
    fn clamp(&self, raw: &str) -> String {
        let sv = self.setup.servo.as_ref().expect("validated: a servo");
        let cap = num(sv.max_speed);
        format!("(({raw}>{cap})*{cap}-({raw}<-{cap})*{cap}+(abs({raw})<={cap})*{raw})")
    }
}

/// The two triangles of plane `w`, overhanging the specimen's box by its largest edge.
pub fn stl(setup: &Setup, w: &Wall) -> String {
    let (lo, hi) = bounds(setup);
    let margin = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let (b, c) = ((w.axis + 1) % 3, (w.axis + 2) % 3);
    let corner = |sb: f64, sc: f64| {
        let mut p = [0.0; 3];
        p[w.axis] = w.position;
        p[b] = if sb < 0.0 {
            lo[b] - margin
        } else {
            hi[b] + margin
        };
        p[c] = if sc < 0.0 {
            lo[c] - margin
        } else {
            hi[c] + margin
        };
        p
    };
    let mut n = [0.0; 3];
    n[w.axis] = w.sense;
    let v = |p: [f64; 3]| format!("      vertex {} {} {}\n", num(p[0]), num(p[1]), num(p[2]));
    let facet = |a, b2, c2| {
        format!(
            "  facet normal {} {} {}\n    outer loop\n{}{}{}    endloop\n  endfacet\n",
            num(n[0]),
            num(n[1]),
            num(n[2]),
            v(a),
            v(b2),
            v(c2)
        )
    };
    format!(
        "solid {}\n{}{}endsolid {}\n",
        w.id,
        facet(corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0)),
        facet(corner(-1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)),
        w.id
    )
}

/// The STL file of a wall.
pub fn stl_name(w: &Wall) -> String {
    format!("{}.stl", w.id)
}

/// The box the planes span and the spheres fill, m (also the non-staged packing's box).
pub fn bounds(setup: &Setup) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &setup.planes {
        for k in 0..3 {
            lo[k] = lo[k].min(p.point[k]);
            hi[k] = hi[k].max(p.point[k]);
        }
    }
    for s in &setup.spheres {
        for k in 0..3 {
            lo[k] = lo[k].min(s.position[k] - s.radius);
            hi[k] = hi[k].max(s.position[k] + s.radius);
        }
    }
    (lo, hi)
}

/// The domain a staged deck declares (fixed boundaries): the meshes with 10 % to spare.
pub fn domain(setup: &Setup) -> ([f64; 3], [f64; 3]) {
    let (lo, hi) = bounds(setup);
    let margin = 1.1 * (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    (lo.map(|x| x - margin), hi.map(|x| x + margin))
}

/// Thermo columns of a staged deck: each a core column by name.
pub fn thermo(setup: &Setup, columns: &[(String, String)]) -> Vec<(String, Quantity)> {
    let col = |n: &str| {
        columns
            .iter()
            .position(|c| c.0 == n)
            .expect("kept columns are in the plan")
    };
    let mut t = vec![("step".to_string(), Quantity::Step)];
    for p in &setup.planes {
        let c = col(&format!("{}.fn", p.name));
        t.push((format!("v_q{c}"), Quantity::Direct(c)));
    }
    for (name, _) in columns {
        if name == "t" || name.ends_with(".fn") {
            continue;
        }
        let c = col(name);
        t.push((format!("v_q{c}"), Quantity::Direct(c)));
    }
    t
}

/// Walls, servo, trace and the stage loops: everything after the contact law.
pub fn render(setup: &Setup, plan: &Plan, model: &str, out: &mut String) {
    let sp = setup
        .specimen
        .as_ref()
        .expect("staged scenes have a specimen");
    let x = Expr { setup, plan, sp };
    render_walls(&x, model, out);
    render_snapshot(&x, out);
    render_trace(&x, out);
    render_motion(&x, out);
    render_stages(&x, out);
}

/// One mesh per plane, all in the one mesh wall fix LIGGGHTS allows.
fn render_walls(x: &Expr, model: &str, out: &mut String) {
    let (setup, plan) = (x.setup, x.plan);
    let axis = ["x", "y", "z"];
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(out, $($a)*); }};
    }

    line!("# ---- walls: one mesh and one fix wall/gran per plane ----");
    for w in &plan.walls {
        let p = &setup.planes[w.plane];
        let mut r = [0.0; 3];
        r[w.axis] = w.position;
        line!(
            "# plane `{}`: at {} = {}, normal {}{}",
            liggghts_comment(&p.name),
            axis[w.axis],
            num(w.position),
            if w.sense > 0.0 { "+" } else { "−" },
            axis[w.axis]
        );
        line!(
            "fix             {}m all mesh/surface/stress file {} type {} reference_point {} {} {}",
            w.id,
            stl_name(w),
            w.atom_type,
            num(r[0]),
            num(r[1]),
            num(r[2])
        );
    }
    // LIGGGHTS allows one mesh wall fix: all meshes share it (the generator refuses planes
    // whose limitForce settings differ).
    let ids: Vec<String> = plan.walls.iter().map(|w| format!("{}m", w.id)).collect();
    line!(
        "fix             walls all wall/gran {model} mesh n_meshes {} meshes {} absolute_damping on tangential_damping off limitForce {}",
        ids.len(),
        ids.join(" "),
        super::plan::on_off(plan.walls.first().is_some_and(|w| w.limit_force))
    );
    line!("fix             integr all nve/sphere");
    line!("");
}

/// The end-of-step copy of each wall's force, position and contact count.
fn render_snapshot(x: &Expr, out: &mut String) {
    let plan = x.plan;
    let axis = ["x", "y", "z"];
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(out, $($a)*); }};
    }

    line!("# ---- the state of t_n, copied at the end of every step: per wall its force along the");
    line!("# axis (on the mesh), its position, and the spheres with δ > 0 against it ----");
    let mut snap = Vec::new();
    for w in &plan.walls {
        let c = axis[w.axis];
        let d = if w.sense > 0.0 {
            format!("(r-({c}-f_{}m[{}]))", w.id, 7 + w.axis)
        } else {
            format!("(r+({c}-f_{}m[{}]))", w.id, 7 + w.axis)
        };
        line!("variable        n{} atom {d}>0", w.id);
        line!("compute         n{} all reduce sum v_n{}", w.id, w.id);
        snap.push(format!(
            "f_{}m[{}] f_{}m[{}] c_n{}",
            w.id,
            w.axis + 1,
            w.id,
            w.axis + 7,
            w.id
        ));
    }
    line!(
        "fix             snap all ave/time 1 1 1 {} mode scalar",
        snap.join(" ")
    );
    line!("");
}

/// Each trace column as a formula, and the thermo output.
fn render_trace(x: &Expr, out: &mut String) {
    let (setup, plan) = (x.setup, x.plan);
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(out, $($a)*); }};
    }

    line!("# ---- trace: every column a self-contained formula over f_snap ----");
    line!("variable        speed atom sqrt(vx*vx+vy*vy+vz*vz)");
    line!("compute         msp all reduce ave v_speed");
    line!("compute         cn all contact/atom");
    line!("compute         csum all reduce sum c_cn");
    line!("compute         ke all ke");
    line!("compute         rot all erotate/sphere");
    let solid = crate::dem::specimen::solid_volume(setup);
    let n = setup.spheres.len();
    // The stage index is an index-style variable advanced with `next`: redefining a variable
    // removes it and renumbers every later one, and thermo and fix move/mesh keep the numbers
    // they looked up at the first set-up (the `run … pre no` chunks do not look again).
    let stages: Vec<String> = (0..=setup.stages.len()).map(|k| k.to_string()).collect();
    line!("variable        stage index {}", stages.join(" "));
    // Tracked fields (only `crossdem diff` tracks spheres of a staged scene): column → formula.
    let tracked: Vec<(String, String)> = setup
        .track
        .iter()
        .flat_map(|t| {
            t.fields.iter().map(move |f| {
                (
                    format!("{}.{}", t.name, f.name()),
                    super::plan::tracked(setup, t.body, *f),
                )
            })
        })
        .collect();
    for (c, (name, _)) in plan.columns.iter().enumerate() {
        let f = if let Some((_, f)) = tracked.iter().find(|t| t.0 == *name) {
            f.clone()
        } else if let Some(p) = setup
            .planes
            .iter()
            .position(|p| *name == format!("{}.fn", p.name))
        {
            x.plane_force(p)
        } else {
            match name.as_str() {
                "t" => continue,
                "sigma_xx" => x.mean_stress(0),
                "sigma_yy" => x.mean_stress(1),
                "sigma_zz" => x.mean_stress(2),
                // 0 while σ3 is, as the core writes it (LIGGGHTS stops on 0/0).
                "stress_ratio" => {
                    let s3 = x.mean_stress(0);
                    format!("({}/({s3}+({s3}==0))*({s3}!=0))", x.mean_stress(2))
                }
                // h0 is a number substituted at each stage start (%.15g: 1e-15 relative).
                "eps11" => format!("((v_h0-{})/v_h0)", x.extent(2)),
                "box_x" => x.extent(0),
                "box_y" => x.extent(1),
                "box_z" => x.extent(2),
                "void_ratio" => format!("(({}-{})/{})", x.volume(), num(solid), num(solid)),
                "mean_speed" => "c_msp".into(),
                "coordination" => format!("(c_csum/{n})"),
                "stage" => "(v_stage)".into(),
                "e_kin_trans" => "c_ke".into(),
                "e_kin_rot" => "c_rot".into(),
                other => unreachable!("column {other} is not kept"),
            }
        };
        line!(
            "variable        q{c} equal {f}   # {}",
            liggghts_comment(name)
        );
    }
    let cols: Vec<&str> = plan.thermo.iter().map(|c| c.0.as_str()).collect();
    line!("thermo_style    custom {}", cols.join(" "));
    line!("thermo_modify   format float %.17g norm no lost error flush no");
    line!("thermo          {}", plan.every);
    line!("thermo_log      {}", super::plan::THERMO);
    line!("");
}

/// Each moving wall's velocity over all stages, and the variables stage starts redefine.
fn render_motion(x: &Expr, out: &mut String) {
    let (setup, plan, sp) = (x.setup, x.plan, x.sp);
    let response = crate::dem::specimen::plane_responses(setup);
    let h0_initial = setup.planes[sp.walls[2][1]].point[2] - setup.planes[sp.walls[2][0]].point[2];
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(out, $($a)*); }};
    }

    // LIGGGHTS parses an equal-style formula anew at every evaluation, and the movers evaluate
    // theirs every step: with each servo law written out in full four times (the clamp reads
    // it thrice) in every stage's term, the parser took about half of the deck's time on the
    // dense biaxial specimen. So each stage's servo law is one variable, evaluated once per
    // step by a `fix ave/time 1 1 1` after the snapshot (its f_ values are exact doubles,
    // unlike a v_ reference), and the movers clamp and select what it stored: the same
    // operations on the same values as the formula written out.
    line!("# ---- wall motion: each moving plane's velocity along its axis, one formula over all");
    line!("# stages (the term of the current stage is the one that is not multiplied by 0); each");
    line!("# stage's servo law is computed once per step, after the snapshot, into f_servo ----");
    line!("variable        zero equal 0.0");
    let moving: Vec<usize> = (0..setup.planes.len())
        .filter(|&p| setup.stages.iter().any(|st| st.controls[p].is_some()))
        .collect();
    let mut laws: Vec<String> = Vec::new();
    let mut speeds: Vec<(usize, Vec<String>)> = Vec::new();
    for &p in &moving {
        let terms: Vec<String> = setup
            .stages
            .iter()
            .enumerate()
            .filter_map(|(k, st)| {
                // Inward speed along the normal; the mesh moves along its axis by sense·v.
                let inward = match st.controls[p]? {
                    WallControl::Velocity(v) => num(v),
                    WallControl::Stress(t) => {
                        // Stages holding a wall at the same stress share its law.
                        let law = x.servo_raw(p, t, response[p]);
                        let j = match laws.iter().position(|l| *l == law) {
                            Some(j) => j,
                            None => {
                                laws.push(law);
                                laws.len() - 1
                            }
                        };
                        x.clamp(&format!("f_servo[{}]", j + 1))
                    }
                };
                Some(format!("(v_stage=={k})*{inward}"))
            })
            .collect();
        speeds.push((p, terms));
    }
    if !laws.is_empty() {
        for (j, law) in laws.iter().enumerate() {
            line!("variable        u{} equal {law}", j + 1);
        }
        let mut refs: Vec<String> = (1..=laws.len()).map(|j| format!("v_u{j}")).collect();
        // One value would make f_servo a scalar; a second keeps it the vector read above.
        if refs.len() == 1 {
            refs.push("v_zero".into());
        }
        line!(
            "fix             servo all ave/time 1 1 1 {} mode scalar",
            refs.join(" ")
        );
    }
    for (p, terms) in &speeds {
        let w = &plan.walls[*p];
        let sign = if w.sense > 0.0 { "" } else { "-" };
        line!(
            "variable        v{} equal {sign}({})",
            w.id,
            terms.join("+")
        );
    }
    for &p in &moving {
        let w = &plan.walls[p];
        let comps: Vec<String> = (0..3)
            .map(|k| {
                if k == w.axis {
                    format!("v_v{}", w.id)
                } else {
                    "v_zero".into()
                }
            })
            .collect();
        line!(
            "fix             mv{} all move/mesh mesh {}m linear/variable {}",
            w.id,
            w.id,
            comps.join(" ")
        );
    }
    // Redefined at stage starts, so defined after everything that thermo and the movers read.
    line!("variable        h0 equal {}", num(h0_initial));
    line!("variable        hnow equal {}", x.extent(2));
    line!("variable        stepnow equal step");
    line!("");
    if plan.contacts {
        line!("compute         pgl all pair/gran/local id force_normal force_tangential history delta");
        out.push_str(&super::plan::contact_output(plan, true, true));
    }
    if plan.particles {
        out.push_str(&super::plan::particle_output(plan));
    }
}

/// The stages after the first that lower a rule's friction, named, or `None`: there the
/// `run 0` set-up caps the springs of t_n at the new cone before the half-kick, where the core
/// kicks with the forces of the old one (raising μ caps nothing a smaller cone had not).
pub fn friction_lowered(setup: &Setup) -> Option<String> {
    if setup.stages.is_empty() || !setup.staged_parameters() {
        return None;
    }
    let lowered = |k: usize| {
        let (now, before) = (setup.stage_friction(k), setup.stage_friction(k - 1));
        now.iter()
            .zip(&before)
            .any(|(n, b)| matches!((n, b), (Some(n), Some(b)) if n < b))
    };
    let named: Vec<String> = (1..setup.stages.len())
        .filter(|&k| lowered(k))
        .map(|k| format!("`{}`", liggghts_comment(&setup.stages[k].name)))
        .collect();
    (!named.is_empty()).then(|| named.join(", "))
}

/// Step 0, then one loop of run chunks per stage until its condition is met.
fn render_stages(x: &Expr, out: &mut String) {
    let (setup, plan) = (x.setup, x.plan);
    macro_rules! line {
        ($($a:tt)*) => {{ let _ = writeln!(out, $($a)*); }};
    }

    let friction = |k: usize| setup.stage_friction(k);
    if setup.staged_parameters() && friction(0) != friction(setup.stages.len()) {
        line!("# the first stage's friction, read by the set-up of step 0");
        super::plan::friction_matrix(setup, plan, &friction(0), out);
    }
    line!("# step 0: set-up and its thermo row");
    line!("run             0 post no");
    let every = plan.every as u64;
    let total = plan.steps;
    line!(
        "variable        chunk equal {every}*(step+{every}<={total})+({total}-step)*(step+{every}>{total})"
    );
    for (k, st) in setup.stages.iter().enumerate() {
        line!("");
        line!("# ---- stage {k}: {} ----", liggghts_comment(&st.name));
        if k > 0 {
            line!("next            stage");
        }
        if st.strain_origin {
            line!("variable        h0 equal ${{hnow}}");
        }
        if k > 0 && setup.staged_parameters() && friction(k) != friction(k - 1) {
            // LIGGGHTS 3.8.0 reads coefficientFriction into the contact models only at a
            // run's init (`pre no` keeps the old μ, measured): a `run 0` with its set-up takes
            // the redefined matrix, the contact history kept. Its set-up re-evaluates the
            // forces of t_n, which the first step's half-kick then uses, with the velocities
            // it finds in the dashpots: so it finds the step's own v_{n−1/2} = v_n − f_n·dt/2m,
            // and v_n is put back after it (docs/engines.md#per-stage-friction).
            let half = num(setup.dt / 2.0);
            line!("# this stage's friction: read at the set-up of the run 0 that follows, whose");
            line!("# force evaluation sees the half-step velocities the step's own saw");
            line!("fix             vn all store/state 0 vx vy vz");
            for c in ["x", "y", "z"] {
                line!("variable        h{c} atom v{c}-f{c}*{half}/mass");
            }
            line!("velocity        all set v_hx v_hy v_hz units box");
            super::plan::friction_matrix(setup, plan, &friction(k), out);
            line!("run             0 post no");
            for (i, c) in ["x", "y", "z"].iter().enumerate() {
                line!("variable        r{c} atom f_vn[{}]", i + 1);
            }
            line!("velocity        all set v_rx v_ry v_rz units box");
            line!("unfix           vn");
        }
        let u = &st.until;
        let mut conds = Vec::new();
        if let Some(tol) = u.stress_tolerance {
            for (p, c) in st.controls.iter().enumerate() {
                if let Some(WallControl::Stress(t)) = c {
                    conds.push(format!(
                        "(abs({}-{})<={})",
                        x.stress(p),
                        num(*t),
                        num(tol * t)
                    ));
                }
            }
        }
        if let Some(v) = u.mean_speed_below {
            conds.push(format!("(c_msp<{})", num(v)));
        }
        if let Some(e) = u.axial_strain {
            conds.push(format!("(((v_h0-{})/v_h0)>={})", x.extent(2), num(e)));
        }
        let met = if conds.is_empty() {
            "1".to_string()
        } else {
            conds.join("*")
        };
        let max_steps = crate::dem::specimen::max_steps(setup, st);
        line!("variable        met{k} equal {met}");
        line!("variable        go{k} equal (step<${{stepnow}}+{max_steps})*(step<{total})");
        line!("label           stage{k}");
        line!("run             ${{chunk}} pre no post no");
        line!("if              \"${{met{k}}} > 0\" then \"jump SELF done{k}\"");
        line!("if              \"${{go{k}}} > 0\" then \"jump SELF stage{k}\"");
        line!("label           done{k}");
    }
    line!("");
    line!("# all stages done: the walls stop; the last row again, with the index after the last stage");
    line!("next            stage");
    line!("run             0 pre no post no");
}
