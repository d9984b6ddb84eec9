//! A box specimen between six planes: what the trace measures (wall stresses, strain, void
//! ratio, mean speed, coordination, Love–Weber stress) and the stage controller that moves the
//! walls (prescribed speed, or the servo law of [`crate::scene::format::ServoSpec`]).
//!
//! The controller runs between steps: it reads the forces of t_n and sets each wall's speed for
//! the step to t_{n+1}, so the walls move like the spheres' positions, once per step. A stage's
//! end conditions (and its `max_time`) are checked only at output rows, every `output.every`
//! steps: that is where the YADE script and the LIGGGHTS deck can check them too (LIGGGHTS ends a
//! stage between two `run` chunks), so the three engines switch stages on the same step.

use super::World;
use crate::scene::{Setup, Specimen, WallControl};

/// Normal stress on each wall, compression positive: its contact force over its current area
/// (the product of the box's extents along the other two axes), Pa. `[axis][low, high]`.
pub fn wall_stresses(w: &World, sp: &Specimen) -> [[f64; 2]; 3] {
    let e = extents(w, sp);
    std::array::from_fn(|k| {
        let area = e[(k + 1) % 3] * e[(k + 2) % 3];
        sp.walls[k].map(|p| w.plane_force[p] / area)
    })
}

/// The box's edge lengths along x, y and z, m.
pub fn extents(w: &World, sp: &Specimen) -> [f64; 3] {
    let p = w.planes();
    std::array::from_fn(|k| p[sp.walls[k][1]].point[k] - p[sp.walls[k][0]].point[k])
}

/// What the trace reports about the specimen at one step.
#[derive(Debug, Clone, Copy)]
pub struct Measures {
    /// Mean of the two walls' stresses per axis, Pa (compression positive).
    pub sigma: [f64; 3],
    pub extents: [f64; 3],
    /// Void ratio (V_box − V_solid)/V_solid, overlaps not subtracted.
    pub void_ratio: f64,
    /// Mean sphere speed |v|, m/s.
    pub mean_speed: f64,
    /// 2·(sphere–sphere contacts)/(spheres).
    pub coordination: f64,
    /// Diagonal of the Love–Weber stress over the box volume, Pa (compression positive).
    pub love_weber: [f64; 3],
}

/// Everything but the Love–Weber stress, which costs a pass over the contacts and is filled in
/// by [`love_weber`] where it is reported.
pub fn measure(w: &World, sp: &Specimen, solid_volume: f64) -> Measures {
    let st = wall_stresses(w, sp);
    let e = extents(w, sp);
    let volume = e[0] * e[1] * e[2];
    let n = w.len().max(1) as f64;
    Measures {
        sigma: std::array::from_fn(|k| 0.5 * (st[k][0] + st[k][1])),
        extents: e,
        void_ratio: (volume - solid_volume) / solid_volume,
        mean_speed: w.mean_speed(),
        coordination: 2.0 * w.pair_contact_count() as f64 / n,
        love_weber: [f64::NAN; 3],
    }
}

/// The diagonal of the Love–Weber stress over the box of `m`, Pa (compression positive).
pub fn love_weber(w: &World, m: &Measures) -> [f64; 3] {
    let lw = w.love_weber_sum() / (m.extents[0] * m.extents[1] * m.extents[2]);
    [lw[(0, 0)], lw[(1, 1)], lw[(2, 2)]]
}

/// How each stage ended, for the run summary.
pub fn stage_ends(c: &Option<Controller>) -> Vec<crate::summary::StageEnd> {
    c.iter()
        .flat_map(|c| &c.ended)
        .map(|(name, t, met)| crate::summary::StageEnd {
            name: name.clone(),
            t: *t,
            converged: *met,
        })
        .collect()
}

/// Σ 4/3·π·r³ of the spheres, m³: the solid volume of the void ratio, in every engine.
pub fn solid_volume(setup: &Setup) -> f64 {
    setup
        .spheres
        .iter()
        .map(|s| 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3))
        .sum()
}

/// The steps after which a stage's `max_time` is up, for the engines that count steps: the
/// core ends a stage once (n − n0)·dt ≥ max_time (to 1e-12).
pub fn max_steps(setup: &Setup, st: &crate::scene::Stage) -> u64 {
    (st.until.max_time / setup.dt * (1.0 - 1e-12)).ceil() as u64
}

/// Per plane, N per (m/s) of wall speed: the force one of its contacts answers the wall's own
/// motion with over one step, the spring k_n·v·dt plus the dashpot c_n·v, the stiffest over the
/// spheres that can touch it. The adapters write these numbers into the script and the deck, so
/// the three engines run the same servo law.
pub fn plane_responses(setup: &Setup) -> Vec<f64> {
    setup
        .planes
        .iter()
        .map(|p| {
            setup
                .spheres
                .iter()
                .filter_map(|s| {
                    let r = setup.rule(s.material, p.material)?;
                    let cn = r.damping.cn(s.mass, r.kn).unwrap_or(0.0);
                    Some(r.kn * setup.dt + cn)
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

/// How each stage ended, read from a trace's `stage` column (an engine's run): a stage ends at
/// the first row with a later index. Whether its conditions held is inferred: it ended before
/// its `max_time` was up.
pub fn stage_ends_of_trace(
    setup: &Setup,
    trace: &crate::trace::Trace,
) -> Vec<crate::summary::StageEnd> {
    let (Some(t), Some(stage)) = (trace.get("t"), trace.get("stage")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut start = 0.0;
    for (k, st) in setup.stages.iter().enumerate() {
        let Some(i) = stage.iter().position(|&s| s > k as f64) else {
            break;
        };
        out.push(crate::summary::StageEnd {
            name: st.name.clone(),
            t: t[i],
            converged: t[i] - start < st.until.max_time * (1.0 - 1e-12),
        });
        start = t[i];
    }
    out
}

/// Runs the stages: wall speeds, end conditions, strain origin.
#[derive(Debug, Clone)]
pub struct Controller {
    /// Current stage; `stages.len()` when all are done.
    pub stage: usize,
    stage_start: f64,
    /// Box height at the strain origin.
    pub height0: f64,
    /// Per plane, N per (m/s) of wall speed: how much one of its contacts' force changes in a
    /// step when the wall moves (k_n·dt + c_n).
    plane_response: Vec<f64>,
    /// (stage name, end time, whether its conditions held rather than its time running out).
    pub ended: Vec<(String, f64, bool)>,
}

impl Controller {
    pub fn new(setup: &Setup, w: &mut World) -> Option<Controller> {
        let sp = setup.specimen.as_ref()?;
        if setup.stages.is_empty() {
            return None;
        }
        let mut c = Controller {
            stage: 0,
            stage_start: 0.0,
            height0: extents(w, sp)[2],
            plane_response: plane_responses(setup),
            ended: Vec::new(),
        };
        c.begin(setup, w);
        Some(c)
    }

    pub fn done(&self, setup: &Setup) -> bool {
        self.stage >= setup.stages.len()
    }

    /// Axial strain ε11 = (H0 − H)/H0 along z, compression positive.
    pub fn axial_strain(&self, w: &World, sp: &Specimen) -> f64 {
        (self.height0 - extents(w, sp)[2]) / self.height0
    }

    fn begin(&mut self, setup: &Setup, w: &mut World) {
        if setup.staged_parameters() {
            // Every stage sets all rules' coefficients, its own or the rules': a stage that
            // changed none restores what an earlier one changed.
            w.set_friction(&setup.stage_friction(self.stage));
        }
        if let Some(st) = setup.stages.get(self.stage) {
            self.stage_start = w.time();
            if st.strain_origin {
                self.height0 = extents(w, setup.specimen.as_ref().expect("stages"))[2];
            }
        }
    }

    /// After the forces of t_n: at a check (an output row, with the mean speed of `check`) ends
    /// the stage if its conditions hold or its time is up; then sets every plane's speed for
    /// the next step.
    pub fn update(&mut self, setup: &Setup, w: &mut World, check: Option<f64>) {
        let sp = setup
            .specimen
            .as_ref()
            .expect("a controller has a specimen");
        let Some(st) = setup.stages.get(self.stage) else {
            w.plane_speed.iter_mut().for_each(|v| *v = 0.0);
            return;
        };
        let stress = wall_stresses(w, sp);
        let stress_of = |p: usize| {
            (0..3)
                .flat_map(|k| (0..2).map(move |s| (k, s)))
                .find(|&(k, s)| sp.walls[k][s] == p)
                .map(|(k, s)| stress[k][s])
        };
        let u = &st.until;
        let stress_ok = u.stress_tolerance.is_none_or(|tol| {
            st.controls.iter().enumerate().all(|(p, c)| match c {
                Some(WallControl::Stress(target)) => {
                    stress_of(p).is_some_and(|s| (s - target).abs() <= tol * target)
                }
                _ => true,
            })
        });
        if let Some(mean_speed) = check {
            let speed_ok = u.mean_speed_below.is_none_or(|v| mean_speed < v);
            let strain_ok = u.axial_strain.is_none_or(|e| self.axial_strain(w, sp) >= e);
            // A relative slack: elapsed time is a sum of steps, max_time a multiple of dt.
            let elapsed = w.time() - self.stage_start;
            let met = stress_ok && speed_ok && strain_ok;
            if met || elapsed >= u.max_time * (1.0 - 1e-12) {
                self.ended.push((st.name.clone(), w.time(), met));
                self.stage += 1;
                self.begin(setup, w);
                return self.update(setup, w, check);
            }
        }
        let e = extents(w, sp);
        let servo = setup.servo.as_ref();
        for (p, c) in st.controls.iter().enumerate() {
            w.plane_speed[p] = match c {
                None => 0.0,
                Some(WallControl::Velocity(v)) => *v,
                Some(WallControl::Stress(target)) => {
                    let sv = servo.expect("validated: stress control needs a servo");
                    let k = sp
                        .axis_of(p)
                        .expect("validated: controlled planes belong to the box");
                    let area = e[(k + 1) % 3] * e[(k + 2) % 3];
                    let sigma = stress_of(p).unwrap_or(0.0);
                    let nc = w.plane_contacts[p].max(1) as f64;
                    let v = sv.gain * (target - sigma) * area / (self.plane_response[p] * nc);
                    v.clamp(-sv.max_speed, sv.max_speed)
                }
            };
        }
    }
}
