//! Run-time guards (issue 13): each of the scenes, reduced to a few hundred steps, stops
//! with exit 2 naming the guard that catches it; `on_violation = "warn"` runs through and
//! records; the canonical drop and stack cases run clean with margin; YADE and LIGGGHTS traces
//! of an exploding lattice are reported by the trace guards; LIGGGHTS' own ERROR line reaches
//! the message under `--mpi 2`.
//!
//! The scenes (tests/scenes/guards/) are all accepted by today's validation: their dt is legal
//! for the single-contact critical step and unstable or unresolved for the configuration. Should
//! the stable-step estimate come to refuse them at validation, these tests must construct the
//! `Setup` and bypass it; they go through the binary now because exit codes and messages are
//! what a user sees.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::in_ci;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crossdem"))
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes/guards")
        .join(format!("{name}.toml"))
}

/// The scene with `checks` added to its `[checks]` table (made if it has none), in a fresh
/// temporary directory.
fn with_checks(name: &str, checks: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scene(name)).unwrap();
    let p = dir.path().join(format!("{name}.toml"));
    let text = if text.contains("\n[checks]\n") {
        text.replacen("\n[checks]\n", &format!("\n[checks]\n{checks}\n"), 1)
    } else {
        format!("{text}\n[checks]\n{checks}\n")
    };
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

struct Ran {
    code: i32,
    stderr: String,
    out: tempfile::TempDir,
}

fn run(path: &Path, extra: &[&str]) -> Ran {
    let out = tempfile::tempdir().unwrap();
    let o = bin()
        .arg("run")
        .arg(path)
        .arg("--out")
        .arg(out.path())
        .arg("-q")
        .args(extra)
        .output()
        .unwrap();
    Ran {
        code: o.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    }
}

/// Exit 2, the guard named first, with the step, a body and a suggested dt.
fn stops(path: &Path, guard: &str) -> String {
    let r = run(path, &[]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    let first = format!("stopped: guard `{guard}` fired at step ");
    assert!(r.stderr.contains(&first), "{}", r.stderr);
    assert!(r.stderr.contains("suggested dt = "), "{}", r.stderr);
    r.stderr
}

#[test]
fn stack9_at_0_9_of_the_critical_step() {
    // By default the contact spanning 1.75 steps fires first, at step 1.
    let e = stops(&scene("stack9-dt09"), "steps-per-contact");
    assert!(e.contains("step 1 ") && e.contains("1.7453 steps"), "{e}");
    // Not checking steps per contact, the energy growth stops it at step 6 of 135.
    let (_d, p) = with_checks("stack9-dt09", "min_steps_per_contact = 0");
    let e = stops(&p, "energy-growth");
    assert!(e.contains("step 6 "), "{e}");
}

#[test]
fn drop_damped_at_0_95_creates_energy_in_an_unresolved_contact() {
    let e = stops(&scene("drop-damped-dt095"), "steps-per-contact");
    assert!(e.contains("sphere 0 (`ball`) and plane 0 (`floor`)"), "{e}");
    let (_d, p) = with_checks("drop-damped-dt095", "min_steps_per_contact = 0");
    stops(&p, "energy-growth");
    // And the contact itself: it ends having given back 2.07 × what it took (e = 2.14).
    let (_d, p) = with_checks(
        "drop-damped-dt095",
        "min_steps_per_contact = 0\nmax_energy_growth = 1e12",
    );
    let e = stops(&p, "contact-gain");
    assert!(e.contains("2.0669 ×"), "{e}");
}

#[test]
fn zeta_0_999_at_dt_fraction_0_42_is_caught_by_the_contact_gain() {
    let (_d, p) = with_checks(
        "zeta0999-dt042",
        "min_steps_per_contact = 0\nmax_energy_growth = 1e12",
    );
    let e = stops(&p, "contact-gain");
    // 0.42 is above the explicit dashpot's limit 0.414: the suggestion is half of it.
    assert!(
        e.contains("half the explicit dashpot's stability limit"),
        "{e}"
    );
}

#[test]
fn two_spheres_at_200_m_s_tunnel() {
    let e = stops(&scene("pair-200"), "overlap");
    assert!(e.contains("sphere 0 (`a`) and sphere 1 (`b`)"), "{e}");
    let (_d, p) = with_checks("pair-200", "max_overlap = 2");
    let e = stops(&p, "tunnelling");
    assert!(e.contains("turned 180° in one step"), "{e}");
}

#[test]
fn a_ball_at_1e4_m_s_goes_behind_the_plane() {
    // At the default overlap bound (the radius) the centre reaches the plane first.
    let e = stops(&scene("plane-1e4"), "tunnelling");
    assert!(e.contains("behind the plane"), "{e}");
    let (_d, p) = with_checks("plane-1e4", "max_overlap = 0.25");
    let e = stops(&p, "overlap");
    assert!(e.contains("at step 4 "), "{e}");
}

#[test]
fn a_dense_lattice_at_0_9_grows_its_energy() {
    stops(&scene("lattice-dt09"), "steps-per-contact");
    let (_d, p) = with_checks("lattice-dt09", "min_steps_per_contact = 0");
    let e = stops(&p, "energy-growth");
    assert!(e.contains("at step 10 "), "{e}");
}

#[test]
fn warn_runs_through_warns_once_per_guard_and_records() {
    let (_d, p) = with_checks("stack9-dt09", "on_violation = \"warn\"");
    let r = run(&p, &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // The scene is above its stable step, accepted by checks.stable_step = "warn": said once,
    // before the run; then one line per guard.
    assert_eq!(
        r.stderr.matches("ABOVE THE STABLE STEP").count(),
        1,
        "{}",
        r.stderr
    );
    let warnings: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| l.starts_with("crossdem: warning:") && l.contains("guard `"))
        .collect();
    let kinds = [
        "steps-per-contact",
        "energy-growth",
        "overlap",
        "tunnelling",
    ];
    assert_eq!(warnings.len(), kinds.len(), "{}", r.stderr);
    for k in kinds {
        let n = warnings
            .iter()
            .filter(|l| l.contains(&format!("guard `{k}`")))
            .count();
        assert_eq!(n, 1, "{k}: {}", r.stderr);
    }
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(r.out.path().join("crossdem/summary.json")).unwrap(),
    )
    .unwrap();
    let fired: Vec<&str> = summary["run"]["guards"]["fired"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["guard"].as_str().unwrap())
        .collect();
    assert_eq!(fired, kinds);
    // The run went to its end: 135 steps.
    assert_eq!(summary["run"]["steps"], 135);
}

#[test]
fn thresholds_are_validated_with_their_field_and_range() {
    for (checks, field, range) in [
        ("max_overlap = 3.0", "checks.max_overlap", "(0, 2]"),
        ("max_overlap = 0", "checks.max_overlap", "(0, 2]"),
        ("max_energy_growth = -1", "checks.max_energy_growth", "(0, "),
        ("max_contact_gain = nan", "checks.max_contact_gain", "[0, "),
        (
            "min_steps_per_contact = -1",
            "checks.min_steps_per_contact",
            "[0, ",
        ),
    ] {
        let (_d, p) = with_checks("pair-200", checks);
        let o = bin().arg("check").arg(&p).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{checks}: {e}");
        assert!(
            e.contains(&format!("field `{field}`")) && e.contains(range),
            "{checks}: {e}"
        );
    }
    let (_d, p) = with_checks("pair-200", "on_violation = \"ignore\"");
    let o = bin().arg("check").arg(&p).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("checks.on_violation"));
}

/// The margins the defaults leave on the fast canonical cases (the specimens are measured in
/// docs/reliability.md; `verify` runs them all under the guards).
#[test]
fn fast_canonical_cases_run_clean_with_margin() {
    for case in ["stack9", "drop-damped", "oblique-stick", "rolling-pair"] {
        let r = run(Path::new(case), &[]);
        assert_eq!(r.code, 0, "{case}: {}", r.stderr);
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(r.out.path().join("crossdem/summary.json")).unwrap(),
        )
        .unwrap();
        let w = &s["run"]["guards"]["worst"];
        let at_most = |k: &str, limit: f64| {
            if let Some(v) = w[k].as_f64() {
                assert!(v <= limit, "{case}: {k} = {v} above {limit}");
            }
        };
        // A fifth of each default threshold, or for the contacts' steps ten times it.
        at_most("energy_growth", 0.1);
        at_most("overlap", 0.2);
        at_most("contact_gain", 0.0);
        at_most("normal_turn_deg", 18.0);
        let steps = w["steps_per_contact"].as_f64().unwrap();
        assert!(steps >= 100.0, "{case}: {steps} steps per contact");
    }
}

/// Whether an engine can run here; absent, say so loudly (and fail under CI).
fn engine_here(engine: &str) -> bool {
    let o = bin().arg("doctor").output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    let found = text
        .lines()
        .any(|l| l.starts_with(engine) && l.contains("found:") && !l.contains("NOT FOUND"));
    if !found {
        assert!(!in_ci(), "{engine} is missing under CI: {text}");
        eprintln!("SKIPPED: {engine} is not installed here; its trace-guard test did not run");
    }
    found
}

#[test]
fn an_exploding_lattice_in_yade_is_reported_by_the_trace_guards() {
    if !engine_here("yade double") {
        return;
    }
    let (_d, p) = with_checks("lattice-dt09", "min_steps_per_contact = 0");
    let r = run(&p, &["--engine", "yade"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("yade run of `lattice-dt09` failed: its trace fails a run-time guard")
            && r.stderr.contains("guard `energy-growth` fired at step 10 "),
        "{}",
        r.stderr
    );
}

#[test]
fn an_exploding_lattice_in_liggghts_on_two_ranks_is_reported_by_the_trace_guards() {
    if !engine_here("liggghts") || !engine_here("mpirun") {
        return;
    }
    let r = run(
        &scene("lattice-dt09"),
        &["--engine", "liggghts", "--mpi", "2"],
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("liggghts run of `lattice-dt09` failed: its trace fails a run-time guard")
            && r.stderr.contains("guard `energy-growth` fired at step 10 "),
        "{}",
        r.stderr
    );
}

/// A LIGGGHTS whose neighbour list overflows (`neigh_modify one 1`): an error each rank finds
/// alone, which LIGGGHTS writes to its screen only and then aborts through MPI. Under
/// `-screen none` only Open MPI's `ORTE_ERROR_LOG` lines were left.
#[test]
fn liggghts_own_error_line_is_shown_under_mpi() {
    if !engine_here("liggghts") || !engine_here("mpirun") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let wrapper = dir.path().join("liggghts-overflow.sh");
    std::fs::write(
        &wrapper,
        "#!/bin/sh\n\
         rank=${OMPI_COMM_WORLD_RANK:-0}\n\
         sed 's/^neigh_modify .*/& one 1 page 10/' deck.in > deck.r$rank.in\n\
         args=\"\"\n\
         for a in \"$@\"; do [ \"$a\" = deck.in ] && a=deck.r$rank.in; args=\"$args $a\"; done\n\
         exec liggghts $args\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    for ranks in [&["--mpi", "2"][..], &[][..]] {
        let out = tempfile::tempdir().unwrap();
        let o = bin()
            .arg("run")
            .arg(scene("lattice-dt09"))
            .args(["--engine", "liggghts", "-q", "--out"])
            .arg(out.path())
            .args(ranks)
            .env("CROSSDEM_LIGGGHTS", &wrapper)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(
            e.contains("LIGGGHTS stopped (exit status 1): ERROR on proc ")
                && e.contains("Neighbor list overflow, boost neigh_modify one"),
            "{ranks:?}: {e}"
        );
    }
}
