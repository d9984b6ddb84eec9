//! Energy bookkeeping with every slot on: E_kin + E_pot + E_el + E_dissipated is conserved up to
//! the integrator's O(dt²) error, and each dissipated term grows.

use crossdem::run::{run_core, RunOptions};
use crossdem::scene;
use crossdem::trace::Trace;
use std::path::Path;

fn run(dt_fraction: f64) -> Trace {
    let path = Path::new("tests/scenes/granular.toml");
    let mut f = scene::parse_file(&std::fs::read_to_string(path).unwrap(), path).unwrap();
    f.time.dt_fraction = Some(dt_fraction);
    let s = scene::validate(f, path).unwrap();
    run_core(&s, &RunOptions::default()).unwrap().0
}

fn max_dev(t: &Trace) -> f64 {
    let e = t.get("e_total").unwrap();
    e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / e[0]
}

#[test]
fn total_energy_with_all_slots_is_conserved_to_second_order() {
    let coarse = run(0.1);
    let fine = run(0.05);
    let (a, b) = (max_dev(&coarse), max_dev(&fine));
    eprintln!("granular: max |ΔE|/E0 = {a:.3e} at 0.1·dt_crit, {b:.3e} at 0.05·dt_crit");
    // Measured 1.9e-3 and 5.1e-4: the violent impact of 1,000 grains at 4 m/s on the floor.
    assert!(a < 5e-3, "{a:e}");
    assert!(a / b > 3.0, "halving dt gave only ×{}", a / b);
}

#[test]
fn every_slot_dissipates_and_stores_energy_in_this_scene() {
    let t = run(0.1);
    for k in [
        "e_diss_normal",
        "e_diss_tangential_dashpot",
        "e_diss_tangential_slip",
        "e_diss_rolling",
    ] {
        let v = t.get(k).unwrap();
        assert!(*v.last().unwrap() > 0.0, "{k} did not grow");
        // Dissipation never runs backwards by more than round-off of the O(dt²) bookkeeping.
        let worst = v.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::min);
        assert!(
            worst > -1e-3 * v.last().unwrap(),
            "{k} decreased by {worst}"
        );
    }
    for k in ["e_el_tangential", "e_el_rolling", "e_kin_rot"] {
        assert!(
            t.get(k).unwrap().iter().any(|&x| x > 0.0),
            "{k} stayed zero"
        );
    }
}

#[test]
fn a_scene_without_a_slot_has_no_column_for_it() {
    let s = crossdem::cases::load("stack9").unwrap();
    let (t, _) = run_core(&s, &RunOptions::default()).unwrap();
    for k in [
        "e_diss_normal",
        "e_el_tangential",
        "e_el_rolling",
        "e_diss_tangential_slip",
    ] {
        assert!(
            t.get(k).is_none(),
            "stack9 has no {k} slot but the trace has the column"
        );
    }
}
