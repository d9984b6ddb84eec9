//! The stable step at the scene level: every canonical case keeps its dt and draws no warning,
//! `--dt` is held to the stable step like the scene's own, and a scene far from the origin is
//! warned about with the digits it keeps. The modes themselves are unit-tested in
//! `src/scene/stability.rs` (damped bound against the integrator, lattice against its bisected
//! instability, Lanczos against a dense eigensolver).

use crossdem::cases;
use crossdem::scene::{self, Setup};
use std::path::Path;

fn canonical() -> Vec<Setup> {
    cases::CANONICAL
        .iter()
        .map(|c| cases::load(c.name).unwrap_or_else(|e| panic!("{}: {e}", c.name)))
        .collect()
}

/// Every canonical case, `verify --full`'s among them, validates with the dt its file gives,
/// below the margin of the stable step, with no warning at all.
#[test]
fn every_canonical_case_keeps_its_dt_and_draws_no_warning() {
    for s in canonical() {
        let file = crossdem::scene::load_file(&s.source)
            .expect("read again")
            .time;
        let dt = match (file.dt, file.dt_fraction) {
            (Some(dt), None) => dt,
            (None, Some(f)) => f * s.dt_critical,
            _ => unreachable!("validated"),
        };
        assert_eq!(s.dt, dt, "{}", s.name);
        let st = &s.stability;
        let m = st.binding().expect("every case has contacts");
        eprintln!(
            "{:<28} dt/stable = {:.4} ({}), dt/critical = {:.4}, densest: {}",
            s.name,
            s.dt / st.stable_step(),
            m.kind.name(),
            s.dt / s.dt_critical,
            st.densest
                .as_ref()
                .map_or("—".to_string(), |d| format!("{:.4}", s.dt / d.limit))
        );
        assert!(
            s.dt < crossdem::scene::stability::WARN_FRACTION * st.stable_step(),
            "{}",
            s.name
        );
        assert!(s.warnings().is_empty(), "{}: {:?}", s.name, s.warnings());
    }
}

/// `--dt` is checked against the stable step with the scene's own message, naming `--dt`.
#[test]
fn dt_flag_is_held_to_the_stable_step() {
    let s = cases::load("drop-damped").unwrap();
    let stable = s.stability.stable_step();
    assert!(s.clone().with_dt(0.99 * stable).is_ok());
    let e = s.with_dt(1.01 * stable).unwrap_err();
    assert_eq!(e.field, "--dt");
    assert!(e.message.contains("damped normal mode"), "{e}");
}

/// drop-damped moved 1e8 m from the origin (the case: z off by 1.3e-6 m): the ball
/// keeps 4.8 digits of its static overlap and is warned about by name; at 1e5 m (7.8 digits)
/// and at the origin it is not.
#[test]
fn a_scene_far_from_the_origin_is_warned_about() {
    let c = cases::find("drop-damped").unwrap();
    let moved = |x: f64| {
        let mut f = scene::parse_file(c.text, Path::new(c.file)).unwrap();
        f.spheres[0].position.0[2] += x;
        f.planes[0].point.0[2] += x;
        scene::validate(f, Path::new("moved.toml")).unwrap()
    };
    let far = moved(1e8).warnings();
    assert_eq!(far.len(), 1, "{far:?}");
    for want in [
        "sphere 0 (`ball`)",
        "1.000e8 m from the origin",
        "keeps 4.8 digits of its static overlap",
    ] {
        assert!(far[0].contains(want), "no `{want}` in {}", far[0]);
    }
    assert!(moved(1e5).warnings().is_empty());
    assert!(moved(0.0).warnings().is_empty());
}
