//! Integration: the half kicks and the drift of velocity Verlet, fused into one pass each way
//! in the default scheme, and the finiteness check that ends every step.

use super::*;

impl World {
    /// The default scheme's opening half kick and drift, one pass over the spheres: v and ω
    /// kicked to the half step, x moved to t_{n+1}. Returns the largest squared displacement
    /// since the neighbour list's build (infinite before the first), which the list's
    /// staleness test needs: a maximum, so the same whatever the thread count.
    pub(super) fn kick_drift(&mut self) -> f64 {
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
    pub(super) fn closing_kick(&mut self) -> Option<usize> {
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

    pub(super) fn half_kick(&mut self) {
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
    pub(super) fn drift(&mut self) {
        let dt = self.dt;
        self.pos
            .par_iter_mut()
            .zip(self.vel.par_iter())
            .for_each(|(x, v)| *x += v * dt);
    }

    /// v_{n+1} ≈ v_{n+½} + dt/2·a_n, to O(dt²): the dashpot force it gives is O(dt²) from
    /// the synchronous one, a local error O(dt³) per step, where the half-step velocity's is
    /// O(dt²).
    pub(super) fn predict_sync(&mut self) {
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
    pub(super) fn closing_kick_accurate(&mut self) {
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
    pub(super) fn first_non_finite(&self) -> Option<usize> {
        self.pos.iter().zip(&self.vel).position(|(x, v)| {
            !(x.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite()))
        })
    }

    pub(super) fn check_finite(&self, bad: Option<usize>) -> Result<()> {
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
}
