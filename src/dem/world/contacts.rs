//! Contacts: the sorted merge of the touching pairs with the old contacts (history carried
//! over, new contacts mixed, ended ones closed) and each sphere's list of its contacts.

use super::accurate::{combine, kick_of, rates, tangential_part};
use super::*;

impl World {
    /// The bodies of contact `i`, counting the pairs, then the walls.
    pub(super) fn bodies(&self, i: usize) -> (Body, Body) {
        match self.pairs.get(i) {
            Some(c) => (Body::Sphere(c.a as usize), Body::Sphere(c.b as usize)),
            None => {
                let c = &self.walls[i - self.pairs.len()];
                (Body::Plane(c.a as usize), Body::Sphere(c.b as usize))
            }
        }
    }

    /// The overlap and turn guards' findings from the worst values, where there were contacts.
    pub(super) fn note_worst(&self, w: &Worst, found: &mut Findings) {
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
    pub(super) fn merge(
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
    pub(super) fn index_pairs(&mut self) {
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
    pub(super) fn new_contact(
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
    pub(super) fn new_edge(&self, ctx: &StepContext) -> Option<Box<Edge>> {
        (self.integrator == Integrator::Accurate).then(|| {
            Box::new(Edge {
                fresh: ctx.work_dt > 0.0,
                ..Edge::default()
            })
        })
    }

    /// Books the end of a contact that the new positions no longer support; under the accurate
    /// scheme also the correction for the part of the step it no longer acted in (`ending`).
    pub(super) fn close(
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
}
