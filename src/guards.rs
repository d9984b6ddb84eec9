//! Run-time guards: a run that goes wrong is stopped (or, with `[checks] on_violation = "warn"`,
//! reported) instead of ending with exit 0 on a trajectory that means nothing.
//!
//! Every figure in issue 13 was reproduced to 12 digits by YADE and LIGGGHTS, and all three said
//! nothing: energy ×650 with the top ball of stack9 at 1,785 m, spheres 21 m outside their walls,
//! a ball through a plane by 216 R, a damped bounce with restitution 2.14. The guards test what
//! such runs break, each against a threshold of the scene (defaults measured, docs/reliability.md
//! "Run-time guards"):
//!
//! * [`Guard::NonFinite`]: a position, velocity, spin or energy that is NaN or infinite;
//! * [`Guard::EnergyGrowth`]: E_total − E_total(0) (kinetic + potential + elastic + dissipated −
//!   the walls' work) above `max_energy_growth` times the largest E_kin + E_el seen so far: a
//!   scale that does not depend on the potential's datum, unlike E_total itself;
//! * [`Guard::Overlap`]: an overlap above `max_overlap` of the smaller radius;
//! * [`Guard::Tunnelling`]: a sphere–sphere contact normal that turns by more than 90° in one
//!   step (the centres passed each other), a sphere centre behind a plane;
//! * [`Guard::ContactGain`]: a damped contact that, when it ends, has given the bodies more
//!   work than it received, by more than `max_contact_gain` of what it received;
//! * [`Guard::StepsPerContact`]: a contact that forms whose π·√(m*/k_n) spans fewer than
//!   `min_steps_per_contact` steps.
//!
//! The core checks them while it runs ([`Monitor`]): the per-contact ones in loops the step has
//! anyway ([`crate::dem::World::findings`]), the energy at output rows and every
//! [`ENERGY_EVERY`] steps. An external engine's parsed trace gets those computable from it
//! ([`check_trace`]), with the same thresholds.

use crate::dem::{ContactState, Energy, Findings, World};
use crate::error::{Error, Result};
use crate::scene::format::OnViolation;
use crate::scene::setup::{Body, Setup};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};

/// The core evaluates the energy (an O(N) pass) at every output row and at least this often.
pub const ENERGY_EVERY: u64 = 1024;

/// A damped contact's gain is judged only when what it gave back beyond what it received, in
/// joules, exceeds this fraction of the run's largest E_kin + E_el (docs/reliability.md: the
/// canonical specimens' grazing contacts reach 5.5e-5 of it, the failing dashpots 0.8).
const CONTACT_GAIN_FLOOR: f64 = 1e-3;

/// Energy differences below this fraction of Σ|terms| are round-off, not growth: E_pot of a
/// sphere 1e8 m from the origin carries ulps that dwarf the kinetic energy of a slow start.
const ROUND_OFF: f64 = 1e-9;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Guard {
    NonFinite,
    EnergyGrowth,
    Overlap,
    Tunnelling,
    ContactGain,
    StepsPerContact,
}

impl Guard {
    pub fn name(self) -> &'static str {
        match self {
            Guard::NonFinite => "non-finite",
            Guard::EnergyGrowth => "energy-growth",
            Guard::Overlap => "overlap",
            Guard::Tunnelling => "tunnelling",
            Guard::ContactGain => "contact-gain",
            Guard::StepsPerContact => "steps-per-contact",
        }
    }
}

/// One guard that fired.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub guard: Guard,
    pub step: u64,
    pub t: f64,
    pub bodies: Vec<Body>,
    /// What broke, with the value and the threshold (and its scene key).
    pub detail: String,
    /// A step that avoids it, and why that number.
    pub suggested_dt: Option<(f64, String)>,
}

impl Violation {
    pub fn describe(&self, setup: &Setup) -> String {
        let mut s = format!(
            "guard `{}` fired at step {} (t = {} s)",
            self.guard.name(),
            self.step,
            short(self.t)
        );
        if !self.bodies.is_empty() {
            let b: Vec<String> = self.bodies.iter().map(|b| b.describe(setup)).collect();
            s.push_str(&format!(", {}", b.join(" and ")));
        }
        s.push_str(&format!(": {}", self.detail));
        match &self.suggested_dt {
            Some((dt, why)) => s.push_str(&format!(
                "; suggested dt = {} s (now {} s): {why}",
                short(*dt),
                short(setup.dt)
            )),
            None => s.push_str(&format!("; dt = {} s", short(setup.dt))),
        }
        s
    }

    fn fired(&self, setup: &Setup) -> Fired {
        Fired {
            guard: self.guard,
            step: self.step,
            t: self.t,
            message: self.describe(setup),
        }
    }
}

/// A number for a message: four significant digits.
fn short(x: f64) -> String {
    format!("{x:.4e}")
        .parse::<f64>()
        .map_or_else(|_| x.to_string(), |r| r.to_string())
}

/// The first occurrence of a guard, as the summary records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fired {
    pub guard: Guard,
    pub step: u64,
    pub t: f64,
    pub message: String,
}

/// Each guard's worst value over a run (`None`: nothing it applies to happened, e.g. no damped
/// contact ended), against its threshold: the margin a clean run had.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Worst {
    /// Largest (E_total − E_total(0)) / max(E_kin + E_el) at the sampled rows.
    pub energy_growth: Option<f64>,
    /// Largest overlap over the smaller radius.
    pub overlap: Option<f64>,
    /// Largest turn of a sphere–sphere contact normal in one step, degrees (90 fires).
    pub normal_turn_deg: Option<f64>,
    /// Largest work a damped contact gave back beyond what it received, over what it received
    /// (among the contacts whose joules count, see `contact_gain_share`).
    pub contact_gain: Option<f64>,
    /// Largest net work a damped contact gave back, over the run's E_kin + E_el scale.
    pub contact_gain_share: Option<f64>,
    /// Fewest steps per contact, π·√(m*/k_n)/dt, over the contacts that formed.
    pub steps_per_contact: Option<f64>,
}

/// What the guards saw in one run, for `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardReport {
    pub worst: Worst,
    /// Guards that fired (first occurrence of each; with `on_violation = "warn"` the run went on).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fired: Vec<Fired>,
}

fn max_opt(a: &mut Option<f64>, v: f64) {
    if a.is_none_or(|x| v > x) {
        *a = Some(v);
    }
}

fn min_opt(a: &mut Option<f64>, v: f64) {
    if a.is_none_or(|x| v < x) {
        *a = Some(v);
    }
}

/// Warns once per guard kind, or ends the run, as the scene asks.
struct Sink<'a> {
    setup: &'a Setup,
    engine: String,
    report: GuardReport,
}

impl Sink<'_> {
    fn fire(&mut self, v: Violation) -> Result<()> {
        let on = self.setup.guards.on_violation;
        if on == OnViolation::Error {
            return Err(Error::Guard {
                engine: self.engine.clone(),
                case: self.setup.name.clone(),
                guard: v.guard.name(),
                message: v.describe(self.setup),
            });
        }
        if self.report.fired.iter().any(|f| f.guard == v.guard) {
            return Ok(());
        }
        let f = v.fired(self.setup);
        eprintln!(
            "crossdem: warning: {} run of `{}`: {} (checks.on_violation = \"warn\": the run goes on)",
            self.engine, self.setup.name, f.message
        );
        self.report.fired.push(f);
        Ok(())
    }
}

/// The core's guards during a run: fed each step's [`Findings`] and the sampled energies.
pub struct Monitor<'a> {
    sink: Sink<'a>,
    e0: Option<f64>,
    /// Largest E_kin + E_el seen so far.
    scale: f64,
}

impl<'a> Monitor<'a> {
    pub fn new(setup: &'a Setup, engine: &str) -> Monitor<'a> {
        Monitor {
            sink: Sink {
                setup,
                engine: engine.into(),
                report: GuardReport::default(),
            },
            e0: None,
            scale: 0.0,
        }
    }

    /// The per-contact guards, on what the last force evaluation found.
    pub fn contacts(&mut self, w: &World) -> Result<()> {
        let f: Findings = w.findings();
        let th = self.sink.setup.guards;
        let worst = &mut self.sink.report.worst;
        if let Some(o) = f.overlap {
            max_opt(&mut worst.overlap, o.value);
        }
        if let Some(o) = f.turn {
            max_opt(
                &mut worst.normal_turn_deg,
                o.value.clamp(-1.0, 1.0).acos().to_degrees(),
            );
        }
        // A contact's gain counts when its joules do: a grazing contact's onset error, first
        // order in dt and O(1) of the little it received, is not a failing dashpot.
        let relevant = |o: &crate::dem::Found| {
            self.scale > 0.0 && (o.value * o.received).abs() > CONTACT_GAIN_FLOOR * self.scale
        };
        if let Some(o) = f.gain.filter(|_| self.scale > 0.0) {
            max_opt(
                &mut worst.contact_gain_share,
                o.value * o.received / self.scale,
            );
        }
        let gain = f.gain.filter(relevant);
        if let Some(o) = gain {
            max_opt(&mut worst.contact_gain, o.value);
        }
        if let Some(o) = f.steps {
            min_opt(&mut worst.steps_per_contact, o.value);
        }
        let (step, t) = (w.step, w.time());
        if let Some(o) = f.steps.filter(|o| o.value < th.min_steps_per_contact) {
            let c = w.contact_state(o.a, o.b);
            let duration = o.value * w.dt;
            self.sink.fire(Violation {
                guard: Guard::StepsPerContact,
                step,
                t,
                bodies: sphere_first(o.a, o.b),
                detail: format!(
                    "their contact lasts π·√(m*/k_n) = {} s (m* = {} kg, k_n = {} N/m), {} \
                     steps; allowed checks.min_steps_per_contact = {}",
                    short(duration),
                    short(c.m_eff),
                    short(c.kn),
                    short(o.value),
                    short(th.min_steps_per_contact)
                ),
                suggested_dt: Some((
                    duration / th.min_steps_per_contact.max(1.0),
                    format!(
                        "π·√(m*/k_n) over checks.min_steps_per_contact = {}",
                        short(th.min_steps_per_contact)
                    ),
                )),
            })?;
        }
        // A sphere centre behind a plane is tunnelling, not an overlap.
        if let Some(o) = f.overlap {
            let behind = matches!(o.a, Body::Plane(_)) && o.value >= 1.0;
            if behind {
                let c = w.contact_state(o.a, o.b);
                self.sink.fire(Violation {
                    guard: Guard::Tunnelling,
                    step,
                    t,
                    bodies: sphere_first(o.a, o.b),
                    detail: format!(
                        "the sphere's centre is {} m behind the plane (overlap {} of its radius) \
                         at {} m/s into it",
                        short(c.delta - c.r_min),
                        short(o.value),
                        short(c.delta_dot)
                    ),
                    suggested_dt: approach_dt(&c, th.max_overlap),
                })?;
            } else if o.value > th.max_overlap {
                let c = w.contact_state(o.a, o.b);
                self.sink.fire(Violation {
                    guard: Guard::Overlap,
                    step,
                    t,
                    bodies: sphere_first(o.a, o.b),
                    detail: format!(
                        "overlap δ = {} m is {} of the smaller radius {} m; allowed \
                         checks.max_overlap = {}",
                        short(c.delta),
                        short(o.value),
                        short(c.r_min),
                        short(th.max_overlap)
                    ),
                    suggested_dt: approach_dt(&c, th.max_overlap),
                })?;
            }
        }
        if let Some(o) = f.turn.filter(|o| o.value < 0.0) {
            let c = w.contact_state(o.a, o.b);
            self.sink.fire(Violation {
                guard: Guard::Tunnelling,
                step,
                t,
                bodies: sphere_first(o.a, o.b),
                detail: format!(
                    "their contact normal turned {}° in one step: the centres passed through \
                     each other (centre distance now {} m, radii sum {} m)",
                    short(o.value.clamp(-1.0, 1.0).acos().to_degrees()),
                    short(c.r_sum - c.delta),
                    short(c.r_sum)
                ),
                suggested_dt: approach_dt(&c, th.max_overlap),
            })?;
        }
        if let Some(o) = gain.filter(|o| o.value > th.max_contact_gain) {
            let c = w.contact_state(o.a, o.b);
            self.sink.fire(Violation {
                guard: Guard::ContactGain,
                step,
                t,
                bodies: sphere_first(o.a, o.b),
                detail: format!(
                    "their damped contact (ζ = {}) ended having given the bodies {} × the work \
                     it received from them ({} J received, counted from touch to separation); a \
                     dashpot only takes energy; allowed checks.max_contact_gain = {}",
                    short(c.zeta()),
                    short(1.0 + o.value),
                    short(o.received),
                    short(th.max_contact_gain)
                ),
                suggested_dt: Some(dashpot_dt(&c, w.dt)),
            })?;
        }
        Ok(())
    }

    /// The energy guards at a sampled step (`e` at the step's synchronous time).
    pub fn energy(&mut self, w: &World, e: &Energy) -> Result<()> {
        let terms = [
            e.kin_trans,
            e.kin_rot,
            e.pot,
            e.el_normal,
            e.el_tangential,
            e.el_rolling,
            e.diss_normal,
            e.diss_tangential_dashpot,
            e.diss_tangential_slip,
            e.diss_rolling,
            e.wall_work,
        ];
        if let Some(k) = terms.iter().position(|x| !x.is_finite()) {
            let names = [
                "e_kin_trans",
                "e_kin_rot",
                "e_pot",
                "e_el_normal",
                "e_el_tangential",
                "e_el_rolling",
                "e_diss_normal",
                "e_diss_tangential_dashpot",
                "e_diss_tangential_slip",
                "e_diss_rolling",
                "e_wall_work",
            ];
            return self.sink.fire(Violation {
                guard: Guard::NonFinite,
                step: w.step,
                t: w.time(),
                bodies: vec![],
                detail: format!("{} = {}", names[k], terms[k]),
                suggested_dt: Some(halved(w.dt)),
            });
        }
        if let Some(i) = w.first_non_finite_spin() {
            return self.sink.fire(Violation {
                guard: Guard::NonFinite,
                step: w.step,
                t: w.time(),
                bodies: vec![Body::Sphere(i)],
                detail: "its spin is not finite".into(),
                suggested_dt: Some(halved(w.dt)),
            });
        }
        let total = e.total();
        let live = e.kin_trans + e.kin_rot + e.el_normal + e.el_tangential + e.el_rolling;
        let floor = ROUND_OFF * terms.iter().map(|x| x.abs()).sum::<f64>();
        if let Some(v) = self.growth(total, live, floor) {
            let th = self.sink.setup.guards.max_energy_growth;
            max_opt(&mut self.sink.report.worst.energy_growth, v.0);
            if v.0 > th {
                return self.sink.fire(Violation {
                    guard: Guard::EnergyGrowth,
                    step: w.step,
                    t: w.time(),
                    bodies: vec![],
                    detail: format!(
                        "E_total − E_total(0) = {} J is {} × the largest kinetic + elastic \
                         energy so far ({} J); allowed checks.max_energy_growth = {}",
                        short(v.1),
                        short(v.0),
                        short(self.scale),
                        short(th)
                    ),
                    suggested_dt: Some(growth_dt(self.sink.setup, w.dt)),
                });
            }
        }
        Ok(())
    }

    /// (growth over the scale, growth) once there is a scale, None before.
    fn growth(&mut self, total: f64, live: f64, floor: f64) -> Option<(f64, f64)> {
        let e0 = *self.e0.get_or_insert(total);
        self.scale = self.scale.max(live);
        let g = total - e0;
        if self.scale <= 0.0 {
            return None;
        }
        Some((if g > floor { g / self.scale } else { 0.0 }, g))
    }

    pub fn finish(self) -> GuardReport {
        self.sink.report
    }
}

/// A contact's bodies for a message, the sphere before the plane.
fn sphere_first(a: Body, b: Body) -> Vec<Body> {
    match a {
        Body::Plane(_) => vec![b, a],
        _ => vec![a, b],
    }
}

/// Halving: the one number that tells an integration error (it shrinks) from a physical source.
fn halved(dt: f64) -> (f64, String) {
    (
        0.5 * dt,
        "half the step: an instability of the explicit integrator shrinks or vanishes with dt, \
         a physical energy source would not"
            .into(),
    )
}

/// For energy growth: half the step, and at most a tenth of the scene's shortest contact.
fn growth_dt(setup: &Setup, dt: f64) -> (f64, String) {
    let tenth = setup.contact_duration / 10.0;
    if tenth < 0.5 * dt {
        (
            tenth,
            format!(
                "ten steps per the shortest contact π·√(m*/k_n) = {} s of the scene; a packing \
                 with several contacts per sphere is stiffer than one contact, so its stable \
                 step lies below the single-contact critical step {} s",
                short(setup.contact_duration),
                short(setup.dt_critical)
            ),
        )
    } else {
        halved(dt)
    }
}

/// The step at which one step's approach is a tenth of the allowed overlap.
fn approach_dt(c: &ContactState, max_overlap: f64) -> Option<(f64, String)> {
    let v = c.delta_dot.abs();
    if v <= 0.0 {
        return None;
    }
    let peak = v * (c.m_eff / c.kn).sqrt();
    Some((
        0.1 * max_overlap * c.r_min / v,
        format!(
            "one step's approach at {} m/s is then a tenth of the allowed overlap; the peak \
             overlap of an elastic impact, v·√(m*/k_n) = {} m, is set by the speed and k_n, not \
             by dt",
            short(v),
            short(peak)
        ),
    ))
}

/// Half the explicit dashpot's stability limit dt·ω < 2(√(1+ζ²) − ζ) when the step is above
/// it; below it the gain comes from a contact resolved in too few steps, and the step that gives
/// it ten is the suggestion.
fn dashpot_dt(c: &ContactState, dt: f64) -> (f64, String) {
    let omega = (c.kn / c.m_eff).sqrt();
    let z = c.zeta();
    let limit = 2.0 * ((1.0 + z * z).sqrt() - z) / omega;
    if dt >= limit {
        (
            0.5 * limit,
            format!(
                "half the explicit dashpot's stability limit 2(√(1+ζ²) − ζ)/ω = {} s (ζ = {}, \
                 ω = √(k_n/m*) = {} rad/s), which this step exceeds",
                short(limit),
                short(z),
                short(omega)
            ),
        )
    } else {
        let duration = std::f64::consts::PI / omega;
        (
            duration / 10.0,
            format!(
                "the step is below the dashpot's stability limit {} s, so the contact is \
                 resolved in too few steps: ten per π·√(m*/k_n) = {} s",
                short(limit),
                short(duration)
            ),
        )
    }
}

/// The guards computable from an engine's parsed trace (non-finite values are the integrity
/// check's): energy growth where its columns allow, overlap and tunnelling of the tracked
/// spheres against the planes, each other and the fixed spheres. Returns the report; an error
/// (when the scene says `error`) names the first guard that fired, in row order.
pub fn check_trace(setup: &Setup, trace: &Trace, engine: &str) -> Result<GuardReport> {
    let mut sink = Sink {
        setup,
        engine: engine.into(),
        report: GuardReport::default(),
    };
    let mut found: Vec<(usize, Violation)> = Vec::new();
    sink.report.worst.energy_growth = trace_energy_growth(setup, trace, &mut found);
    let tracked = TrackedPositions::of(setup, trace);
    let mut worst_overlap: Option<f64> = None;
    // Planes stay put in a scene without stages; a staged scene's walls move, and their
    // positions are not in the trace.
    if setup.stages.is_empty() {
        trace_plane_overlaps(setup, trace, &tracked, &mut worst_overlap, &mut found);
    }
    trace_pair_overlaps(setup, trace, &tracked, &mut worst_overlap, &mut found);
    sink.report.worst.overlap = worst_overlap;
    found.sort_by_key(|f| f.0);
    for (_, v) in found {
        sink.fire(v)?;
    }
    Ok(sink.report)
}

/// The step a trace row was written at.
fn step_of_row(setup: &Setup, trace: &Trace, row: usize) -> u64 {
    (trace.time()[row] / setup.dt).round() as u64
}

/// Records `v` unless its guard has fired at an earlier row: each guard reports its first.
fn push_first(found: &mut Vec<(usize, Violation)>, r: usize, v: Violation) {
    if !found.iter().any(|f| f.1.guard == v.guard) {
        found.push((r, v));
    }
}

/// Energy: the total where the trace has one; else the mechanical part (kinetic, potential
/// and elastic), which dissipation only lowers, when every elastic term is there and no wall
/// moves (no wall work to account for). Returns the worst growth seen.
fn trace_energy_growth(
    setup: &Setup,
    trace: &Trace,
    found: &mut Vec<(usize, Violation)>,
) -> Option<f64> {
    let rows = trace.len();
    let t = trace.time();
    let th = setup.guards;
    let col = |n: &str| trace.get(n);
    let live_cols: Vec<&[f64]> = ["e_kin_trans", "e_kin_rot", "e_el_normal"]
        .iter()
        .chain(["e_el_tangential", "e_el_rolling"].iter())
        .filter_map(|n| col(n))
        .collect();
    let elastic_complete = col("e_kin_trans").is_some()
        && col("e_el_normal").is_some()
        && (col("e_el_tangential").is_some()
            || !setup.rules.iter().any(|r| r.tangential.is_some()))
        && (col("e_el_rolling").is_some() || !setup.rules.iter().any(|r| r.rolling.is_some()));
    let total: Vec<f64> = match col("e_total") {
        Some(e) if elastic_complete => e.to_vec(),
        None if elastic_complete && setup.stages.is_empty() && col("e_pot").is_some() => {
            let pot = col("e_pot").expect("checked");
            (0..rows)
                .map(|r| pot[r] + live_cols.iter().map(|c| c[r]).sum::<f64>())
                .collect()
        }
        _ => return None,
    };
    let mut scale: f64 = 0.0;
    let mut worst: Option<f64> = None;
    for r in 0..rows {
        let live: f64 = live_cols.iter().map(|c| c[r]).sum();
        scale = scale.max(live);
        let g = total[r] - total[0];
        if scale <= 0.0 {
            continue;
        }
        let floor = ROUND_OFF * (total[r].abs() + live.abs());
        let v = if g > floor { g / scale } else { 0.0 };
        max_opt(&mut worst, v);
        if v > th.max_energy_growth && !found.iter().any(|f| f.1.guard == Guard::EnergyGrowth) {
            found.push((
                r,
                Violation {
                    guard: Guard::EnergyGrowth,
                    step: step_of_row(setup, trace, r),
                    t: t[r],
                    bodies: vec![],
                    detail: format!(
                        "E_total − E_total(0) = {} J is {} × the largest kinetic + elastic \
                         energy so far ({} J) in its trace; allowed checks.max_energy_growth \
                         = {}",
                        short(g),
                        short(v),
                        short(scale),
                        short(th.max_energy_growth)
                    ),
                    suggested_dt: Some(growth_dt(setup, setup.dt)),
                },
            ));
        }
    }
    worst
}

/// Positions of the tracked spheres, row by row, as far as the trace has them: a drop
/// tracks z alone, which is all a horizontal plane needs (an axis the trace lacks counts
/// only where a check does not depend on it).
struct TrackedPositions<'a> {
    /// (sphere index, its x, y, z columns where the trace has them).
    bodies: Vec<(usize, [Option<&'a [f64]>; 3])>,
}

impl<'a> TrackedPositions<'a> {
    fn of(setup: &Setup, trace: &'a Trace) -> Self {
        let bodies = setup
            .track
            .iter()
            .map(|tr| {
                let c = |f: &str| trace.get(&format!("{}.{f}", tr.name));
                (tr.body, [c("x"), c("y"), c("z")])
            })
            .filter(|(_, p)| p.iter().any(Option::is_some))
            .collect();
        TrackedPositions { bodies }
    }

    fn complete(&self, k: usize) -> bool {
        self.bodies[k].1.iter().all(Option::is_some)
    }

    /// The axes missing from the trace are taken as 0: used only where they do not matter.
    fn at(&self, k: usize, r: usize) -> nalgebra::Vector3<f64> {
        let p = self.bodies[k].1;
        let v = |a: usize| p[a].map_or(0.0, |c| c[r]);
        nalgebra::Vector3::new(v(0), v(1), v(2))
    }
}

/// Each tracked sphere against each plane: tunnelling (centre behind it) and overlap.
fn trace_plane_overlaps(
    setup: &Setup,
    trace: &Trace,
    tracked: &TrackedPositions,
    worst_overlap: &mut Option<f64>,
    found: &mut Vec<(usize, Violation)>,
) {
    let t = trace.time();
    let th = setup.guards;
    let radius = |i: usize| setup.spheres[i].radius;
    for (k, (b, axes)) in tracked.bodies.iter().enumerate() {
        for (p, pl) in setup.planes.iter().enumerate() {
            if (0..3).any(|a| axes[a].is_none() && pl.normal[a] != 0.0) {
                continue;
            }
            for (r, &tr) in t.iter().enumerate() {
                // An axis the trace lacks has a zero normal component here.
                let d = (tracked.at(k, r) - pl.point).dot(&pl.normal);
                let delta = radius(*b) - d;
                let ratio = delta / radius(*b);
                if delta > 0.0 {
                    max_opt(worst_overlap, ratio);
                }
                if d < 0.0 {
                    push_first(
                        found,
                        r,
                        Violation {
                            guard: Guard::Tunnelling,
                            step: step_of_row(setup, trace, r),
                            t: tr,
                            bodies: vec![Body::Sphere(*b), Body::Plane(p)],
                            detail: format!(
                                "in its trace the sphere's centre is {} m behind the plane",
                                short(-d)
                            ),
                            suggested_dt: None,
                        },
                    );
                } else if ratio > th.max_overlap {
                    push_first(
                        found,
                        r,
                        overlap_violation(
                            step_of_row(setup, trace, r),
                            tr,
                            *b,
                            Body::Plane(p),
                            delta,
                            ratio,
                            radius(*b),
                            th.max_overlap,
                        ),
                    );
                }
            }
        }
    }
}

/// Tracked pairs, and each tracked sphere against the fixed ones (which stay where they are):
/// centres passing through each other, and overlap.
fn trace_pair_overlaps(
    setup: &Setup,
    trace: &Trace,
    tracked: &TrackedPositions,
    worst_overlap: &mut Option<f64>,
    found: &mut Vec<(usize, Violation)>,
) {
    let rows = trace.len();
    let t = trace.time();
    let th = setup.guards;
    let radius = |i: usize| setup.spheres[i].radius;
    let mut others: Vec<(usize, Option<usize>)> = (0..tracked.bodies.len())
        .map(|k| (tracked.bodies[k].0, Some(k)))
        .collect();
    others.extend(
        setup
            .spheres
            .iter()
            .enumerate()
            .filter(|(i, s)| s.fixed && !tracked.bodies.iter().any(|t| t.0 == *i))
            .map(|(i, _)| (i, None)),
    );
    for (k, (a, _)) in tracked.bodies.iter().enumerate() {
        for &(b, kb) in &others {
            if kb.is_some_and(|kb| kb <= k || !tracked.complete(kb)) || !tracked.complete(k) {
                continue;
            }
            let pos_b = |r: usize| match kb {
                Some(kb) => tracked.at(kb, r),
                None => setup.spheres[b].position,
            };
            let (ra, rb) = (radius(*a), radius(b));
            let rmin = ra.min(rb);
            let mut prev: Option<nalgebra::Vector3<f64>> = None;
            for r in 0..rows {
                let d = pos_b(r) - tracked.at(k, r);
                let delta = ra + rb - d.norm();
                if delta > 0.0 {
                    max_opt(worst_overlap, delta / rmin);
                }
                // Centres that passed each other between two rows: the relative position turned
                // more than 90° and the straight path between the two rows runs inside the
                // smaller sphere (an orbit at contact distance never comes that close).
                if let Some(p) = prev {
                    let seg = d - p;
                    let s = if seg.norm_squared() > 0.0 {
                        (-p.dot(&seg) / seg.norm_squared()).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let closest = (p + seg * s).norm();
                    if p.dot(&d) < 0.0 && closest < rmin {
                        push_first(
                            found,
                            r,
                            Violation {
                                guard: Guard::Tunnelling,
                                step: step_of_row(setup, trace, r),
                                t: t[r],
                                bodies: vec![Body::Sphere(*a), Body::Sphere(b)],
                                detail: format!(
                                    "in its trace their centres passed through each other \
                                     between t = {} s and this row (closest {} m apart, radii \
                                     sum {} m)",
                                    short(t[r - 1]),
                                    short(closest),
                                    short(ra + rb)
                                ),
                                suggested_dt: None,
                            },
                        );
                    }
                }
                if delta / rmin > th.max_overlap {
                    push_first(
                        found,
                        r,
                        overlap_violation(
                            step_of_row(setup, trace, r),
                            t[r],
                            *a,
                            Body::Sphere(b),
                            delta,
                            delta / rmin,
                            rmin,
                            th.max_overlap,
                        ),
                    );
                }
                prev = Some(d);
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn overlap_violation(
    step: u64,
    t: f64,
    a: usize,
    b: Body,
    delta: f64,
    ratio: f64,
    rmin: f64,
    max: f64,
) -> Violation {
    Violation {
        guard: Guard::Overlap,
        step,
        t,
        bodies: vec![Body::Sphere(a), b],
        detail: format!(
            "in its trace the overlap δ = {} m is {} of the smaller radius {} m; allowed \
             checks.max_overlap = {}",
            short(delta),
            short(ratio),
            short(rmin),
            short(max)
        ),
        suggested_dt: None,
    }
}
