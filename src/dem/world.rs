//! The simulated world and its step.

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

/// a·x + b·y on each part of a force-and-torques triple.
fn combine(a: f64, x: &Kick, b: f64, y: &Kick) -> Kick {
    Kick {
        force_b: a * x.force_b + b * y.force_b,
        torque_a: a * x.torque_a + b * y.torque_a,
        torque_b: a * x.torque_b + b * y.torque_b,
    }
}

fn kick_of(r: &Response) -> Kick {
    Kick {
        force_b: r.force_b,
        torque_a: r.torque_a,
        torque_b: r.torque_b,
    }
}

/// Adds a contact's correction to its bodies' (a plane's goes nowhere; a receives −force_b).
fn add_kick(force: &mut [V3], torque: &mut [V3], wall: bool, a: usize, b: usize, k: &Kick) {
    force[b] += k.force_b;
    torque[b] += k.torque_b;
    if !wall {
        force[a] -= k.force_b;
        torque[a] += k.torque_a;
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

    /// Σ over the contacts of branch vector ⊗ force, compression positive: for a pair
    /// (x_b − x_a) ⊗ f_b, for a plane contact (x_b − x_c) ⊗ f_b with x_c the sphere centre's
    /// foot on the plane. Over
    /// the volume it holds, this is the Love–Weber stress; it equals the boundary stress when
    /// every sphere is in equilibrium (no inertia, no gravity).
    pub fn love_weber_sum(&self) -> nalgebra::Matrix3<f64> {
        let mut s = nalgebra::Matrix3::zeros();
        for (c, r) in self.pairs.iter().zip(&self.pushes) {
            let (a, b) = (c.a as usize, c.b as usize);
            s += (self.pos[b] - self.pos[a]) * r.force_b.transpose();
        }
        for (c, r) in self.walls.iter().zip(&self.wall_resp) {
            let (p, b) = (c.a as usize, c.b as usize);
            // The branch to the foot on the plane (R − δ), not to the overlap's midpoint: the
            // box's stress is the walls', so that is where the boundary forces act.
            let g = self.wall_geometry(p, b);
            s += (g.n * (self.radius[b] - g.delta)) * r.force_b.transpose();
        }
        0.5 * (s + s.transpose())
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

    /// The default scheme's opening half kick and drift, one pass over the spheres: v and ω
    /// kicked to the half step, x moved to t_{n+1}. Returns the largest squared displacement
    /// since the neighbour list's build (infinite before the first), which the list's
    /// staleness test needs: a maximum, so the same whatever the thread count.
    fn kick_drift(&mut self) -> f64 {
        let (h, dt, g) = (0.5 * self.dt, self.dt, self.gravity);
        let n = self.pos.len();
        if self.neighbours.built_at().len() != n {
            // No list built yet (World::new builds it): it is stale whatever moved.
            self.half_kick();
            self.drift();
            return f64::INFINITY;
        }
        let built = self.neighbours.built_at();
        self.pos
            .par_chunks_mut(SPHERE_BLOCK)
            .zip(self.vel.par_chunks_mut(SPHERE_BLOCK))
            .zip(self.omega.par_chunks_mut(SPHERE_BLOCK))
            .zip(self.force.par_chunks(SPHERE_BLOCK))
            .zip(self.torque.par_chunks(SPHERE_BLOCK))
            .zip(self.inv_mass.par_chunks(SPHERE_BLOCK))
            .zip(self.inv_inertia.par_chunks(SPHERE_BLOCK))
            .zip(built.par_chunks(SPHERE_BLOCK))
            .map(|(((((((xs, vs), ws), fs), ts), ims), iis), bs)| {
                let mut moved = 0.0f64;
                for (((((((x, v), w), f), t), im), ii), b) in xs
                    .iter_mut()
                    .zip(vs)
                    .zip(ws)
                    .zip(fs)
                    .zip(ts)
                    .zip(ims)
                    .zip(iis)
                    .zip(bs)
                {
                    // Gravity acts on what moves; a fixed sphere (zero inverse mass) stays.
                    if *im > 0.0 {
                        *v += (f * *im + g) * h;
                    }
                    *w += t * (ii * h);
                    *x += *v * dt;
                    moved = moved.max((*x - b).norm_squared());
                }
                moved
            })
            .reduce(|| 0.0, f64::max)
    }

    /// The default scheme's closing half kick, with the finiteness check of the step in the
    /// same pass: the first sphere (lowest index) whose position or velocity is not finite.
    fn closing_kick(&mut self) -> Option<usize> {
        let (h, g) = (0.5 * self.dt, self.gravity);
        self.vel
            .par_chunks_mut(SPHERE_BLOCK)
            .zip(self.omega.par_chunks_mut(SPHERE_BLOCK))
            .zip(self.pos.par_chunks(SPHERE_BLOCK))
            .zip(self.force.par_chunks(SPHERE_BLOCK))
            .zip(self.torque.par_chunks(SPHERE_BLOCK))
            .zip(self.inv_mass.par_chunks(SPHERE_BLOCK))
            .zip(self.inv_inertia.par_chunks(SPHERE_BLOCK))
            .enumerate()
            .map(|(k, ((((((vs, ws), xs), fs), ts), ims), iis))| {
                let mut bad = None;
                for (j, ((((((v, w), x), f), t), im), ii)) in vs
                    .iter_mut()
                    .zip(ws)
                    .zip(xs)
                    .zip(fs)
                    .zip(ts)
                    .zip(ims)
                    .zip(iis)
                    .enumerate()
                {
                    if *im > 0.0 {
                        *v += (f * *im + g) * h;
                    }
                    *w += t * (ii * h);
                    let finite = x.x.is_finite()
                        & x.y.is_finite()
                        & x.z.is_finite()
                        & v.x.is_finite()
                        & v.y.is_finite()
                        & v.z.is_finite();
                    if !finite && bad.is_none() {
                        bad = Some(k * SPHERE_BLOCK + j);
                    }
                }
                bad
            })
            .reduce(|| None, |a, b| a.or(b))
    }

    fn half_kick(&mut self) {
        let h = 0.5 * self.dt;
        let g = self.gravity;
        self.vel
            .par_iter_mut()
            .zip(self.force.par_iter())
            .zip(self.inv_mass.par_iter())
            // Gravity acts on what moves; a fixed sphere (zero inverse mass) stays at rest.
            .for_each(|((v, f), im)| {
                if *im > 0.0 {
                    *v += (f * *im + g) * h
                }
            });
        self.omega
            .par_iter_mut()
            .zip(self.torque.par_iter())
            .zip(self.inv_inertia.par_iter())
            .for_each(|((w, t), ii)| *w += t * (ii * h));
    }

    /// x_{n+1} = x_n + dt·v_{n+½}.
    fn drift(&mut self) {
        let dt = self.dt;
        self.pos
            .par_iter_mut()
            .zip(self.vel.par_iter())
            .for_each(|(x, v)| *x += v * dt);
    }

    /// v_{n+1} ≈ v_{n+½} + dt/2·a_n, to O(dt²): the dashpot force it gives is O(dt²) from
    /// the synchronous one, a local error O(dt³) per step, where the half-step velocity's is
    /// O(dt²).
    fn predict_sync(&mut self) {
        let h = 0.5 * self.dt;
        let g = self.gravity;
        for i in 0..self.vel.len() {
            self.vel_sync[i] = if self.inv_mass[i] > 0.0 {
                self.vel[i] + (self.force[i] * self.inv_mass[i] + g) * h
            } else {
                self.vel[i]
            };
            self.omega_sync[i] = self.omega[i] + self.torque[i] * (self.inv_inertia[i] * h);
        }
    }

    /// The closing half kick of the accurate scheme: the forces at t_{n+1} plus this step's
    /// event corrections, which the next step's opening half kick does not repeat.
    fn closing_kick_accurate(&mut self) {
        let h = 0.5 * self.dt;
        let g = self.gravity;
        for i in 0..self.vel.len() {
            if self.inv_mass[i] > 0.0 {
                self.vel[i] += ((self.force[i] + self.kick_force[i]) * self.inv_mass[i] + g) * h;
            }
            self.omega[i] += (self.torque[i] + self.kick_torque[i]) * (self.inv_inertia[i] * h);
        }
    }

    /// The first sphere whose position or velocity is not finite.
    fn first_non_finite(&self) -> Option<usize> {
        self.pos.iter().zip(&self.vel).position(|(x, v)| {
            !(x.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite()))
        })
    }

    fn check_finite(&self, bad: Option<usize>) -> Result<()> {
        // The step finds the first place that went bad; the message names the scene's lowest.
        let bad = bad.and_then(|_| {
            self.lowest_in_scene(|k| {
                !(self.pos[k].iter().all(|c| c.is_finite())
                    && self.vel[k].iter().all(|c| c.is_finite()))
            })
        });
        match bad {
            None => Ok(()),
            Some(i) => Err(Error::Diverged {
                step: self.step,
                t: self.time(),
                what: format!(
                    "guard `non-finite`: sphere {i} has a non-finite position or velocity; \
                     dt = {} s may be too large for this packing",
                    self.dt
                ),
            }),
        }
    }

    #[inline(always)]
    fn pair_geometry(&self, a: usize, b: usize) -> Geometry {
        let d = self.pos[b] - self.pos[a];
        let dist = d.norm();
        let delta = self.radius[a] + self.radius[b] - dist;
        let n = if dist > 0.0 { d / dist } else { V3::z() };
        Geometry {
            n,
            delta,
            arm_a: self.radius[a] - 0.5 * delta,
            arm_b: self.radius[b] - 0.5 * delta,
        }
    }

    #[inline(always)]
    fn wall_geometry(&self, p: usize, b: usize) -> Geometry {
        let pl = &self.planes[p];
        let delta = self.radius[b] - (self.pos[b] - pl.point).dot(&pl.normal);
        let arm_b = match self.conventions.wall_torque_arm {
            WallTorqueArm::RMinusHalfDelta => self.radius[b] - 0.5 * delta,
            WallTorqueArm::RMinusDelta => self.radius[b] - delta,
        };
        Geometry {
            n: pl.normal,
            delta,
            arm_a: 0.0,
            arm_b,
        }
    }

    #[inline(always)]
    fn pair_kinematics(&self, a: usize, b: usize, g: &Geometry) -> Kinematics {
        let vb = self.vel[b] + self.omega[b].cross(&(-g.arm_b * g.n));
        let va = self.vel[a] + self.omega[a].cross(&(g.arm_a * g.n));
        let v_damp = if self.integrator == Integrator::Accurate {
            let vb = self.vel_sync[b] + self.omega_sync[b].cross(&(-g.arm_b * g.n));
            let va = self.vel_sync[a] + self.omega_sync[a].cross(&(g.arm_a * g.n));
            vb - va
        } else {
            vb - va
        };
        Kinematics {
            v_rel: vb - va,
            w_a: self.omega[a],
            w_b: self.omega[b],
            w_roll: self.omega[a] - self.omega[b],
            v_damp,
        }
    }

    #[inline(always)]
    fn wall_kinematics(&self, p: usize, b: usize, g: &Geometry) -> Kinematics {
        let w_roll = match self.conventions.wall_rolling_spin {
            WallRollingSpin::Omega => -self.omega[b],
            WallRollingSpin::OmegaArmRatio => {
                let r = self.radius[b];
                -self.omega[b] * ((r - 0.5 * g.delta) / (r - g.delta))
            }
        };
        let v_rel =
            self.vel[b] + self.omega[b].cross(&(-g.arm_b * g.n)) - g.n * self.plane_speed[p];
        let v_damp = if self.integrator == Integrator::Accurate {
            self.vel_sync[b] + self.omega_sync[b].cross(&(-g.arm_b * g.n))
                - g.n * self.plane_speed[p]
        } else {
            v_rel
        };
        Kinematics {
            v_rel,
            w_a: V3::zeros(),
            w_b: self.omega[b],
            w_roll,
            v_damp,
        }
    }

    /// Reduced mass of a pair of spheres; against a fixed one it is the other's mass, as
    /// against a plane (two fixed spheres keep their finite reduced mass, so that a dashpot
    /// between them stays finite; it moves neither).
    fn pair_mass(&self, a: usize, b: usize) -> f64 {
        match (self.inv_mass[a] == 0.0, self.inv_mass[b] == 0.0) {
            (false, true) => self.mass[a],
            (true, false) => self.mass[b],
            _ => reduced_mass(self.mass[a], Some(self.mass[b])),
        }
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

    /// Broad phase, history merge, laws and scatter at the current positions.
    fn compute_forces(&mut self, ctx: &StepContext, moved: Option<f64>) {
        let t0 = Instant::now();
        let mut candidates = std::mem::take(&mut self.candidates);
        self.neighbours.touching(
            &self.pos,
            &self.radius,
            moved,
            self.conventions.touch_at_zero,
            &mut candidates,
        );
        let t1 = Instant::now();
        self.timers.broad += t1 - t0;

        // Merge the new pair list with the old contacts (both sorted): carry history over,
        // mix parameters for new contacts, close the ones that ended.
        let mut closing = ContactEnergy::default();
        let mut found = Findings::default();
        let mut ending = Vec::new();
        let old = std::mem::take(&mut self.pairs);
        let (mut pairs, pairs_changed) = self.merge(
            old,
            candidates.iter().copied(),
            false,
            ctx,
            &mut closing,
            &mut found,
            &mut ending,
        );
        let mut touching = std::mem::take(&mut self.plane_touching);
        self.plane_touching_keys(&mut touching);
        let old = std::mem::take(&mut self.walls);
        let (mut walls, _) = self.merge(
            old,
            touching.iter().flatten().copied(),
            true,
            ctx,
            &mut closing,
            &mut found,
            &mut ending,
        );
        let t2 = Instant::now();
        self.timers.narrow += t2 - t1;

        let mut pushes = std::mem::take(&mut self.pushes);
        let mut wall_resp = std::mem::take(&mut self.wall_resp);
        let mut blocks = std::mem::take(&mut self.blocks);
        self.pair_laws(&mut pairs, &mut pushes, &mut blocks, ctx);
        self.wall_laws(&mut walls, &mut wall_resp, ctx);
        let t3 = Instant::now();
        self.timers.laws += t3 - t2;

        self.pairs = pairs;
        self.walls = walls;
        if pairs_changed {
            self.index_pairs();
        }
        self.scatter_pairs(&pushes);
        let mut energy = Energy {
            diss_normal: self.contact_energy.diss_normal,
            diss_tangential_dashpot: self.contact_energy.diss_tangential_dashpot,
            diss_tangential_slip: self.contact_energy.diss_tangential_slip,
            diss_rolling: self.contact_energy.diss_rolling,
            ..Energy::default()
        };
        closing.add_to(&mut energy);
        let mut worst = Worst::default();
        for s in &blocks {
            worst.merge(&s.worst);
            s.energy.add_to(&mut energy);
        }
        self.add_walls(&wall_resp, &mut worst, &mut energy);
        if self.integrator == Integrator::Accurate {
            self.gather_kicks(&ending);
        }
        self.note_worst(&worst, &mut found);
        self.findings = found;
        self.contact_energy = energy;
        self.candidates = candidates;
        self.plane_touching = touching;
        self.pushes = pushes;
        self.wall_resp = wall_resp;
        self.blocks = blocks;
        self.timers.scatter += t3.elapsed();
    }

    /// Each plane's touching (plane, sphere) keys, found in parallel over the planes (each its
    /// own list, concatenated in plane order by the caller): the sorted keys the wall merge
    /// needs.
    fn plane_touching_keys(&mut self, touching: &mut Vec<Vec<(u32, u32)>>) {
        self.plane_list.update(
            &self.pos,
            &self.radius,
            &self.planes,
            self.neighbours.builds,
        );
        touching.resize_with(self.planes.len(), Vec::new);
        let this = &*self;
        let rule = this.conventions.touch_at_zero;
        this.plane_list
            .near
            .par_iter()
            .zip(touching.par_iter_mut())
            .enumerate()
            .for_each(|(p, (near, slot))| {
                // Filled on this thread's stack and put back: the planes' list headers sit
                // side by side, and a push through one that another thread is pushing next
                // to bounces their shared cache line between the cores (see `touching`).
                let mut t = std::mem::take(slot);
                t.clear();
                t.extend(
                    near.iter()
                        .filter(|&&b| rule.plane_touches(this.wall_geometry(p, b as usize).delta))
                        .map(|&b| (p as u32, b)),
                );
                *slot = t;
            });
    }

    /// The sphere pairs' laws, in parallel; each contact owns its history, so the result is
    /// independent of the thread count. The pairs go in fixed blocks of BLOCK contacts, each
    /// summing its energy and the guards' worst values in contact order, the blocks then
    /// combined in block order by the caller: the same sums whatever thread took which block.
    fn pair_laws(
        &self,
        pairs: &mut [Contact],
        pushes: &mut Vec<Push>,
        blocks: &mut Vec<BlockSum>,
        ctx: &StepContext,
    ) {
        let accurate = self.integrator == Integrator::Accurate;
        pushes.resize(pairs.len(), Push::default());
        pairs
            .par_chunks_mut(BLOCK)
            .zip(pushes.par_chunks_mut(BLOCK))
            .enumerate()
            .map(|(k, (cs, ps))| {
                let mut sum = BlockSum::default();
                for (i, (c, p)) in cs.iter_mut().zip(ps.iter_mut()).enumerate() {
                    let (a, b) = (c.a as usize, c.b as usize);
                    let g = self.pair_geometry(a, b);
                    let kin = self.pair_kinematics(a, b, &g);
                    // The cosine of the normal's turn since the last evaluation (the
                    // history's normal is that evaluation's).
                    let turn = c.history.n_prev.dot(&g.n);
                    let r = if accurate {
                        evaluate_accurate(c, &g, &kin, ctx)
                    } else {
                        law::evaluate(&g, &kin, &c.params, &mut c.history, ctx)
                    };
                    let overlap = g.delta / self.radius[a].min(self.radius[b]);
                    sum.note(k * BLOCK + i, overlap, turn, &r.energy);
                    *p = Push {
                        force_b: r.force_b,
                        torque_a: r.torque_a,
                        torque_b: r.torque_b,
                    };
                }
                sum
            })
            .collect_into_vec(blocks);
    }

    /// The sphere–plane laws, in parallel, each response in contact order with its overlap
    /// over the sphere's radius (the overlap guard's measure).
    fn wall_laws(&self, walls: &mut [Contact], resp: &mut Vec<Response>, ctx: &StepContext) {
        let accurate = self.integrator == Integrator::Accurate;
        walls
            .par_iter_mut()
            .map(|c| {
                let (p, b) = (c.a as usize, c.b as usize);
                let g = self.wall_geometry(p, b);
                let kin = self.wall_kinematics(p, b, &g);
                let mut r = if accurate {
                    evaluate_accurate(c, &g, &kin, ctx)
                } else {
                    law::evaluate(&g, &kin, &c.params, &mut c.history, ctx)
                };
                r.overlap = g.delta / self.radius[b];
                r
            })
            .collect_into_vec(resp);
    }

    /// Each sphere sums its own pair contacts' pushes in contact order: the order the serial
    /// scatter over the contacts added them in, so the sums are that scatter's, bit for bit,
    /// and independent of the thread count. Overwrites the forces and torques.
    fn scatter_pairs(&mut self, pushes: &[Push]) {
        let (start, adj) = (&self.adj_start, &self.adj);
        self.force
            .par_iter_mut()
            .zip(self.torque.par_iter_mut())
            .enumerate()
            .for_each(|(i, (f, t))| {
                let (mut fi, mut ti) = (V3::zeros(), V3::zeros());
                for &e in &adj[start[i] as usize..start[i + 1] as usize] {
                    let p = &pushes[(e >> 1) as usize];
                    if e & 1 == 1 {
                        fi += p.force_b;
                        ti += p.torque_b;
                    } else {
                        fi -= p.force_b;
                        ti += p.torque_a;
                    }
                }
                *f = fi;
                *t = ti;
            });
    }

    /// The plane contacts' responses added, serially in contact order after the pairs', to
    /// their spheres and planes, with their energy and overlaps (contact `pairs.len() + i`).
    fn add_walls(&mut self, resp: &[Response], worst: &mut Worst, energy: &mut Energy) {
        self.plane_force.iter_mut().for_each(|f| *f = 0.0);
        self.plane_contacts.iter_mut().for_each(|n| *n = 0);
        let first = self.pairs.len();
        for (i, (c, r)) in self.walls.iter().zip(resp).enumerate() {
            let (p, b) = (c.a as usize, c.b as usize);
            worst.overlap_at(first + i, r.overlap);
            self.force[b] += r.force_b;
            self.torque[b] += r.torque_b;
            self.plane_force[p] += r.fn_;
            self.plane_contacts[p] += 1;
            r.energy.add_to(energy);
        }
    }

    /// The accurate scheme's corrections of this step summed per sphere, for the closing half
    /// kick: the live contacts' and those of the contacts that ended (`ending`).
    fn gather_kicks(&mut self, ending: &[(bool, usize, usize, Kick)]) {
        let (force, torque) = (&mut self.kick_force, &mut self.kick_torque);
        force.iter_mut().for_each(|f| *f = V3::zeros());
        torque.iter_mut().for_each(|t| *t = V3::zeros());
        for c in &self.pairs {
            add_kick(force, torque, false, c.a as usize, c.b as usize, &c.kick());
        }
        for c in &self.walls {
            add_kick(force, torque, true, c.a as usize, c.b as usize, &c.kick());
        }
        for (wall, a, b, k) in ending {
            add_kick(force, torque, *wall, *a, *b, k);
        }
    }

    /// The bodies of contact `i`, counting the pairs, then the walls.
    fn bodies(&self, i: usize) -> (Body, Body) {
        match self.pairs.get(i) {
            Some(c) => (Body::Sphere(c.a as usize), Body::Sphere(c.b as usize)),
            None => {
                let c = &self.walls[i - self.pairs.len()];
                (Body::Plane(c.a as usize), Body::Sphere(c.b as usize))
            }
        }
    }

    /// The overlap and turn guards' findings from the worst values, where there were contacts.
    fn note_worst(&self, w: &Worst, found: &mut Findings) {
        let at = |value: f64, i: usize| {
            let (a, b) = self.bodies(i);
            Some(Found {
                value,
                a,
                b,
                received: 0.0,
            })
        };
        if w.over > f64::NEG_INFINITY {
            found.overlap = at(w.over, w.over_at);
        }
        if w.turn < 1.0 {
            found.turn = at(w.turn, w.turn_at);
        }
    }

    /// The sorted merge of the old contacts (sphere pairs, or sphere–plane ones when `wall`)
    /// with this step's touching keys, both sorted: history carried over, parameters mixed
    /// for new contacts, the ended ones closed. Most steps of a dense packing keep every
    /// contact: then the old list is the new one and nothing moves (rebuilding it moved each
    /// 300-byte record every step: a third of the step on a 19k-contact lattice, measured
    /// with perf).
    #[allow(clippy::too_many_arguments)]
    fn merge(
        &self,
        old: Vec<Contact>,
        keys: impl Iterator<Item = (u32, u32)> + Clone,
        wall: bool,
        ctx: &StepContext,
        closing: &mut ContactEnergy,
        found: &mut Findings,
        ending: &mut Vec<(bool, usize, usize, Kick)>,
    ) -> (Vec<Contact>, bool) {
        if old.iter().map(|c| (c.a, c.b)).eq(keys.clone()) {
            return (old, false);
        }
        let mut merged = Vec::with_capacity(old.len() + 16);
        // The old contacts are looked at in place (`as_slice`) and each moved once, into
        // `merged`: a `Peekable` moved every record into its peek slot first, then out of it
        // (perf: those copies were a quarter of a step on the dense biaxial specimen, whose
        // contacts change every step).
        let mut it = old.into_iter();
        let next_key = |it: &std::vec::IntoIter<Contact>| it.as_slice().first().map(|c| (c.a, c.b));
        for key in keys {
            while next_key(&it).is_some_and(|k| k < key) {
                let c = it.next().expect("an old contact was just seen");
                self.close(&c, wall, ctx, closing, found, ending);
            }
            if next_key(&it) == Some(key) {
                merged.push(it.next().expect("the old contact was just seen"));
            } else {
                merged.push(self.new_contact(key, wall, ctx, found));
            }
        }
        for c in it {
            self.close(&c, wall, ctx, closing, found, ending);
        }
        (merged, true)
    }

    /// Lists each sphere's pair contacts in contact order (`adj_start`, `adj`): a counting
    /// pass, then one pass over the contacts, which visits each sphere's in ascending order.
    fn index_pairs(&mut self) {
        let (n, pairs) = (self.pos.len(), &self.pairs);
        let start = &mut self.adj_start;
        start.clear();
        start.resize(n + 1, 0);
        for c in pairs {
            start[c.a as usize + 1] += 1;
            start[c.b as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        self.adj.clear();
        self.adj.resize(2 * pairs.len(), 0);
        let mut next: Vec<u32> = start[..n].to_vec();
        for (k, c) in pairs.iter().enumerate() {
            let k = k as u32;
            for (sphere, side) in [(c.a, 0), (c.b, 1)] {
                let at = &mut next[sphere as usize];
                self.adj[*at as usize] = 2 * k + side;
                *at += 1;
            }
        }
    }

    /// A contact that forms this step: key (sphere, sphere), or (plane, sphere) when `wall`.
    fn new_contact(
        &self,
        (a, b): (u32, u32),
        wall: bool,
        ctx: &StepContext,
        found: &mut Findings,
    ) -> Contact {
        let (ai, bi) = (a as usize, b as usize);
        let (g, params, kn, m, first) = if wall {
            let g = self.wall_geometry(ai, bi);
            let rule = self.rule(self.material[bi], self.planes[ai].material);
            let params = rule.contact(
                reduced_mass(self.mass[bi], None),
                rolling_radius(self.radius[bi], None),
            );
            (g, params, rule.kn, self.mass[bi], Body::Plane(ai))
        } else {
            let m = self.pair_mass(ai, bi);
            let rule = self.rule(self.material[ai], self.material[bi]);
            let params = rule.contact(m, rolling_radius(self.radius[ai], Some(self.radius[bi])));
            (
                self.pair_geometry(ai, bi),
                params,
                rule.kn,
                m,
                Body::Sphere(ai),
            )
        };
        // The rule's k_n, not the pair's: a Hertz pair holds a coefficient of δ^{3/2} there.
        found.new_contact(m, kn, ctx.dt, first, Body::Sphere(bi));
        let mut history = History::new(&params, g.n);
        // A contact present at t = 0 (a packing's) starts with the elastic energy of its overlap,
        // which no step gave it: counted as received, or the contact-gain guard takes its release
        // for a dashpot giving energy. A contact that forms later books its overlap's energy in
        // its first step's trapezoid (f_prev = 0, δ = δ̇·dt).
        if ctx.work_dt == 0.0 && params.cn.is_some() {
            let d = g.delta.max(0.0);
            let stored = match params.law {
                PairLaw::Linear => 0.5 * params.kn * d * d,
                // ∫ k·δ^{3/2} dδ; params.kn is the pair's Hertz coefficient here.
                PairLaw::Hertz => 0.4 * params.kn * d * d * d.sqrt(),
            };
            history.work = stored;
            history.work_in = stored;
        }
        Contact {
            a,
            b,
            params,
            history,
            edge: self.new_edge(ctx),
        }
    }

    /// The accurate scheme's per-contact memory of a new contact (none under the default).
    fn new_edge(&self, ctx: &StepContext) -> Option<Box<Edge>> {
        (self.integrator == Integrator::Accurate).then(|| {
            Box::new(Edge {
                fresh: ctx.work_dt > 0.0,
                ..Edge::default()
            })
        })
    }

    /// Books the end of a contact that the new positions no longer support; under the accurate
    /// scheme also the correction for the part of the step it no longer acted in (`ending`).
    fn close(
        &self,
        c: &Contact,
        wall: bool,
        ctx: &StepContext,
        acc: &mut ContactEnergy,
        found: &mut Findings,
        ending: &mut Vec<(bool, usize, usize, Kick)>,
    ) {
        let (a, b) = (c.a as usize, c.b as usize);
        let (g, k) = if wall {
            let g = self.wall_geometry(a, b);
            (g, self.wall_kinematics(a, b, &g))
        } else {
            let g = self.pair_geometry(a, b);
            (g, self.pair_kinematics(a, b, &g))
        };
        let (e, life) = law::close(&g, &k, &c.history, ctx);
        // Only a dashpot is bound to take energy; an elastic contact's onset error goes either
        // way and the energy guard watches it.
        if c.params.cn.is_some_and(|cn| cn > 0.0) && life.received > 0.0 {
            // The contact that gave back the most joules, not the largest ratio: a grazing
            // contact's ratio is noise (see `guards::CONTACT_GAIN_FLOOR`).
            let a = if wall {
                Body::Plane(a)
            } else {
                Body::Sphere(a)
            };
            if found.gain.is_none_or(|g| -life.net > g.value * g.received) {
                found.gain = Some(Found {
                    value: -life.net / life.received,
                    a,
                    b: Body::Sphere(b),
                    received: life.received,
                });
            }
        }
        if self.integrator == Integrator::Accurate && ctx.work_dt > 0.0 {
            // The overlap crossed zero at φ of the step (linear between the two evaluations);
            // the contact acted over [t_n, t_n + φ·dt] with a force going from R_n to R_e, its
            // value at δ = 0 (zero without a dashpot: the spring is slack and the slider's cap
            // μ·f_n vanishes), where the trapezoid gave it dt/2·R_n.
            let ed = c.edge.as_deref().copied().unwrap_or_default();
            let phi = if ed.delta > g.delta {
                (ed.delta / (ed.delta - g.delta)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let g0 = Geometry { delta: 0.0, ..g };
            let mut h0 = c.history.clone();
            let ctx0 = StepContext {
                update_history: false,
                work_dt: 0.0,
                ..*ctx
            };
            let re = law::evaluate(&g0, &k, &c.params, &mut h0, &ctx0);
            let kick = combine(phi - 1.0, &ed.r, phi, &kick_of(&re));
            let kick_dash = phi * (ed.diss + re.fn_) - ed.diss;
            let (dd, vt) = rates(&g, &k);
            acc.diss_normal += 0.5 * ctx.dt * kick_dash * dd;
            if c.params.tangential.is_some() {
                acc.diss_tangential_slip -= 0.5 * ctx.dt * tangential_part(&kick, g.n).dot(&vt);
            }
            ending.push((wall, a, b, kick));
        }
        acc.diss_normal += e.diss_normal;
        acc.diss_tangential_dashpot += e.diss_tangential_dashpot;
        acc.diss_tangential_slip += e.diss_tangential_slip;
        acc.diss_rolling += e.diss_rolling;
    }

    /// Every contact's state at the last force evaluation, for `crossdem diff`: its bodies,
    /// overlap, the force on b split into normal and tangential parts, and the springs'
    /// elongations (zero for an absent slot).
    pub fn probe(&self) -> Vec<ContactProbe> {
        let split = |n: V3, f: V3| (n.dot(&f), f - n * n.dot(&f));
        let springs = |h: &History| {
            (
                h.tangential.map_or(V3::zeros(), |t| t.s),
                h.rolling.as_deref().map_or(V3::zeros(), |r| r.s),
            )
        };
        let probe = |a: Body, c: &Contact, g: Geometry, f: V3| {
            let (fn_, ft) = split(g.n, f);
            let (spring, rolling) = springs(&c.history);
            ContactProbe {
                a: self.in_scene_terms(a),
                b: self.in_scene_terms(Body::Sphere(c.b as usize)),
                delta: g.delta,
                fn_,
                ft,
                spring,
                rolling,
                // The moment the stored spring holds (on a it is −k_r·s, b receives the
                // opposite): state, as the engines store it, so that a set-up evaluation that
                // applies its increment without keeping it (LIGGGHTS') shows as kept nothing.
                rolling_moment: match (c.params.rolling, c.history.rolling.as_deref()) {
                    (Some(p), Some(r)) => r.s * p.kr,
                    _ => V3::zeros(),
                },
            }
        };
        let pairs = self.pairs.iter().zip(&self.pushes).map(|(c, p)| {
            let g = self.pair_geometry(c.a as usize, c.b as usize);
            probe(Body::Sphere(c.a as usize), c, g, p.force_b)
        });
        let walls = self.walls.iter().zip(&self.wall_resp).map(|(c, r)| {
            let g = self.wall_geometry(c.a as usize, c.b as usize);
            probe(Body::Plane(c.a as usize), c, g, r.force_b)
        });
        pairs.chain(walls).collect()
    }

    /// What the guards need from the last force evaluation.
    pub fn findings(&self) -> Findings {
        let f = self.findings;
        let map = |x: Option<Found>| {
            x.map(|x| Found {
                a: self.in_scene_terms(x.a),
                b: self.in_scene_terms(x.b),
                ..x
            })
        };
        Findings {
            overlap: map(f.overlap),
            turn: map(f.turn),
            gain: map(f.gain),
            steps: map(f.steps),
        }
    }

    /// The lowest scene index among the spheres at the places `bad` picks out.
    fn lowest_in_scene(&self, bad: impl Fn(usize) -> bool) -> Option<usize> {
        (0..self.order.len())
            .filter(|&k| bad(k))
            .map(|k| self.order[k] as usize)
            .min()
    }

    /// The first sphere whose spin is not finite (the step checks positions and velocities).
    pub fn first_non_finite_spin(&self) -> Option<usize> {
        self.lowest_in_scene(|k| !self.omega[k].iter().all(|c| c.is_finite()))
    }

    /// One contact's state for a guard's message: a sphere pair, or a plane and a sphere.
    pub fn contact_state(&self, a: Body, b: Body) -> ContactState {
        let (a, b) = (self.in_core_order(a), self.in_core_order(b));
        let (g, k, m_eff, ma, mb, r_min, r_sum) = match (a, b) {
            (Body::Plane(p), Body::Sphere(s)) | (Body::Sphere(s), Body::Plane(p)) => {
                let g = self.wall_geometry(p, s);
                let k = self.wall_kinematics(p, s, &g);
                let r = self.radius[s];
                (
                    g,
                    k,
                    self.mass[s],
                    self.material[s],
                    self.planes[p].material,
                    r,
                    r,
                )
            }
            (Body::Sphere(i), Body::Sphere(j)) => {
                let g = self.pair_geometry(i, j);
                let k = self.pair_kinematics(i, j, &g);
                let (ri, rj) = (self.radius[i], self.radius[j]);
                (
                    g,
                    k,
                    self.pair_mass(i, j),
                    self.material[i],
                    self.material[j],
                    ri.min(rj),
                    ri + rj,
                )
            }
            (Body::Plane(_), Body::Plane(_)) => return ContactState::default(),
        };
        let rule = self.rule(ma, mb);
        let params = rule.mix(m_eff, r_min);
        ContactState {
            delta: g.delta,
            delta_dot: -k.v_rel.dot(&g.n),
            r_min,
            r_sum,
            m_eff,
            kn: params.kn,
            cn: params.cn.unwrap_or(0.0),
        }
    }

    /// All energy terms at the current (synchronous) time.
    pub fn energy(&mut self) -> Energy {
        let t0 = Instant::now();
        let mut e = self.contact_energy;
        e.wall_work = self.wall_work;
        e.kin_trans = 0.0;
        e.kin_rot = 0.0;
        e.pot = 0.0;
        for i in 0..self.pos.len() {
            e.kin_trans += 0.5 * self.mass[i] * self.vel[i].norm_squared();
            if self.inv_inertia[i] > 0.0 {
                e.kin_rot += 0.5 / self.inv_inertia[i] * self.omega[i].norm_squared();
            }
            e.pot -= self.mass[i] * self.gravity.dot(&self.pos[i]);
        }
        self.timers.energy += t0.elapsed();
        e
    }
}

/// The half-step approach speed δ̇ and tangential slip rate: the rates that move the positions,
/// against which the dissipated work is booked.
fn rates(g: &Geometry, k: &Kinematics) -> (f64, V3) {
    let dd = -k.v_rel.dot(&g.n);
    (dd, k.v_rel - g.n * k.v_rel.dot(&g.n))
}

fn tangential_part(k: &Kick, n: V3) -> V3 {
    k.force_b - n * k.force_b.dot(&n)
}

/// The law under the accurate scheme: the dashpots on the predicted synchronous velocity (in
/// `k.v_damp`), and the trapezoid of the step corrected when the contact started inside it, or
/// the no-tension clamp released or re-engaged inside it; the correction is returned beside the response
/// (closing half kick only) and its dissipated work in `r.energy`.
fn evaluate_accurate(c: &mut Contact, g: &Geometry, k: &Kinematics, ctx: &StepContext) -> Response {
    let p = c.params;
    let (dd, vt) = rates(g, k);
    let dd_sync = -k.v_damp.dot(&g.n);
    let prev = c.edge.as_deref().copied().unwrap_or_default();
    let h = 0.5 * ctx.dt;
    let (mut r, kick, kick_dash) = if prev.fresh {
        // The gap closed at t_n + φ·dt: the bodies drifted at the half-step velocity, so the
        // contact has existed for s = 1 − φ = δ_{n+1}/(δ̇·dt) of the step. Its springs load
        // over that time only; its force rose from R_c (at δ = 0: the dashpot alone) to
        // R_{n+1}, ∫ = s·dt/2·(R_c + R_{n+1}), where the trapezoid gives dt/2·(0 + R_{n+1}).
        let s = if dd > 0.0 {
            (g.delta / (dd * ctx.dt)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let ctx_s = StepContext {
            dt: s * ctx.dt,
            ..*ctx
        };
        let r = law::evaluate(g, k, &p, &mut c.history, &ctx_s);
        let g0 = Geometry { delta: 0.0, ..*g };
        let mut h0 = History::new(&p, g.n);
        let ctx0 = StepContext {
            update_history: false,
            work_dt: 0.0,
            ..*ctx
        };
        let rc = law::evaluate(&g0, k, &p, &mut h0, &ctx0);
        let kick = combine(s, &kick_of(&rc), s - 1.0, &kick_of(&r));
        let diss = r.fn_ - p.kn * g.delta;
        (r, kick, s * (rc.fn_ + diss) - diss)
    } else {
        let r = law::evaluate(g, k, &p, &mut c.history, ctx);
        let f_free = p.kn * g.delta + p.cn.unwrap_or(0.0) * dd_sync;
        if p.no_tension && ctx.work_dt > 0.0 && (prev.f_free > 0.0) != (f_free > 0.0) {
            // The clamp released (or re-engaged) at φ of the step, where k_n·δ + c_n·δ̇ crossed
            // zero; there the force is zero and the dashpot holds −k_n·δ_e.
            let phi = (prev.f_free / (prev.f_free - f_free)).clamp(0.0, 1.0);
            let delta_e = prev.delta + phi * (g.delta - prev.delta);
            let d_e = -p.kn * delta_e;
            let diss = r.fn_ - p.kn * g.delta;
            // Over the part of the step the clamp holds, the force is zero but the dashpot's
            // share is still −k_n·δ (it eats the spring, which the accounting books as
            // dissipated), so both parts of the step enter the dashpot's sum; the total force
            // is zero on the clamped part (R_e = 0 at the switch).
            let now = kick_of(&r);
            let kick = combine(phi - 1.0, &prev.r, -phi, &now);
            let exact = phi * (prev.diss + d_e) + (1.0 - phi) * (d_e + diss);
            (r, kick, exact - (prev.diss + diss))
        } else {
            (r, Kick::default(), 0.0)
        }
    };
    if ctx.work_dt > 0.0 {
        r.energy.diss_normal += h * kick_dash * dd;
        if p.tangential.is_some() {
            r.energy.diss_tangential_slip -= h * tangential_part(&kick, g.n).dot(&vt);
        }
        if p.cn.is_some() {
            let w = h * kick.force_b.dot(&g.n) * dd;
            c.history.work += w;
            c.history.work_in += w.max(0.0);
        }
    }
    if let Some(e) = c.edge.as_deref_mut() {
        *e = Edge::of(g, &p, dd_sync, &r, kick);
    }
    r
}
