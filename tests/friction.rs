//! The tangential and rolling slots against rigid-body physics (the oblique and
//! rolling cases of docs/cases.md, core side of issue 6).

use crossdem::dem::World;
use crossdem::run::{run_core, RunOptions};
use crossdem::scene;
use std::path::Path;

fn load(name: &str) -> scene::SceneFile {
    let p = format!("tests/scenes/{name}.toml");
    scene::parse_file(&std::fs::read_to_string(&p).unwrap(), Path::new(&p)).unwrap()
}

fn last(t: &crossdem::trace::Trace, k: &str) -> f64 {
    *t.get(k).unwrap().last().unwrap()
}

/// Steps the oblique impact and integrates, in the turning contact frame, the normal and
/// tangential force on A and the moment of the tangential force about A's centre.
fn sliding_impulses(zeta: f64) -> (f64, f64, f64, f64, usize) {
    let mut f = load("oblique-slide");
    f.contacts[0].damping = if zeta == 0.0 {
        scene::format::DampingSpec::None
    } else {
        scene::format::DampingSpec::Ratio { zeta }
    };
    let s = scene::validate(f, Path::new("oblique-slide")).unwrap();
    let mut w = World::new(&s).unwrap();
    let (mut jn, mut jt, mut moment) = (0.0, 0.0, 0.0);
    let mut sticking = 0;
    let dt = s.dt;
    for _ in 0..s.steps {
        w.step().unwrap();
        let d = w.sphere(1).position - w.sphere(0).position;
        let n = d / d.norm();
        let delta = 1.0 - d.norm();
        let force = w.sphere(0).force;
        let fn_ = -force.dot(&n);
        let ft = force + n * fn_;
        if fn_ > 0.0 && ft.norm() < 0.3 * fn_ * (1.0 - 1e-9) {
            sticking += 1;
        }
        jn += fn_ * dt;
        jt += ft.norm() * dt;
        moment += (0.5 - delta / 2.0) * ft.norm() * dt * (n.cross(&ft)).z.signum();
    }
    (
        jn,
        jt,
        moment,
        0.4 * w.sphere(0).mass * 0.25 * w.sphere(0).spin.z,
        sticking,
    )
}

/// In gross sliding the slider holds |f_t| = μ·f_n at every step, so the tangential impulse is
/// μ times the normal impulse to round-off.
#[test]
fn gross_sliding_impulse_ratio_is_mu() {
    let (jn, jt, _, _, sticking) = sliding_impulses(0.0);
    let ratio = jt / jn;
    eprintln!(
        "ζ = 0: J_n = {jn:.6} N·s, J_t/J_n = {ratio:.12} (μ = 0.3), {sticking} sticking steps"
    );
    assert_eq!(sticking, 0);
    assert!((ratio - 0.3).abs() < 1e-6, "ratio {ratio}");
}

/// With a normal dashpot the contact does not slide from its first step: the onset force
/// c_n·v_n lifts the Coulomb cap above what the tangential spring has built, so it sticks until
/// k_s·v_t·t = μ·(c_n·v_n + k_n·v_n·t), t = μ·c_n·v_n/(k_s·v_t − μ·k_n·v_n) ≈ 4.4e-4 s (44 steps;
/// the slowing approach makes it 42). The impulse ratio falls short of μ by that stick phase's
/// share (measured 1.5e-3): a property of the law, which the engines share, not an integration
/// error.
#[test]
fn a_dashpot_makes_the_onset_stick_before_the_contact_slides() {
    let (jn, jt, _, _, sticking) = sliding_impulses(0.05);
    let ratio = jt / jn;
    let m_eff = 0.5 * 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.125;
    let cn = 2.0 * 0.05 * (m_eff * 1e7_f64).sqrt();
    let predicted = 0.3 * cn * 1.0 / (2857142.857142857 * 3.0 - 0.3 * 1e7 * 1.0) / 1e-5;
    eprintln!(
        "ζ = 0.05: J_t/J_n = {ratio:.9}, {sticking} sticking steps (predicted {predicted:.1})"
    );
    // The prediction holds v_n at its initial value; the contact slows it by ~6 % over those
    // steps, which shortens the stick phase by about as much: 10 % covers that neglect.
    assert!(
        (sticking as f64 - predicted).abs() <= 0.1 * predicted,
        "{sticking} vs {predicted}"
    );
    assert!(ratio < 0.3 && ratio > 0.3 * (1.0 - 3e-3), "ratio {ratio}");
}

/// The spin A acquires is the moment of the tangential force about its centre, with the arm
/// R − δ/2 of every step (angular momentum balance, to round-off), and momentum is conserved.
#[test]
fn sliding_spin_is_the_moment_of_the_tangential_impulse() {
    let (_, _, moment, l, _) = sliding_impulses(0.0);
    eprintln!("∫(R − δ/2)·f_t dt = {moment:.9}, I·ω = {l:.9}");
    assert!(
        (moment.abs() - l.abs()).abs() < 1e-6 * l.abs(),
        "{moment} vs {l}"
    );
    let s = scene::validate(load("oblique-slide"), Path::new("oblique-slide")).unwrap();
    let m = s.spheres[0].mass;
    let (t, _) = run_core(&s, &RunOptions::default()).unwrap();
    let p = m * (last(&t, "a.vy") + last(&t, "b.vy"));
    assert!((p - m * 3.0).abs() < 1e-9 * m, "p_y = {p}");
    let wa = last(&t, "a.wz");
    let wb = last(&t, "b.wz");
    assert!(
        (wa - wb).abs() < 1e-9 * wa.abs(),
        "equal spheres spin alike: {wa} vs {wb}"
    );
}

/// A constant rolling torque μ_r·R·m·g decelerates the rolling sphere at
/// a = −μ_r·R·m·g·r_c/(I + m·r_c²), r_c = R − δs/2, until it stops at T = v0/|a|; the spring–
/// slider adds a small oscillation once the torque reverses.
#[test]
fn rolling_sphere_stops_at_the_constant_torque_time() {
    let mut f = load("rolling-plane");
    let r = 0.5;
    let m = 2600.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let ds = m * 9.81 / 1e7;
    let rc = r - ds / 2.0;
    f.spheres[0].position[2] = r - ds;
    f.spheres[0].spin[1] = 1.0 / rc;
    let s = scene::validate(f, Path::new("rolling-plane")).unwrap();
    let (t, _) = run_core(&s, &RunOptions::default()).unwrap();
    let a = 0.1 * r * m * 9.81 * rc / (0.4 * m * r * r + m * rc * rc);
    let t_stop = 1.0 / a;
    let time = t.time();
    let vx = t.get("ball.vx").unwrap();
    let k = vx.iter().position(|&v| v <= 0.0).expect("the sphere stops");
    // Linear interpolation between the samples around the zero crossing.
    let t0 = time[k - 1] + vx[k - 1] / (vx[k - 1] - vx[k]) * (time[k] - time[k - 1]);
    let rel = (t0 - t_stop).abs() / t_stop;
    eprintln!("stopping time {t0:.6} s, constant-torque value {t_stop:.6} s, relative {rel:.3e}");
    assert!(rel < 0.01, "{t0} vs {t_stop}");
}

/// A fixed sphere takes forces but never moves (gravity does not act on it either), and the
/// sphere resting on it at m·g/k_n stays in equilibrium: the contact's force balances the
/// weight of the top sphere alone.
#[test]
fn a_fixed_sphere_holds_still_under_its_load() {
    let p = Path::new("cases/rolling-pair.toml");
    let mut f = scene::parse_file(&std::fs::read_to_string(p).unwrap(), p).unwrap();
    f.spheres[1].velocity = [0.0; 3].into();
    f.spheres[1].spin = [0.0; 3].into();
    f.time.duration = 0.1;
    let s = scene::validate(f, p).unwrap();
    let mut w = World::new(&s).unwrap();
    for _ in 0..s.steps {
        w.step().unwrap();
    }
    assert_eq!(w.sphere(0).position, s.spheres[0].position);
    assert_eq!(w.sphere(0).velocity, nalgebra::Vector3::zeros());
    // The top sphere started at the static overlap: it drifts only by round-off.
    let dz = (w.sphere(1).position.z - s.spheres[1].position.z).abs();
    assert!(dz < 1e-12, "top sphere moved by {dz:e} m");
    assert!(
        (w.sphere(0).force.z + s.spheres[1].mass * 9.81).abs() < 1e-6 * s.spheres[1].mass * 9.81,
        "the base carries the top sphere's weight: {}",
        w.sphere(0).force.z
    );
}
