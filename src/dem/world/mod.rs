//! The simulated world and its step.
//!
//! Here: the world's state, its construction (the sphere order, the forces at t = 0) and
//! [`World::step`], which reads as the whole step. Each stage is a file of its own:
//! [`integrate`] (the kicks and the drift), [`forces`] (broad phase, merge, laws, force sums),
//! [`contacts`] (the merge's new and ended contacts, each sphere's contact list), [`accurate`]
//! (the accurate scheme's law and kicks) and [`inspect`] (probes, findings, energies, stress).

use super::broad;
use super::energy::{ContactEnergy, Energy};
use super::law::{self, Geometry, History, Kick, Kinematics, Response, StepContext};
use crate::contact::{reduced_mass, rolling_radius, ContactRule, PairLaw, PairParams};
use crate::error::{Error, Result};
use crate::scene::setup::Body;
use crate::scene::{
    Conventions, HistoryAtStep0, Integrator, Plane, Setup, WallRollingSpin, WallTorqueArm,
};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::time::{Duration, Instant};

mod accurate;
mod contacts;
mod forces;
mod inspect;
mod integrate;

type V3 = Vector3<f64>;

/// A contact between spheres a < b, or between plane a and sphere b.
#[derive(Debug, Clone)]
struct Contact {
    a: u32,
    b: u32,
    params: PairParams,
    /// (Its `n_prev`, the normal at the last evaluation, is what the `turn` guard compares
    /// with: a pair's that turns past 90° in one step tunnelled.)
    history: History,
    /// What the accurate scheme needs from the previous evaluation; `None` under the default,
    /// so that the default's contacts stay as small as they were (they are moved every step).
    edge: Option<Box<Edge>>,
}

impl Contact {
    /// The accurate scheme's correction at the last evaluation (none under the default).
    fn kick(&self) -> Kick {
        self.edge.as_deref().map_or(Kick::default(), |e| e.kick)
    }
}

/// What a sphere pair's law does to its two bodies at one evaluation: all the per-sphere sum
/// needs (a receives −force_b).
#[derive(Debug, Default, Clone, Copy)]
struct Push {
    force_b: V3,
    torque_a: V3,
    torque_b: V3,
}

/// Spheres per block of the integrator's passes (a fixed block: see [`BLOCK`]).
const SPHERE_BLOCK: usize = 512;

/// Sphere pairs per block of the law pass: fixed, so that the blocks' sums do not depend on
/// the thread count; large enough that a block is worth a hand-off between threads.
const BLOCK: usize = 256;

/// The overlap and turn guards' worst values over some contacts, and which contacts (an index
/// counting the pairs, then the walls): the first of the largest overlap and of the smallest
/// cosine, as a serial pass over all contacts would keep them.
#[derive(Debug, Clone, Copy)]
struct Worst {
    over: f64,
    over_at: usize,
    turn: f64,
    turn_at: usize,
}

impl Default for Worst {
    fn default() -> Worst {
        Worst {
            over: f64::NEG_INFINITY,
            over_at: 0,
            turn: 1.0,
            turn_at: 0,
        }
    }
}

impl Worst {
    #[inline(always)]
    fn overlap_at(&mut self, i: usize, overlap: f64) {
        if overlap > self.over {
            (self.over, self.over_at) = (overlap, i);
        }
    }

    /// A later run of contacts' worst values: on a tie the earlier contact stays.
    fn merge(&mut self, o: &Worst) {
        self.overlap_at(o.over_at, o.over);
        if o.turn < self.turn {
            (self.turn, self.turn_at) = (o.turn, o.turn_at);
        }
    }
}

/// A block's energy and the guards' worst values over it, in contact order.
#[derive(Debug, Default, Clone, Copy)]
struct BlockSum {
    energy: ContactEnergy,
    worst: Worst,
}

impl BlockSum {
    /// Contact `i`'s share.
    #[inline(always)]
    fn note(&mut self, i: usize, overlap: f64, turn: f64, e: &ContactEnergy) {
        self.worst.overlap_at(i, overlap);
        if turn < self.worst.turn {
            (self.worst.turn, self.worst.turn_at) = (turn, i);
        }
        self.energy.add(e);
    }
}

/// The accurate scheme's memory of a contact's previous evaluation, from which it locates a
/// start, end, clamp or re-engagement inside the step (docs/physics.md, "The accurate scheme").
#[derive(Debug, Default, Clone, Copy)]
struct Edge {
    /// Formed at this evaluation, inside a step (not at t = 0).
    fresh: bool,
    /// Overlap, m.
    delta: f64,
    /// The normal law before the no-tension clamp, k_n·δ + c_n·δ̇, N.
    f_free: f64,
    /// The dashpot's part of the normal force (after the clamp), N.
    diss: f64,
    /// The contact's force and torques.
    r: Kick,
    /// This evaluation's correction, for the closing half kick only.
    kick: Kick,
}

impl Edge {
    fn of(g: &Geometry, p: &PairParams, dd_sync: f64, r: &Response, kick: Kick) -> Edge {
        Edge {
            fresh: false,
            delta: g.delta,
            f_free: p.kn * g.delta + p.cn.unwrap_or(0.0) * dd_sync,
            diss: r.fn_ - p.kn * g.delta,
            r: Kick {
                force_b: r.force_b,
                torque_a: r.torque_a,
                torque_b: r.torque_b,
            },
            kick,
        }
    }
}

/// The worst value of one per-contact guard at a force evaluation, and its contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    pub value: f64,
    pub a: Body,
    pub b: Body,
    /// For `gain`: the work the contact received, J.
    pub received: f64,
}

/// One contact's state (see [`World::probe`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactProbe {
    pub a: Body,
    pub b: Body,
    /// Overlap, m.
    pub delta: f64,
    /// Normal and tangential force on b, N.
    pub fn_: f64,
    pub ft: V3,
    /// Tangential and rolling spring elongations (m, rad).
    pub spring: V3,
    pub rolling: V3,
    /// The rolling spring's stored moment on b, k_r·s, N·m (zero without the slot): what YADE's
    /// `moment_bending` and LIGGGHTS' epsd2 history hold.
    pub rolling_moment: V3,
}

/// The state of one contact, for a guard's message (computed only when one fires).
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactState {
    pub delta: f64,
    /// Approach speed, positive closing.
    pub delta_dot: f64,
    pub r_min: f64,
    pub r_sum: f64,
    pub m_eff: f64,
    pub kn: f64,
    pub cn: f64,
}

impl ContactState {
    pub fn zeta(&self) -> f64 {
        self.cn / (2.0 * (self.m_eff * self.kn).sqrt())
    }
}

/// What the last force evaluation saw, for [`crate::guards::Monitor`]: each a comparison in a
/// loop the step runs anyway.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Findings {
    /// Largest overlap over the smaller radius (for a plane contact, over the sphere's radius).
    pub overlap: Option<Found>,
    /// Smallest cosine of a sphere–sphere normal's turn since the previous step.
    pub turn: Option<Found>,
    /// Largest work a damped contact that ended gave back beyond what it received, over what it
    /// received.
    pub gain: Option<Found>,
    /// Fewest steps π·√(m*/k_n)/dt of a contact that formed.
    pub steps: Option<Found>,
}

impl Findings {
    fn new_contact(&mut self, m_eff: f64, kn: f64, dt: f64, a: Body, b: Body) {
        let steps = std::f64::consts::PI * (m_eff / kn).sqrt() / dt;
        Findings::keep(
            &mut self.steps,
            Found {
                value: steps,
                a,
                b,
                received: 0.0,
            },
            false,
        );
    }

    fn keep(slot: &mut Option<Found>, f: Found, larger: bool) {
        let better = match slot {
            None => true,
            Some(o) => (larger && f.value > o.value) || (!larger && f.value < o.value),
        };
        if better {
            *slot = Some(f);
        }
    }
}

/// One sphere's state (see [`World::sphere`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereState {
    pub position: V3,
    pub velocity: V3,
    pub spin: V3,
    pub force: V3,
    pub torque: V3,
    pub radius: f64,
    pub mass: f64,
}

/// Wall-clock time spent in each stage of the step, summed over the run.
#[derive(Debug, Default, Clone, Copy)]
pub struct StageTimers {
    pub integrate: Duration,
    pub broad: Duration,
    pub narrow: Duration,
    pub laws: Duration,
    pub scatter: Duration,
    pub energy: Duration,
}

pub struct World {
    pub dt: f64,
    pub step: u64,
    pub gravity: V3,
    // The spheres' state in the core's own order ([`broad::cell_order`]), not the scene's:
    // `order[k]` is the scene's index of the sphere at place k, `place[i]` the place of the
    // scene's sphere i. Everything the world gives out or takes in (the accessors, the
    // probes, the findings, the errors) is in the scene's indices.
    pos: Vec<V3>,
    vel: Vec<V3>,
    omega: Vec<V3>,
    force: Vec<V3>,
    torque: Vec<V3>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    order: Vec<u32>,
    place: Vec<u32>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    material: Vec<usize>,
    planes: Vec<Plane>,
    rules: Vec<ContactRule>,
    rule_index: Vec<Vec<Option<usize>>>,
    conventions: Conventions,
    pairs: Vec<Contact>,
    walls: Vec<Contact>,
    /// Normal force summed over each plane's contacts at the current step, N.
    pub plane_force: Vec<f64>,
    /// Sphere contacts on each plane at the current step.
    pub plane_contacts: Vec<usize>,
    /// Each plane's speed along its own normal (into the spheres' side), m/s, during the next
    /// step; set by a stage controller, zero otherwise.
    pub plane_speed: Vec<f64>,
    /// Work the moving planes have done on the spheres (trapezoidal, like the dissipation).
    wall_work: f64,
    /// Accumulated dissipation and current elastic store of the contacts.
    contact_energy: Energy,
    pub timers: StageTimers,
    neighbours: broad::NeighbourList,
    plane_list: broad::PlaneList,
    // Per-step scratch, kept to avoid reallocating.
    candidates: Vec<(u32, u32)>,
    /// Each plane's touching (plane, sphere) keys.
    plane_touching: Vec<Vec<(u32, u32)>>,
    /// The pairs' pushes at the last evaluation, in the order of `pairs`.
    pushes: Vec<Push>,
    /// The plane contacts' responses at the last evaluation, in the order of `walls`.
    wall_resp: Vec<Response>,
    blocks: Vec<BlockSum>,
    /// Each sphere's pair contacts, in contact order: sphere i's are
    /// `adj[adj_start[i]..adj_start[i + 1]]`, each `2·index + 1` where the sphere is the
    /// contact's b and `2·index` where it is its a. Rebuilt when the pair list changes.
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    findings: Findings,
    integrator: Integrator,
    /// Accurate scheme only (empty otherwise): the synchronous velocities predicted for the end
    /// of the step, which the dashpots see, and the event corrections of the closing half kick.
    vel_sync: Vec<V3>,
    omega_sync: Vec<V3>,
    kick_force: Vec<V3>,
    kick_torque: Vec<V3>,
}

impl World {
    /// Builds the world and evaluates the forces at t = 0, so that the first step has a_0.
    ///
    /// Under `history_at_step0 = "store"` (YADE's) that evaluation is YADE's first one: a
    /// leapfrog code starts from v(−dt/2) = v0 − a0·dt/2, so its first force evaluation, the
    /// only one whose increments it stores at t = 0, sees the velocities half a step back, and
    /// so do its dashpots. a0 depends on those forces, which depend on v(−dt/2): a fixed point,
    /// contracting by about k·dt²/m per pass, so a few passes settle it to the last bit. The
    /// world then starts from v0 with that a0 (velocity Verlet's first half kick lands on
    /// v(dt/2) = v0 + a0·dt/2 = v(−dt/2) + a0·dt, the leapfrog's), and the YADE script is given
    /// the same v(−dt/2) ([`World::half_step_back`]), so both evaluate the same first forces.
    pub fn new(setup: &Setup) -> Result<World> {
        // The positions' copies go before the world's arrays come: the resource estimate's
        // bytes per sphere is the run's peak.
        let order = {
            let pos: Vec<V3> = setup.spheres.iter().map(|s| s.position).collect();
            let radius: Vec<f64> = setup.spheres.iter().map(|s| s.radius).collect();
            broad::cell_order(&pos, &radius)
        };
        World::new_in_order(setup, order)
    }

    /// [`World::new`] in the order the scene lists its spheres, unsorted: for what a generated
    /// file takes from the core (YADE's v(−dt/2), [`World::half_step_back`]), so that the file
    /// depends on the scene alone and not on how the core lays out its memory; its set-up
    /// forces differ from the sorted world's at round-off, the order of each sphere's sum.
    pub fn new_as_listed(setup: &Setup) -> Result<World> {
        World::new_in_order(setup, (0..setup.spheres.len() as u32).collect())
    }

    /// [`World::new`] with the spheres at the places `order` gives (`order[k]`, the scene's
    /// index of the sphere at place k), read through it rather than copied: a copy of a
    /// million-sphere scene's spheres would be a third of the run's memory again.
    fn new_in_order(setup: &Setup, order: Vec<u32>) -> Result<World> {
        let placed = || order.iter().map(|&i| &setup.spheres[i as usize]);
        let v0: Vec<V3> = placed().map(|s| s.velocity).collect();
        let w0: Vec<V3> = placed().map(|s| s.spin).collect();
        let mut w = World::evaluated_at(setup, &v0, &w0, &order)?;
        if setup.conventions.history_at_step0 == HistoryAtStep0::Store && w.contact_count() > 0 {
            // Eight passes: bitwise convergence takes two or three at any stable dt; a pass
            // that still moves the last bit after eight changes nothing measurable.
            for _ in 0..8 {
                let (vb, wb) = w.half_step_back_in_order(setup);
                let next = World::evaluated_at(setup, &vb, &wb, &order)?;
                let settled = next.force == w.force && next.torque == w.torque;
                w = next;
                if settled {
                    break;
                }
            }
            w.vel = v0;
            w.omega = w0;
            if w.integrator == Integrator::Accurate {
                w.vel_sync = w.vel.clone();
                w.omega_sync = w.omega.clone();
            }
        }
        Ok(w)
    }

    /// Each sphere's velocity and spin half a step before t = 0, v0 − (f0/m + g)·dt/2 and
    /// ω0 − τ0/I·dt/2, from this world's set-up forces (a fixed sphere keeps its own): where a
    /// leapfrog code (YADE) starts so that its positions follow velocity Verlet's.
    pub fn half_step_back(&self, setup: &Setup) -> (Vec<V3>, Vec<V3>) {
        let (v, w) = self.half_step_back_in_order(setup);
        (self.in_scene_order(&v), self.in_scene_order(&w))
    }

    /// [`World::half_step_back`] in the core's order, what `new`'s fixed point iterates on.
    fn half_step_back_in_order(&self, setup: &Setup) -> (Vec<V3>, Vec<V3>) {
        let h = 0.5 * setup.dt;
        self.order
            .iter()
            .map(|&i| &setup.spheres[i as usize])
            .enumerate()
            .map(|(i, s)| {
                if s.fixed {
                    (s.velocity, s.spin)
                } else {
                    let a = self.force[i] / s.mass + setup.gravity;
                    (
                        s.velocity - a * h,
                        s.spin - self.torque[i] / s.inertia() * h,
                    )
                }
            })
            .unzip()
    }

    /// The world at t = 0 with its set-up forces evaluated at the given velocities.
    fn evaluated_at(setup: &Setup, vel: &[V3], omega: &[V3], order: &[u32]) -> Result<World> {
        let placed = || order.iter().map(|&i| &setup.spheres[i as usize]);
        let n = order.len();
        // A tenth of the smallest radius: a sphere crosses it in dozens of steps at any stable dt,
        // so the lists are rebuilt rarely and stay short.
        let skin = 0.1
            * placed()
                .map(|s| s.radius)
                .fold(f64::INFINITY, f64::min)
                .min(1e300);
        let mut w = World {
            dt: setup.dt,
            step: 0,
            gravity: setup.gravity,
            pos: placed().map(|s| s.position).collect(),
            vel: vel.to_vec(),
            omega: omega.to_vec(),
            force: vec![V3::zeros(); n],
            torque: vec![V3::zeros(); n],
            radius: placed().map(|s| s.radius).collect(),
            mass: placed().map(|s| s.mass).collect(),
            order: order.to_vec(),
            place: {
                let mut place = vec![0; order.len()];
                for (k, &i) in order.iter().enumerate() {
                    place[i as usize] = k as u32;
                }
                place
            },
            // A fixed sphere takes no force: its inverse mass and inertia are zero.
            inv_mass: placed()
                .map(|s| if s.fixed { 0.0 } else { 1.0 / s.mass })
                .collect(),
            inv_inertia: placed()
                .map(|s| if s.fixed { 0.0 } else { 1.0 / s.inertia() })
                .collect(),
            material: placed().map(|s| s.material).collect(),
            planes: setup.planes.clone(),
            rules: setup.rules.clone(),
            rule_index: setup.rule_index.clone(),
            conventions: setup.conventions,
            pairs: Vec::new(),
            walls: Vec::new(),
            plane_force: vec![0.0; setup.planes.len()],
            plane_contacts: vec![0; setup.planes.len()],
            plane_speed: vec![0.0; setup.planes.len()],
            wall_work: 0.0,
            contact_energy: Energy::default(),
            timers: StageTimers::default(),
            neighbours: broad::NeighbourList::new(skin),
            // The pair list's skin: it must not be larger (see PlaneList).
            plane_list: broad::PlaneList::new(skin),
            candidates: Vec::new(),
            plane_touching: Vec::new(),
            pushes: Vec::new(),
            wall_resp: Vec::new(),
            blocks: Vec::new(),
            adj_start: vec![0; n + 1],
            adj: Vec::new(),
            findings: Findings::default(),
            integrator: setup.integrator,
            vel_sync: Vec::new(),
            omega_sync: Vec::new(),
            kick_force: Vec::new(),
            kick_torque: Vec::new(),
        };
        if w.integrator == Integrator::Accurate {
            // At t = 0 the velocities are synchronous already.
            w.vel_sync = w.vel.clone();
            w.omega_sync = w.omega.clone();
            w.kick_force = vec![V3::zeros(); n];
            w.kick_torque = vec![V3::zeros(); n];
        }
        let ctx = StepContext {
            dt: w.dt,
            work_dt: 0.0,
            update_history: w.conventions.history_at_step0 == HistoryAtStep0::Store,
            history: w.conventions.tangential_history,
            rolling_history: w.conventions.rolling_history,
            mindlin: w.conventions.mindlin_spring,
        };
        w.compute_forces(&ctx, None);
        w.check_finite(w.first_non_finite())?;
        Ok(w)
    }

    /// The scene's sphere `i`: where it is and how it moves, and the force and torque on it.
    pub fn sphere(&self, i: usize) -> SphereState {
        let k = self.place[i] as usize;
        SphereState {
            position: self.pos[k],
            velocity: self.vel[k],
            spin: self.omega[k],
            force: self.force[k],
            torque: self.torque[k],
            radius: self.radius[k],
            mass: self.mass[k],
        }
    }

    /// One quantity of every sphere, in the scene's order.
    fn in_scene_order<T: Copy>(&self, of: &[T]) -> Vec<T> {
        self.place.iter().map(|&k| of[k as usize]).collect()
    }

    /// Every sphere's position, in the scene's order (as are the others below).
    pub fn positions(&self) -> Vec<V3> {
        self.in_scene_order(&self.pos)
    }

    pub fn velocities(&self) -> Vec<V3> {
        self.in_scene_order(&self.vel)
    }

    pub fn spins(&self) -> Vec<V3> {
        self.in_scene_order(&self.omega)
    }

    pub fn forces(&self) -> Vec<V3> {
        self.in_scene_order(&self.force)
    }

    pub fn torques(&self) -> Vec<V3> {
        self.in_scene_order(&self.torque)
    }

    pub fn radii(&self) -> Vec<f64> {
        self.in_scene_order(&self.radius)
    }

    /// The spheres' mean speed, m/s (the specimen's settling test).
    pub fn mean_speed(&self) -> f64 {
        self.vel.iter().map(|v| v.norm()).sum::<f64>() / self.vel.len() as f64
    }

    /// A body of the core's order as the scene names it.
    fn in_scene_terms(&self, b: Body) -> Body {
        match b {
            Body::Sphere(k) => Body::Sphere(self.order[k] as usize),
            plane => plane,
        }
    }

    /// A body the scene names, in the core's order.
    fn in_core_order(&self, b: Body) -> Body {
        match b {
            Body::Sphere(i) => Body::Sphere(self.place[i] as usize),
            plane => plane,
        }
    }

    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn contact_count(&self) -> usize {
        self.pairs.len() + self.walls.len()
    }

    /// Sphere–sphere contacts at the current step.
    pub fn pair_contact_count(&self) -> usize {
        self.pairs.len()
    }

    pub fn planes(&self) -> &[Plane] {
        &self.planes
    }

    /// One velocity-Verlet step: x, v and f all end at t_{n+1}. Contact laws see the half-step
    /// velocity v_{n+1/2}, exactly as LIGGGHTS' `fix nve/sphere` and YADE's leapfrog do.
    pub fn step(&mut self) -> Result<()> {
        let t0 = Instant::now();
        let accurate = self.integrator == Integrator::Accurate;
        let dt = self.dt;
        let moved = if accurate {
            self.half_kick();
            self.predict_sync();
            self.drift();
            None
        } else {
            Some(self.kick_drift())
        };
        let moving = self.plane_speed.iter().any(|&v| v != 0.0);
        let force_before = moving.then(|| self.plane_force.clone());
        for (p, v) in self.planes.iter_mut().zip(&self.plane_speed) {
            p.point += p.normal * (v * dt);
        }
        self.timers.integrate += t0.elapsed();

        let ctx = StepContext {
            dt,
            work_dt: dt,
            update_history: true,
            history: self.conventions.tangential_history,
            rolling_history: self.conventions.rolling_history,
            mindlin: self.conventions.mindlin_spring,
        };
        self.compute_forces(&ctx, moved);
        if let Some(before) = force_before {
            // A plane moves at constant speed through the step while its force goes from F_n
            // to F_{n+1}: the trapezoid, the same quadrature as the dissipated work.
            for ((f0, f1), v) in before.iter().zip(&self.plane_force).zip(&self.plane_speed) {
                self.wall_work += 0.5 * (f0 + f1) * v * dt;
            }
        }

        let t1 = Instant::now();
        let bad = if accurate {
            self.closing_kick_accurate();
            self.first_non_finite()
        } else {
            self.closing_kick()
        };
        self.step += 1;
        self.timers.integrate += t1.elapsed();
        self.check_finite(bad)
    }

    /// Sets each rule's Coulomb coefficient (`mu[i]` for rule i; `None` for a rule without a
    /// tangential slot), in the rules that mix new contacts and in every existing contact: a
    /// stage's friction. The springs keep their elongation; the next evaluation caps them at
    /// the new cone, as any step does.
    pub fn set_friction(&mut self, mu: &[Option<f64>]) {
        for (r, m) in self.rules.iter_mut().zip(mu) {
            if let (Some(t), Some(m)) = (r.tangential.as_mut(), m) {
                t.mu = *m;
            }
        }
        let index = &self.rule_index;
        let rule_of = |ma: usize, mb: usize| index[ma][mb];
        for (wall, list) in [(false, &mut self.pairs), (true, &mut self.walls)] {
            for c in list.iter_mut() {
                let (ma, mb) = if wall {
                    (
                        self.material[c.b as usize],
                        self.planes[c.a as usize].material,
                    )
                } else {
                    (self.material[c.a as usize], self.material[c.b as usize])
                };
                let m = rule_of(ma, mb).and_then(|i| mu[i]);
                if let (Some(t), Some(m)) = (c.params.tangential.as_mut(), m) {
                    t.mu = m;
                }
            }
        }
    }

    fn rule(&self, ma: usize, mb: usize) -> &ContactRule {
        let i =
            self.rule_index[ma][mb].expect("validated: every touching material pair has a rule");
        &self.rules[i]
    }
}
