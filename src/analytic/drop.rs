//! The exact drop of a sphere on a fixed plane with a linear spring–dashpot contact.
//!
//! In flight the centre follows a parabola; in contact the overlap δ = R − z obeys
//! δ̈ + 2ζω·δ̇ + ω²·δ = g, whose solution is δ_s + e^{−ζωτ}(A·cos ω_d τ + B·sin ω_d τ) with
//! δ_s = m·g/k. With the no-tension clamp the ball leaves when the force k·δ + c·δ̇ (not the
//! overlap) reaches zero and may fly while still overlapping; without it the contact lasts
//! until δ = 0 and the dashpot pulls at the end. Event times are roots of closed forms found by
//! bracketing and bisection to round-off (well below 1e-12 s).

use crate::error::{Error, Result};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropParams {
    pub mass: f64,
    pub radius: f64,
    /// Initial centre height above the plane z = 0, m.
    pub z0: f64,
    /// Initial vertical velocity, m/s.
    pub v0: f64,
    pub kn: f64,
    /// Absolute damping coefficient, N·s/m.
    pub cn: f64,
    /// Magnitude of gravity, m/s² (acting along −z).
    pub g: f64,
    pub no_tension: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    ContactStart,
    ContactEnd,
    Apex,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    pub t: f64,
    pub z: f64,
    pub v: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Flight,
    Contact,
}

#[derive(Debug, Clone, Copy)]
struct Phase {
    kind: Kind,
    t0: f64,
    z0: f64,
    v0: f64,
}

/// The piecewise solution up to `t_end`.
#[derive(Debug, Clone)]
pub struct DropSolution {
    pub p: DropParams,
    pub t_end: f64,
    phases: Vec<Phase>,
    pub events: Vec<Event>,
}

/// The sampled state at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub z: f64,
    pub v: f64,
    /// Contact force on the ball, N (0 in flight).
    pub force: f64,
}

/// Bisection on a bracket with f(a) and f(b) of opposite signs, to the last representable time.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

impl DropParams {
    fn omega(&self) -> f64 {
        (self.kn / self.mass).sqrt()
    }
    fn zeta(&self) -> f64 {
        self.cn / (2.0 * (self.kn * self.mass).sqrt())
    }
    /// Static overlap m·g/k.
    pub fn static_overlap(&self) -> f64 {
        self.mass * self.g / self.kn
    }
    /// Rest position of the centre, R − m·g/k.
    pub fn rest_z(&self) -> f64 {
        self.radius - self.static_overlap()
    }
    pub fn energy0(&self) -> f64 {
        0.5 * self.mass * self.v0 * self.v0 + self.mass * self.g * self.z0
    }
}

/// Closed form of the contact phase started with overlap d0 and rate dd0.
#[derive(Debug, Clone, Copy)]
struct Oscillator {
    zw: f64,
    wd: f64,
    ds: f64,
    a: f64,
    b: f64,
}

impl Oscillator {
    fn new(p: &DropParams, d0: f64, dd0: f64) -> Oscillator {
        let w = p.omega();
        let zeta = p.zeta();
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let ds = p.static_overlap();
        let a = d0 - ds;
        let b = (dd0 + zeta * w * a) / wd;
        Oscillator {
            zw: zeta * w,
            wd,
            ds,
            a,
            b,
        }
    }
    fn delta(&self, t: f64) -> f64 {
        let (s, c) = (self.wd * t).sin_cos();
        self.ds + (-self.zw * t).exp() * (self.a * c + self.b * s)
    }
    fn delta_dot(&self, t: f64) -> f64 {
        let (s, c) = (self.wd * t).sin_cos();
        (-self.zw * t).exp()
            * ((-self.zw * self.a + self.wd * self.b) * c
                + (-self.zw * self.b - self.wd * self.a) * s)
    }
}

impl DropSolution {
    pub fn solve(p: DropParams, t_end: f64) -> Result<DropSolution> {
        if !(p.mass > 0.0 && p.radius > 0.0 && p.kn > 0.0 && p.cn >= 0.0 && p.g > 0.0) {
            return Err(Error::Analytic(format!(
                "the drop needs m, R, k_n, g > 0 and c_n ≥ 0, got {p:?}"
            )));
        }
        if p.zeta() >= 1.0 {
            return Err(Error::Analytic(format!(
                "damping ratio {} ≥ 1: only the under-damped contact is solved",
                p.zeta()
            )));
        }
        if p.z0 < p.radius {
            return Err(Error::Analytic(
                "the ball must start out of contact (z0 ≥ R)".into(),
            ));
        }
        let mut s = DropSolution {
            p,
            t_end,
            phases: Vec::new(),
            events: Vec::new(),
        };
        let mut cur = Phase {
            kind: Kind::Flight,
            t0: 0.0,
            z0: p.z0,
            v0: p.v0,
        };
        // A sphere that keeps bouncing makes at most a few hundred phases in any case we run;
        // the bound only guards against a pathological parameter set looping forever.
        for _ in 0..100_000 {
            s.phases.push(cur);
            let next = match cur.kind {
                Kind::Flight => s.flight_end(&cur),
                Kind::Contact => s.contact_end(&cur),
            };
            match next {
                Some(n) if n.t0 < t_end => cur = n,
                _ => return Ok(s),
            }
        }
        Err(Error::Analytic("too many bounces".into()))
    }

    /// Ends a flight phase: records the apex and returns the contact that follows, if any.
    fn flight_end(&mut self, ph: &Phase) -> Option<Phase> {
        let p = self.p;
        let (g, k, c) = (p.g, p.kn, p.cn);
        // δ(τ) = (R − z0) − v0·τ + g·τ²/2.
        let d0 = p.radius - ph.z0;
        let disc = ph.v0 * ph.v0 - 2.0 * g * d0;
        let mut tau_contact = f64::INFINITY;
        if disc >= 0.0 {
            // The downward crossing of z = R is the larger root.
            tau_contact = (ph.v0 + disc.sqrt()) / g;
        }
        if d0 > 0.0 && p.no_tension {
            // Flying while still overlapping: the force k·δ + c·δ̇ is a quadratic in τ that is
            // zero now; its other root, if the overlap is still positive there, re-starts contact.
            let (a2, a1) = (k * g / 2.0, -k * ph.v0 + c * g);
            let tau_f = -a1 / a2;
            let delta_f = d0 - ph.v0 * tau_f + 0.5 * g * tau_f * tau_f;
            if tau_f > 0.0 && delta_f > 0.0 && tau_f < tau_contact {
                tau_contact = tau_f;
            }
        }
        if ph.v0 > 0.0 {
            let tau_apex = ph.v0 / g;
            if tau_apex < tau_contact && ph.t0 + tau_apex <= self.t_end {
                self.events.push(Event {
                    kind: EventKind::Apex,
                    t: ph.t0 + tau_apex,
                    z: ph.z0 + ph.v0 * ph.v0 / (2.0 * g),
                    v: 0.0,
                });
            }
        }
        if !tau_contact.is_finite() {
            return None;
        }
        let t = ph.t0 + tau_contact;
        let z = ph.z0 + ph.v0 * tau_contact - 0.5 * g * tau_contact * tau_contact;
        let v = ph.v0 - g * tau_contact;
        if t < self.t_end {
            self.events.push(Event {
                kind: EventKind::ContactStart,
                t,
                z,
                v,
            });
        }
        Some(Phase {
            kind: Kind::Contact,
            t0: t,
            z0: z,
            v0: v,
        })
    }

    /// Ends a contact phase at the first loss of force (clamp) or of overlap (no clamp).
    fn contact_end(&mut self, ph: &Phase) -> Option<Phase> {
        let p = self.p;
        let osc = Oscillator::new(&p, p.radius - ph.z0, -ph.v0);
        let leaves = |t: f64| {
            if p.no_tension {
                p.kn * osc.delta(t) + p.cn * osc.delta_dot(t)
            } else {
                osc.delta(t)
            }
        };
        // Scan in 1/400 of a damped period: far finer than any sign pattern of this function.
        let h = 2.0 * std::f64::consts::PI / osc.wd / 400.0;
        let horizon = self.t_end - ph.t0;
        let mut a = 0.0;
        let mut fa = leaves(h * 1e-6).max(0.0);
        if fa == 0.0 {
            // Started at zero force (re-contact from an overlapping flight): step off the root.
            fa = f64::MIN_POSITIVE;
        }
        loop {
            let b = a + h;
            if a > horizon {
                return None;
            }
            let fb = leaves(b);
            if fb < 0.0 && fa >= 0.0 {
                let tau = bisect(leaves, a, b);
                let z = p.radius - osc.delta(tau);
                let v = -osc.delta_dot(tau);
                let t = ph.t0 + tau;
                if t < self.t_end {
                    self.events.push(Event {
                        kind: EventKind::ContactEnd,
                        t,
                        z,
                        v,
                    });
                }
                return Some(Phase {
                    kind: Kind::Flight,
                    t0: t,
                    z0: z,
                    v0: v,
                });
            }
            a = b;
            fa = fb;
        }
    }

    fn phase_at(&self, t: f64) -> &Phase {
        let i = self.phases.partition_point(|ph| ph.t0 <= t);
        &self.phases[i.saturating_sub(1)]
    }

    pub fn state(&self, t: f64) -> State {
        let p = &self.p;
        let ph = self.phase_at(t);
        let tau = t - ph.t0;
        match ph.kind {
            Kind::Flight => State {
                z: ph.z0 + ph.v0 * tau - 0.5 * p.g * tau * tau,
                v: ph.v0 - p.g * tau,
                force: 0.0,
            },
            Kind::Contact => {
                let osc = Oscillator::new(p, p.radius - ph.z0, -ph.v0);
                let d = osc.delta(tau);
                let dd = osc.delta_dot(tau);
                let mut f = p.kn * d + p.cn * dd;
                if p.no_tension {
                    f = f.max(0.0);
                }
                State {
                    z: p.radius - d,
                    v: -dd,
                    force: f,
                }
            }
        }
    }

    /// Energy terms at time t: kinetic, potential (datum z = 0), elastic ½k·max(δ,0)², and the
    /// dissipated remainder E0 − (the rest).
    pub fn energy(&self, t: f64) -> [f64; 4] {
        let p = &self.p;
        let s = self.state(t);
        let kin = 0.5 * p.mass * s.v * s.v;
        let pot = p.mass * p.g * s.z;
        let d = (p.radius - s.z).max(0.0);
        let el = 0.5 * p.kn * d * d;
        [kin, pot, el, p.energy0() - kin - pot - el]
    }

    fn events_of(&self, kind: EventKind) -> impl Iterator<Item = &Event> {
        self.events.iter().filter(move |e| e.kind == kind)
    }

    /// Exact values of the drop metrics, under the names of [`crate::summary`].
    pub fn metrics(&self) -> BTreeMap<String, f64> {
        let p = &self.p;
        let mut m = BTreeMap::new();
        let starts: Vec<_> = self.events_of(EventKind::ContactStart).copied().collect();
        let ends: Vec<_> = self.events_of(EventKind::ContactEnd).copied().collect();
        let apexes: Vec<_> = self.events_of(EventKind::Apex).copied().collect();
        for i in 0..2 {
            if let (Some(s), Some(e)) = (starts.get(i), ends.get(i)) {
                let n = i + 1;
                m.insert(format!("contact_start_{n}"), s.t);
                m.insert(format!("contact_end_{n}"), e.t);
                m.insert(format!("contact_duration_{n}"), e.t - s.t);
                m.insert(format!("restitution_{n}"), -e.v / s.v);
            }
        }
        // The release point is not an apex of a bounce: apex_n follows contact n.
        let after = |t: f64| apexes.iter().find(|a| a.t > t);
        for (i, e) in ends.iter().take(2).enumerate() {
            if let Some(a) = after(e.t) {
                m.insert(format!("apex_{}", i + 1), a.z);
                m.insert(format!("apex_time_{}", i + 1), a.t);
            }
        }
        if let (Some(s), Some(e)) = (starts.first(), ends.first()) {
            let osc = Oscillator::new(p, p.radius - s.z, -s.v);
            let dur = e.t - s.t;
            let force = |t: f64| p.kn * osc.delta(t) + p.cn * osc.delta_dot(t);
            let force_rate = |t: f64| {
                let dd = osc.delta_dot(t);
                let ddd = p.g - 2.0 * p.zeta() * p.omega() * dd - p.omega().powi(2) * osc.delta(t);
                p.kn * dd + p.cn * ddd
            };
            let t_max = first_root(|t| osc.delta_dot(t), 0.0, dur);
            m.insert("max_overlap_1".into(), osc.delta(t_max));
            let t_peak = first_root(force_rate, 1e-9 * dur, dur);
            m.insert("peak_force_1".into(), force(t_peak).max(force(0.0)));
        }
        m.insert("rest_z".into(), p.rest_z());
        m
    }
}

/// First sign change of f in (a, b], located by a fine scan and bisection.
fn first_root(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let n = 2000;
    let h = (b - a) / n as f64;
    let mut x0 = a;
    let mut f0 = f(a);
    for i in 1..=n {
        let x1 = a + h * i as f64;
        let f1 = f(x1);
        if (f0 > 0.0) != (f1 > 0.0) {
            return bisect(&f, x0, x1);
        }
        x0 = x1;
        f0 = f1;
    }
    b
}

/// The stack's initial energy Σ m_i·g·z_i (spheres at rest).
pub fn stack_e0(masses: &[f64], heights: &[f64], g: f64) -> f64 {
    masses.iter().zip(heights).map(|(m, z)| m * g * z).sum()
}
