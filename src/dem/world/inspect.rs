//! What a run reads off the world without stepping it: probes, findings, a contact's state,
//! the energies and the Love–Weber stress sum.

use super::*;

impl World {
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
    pub(super) fn lowest_in_scene(&self, bad: impl Fn(usize) -> bool) -> Option<usize> {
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
