//! Helpers the test binaries share (`mod common;` in each that needs them): the CI rule for a
//! missing engine, engine traces live or stored, the canonical cases as files, the drop metrics.
#![allow(dead_code)] // each test binary uses its own subset

use crossdem::adapters::AdapterOptions;
use crossdem::analytic::drop::DropSolution;
use crossdem::cases;
use crossdem::reference::{live_or_stored, Source};
use crossdem::run::{drop_params, run_core, Engine, RunOptions};
use crossdem::scene::{self, SceneFile, Setup};
use crossdem::summary::Summary;
use crossdem::trace::Trace;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Whether this is CI's run (`.ci/run` sets CI=true): there a missing engine, or an engine
/// trace taken from `reference/` instead of a live run, fails the test instead of skipping.
pub fn in_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty() && v != "false" && v != "0")
}

/// The stored engine references.
pub fn reference_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reference")
}

/// Run options with the adapter's settings and nothing else changed.
pub fn opts(adapter: AdapterOptions) -> RunOptions {
    RunOptions {
        adapter,
        ..Default::default()
    }
}

/// The core's trace of a scene.
pub fn core_trace(setup: &Setup) -> Trace {
    run_core(setup, &RunOptions::default()).unwrap().0
}

/// An external engine's trace of a case, live where it is installed and stored otherwise, and
/// where it came from; a stored one says so loudly, and under CI fails the test.
pub fn engine_trace(setup: &Setup, engine: Engine, adapter: AdapterOptions) -> (Trace, Source) {
    let o = live_or_stored(setup, engine, &opts(adapter), &reference_root()).unwrap();
    let who = format!("{engine:?}").to_uppercase();
    eprintln!("=== {}: {who} trace source: {} ===", setup.name, o.source);
    if let Source::Stored { reason } = &o.source {
        assert!(!in_ci(), "CI must run {who} live, but: {reason}");
        eprintln!("!!! {who} NOT RUN LIVE for {}: {reason}", setup.name);
    }
    (o.trace, o.source)
}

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
    use crossdem::adapters::{liggghts, AdapterOptions};
    if engine == "yade" {
        return yade_here(what).is_some();
    }
    let found = liggghts::locate(&AdapterOptions::from_env()).map(|_| ());
    match found {
        Ok(()) => true,
        Err(e) => {
            assert!(!in_ci(), "CI must have {engine}: {e}");
            eprintln!(
                "!!! {} NOT FOUND: {what} is SKIPPED here ({e})",
                engine.to_uppercase()
            );
            false
        }
    }
}

/// YADE's double build as the harness finds it, for a test that runs its interpreter itself;
/// `None` only where YADE is absent, said loudly (the test named `what` is skipped), and never
/// in CI.
#[allow(dead_code)]
pub fn yade_here(what: &str) -> Option<crossdem::adapters::yade::Installation> {
    use crossdem::adapters::{yade, AdapterOptions};
    match yade::locate(yade::Precision::Double, &AdapterOptions::from_env()) {
        Ok(i) => Some(i),
        Err(e) => {
            assert!(!in_ci(), "CI must have yade: {e}");
            eprintln!("!!! YADE NOT FOUND: {what} is SKIPPED here ({e})");
            None
        }
    }
}

/// The core's run of a scene as `verify` holds it.
pub fn core_obtained(setup: &Setup) -> crossdem::verify::Obtained {
    let (trace, summary) = run_core(setup, &RunOptions::default()).unwrap();
    crossdem::verify::Obtained {
        engine: crossdem::engine::EngineId::Crossdem,
        source: Source::Live,
        version: String::new(),
        trace,
        summary,
    }
}

/// An external engine's run of a case as `verify` holds it: live or stored, loud when stored,
/// fatal under CI when stored ([`engine_trace`]'s rule).
pub fn engine_obtained(
    setup: &Setup,
    engine: Engine,
    adapter: AdapterOptions,
) -> crossdem::verify::Obtained {
    let o = live_or_stored(setup, engine, &opts(adapter), &reference_root()).unwrap();
    let who = engine.name().to_uppercase();
    eprintln!("=== {}: {who} trace source: {} ===", setup.name, o.source);
    if let Source::Stored { reason } = &o.source {
        assert!(!in_ci(), "CI must run {who} live, but: {reason}");
        eprintln!("!!! {who} NOT RUN LIVE for {}: {reason}", setup.name);
    }
    crossdem::verify::Obtained {
        engine: engine.into(),
        source: o.source,
        version: String::new(),
        trace: o.trace,
        summary: o.summary,
    }
}

/// Applies the case's own `[[tolerances]]` on trace columns of `of` against `against` through
/// `verify`'s pure `check`, printing each and failing on any that does not hold, so that a test
/// holds the engines to the bounds the case states rather than to a copy of them. Returns how
/// many it applied; the caller says how many it expects.
pub fn holds_declared(
    setup: &Setup,
    of: &crossdem::verify::Obtained,
    against: &crossdem::verify::Obtained,
) -> usize {
    use crossdem::scene::tolerance::Subject;
    let mut n = 0;
    for t in &setup.tolerances {
        if t.of != of.engine || t.against != Some(against.engine) {
            continue;
        }
        let Subject::Column { name, .. } = &t.subject else {
            continue;
        };
        let c = crossdem::verify::check(t, of, against);
        eprintln!(
            "{}: {name} {} vs {}: {t}: |Δ| = {:?} → {}",
            setup.name,
            of.engine,
            against.engine,
            c.difference,
            if c.pass { "pass" } else { "FAIL" }
        );
        assert!(c.pass, "{}: declared check fails: {t}: {c:?}", setup.name);
        n += 1;
    }
    n
}

/// The work directory a kept run names in its message ("… (work files kept in DIR)"): an
/// engine's timeout or failure with `--keep`, or a signal's stop line.
pub fn kept_work_dir(message: &str) -> PathBuf {
    message
        .split("work files kept in ")
        .nth(1)
        .and_then(|r| r.split([')', ';', '\n']).next())
        .map(|d| PathBuf::from(d.trim()))
        .unwrap_or_else(|| panic!("no kept work directory named in: {message}"))
}
