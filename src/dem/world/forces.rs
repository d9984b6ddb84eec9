//! Forces: broad phase, history merge, the contact laws and the force sums, at the current
//! positions; the geometry and kinematics each law reads.

use super::accurate::{add_kick, evaluate_accurate};
use super::*;

impl World {
    #[inline(always)]
    pub(super) fn pair_geometry(&self, a: usize, b: usize) -> Geometry {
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
    pub(super) fn wall_geometry(&self, p: usize, b: usize) -> Geometry {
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
    pub(super) fn pair_kinematics(&self, a: usize, b: usize, g: &Geometry) -> Kinematics {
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
    pub(super) fn wall_kinematics(&self, p: usize, b: usize, g: &Geometry) -> Kinematics {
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
    pub(super) fn pair_mass(&self, a: usize, b: usize) -> f64 {
        match (self.inv_mass[a] == 0.0, self.inv_mass[b] == 0.0) {
            (false, true) => self.mass[a],
            (true, false) => self.mass[b],
            _ => reduced_mass(self.mass[a], Some(self.mass[b])),
        }
    }

    /// Broad phase, history merge, laws and scatter at the current positions.
    pub(super) fn compute_forces(&mut self, ctx: &StepContext, moved: Option<f64>) {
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
    pub(super) fn plane_touching_keys(&mut self, touching: &mut Vec<Vec<(u32, u32)>>) {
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
    pub(super) fn pair_laws(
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
    pub(super) fn wall_laws(
        &self,
        walls: &mut [Contact],
        resp: &mut Vec<Response>,
        ctx: &StepContext,
    ) {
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
    pub(super) fn scatter_pairs(&mut self, pushes: &[Push]) {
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
    pub(super) fn add_walls(&mut self, resp: &[Response], worst: &mut Worst, energy: &mut Energy) {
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
    pub(super) fn gather_kicks(&mut self, ending: &[(bool, usize, usize, Kick)]) {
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
}
