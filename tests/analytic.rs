//! The exact drop solution checked against closed forms and its own defining equations.

use crossdem::analytic::drop::{DropParams, DropSolution, EventKind};

fn params(cn: f64, no_tension: bool) -> DropParams {
    let mass = 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.125;
    DropParams {
        mass,
        radius: 0.5,
        z0: 0.75,
        v0: 0.0,
        kn: 1e7,
        cn,
        g: 9.81,
        no_tension,
    }
}

fn damped(no_tension: bool) -> DropParams {
    let p = params(0.0, no_tension);
    DropParams {
        cn: 2.0 * 0.05 * (p.mass * p.kn).sqrt(),
        ..p
    }
}

#[test]
fn flight_time_to_contact_is_the_free_fall_time() {
    let s = DropSolution::solve(params(0.0, true), 1.0).unwrap();
    let e = s.events[0];
    assert_eq!(e.kind, EventKind::ContactStart);
    let t = (2.0 * 0.25 / 9.81_f64).sqrt();
    assert!((e.t - t).abs() < 1e-15, "{} vs {t}", e.t);
    assert!((e.v + (2.0 * 9.81 * 0.25_f64).sqrt()).abs() < 1e-13);
}

/// An undamped linear contact with gravity lasts (π + 2·atan(δ_s·ω/v))/ω, longer than π/ω.
#[test]
fn elastic_contact_duration_matches_its_closed_form() {
    let p = params(0.0, true);
    let s = DropSolution::solve(p, 1.0).unwrap();
    let m = s.metrics();
    let w = (p.kn / p.mass).sqrt();
    let v = (2.0 * p.g * 0.25).sqrt();
    let closed = (std::f64::consts::PI + 2.0 * (p.static_overlap() * w / v).atan()) / w;
    let d = (m["contact_duration_1"] - closed).abs();
    assert!(d < 1e-12, "|Δ| = {d:e} s");
    assert!((m["restitution_1"] - 1.0).abs() < 1e-12);
    assert!((m["apex_1"] - 0.75).abs() < 1e-12);
}

/// Event times are roots to round-off: the force changes sign within 1e-12 s of contact end.
#[test]
fn clamped_contact_ends_where_the_force_reaches_zero() {
    let s = DropSolution::solve(damped(true), 2.0).unwrap();
    let end = s
        .events
        .iter()
        .find(|e| e.kind == EventKind::ContactEnd)
        .unwrap();
    assert!(s.state(end.t - 1e-12).force > 0.0);
    assert_eq!(s.state(end.t + 1e-12).force, 0.0);
    // It leaves while still overlapping: the dashpot ate the spring force.
    assert!(end.z < 0.5, "z at release {}", end.z);
}

#[test]
fn unclamped_contact_ends_where_the_overlap_reaches_zero() {
    let s = DropSolution::solve(damped(false), 2.0).unwrap();
    let end = s
        .events
        .iter()
        .find(|e| e.kind == EventKind::ContactEnd)
        .unwrap();
    assert!((end.z - 0.5).abs() < 1e-13, "z at release {}", end.z);
    // The dashpot pulls at the end: tension just before release.
    assert!(s.state(end.t - 1e-6).force < 0.0);
}

#[test]
fn elastic_energy_is_conserved_by_the_exact_solution() {
    let p = params(0.0, true);
    let s = DropSolution::solve(p, 2.0).unwrap();
    for i in 0..2000 {
        let [kin, pot, el, diss] = s.energy(i as f64 * 1e-3);
        assert!(
            diss.abs() < 1e-9 * p.energy0(),
            "t = {}: {kin} {pot} {el} {diss}",
            i as f64 * 1e-3
        );
    }
}

#[test]
fn damped_ball_comes_to_rest_at_r_minus_mg_over_k() {
    let p = damped(true);
    let s = DropSolution::solve(p, 8.0).unwrap();
    let st = s.state(8.0);
    assert!(
        (st.z - p.rest_z()).abs() < 1e-12,
        "{} vs {}",
        st.z,
        p.rest_z()
    );
    assert!(st.v.abs() < 1e-9);
    // Dissipation is monotone and positive.
    let mut last = 0.0;
    for i in 0..800 {
        let d = s.energy(i as f64 * 1e-2)[3];
        assert!(
            d >= last - 1e-9,
            "dissipation decreased at t = {}",
            i as f64 * 1e-2
        );
        last = d;
    }
}

#[test]
fn linear_law_restitution_does_not_depend_on_impact_speed() {
    let s = DropSolution::solve(damped(true), 2.0).unwrap();
    let m = s.metrics();
    // Without gravity e would be exactly speed-independent; gravity's static overlap δ_s
    // couples it weakly to the impact speed, so two bounces agree to better than 1e-3.
    assert!((m["restitution_1"] - m["restitution_2"]).abs() < 1e-3);
}
