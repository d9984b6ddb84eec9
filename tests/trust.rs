//! Issue 12, "must show": bad engine output never passes, the core stops on a non-finite state,
//! and the command line never panics. The engines run live where they are installed (CI installs
//! them, and there a missing one fails these tests); their output is corrupted on its way back by
//! a wrapper around the real binary, exactly as a broken build or a killed run would leave it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

mod common;
use common::in_ci;

fn crossdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crossdem"))
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// The real YADE interpreter and module directory, or `None` (loudly) where YADE is absent.
fn yade() -> Option<crossdem::adapters::yade::Installation> {
    common::yade_here("a test of broken YADE output")
}

fn liggghts() -> Option<PathBuf> {
    use crossdem::adapters::{liggghts, AdapterOptions};
    match liggghts::locate(&AdapterOptions::default()) {
        Ok(i) => Some(i.binary),
        Err(e) => {
            assert!(!in_ci(), "CI must have LIGGGHTS: {e}");
            eprintln!("!!! LIGGGHTS NOT FOUND, test not run: {e}");
            None
        }
    }
}

/// `verify drop-damped` with YADE and LIGGGHTS wrapped so that `corrupt_yade` / `corrupt_liggghts`
/// (shell commands run after the real engine, in its work directory) damage what they wrote.
/// They name the files, not the engine's arguments: how an engine is invoked may change (YADE's
/// script now goes through a launcher) while what it writes where stays. The folder goes when
/// the returned `TempDir` does, at the end of the test.
fn verify_with(
    corrupt_yade: &str,
    corrupt_liggghts: &str,
) -> Option<(Output, PathBuf, tempfile::TempDir)> {
    let (y, l) = (yade()?, liggghts()?);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let py = script(
        &dir,
        "python",
        &format!("{} \"$@\" || exit $?\n{corrupt_yade}", y.python.display()),
    );
    let lg = script(
        &dir,
        "liggghts",
        &format!("{} \"$@\" || exit $?\n{corrupt_liggghts}", l.display()),
    );
    let out = dir.join("out");
    let o = crossdem()
        .args(["verify", "drop-damped", "--out"])
        .arg(&out)
        .env("CROSSDEM_YADE_PYTHON", &py)
        .env("CROSSDEM_YADE_MODULES", &y.module_dir)
        .env("CROSSDEM_LIGGGHTS", &lg)
        .output()
        .unwrap();
    Some((o, out, tmp))
}

/// No check that involves `engine` may pass, and the JUnit report carries the engine error.
fn assert_engine_errors(o: &Output, out: &Path, engines: &[&str], needle: &str) {
    let t = text(o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    for line in t.lines() {
        if line.starts_with("drop-damped") && line.ends_with(" pass") {
            assert!(
                !engines.iter().any(|e| line.contains(e)),
                "a check on broken output passed: {line}"
            );
        }
    }
    assert!(t.contains(needle), "`{needle}` not reported:\n{t}");
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(
        junit.contains("<error") && junit.contains(needle),
        "junit.xml does not report the engine error"
    );
}

#[test]
fn nan_engine_output_is_an_engine_error_never_a_pass() {
    // The last column of every data row becomes nan, under the engines' own real headers.
    let Some((o, out, _dir)) = verify_with(
        "sed -i '2,$ s/[^,]*$/nan/' trace.csv",
        "sed -i -E '/^ *[0-9]/ s/[^ ]+ *$/nan/' thermo.txt",
    ) else {
        return;
    };
    assert_engine_errors(
        &o,
        &out,
        &["yade", "liggghts"],
        "non-finite value in column",
    );
}

#[test]
fn a_truncated_yade_trace_is_an_engine_error() {
    // 22 data rows of 80,001 kept: what a YADE killed after a few steps leaves behind.
    let Some((o, out, _dir)) = verify_with(
        "head -n 23 trace.csv > trace.csv.cut && mv trace.csv.cut trace.csv",
        "true",
    ) else {
        return;
    };
    assert_engine_errors(&o, &out, &["yade"], "truncated: 22 of 80001 rows");
}

#[test]
fn a_core_run_that_overflows_stops_naming_the_quantity_and_step() {
    let c = crossdem::cases::find("drop-damped").unwrap();
    let scene_text = c.text.split("[[tolerances]]").next().unwrap();
    let scene_text = scene_text
        .replace(
            "position = [0.0, 0.0, 0.75]",
            "position = [0.0, 0.0, 1e308]",
        )
        .replace("point = [0.0, 0.0, 0.0]", "point = [0.0, 0.0, 9.99e307]");
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("far.toml");
    std::fs::write(&scene, scene_text).unwrap();
    let o = crossdem()
        .arg("run")
        .arg(&scene)
        .args(["-q", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("diverged at step 0") && t.contains("non-finite e_pot"),
        "{t}"
    );
    assert!(!dir.path().join("out/crossdem/trace.csv").exists());
}

#[test]
fn a_closed_pipe_ends_quietly_with_exit_0() {
    let mut child = crossdem()
        .arg("cases")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close our end before crossdem writes: its first line meets a broken pipe.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(o.stderr.is_empty(), "{}", text(&o));
}

#[test]
fn out_of_range_flags_are_usage_errors_not_panics() {
    for args in [
        vec![
            "run",
            "drop-damped",
            "--engine",
            "yade",
            "--timeout",
            "1e20",
        ],
        vec!["run", "drop-damped", "--engine", "yade", "--timeout", "nan"],
        vec!["verify", "drop-damped", "--timeout=-1"],
        vec!["bench", "drop-damped", "--timeout", "18446744073709551615"],
        vec![
            "run",
            "drop-damped",
            "--engine",
            "liggghts",
            "--mpi",
            "100000",
        ],
    ] {
        let o = crossdem().args(&args).output().unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(t.contains("crossdem: error: --"), "{args:?}: {t}");
        assert!(!t.contains("panicked"), "{args:?}: {t}");
    }
    let dir = tempfile::tempdir().unwrap();
    let a = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/drop-damped/yade/trace.csv");
    for flag in ["--abs", "--rel"] {
        let o = crossdem()
            .arg("compare")
            .arg(&a)
            .arg(&a)
            .args([flag, "nan"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    }
    // More threads than cores: capped with a note, and the run goes on.
    let o = crossdem()
        .args(["run", "drop-elastic", "-q", "--threads", "5000", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("--threads 5000 capped at"), "{t}");
}

/// A streamed run writes the same bytes as an in-memory one and summarises to the same metrics
/// from the columns it keeps, on every kind of summary.
#[test]
fn a_streamed_trace_is_the_in_memory_one_byte_for_byte() {
    use crossdem::run::{run_core, RunOptions};
    for case in [
        "drop-damped",
        "stack9",
        "oblique-slide",
        "oblique-sweep",
        "rolling-plane",
        "biaxial-small",
    ] {
        let setup = crossdem::cases::load(case).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (full, s_full) = run_core(&setup, &RunOptions::default()).unwrap();
        let streamed = dir.path().join("streamed.csv");
        let opts = RunOptions {
            trace_file: Some(streamed.clone()),
            ..Default::default()
        };
        let (kept, s_kept) = run_core(&setup, &opts).unwrap();
        let in_memory = dir.path().join("memory.csv");
        full.write_csv(&in_memory).unwrap();
        assert!(
            std::fs::read(&streamed).unwrap() == std::fs::read(&in_memory).unwrap(),
            "{case}: the streamed trace differs from the in-memory one"
        );
        assert_eq!(s_full.metrics, s_kept.metrics, "{case}");
        assert!(
            kept.series.len() < full.series.len(),
            "{case}: nothing was left on disk only"
        );
    }
}

/// The two resource bombs, refused by `check` within a second with the estimate and the
/// knob: a 1e9-sphere grid (which aborted on allocation) and 1e10 steps written every step.
#[test]
fn resource_bombs_are_refused_by_check_within_a_second() {
    let c = crossdem::cases::find("drop-damped").unwrap();
    let base = c.text.split("[[tolerances]]").next().unwrap();
    let grid = "\n[[contacts]]\nbetween = [\"ball\", \"ball\"]\nnormal = { model = \"linear\", kn = 1e7 }\n\
                \n[[grids]]\nmaterial = \"ball\"\norigin = [0.0, 0.0, 3.0]\ncounts = [1000, 1000, 1000]\n\
                spacing = 1.0\nradius_min = 0.1\nradius_max = 0.2\nseed = 1\n";
    let long = base.replace("duration = 8.0", "duration = 1e6");
    assert_ne!(long, base);
    let dir = tempfile::tempdir().unwrap();
    for (name, text, field, needle) in [
        (
            "grid.toml",
            format!("{base}{grid}"),
            "grids[0].counts",
            "1.0e9 spheres need an estimated 5.500 TB of memory",
        ),
        ("long.toml", long, "output.every", "trace 1.0e10 rows"),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let start = std::time::Instant::now();
        let o = crossdem().arg("check").arg(&p).output().unwrap();
        let elapsed = start.elapsed();
        let t = text_of(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {t}");
        assert!(
            elapsed < std::time::Duration::from_secs(1),
            "{name}: {elapsed:?}"
        );
        assert!(
            t.contains(&format!("field `{field}`")) && t.contains(needle),
            "{name}: {t}"
        );
        assert!(t.contains("--max-memory"), "{name}: {t}");
    }
}

fn text_of(o: &Output) -> String {
    text(o)
}

#[test]
fn an_output_folder_never_leaves_its_root() {
    let root = Path::new("/tmp/out");
    for bad in ["../../ESCAPED", "/abs", "a/b", "..", "", "."] {
        assert!(crossdem::lifecycle::confined(root, bad).is_err(), "{bad}");
    }
    assert_eq!(
        crossdem::lifecycle::confined(root, "drop-damped").unwrap(),
        root.join("drop-damped")
    );
}

/// Copies `reference/<case>/<engine>/` into `root`.
fn copy_reference(root: &Path, case: &str, engine: &str) -> PathBuf {
    let from = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join(case)
        .join(engine);
    let to = root.join(case).join(engine);
    std::fs::create_dir_all(&to).unwrap();
    for f in ["trace.csv", "summary.json", "meta.json"] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
    to
}

/// A stored reference made by other generated files than the generator writes now is stale:
/// `verify` reports it as the engine's error, names the hashes and how to refresh it, and
/// checks nothing against it; the same reference with its true hash is used.
#[test]
fn a_stale_reference_is_reported_never_used() {
    use crossdem::engine::{EngineId, External};
    let yade_id = || EngineId::External(External::Yade);
    use crossdem::verify::CheckSource;
    let root = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let dir = copy_reference(root.path(), "drop-elastic", "yade");
    let opts = crossdem::run::RunOptions {
        adapter: crossdem::adapters::AdapterOptions {
            yade_python: Some("/nonexistent".into()),
            ..Default::default()
        },
        ..Default::default()
    };
    let verify = || {
        crossdem::verify::verify(
            &["drop-elastic".into()],
            out.path(),
            &opts,
            root.path(),
            &[yade_id()],
        )
        .unwrap()
    };
    let fresh = verify();
    let case = &fresh.cases[0];
    assert!(case.errors.is_empty(), "{:?}", case.errors);
    let yade = EngineId::External(External::Yade);
    assert!(case
        .checks
        .iter()
        .any(|k| k.tolerance.against == Some(yade)));
    assert!(case.checks.iter().all(|k| k.source.kind() != "error"));

    let meta = dir.join("meta.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let was = json["script_sha256"].as_str().unwrap().to_string();
    json["script_sha256"] = serde_json::Value::from("0".repeat(64));
    std::fs::write(&meta, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let stale = verify();
    let case = &stale.cases[0];
    let (engine, why) = &case.errors[0];
    assert_eq!(*engine, yade);
    for want in [
        "stale reference",
        &"0".repeat(64),
        &format!("generator now writes {was}"),
        "not used",
        "refresh-references drop-elastic --engines yade",
    ] {
        assert!(why.contains(want), "no `{want}` in {why}");
    }
    let against_yade: Vec<_> = case
        .checks
        .iter()
        .filter(|k| k.tolerance.engines().any(|e| e == yade))
        .collect();
    assert!(!against_yade.is_empty());
    for k in against_yade {
        assert!(
            matches!(&k.source, CheckSource::Error(e) if e.contains("stale reference")),
            "{}",
            k.source
        );
        assert!(!k.pass && k.value.is_none() && k.difference.is_none());
    }
    assert_eq!(stale.exit_code(), 2);
}
