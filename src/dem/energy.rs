//! Energy terms of the core. Elastic terms are potentials evaluated from the current springs;
//! dissipated terms accumulate the trapezoidal work of each dashpot and slider, which is the
//! quadrature velocity Verlet itself performs, so the total is conserved up to the integrator's
//! bounded O(dt²) oscillation instead of drifting at O(dt).

use serde::Serialize;

#[derive(Debug, Default, Clone, Copy, PartialEq, Serialize)]
pub struct Energy {
    pub kin_trans: f64,
    pub kin_rot: f64,
    /// −Σ m·g·x: gravitational potential with datum z = 0 for g along −z.
    pub pot: f64,
    pub el_normal: f64,
    pub el_tangential: f64,
    pub el_rolling: f64,
    pub diss_normal: f64,
    pub diss_tangential_dashpot: f64,
    pub diss_tangential_slip: f64,
    pub diss_rolling: f64,
    /// Work moving planes did on the spheres (energy fed in, so it counts against the total).
    pub wall_work: f64,
}

impl Energy {
    pub fn total(&self) -> f64 {
        self.kin_trans
            + self.kin_rot
            + self.pot
            + self.el_normal
            + self.el_tangential
            + self.el_rolling
            + self.diss_normal
            + self.diss_tangential_dashpot
            + self.diss_tangential_slip
            + self.diss_rolling
            - self.wall_work
    }
}

/// Energy moved by one contact in one step: its current elastic store and what it dissipated.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct ContactEnergy {
    pub el_normal: f64,
    pub el_tangential: f64,
    pub el_rolling: f64,
    pub diss_normal: f64,
    pub diss_tangential_dashpot: f64,
    pub diss_tangential_slip: f64,
    pub diss_rolling: f64,
}

impl ContactEnergy {
    /// Adds another contact's terms (a block's sum, in contact order).
    pub fn add(&mut self, o: &ContactEnergy) {
        self.el_normal += o.el_normal;
        self.el_tangential += o.el_tangential;
        self.el_rolling += o.el_rolling;
        self.diss_normal += o.diss_normal;
        self.diss_tangential_dashpot += o.diss_tangential_dashpot;
        self.diss_tangential_slip += o.diss_tangential_slip;
        self.diss_rolling += o.diss_rolling;
    }

    pub fn add_to(&self, e: &mut Energy) {
        e.el_normal += self.el_normal;
        e.el_tangential += self.el_tangential;
        e.el_rolling += self.el_rolling;
        e.diss_normal += self.diss_normal;
        e.diss_tangential_dashpot += self.diss_tangential_dashpot;
        e.diss_tangential_slip += self.diss_tangential_slip;
        e.diss_rolling += self.diss_rolling;
    }
}
