//! Energy conservation of the nine-ball stack (issue 2, "must show").

use crossdem::cases;
use crossdem::run::{run_core, RunOptions};
use crossdem::scene::{self, Setup};
use std::path::Path;

fn stack(dt: f64, duration: f64) -> Setup {
    let c = cases::find("stack9").unwrap();
    let mut f = scene::parse_file(c.text, Path::new(c.file)).unwrap();
    f.time.dt = Some(dt);
    f.time.duration = duration;
    scene::validate(f, Path::new(c.file)).unwrap()
}

/// Max |E(t) − E0|/E0 over the run.
fn deviation(s: &Setup) -> f64 {
    let (trace, _) = run_core(s, &RunOptions::default()).unwrap();
    let e = trace.get("e_total").unwrap();
    e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / e[0]
}

#[test]
fn e0_is_the_papers_540_73_kn_m() {
    let s = cases::load("stack9").unwrap();
    let (_, summary) = run_core(&s, &RunOptions::default()).unwrap();
    let e0 = summary.metrics["e0"].unwrap();
    // m·g·Σz = 1361 · 9.81 · 40.5.
    assert!((e0 - 540_732.105).abs() < 1e-6, "E0 = {e0}");
}

#[test]
fn total_energy_is_constant_within_2e_7_at_dt_1e_4() {
    let s = cases::load("stack9").unwrap();
    let (_, summary) = run_core(&s, &RunOptions::default()).unwrap();
    let dev = summary.metrics["energy_max_rel_dev"].unwrap();
    eprintln!("stack9 at dt = 1e-4 over 5 s: max relative energy deviation {dev:.3e}");
    assert!(dev < 2e-7, "{dev:e}");
}

/// Velocity Verlet's energy error is O(dt²). Before contacts open and close repeatedly (first
/// 0.5 s) a halving of dt divides it by 4.0; over the full 5 s each contact start or end adds a
/// kink error k·v²·dt²·φ(1−φ)/2 that depends on the sub-step phase φ, and the stack is chaotic,
/// so single halvings scatter (measured ratios 4.0, 2.1, 2.8, 13) while the fitted order over
/// four halvings stays 2.
#[test]
fn energy_deviation_shrinks_4x_when_dt_halves() {
    let early = [deviation(&stack(1e-4, 0.5)), deviation(&stack(5e-5, 0.5))];
    let ratio = early[0] / early[1];
    eprintln!(
        "first 0.5 s: {:.3e} → {:.3e}, ratio {ratio:.3}",
        early[0], early[1]
    );
    assert!((3.8..4.2).contains(&ratio), "ratio {ratio}");

    let dts = [2e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5];
    let devs: Vec<f64> = dts.iter().map(|&dt| deviation(&stack(dt, 5.0))).collect();
    let n = dts.len() as f64;
    let xs: Vec<f64> = dts.iter().map(|d| d.ln()).collect();
    let ys: Vec<f64> = devs.iter().map(|e| e.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    eprintln!("full 5 s: deviations {devs:?} at dt {dts:?}: fitted order {slope:.3}");
    assert!((1.7..2.5).contains(&slope), "order {slope}");
}
