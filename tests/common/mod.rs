//! Helpers the drop tests share (`mod common;` in each test binary that needs them).
#![allow(dead_code)] // each test binary uses its own subset

use crossdem::analytic::drop::DropSolution;
use crossdem::cases;
use crossdem::run::{drop_params, run_core, RunOptions};
use crossdem::scene::{self, SceneFile, Setup};
use crossdem::summary::Summary;
use std::collections::BTreeMap;
use std::path::Path;

/// A canonical case's scene file, parsed but not validated (to be edited).
pub fn case_file(name: &str) -> SceneFile {
    let c = cases::find(name).unwrap();
    scene::parse_file(c.text, Path::new(c.file)).unwrap()
}

/// The core's summary of a run.
pub fn run(s: &Setup) -> Summary {
    run_core(s, &RunOptions::default()).unwrap().1
}

/// The exact drop solution's metrics over the scene's duration.
pub fn exact(s: &Setup) -> BTreeMap<String, f64> {
    DropSolution::solve(drop_params(s).unwrap(), s.steps as f64 * s.dt)
        .unwrap()
        .metrics()
}

/// A metric the run must define.
pub fn metric(s: &Summary, k: &str) -> f64 {
    s.metrics[k].unwrap_or_else(|| panic!("metric {k} undefined"))
}

/// Whether `engine` ("yade" or "liggghts") can run here. In CI a missing engine fails the test
/// instead; elsewhere the test says loudly that it skips.
pub fn have(engine: &str, what: &str) -> bool {
    use crossdem::adapters::{liggghts, yade, AdapterOptions};
    let opts = AdapterOptions::from_env();
    let found = match engine {
        "yade" => yade::locate(yade::Precision::Double, &opts).map(|_| ()),
        _ => liggghts::locate(&opts).map(|_| ()),
    };
    match found {
        Ok(()) => true,
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must have {engine}: {e}"
            );
            eprintln!(
                "!!! {} NOT FOUND: {what} is SKIPPED here ({e})",
                engine.to_uppercase()
            );
            false
        }
    }
}
