//! The `crossdem` binary: commands, outputs and exit codes (0 ok, 1 out of tolerance, 2 error).

use std::path::Path;
use std::process::{Command, Output};

fn crossdem(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn cases_lists_the_canonical_cases() {
    let o = crossdem(&["cases"]);
    assert!(o.status.success());
    let t = String::from_utf8_lossy(&o.stdout).to_string();
    for c in ["stack9", "drop-elastic", "drop-damped"] {
        assert!(t.contains(c), "{t}");
    }
    // One column per field, aligned whatever the longest name, and which engines run each
    // case: the exact solution only where it covers the scene, YADE where its generator does
    // not refuse the scene (it has no law for rolling resistance with a dashpot).
    let lines: Vec<&str> = t.lines().collect();
    let at = |l: &str, w: &str| l.find(w).unwrap();
    let (engines, description) = (at(lines[0], "engines"), at(lines[0], "description"));
    let row = |name: &str| {
        *lines
            .iter()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("{name} in {t}"))
    };
    for l in &lines[1..] {
        assert_eq!(l.char_indices().nth(engines).map(|c| c.1), Some('c'), "{l}");
        let b = l.as_bytes();
        assert!(b[description - 1] == b' ' && b[description] != b' ', "{l}");
    }
    assert!(row("drop-damped").contains("crossdem analytic yade liggghts"));
    assert!(row("oblique-stick").contains("crossdem yade liggghts"));
    assert!(row("biaxial-small-rolling-seed3").contains("crossdem liggghts  "));
}

#[test]
fn run_writes_trace_and_summary_with_the_documented_fields() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = crossdem(&["run", "drop-damped", "--out", out, "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(dir.path().join("crossdem/trace.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("t [s],ball.z [m],ball.vz [m/s],floor.fn [N]"),
        "{header}"
    );
    assert!(header.contains("e_diss_normal [J]") && header.ends_with("e_total [J]"));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("crossdem/summary.json")).unwrap(),
    )
    .unwrap();
    for k in [
        "contact_duration_1",
        "restitution_1",
        "restitution_2",
        "apex_1",
        "apex_2",
        "max_overlap_1",
        "peak_force_1",
        "rest_z",
        "steps_to_rest",
        "energy_max_rel_dev",
    ] {
        assert!(
            json["metrics"][k].is_number(),
            "metric {k}: {}",
            json["metrics"]
        );
    }
    for k in [
        "dt",
        "dt_over_critical",
        "dt_over_contact_duration",
        "steps",
        "wall_time_s",
        "particle_steps_per_s",
        "stable_step",
        "dt_over_stable",
    ] {
        assert!(json["run"][k].is_number(), "run.{k}");
    }
    // drop-damped's ζ = 0.05 dashpot on the half-step velocity binds: dt·ω < 1.9025.
    assert_eq!(json["run"]["stable_step_mode"], "damped normal");
    let ratio = json["run"]["dt_over_stable"].as_f64().unwrap()
        / json["run"]["dt_over_critical"].as_f64().unwrap();
    assert!((ratio - 2.0 / 1.902_498).abs() < 1e-5, "{ratio}");
    assert_eq!(json["schema"], "crossdem.summary/1");
}

/// `check` prints every mode with its limit and marks the binding one; a canonical case draws
/// no warning, a dt above the margin of the stable step draws one at `check` and at `run`, with
/// the consequence, and a dt above the stable step exits 2 naming the mode.
#[test]
fn check_prints_the_modes_and_warns_within_the_margin() {
    let o = crossdem(&["check", "drop-damped"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let binding: Vec<&str> = out.lines().filter(|l| l.contains("← binding")).collect();
    assert_eq!(binding.len(), 1, "{out}");
    assert!(
        binding[0].contains("damped normal") && binding[0].contains("ζ = 0.05"),
        "{out}"
    );
    for want in [
        "stable dt",
        "  normal ",
        "limit 2.3335e-2 s",
        "limit 2.2198e-2 s",
    ] {
        assert!(out.contains(want), "no `{want}` in:\n{out}");
    }
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let dir = tempfile::tempdir().unwrap();
    let case = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/drop-damped.toml"),
    )
    .unwrap();
    // Without its tolerances: over 0.5 s there is no second bounce, and `check` refuses a
    // comparison with the exact solution on a metric it does not give (restitution_2).
    let case = case[..case.find("\n[[tolerances]]").unwrap()].to_string();
    let write = |name: &str, time: &str| {
        let p = dir.path().join(name);
        std::fs::write(
            &p,
            case.replace("dt = 1e-4", time)
                .replace("duration = 8.0", "duration = 0.5"),
        )
        .unwrap();
        p
    };
    // 0.6 of the critical step: 0.631 of the stable step, above the margin of 0.5.
    let near = write("near.toml", "dt_fraction = 0.6");
    let o = crossdem(&["check", near.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    for want in [
        "warning",
        "0.631 of the stable step",
        "damped normal",
        "energy error of order",
    ] {
        assert!(err.contains(want), "no `{want}` in:\n{err}");
    }
    // At 2.6 steps per contact the run itself is stopped by the `steps-per-contact` guard
    // (tests/guards.rs); the warning comes first, at validation.
    let out = dir.path().join("out");
    let o = crossdem(&[
        "run",
        near.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("0.631 of the stable step"), "{err}");
    assert!(err.contains("guard `steps-per-contact`"), "{err}");
    // With the guards set to warn, the run completes; the rebound gains energy, as the
    // warning said it could, and the `contact-gain` guard says so.
    let relaxed = dir.path().join("relaxed.toml");
    std::fs::write(
        &relaxed,
        std::fs::read_to_string(&near).unwrap() + "\n[checks]\non_violation = \"warn\"\n",
    )
    .unwrap();
    let o = crossdem(&[
        "run",
        relaxed.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("0.631 of the stable step"), "{err}");
    assert!(err.contains("`contact-gain`"), "{err}");

    let far = write("far.toml", "dt_fraction = 0.96");
    let o = crossdem(&["check", far.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("time.dt_fraction") && t.contains("damped normal mode (ζ = 0.05: dt·ω < 1.9"),
        "{t}"
    );
}

#[test]
fn analytic_prefix_writes_the_exact_solution_in_the_same_format() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = crossdem(&["run", "analytic:drop-damped", "--out", out]);
    assert!(o.status.success(), "{}", text(&o));
    let a = std::fs::read_to_string(dir.path().join("analytic/trace.csv")).unwrap();
    let o = crossdem(&["run", "drop-damped", "--out", out, "-q"]);
    assert!(o.status.success());
    let c = std::fs::read_to_string(dir.path().join("crossdem/trace.csv")).unwrap();
    assert_eq!(a.lines().next(), c.lines().next(), "same columns");
    assert_eq!(a.lines().count(), c.lines().count(), "same rows");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("analytic/summary.json")).unwrap(),
    )
    .unwrap();
    assert!(json["exact"]["restitution_1"].is_number());
}

#[test]
fn errors_exit_2_with_a_message_naming_what_is_wrong() {
    let o = crossdem(&["run", "no-such-case"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("unknown case `no-such-case`"),
        "{}",
        text(&o)
    );

    let o = crossdem(&["run", "drop-damped", "--dt", "0.1", "--out", "target/never"]);
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(t.contains("--dt") && t.contains("critical step"), "{t}");

    let o = crossdem(&["run", "analytic:stack9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("exact drop solution"), "{}", text(&o));

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "version = 1\nname = \"x\"\nbogus = 3\n").unwrap();
    let o = crossdem(&["run", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(t.contains("bad.toml") && t.contains("bogus"), "{t}");
}

/// A misspelt quantity in a tolerance used to pass `check` and fail `verify` with
/// `value None, reference None`; `check` now refuses it, naming the file, the field and the
/// columns the scene's trace has.
#[test]
fn check_refuses_a_misspelt_quantity_with_the_known_names() {
    let bad = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bad_scenes/tolerance-unknown-quantity.toml");
    let o = crossdem(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    for want in [
        "tolerance-unknown-quantity.toml",
        "field `tolerances[0].quantity`",
        "unknown quantity `ball.zz`",
        "`ball.z`, `ball.vz`, `floor.fn`",
    ] {
        assert!(t.contains(want), "no `{want}` in:\n{t}");
    }
}

/// Each case's outputs go to OUT/<name>/ beside the report files, so `verify` refuses, before
/// any run, a case named as a report file (its folder took `report.html`'s place, and the run
/// ended in "Is a directory" after every case had run) and two cases of one name (each
/// overwrote the other's traces while the report showed both).
#[test]
fn verify_refuses_cases_whose_folders_would_collide() {
    let dir = tempfile::tempdir().unwrap();
    let case = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/drop-elastic.toml"),
    )
    .unwrap();
    let named = |name: &str, file: &str| {
        let text = case.replacen("name = \"drop-elastic\"", &format!("name = \"{name}\""), 1);
        assert_ne!(text, case);
        let path = dir.path().join(file);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let report = named("report.html", "r.toml");
    let o = crossdem(&["verify", &report, "--out", out]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("r.toml: field `name`: `report.html` is the name of a file"),
        "{t}"
    );
    let (a, b) = (named("twin", "a.toml"), named("twin", "b.toml"));
    for args in [[a.as_str(), b.as_str()], ["drop-elastic", "drop-elastic"]] {
        let o = crossdem(&["verify", args[0], args[1], "--out", out]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let t = text(&o);
        assert!(t.contains("is given twice") && t.contains(args[1]), "{t}");
    }
    // Refused before any run: the output folder, made for the lock, went with it.
    assert!(!Path::new(out).exists());
}

/// A verify that would check nothing says so and fails: "0 checks, 0 failed" with exit 0
/// would be a pass that verified nothing. Refused before anything runs.
#[test]
fn verify_refuses_a_run_that_would_check_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let case = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/drop-elastic.toml"),
    )
    .unwrap();
    let body = &case[..case
        .find("[[tolerances]]")
        .expect("drop-elastic has tolerances")];
    let bare = dir.path().join("bare.toml");
    std::fs::write(&bare, body).unwrap();
    let bare = bare.to_str().unwrap();
    // A scene written for `run`, and a benchmark case: no tolerances at all.
    for (given, file) in [(bare, "bare.toml"), ("lattice", "lattice.toml")] {
        let o = crossdem(&["verify", given, "--out", out]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let t = text(&o);
        assert!(
            t.contains(&format!("{file}: field `tolerances`: "))
                && t.contains("declares no [[tolerances]]")
                && t.contains(&format!("crossdem run {given}")),
            "{t}"
        );
    }
    // Tolerances, but every one against an engine `--engines` leaves out.
    let one = format!(
        "{body}[[tolerances]]\nquantity = \"ball.z\"\nagainst = \"yade\"\nabs = 1e-9\n\
         reason = \"round-off\"\n"
    );
    let only_yade = dir.path().join("only-yade.toml");
    std::fs::write(&only_yade, one).unwrap();
    let o = crossdem(&[
        "verify",
        only_yade.to_str().unwrap(),
        "--engines",
        "liggghts",
        "--out",
        out,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("--engines liggghts: every check of drop-elastic also needs yade")
            && t.contains("would check nothing"),
        "{t}"
    );
    assert!(!Path::new(out).exists(), "refused before any run");
}

#[test]
fn an_unwritable_output_is_an_error_and_leaves_nothing_half_written() {
    let dir = tempfile::tempdir().unwrap();
    // `out/crossdem` is a file, so the trace cannot be written below it.
    std::fs::write(dir.path().join("crossdem"), "in the way").unwrap();
    let o = crossdem(&[
        "run",
        "drop-elastic",
        "-q",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "stray files: {left:?}");
}

#[test]
fn verify_exits_0_when_within_tolerance_and_1_when_not() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v");
    let o = crossdem(&["verify", "drop-damped", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(out.join("verify.json").exists());

    // The same case with a tolerance no first-order scheme can meet.
    let case = std::fs::read_to_string(Path::new("cases/drop-damped.toml")).unwrap();
    let strict = case.replacen("abs = 3e-4", "abs = 1e-9", 1);
    let path = dir.path().join("strict.toml");
    std::fs::write(&path, strict).unwrap();
    let o = crossdem(&[
        "verify",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("FAIL"));
}

#[test]
fn compare_reports_per_column_and_exits_1_over_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    assert!(crossdem(&["run", "drop-damped", "-q", "--out", out])
        .status
        .success());
    assert!(crossdem(&["run", "analytic:drop-damped", "--out", out])
        .status
        .success());
    let core = dir.path().join("crossdem/trace.csv");
    let exact = dir.path().join("analytic/trace.csv");
    let (c, e) = (core.to_str().unwrap(), exact.to_str().unwrap());
    // The core is within 1e-3 m of the exact z(t) (the first-order dashpot error accumulates
    // as a phase drift: 5.5e-4 m at t = 2 s)…
    let o = crossdem(&["compare", c, e, "--columns", "ball.z", "--abs", "1e-3"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // …but not within 1e-9 m, and the first time it breaks is in the first contact.
    let o = crossdem(&["compare", c, e, "--columns", "ball.z", "--abs", "1e-9"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    // Free fall is exact in velocity Verlet; the difference starts in the first contact.
    let t = text(&o);
    let first: f64 = t
        .split("first at t = ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{t}"));
    assert!((0.2257..0.27).contains(&first), "{t}");
    // Over the free fall alone, as docs/commands.md writes the window, it holds to 1e-9 m.
    let o = crossdem(&[
        "compare",
        c,
        e,
        "--columns",
        "ball.z",
        "--abs",
        "1e-9",
        "--window",
        "0,0.2",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = crossdem(&["compare", c, e, "--window", "0.2,0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = crossdem(&["compare", c, "/nonexistent.csv"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A trace cut short agrees with the whole one on every row it kept: compared only there, it
/// passed. Now the missing span is a failed check when bounds are given, a note when not; a
/// window the traces do not reach, and a time column that does not increase, are errors.
/// `compare` holds two bare CSVs to what `verify` holds every trace to before a verdict: a NaN
/// or an infinity is an error naming the file, the column and the row (a NaN compared as no
/// difference, and printed a table with exit 0 when no bound was given), and two traces with
/// no column in common are refused rather than passed on an empty table.
#[test]
fn compare_refuses_non_finite_values_and_traces_with_nothing_in_common() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let good = file("good.csv", "t [s],x [m]\n0,1\n1,2\n2,3\n");
    for (name, cell) in [
        ("nan.csv", "NaN"),
        ("inf.csv", "inf"),
        ("minus.csv", "-inf"),
    ] {
        let bad = file(name, &format!("t [s],x [m]\n0,1\n1,{cell}\n2,3\n"));
        for (a, b) in [(&good, &bad), (&bad, &good)] {
            for bound in [&[][..], &["--rel", "1e-3"][..]] {
                let mut args = vec!["compare", a.as_str(), b.as_str()];
                args.extend_from_slice(bound);
                let o = crossdem(&args);
                let t = text(&o);
                assert_eq!(o.status.code(), Some(2), "{t}");
                assert!(
                    t.contains(&format!(
                        "{name}: non-finite value in column x at t = 1 s (row 3)"
                    )),
                    "{t}"
                );
            }
        }
    }
    let other = file("other.csv", "t [s],y [m]\n0,1\n1,2\n2,3\n");
    for bound in [&[][..], &["--abs", "1"][..]] {
        let mut args = vec!["compare", good.as_str(), other.as_str()];
        args.extend_from_slice(bound);
        let o = crossdem(&args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(
            t.contains("have no column in common besides t") && t.contains("(A has x; B has y)"),
            "{t}"
        );
    }
}

#[test]
fn compare_fails_a_trace_cut_short_instead_of_passing_the_rows_it_kept() {
    let dir = tempfile::tempdir().unwrap();
    let whole = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/drop-damped/yade/trace.csv");
    let text_of = std::fs::read_to_string(&whole).unwrap();
    let lines: Vec<&str> = text_of.lines().collect();
    let cut = dir.path().join("cut.csv");
    std::fs::write(&cut, lines[..lines.len() / 2].join("\n") + "\n").unwrap();
    let (w, c) = (whole.to_str().unwrap(), cut.to_str().unwrap());
    let o = crossdem(&["compare", w, w, "--rel", "1e-12"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    for (a, b, label) in [(w, c, "B"), (c, w, "A")] {
        let o = crossdem(&["compare", a, b, "--rel", "1e-12"]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{t}");
        assert!(t.contains(&format!("FAIL: {label} ({c})")), "{t}");
        // Every column still passes on the rows both have: the failure is the missing span.
        assert!(!t.contains("FAIL (first"), "{t}");
        let o = crossdem(&["compare", a, b]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(
            text(&o).contains(&format!("note: {label} ({c})")),
            "{}",
            text(&o)
        );
    }
    // Over a window the cut trace covers, it is whole.
    let o = crossdem(&["compare", w, c, "--rel", "1e-12", "--window", "0,0.1"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = crossdem(&["compare", w, w, "--rel", "1e-12", "--window", "50,60"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--window: no row"), "{}", text(&o));
    // A time column that goes back is refused, naming the file and the row.
    let back = dir.path().join("back.csv");
    let mut rows = lines.clone();
    rows.swap(3, 4);
    std::fs::write(&back, rows.join("\n") + "\n").unwrap();
    let o = crossdem(&["compare", w, back.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("back.csv: row 5"), "{}", text(&o));
}

/// An output folder whose path runs through a file names that file, once: it said
/// "afile: File exists (os error 17)" and then the same cause again.
#[test]
fn an_output_folder_in_the_way_of_a_file_names_the_file_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, "mine").unwrap();
    let f = file.to_str().unwrap();
    let below = file.join("x/y");
    let vtk = dir.path().join("views");
    for args in [
        vec!["run", "drop-elastic", "-q", "--out", f],
        vec![
            "run",
            "drop-elastic",
            "-q",
            "--out",
            below.to_str().unwrap(),
        ],
        vec!["verify", "drop-elastic", "--out", f],
        vec![
            "run",
            "drop-elastic",
            "-q",
            "--out",
            vtk.to_str().unwrap(),
            "--vtk",
            f,
        ],
    ] {
        let o = crossdem(&args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(
            t.contains(&format!("{f}: exists and is not a directory")),
            "{args:?}: {t}"
        );
        assert!(!t.contains("caused by"), "{args:?}: {t}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
}

#[test]
fn an_external_only_flag_refuses_the_core_and_lists_what_it_accepts() {
    // `--as`, `generate --engine` and `refresh-references --engines` need an engine outside
    // the crate: `crossdem` and `analytic` are refused at parsing, with the accepted values.
    for args in [
        &["generate", "stack9", "--engine", "crossdem"][..],
        &["run", "stack9", "--as", "analytic"][..],
        &["refresh-references", "stack9", "--engines", "yade,crossdem"][..],
    ] {
        let o = crossdem(args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(
            t.contains("possible values: yade, liggghts"),
            "{args:?} must list the accepted values: {t}"
        );
    }
    // `bench` and `converge` run a scene: every engine but the exact solution.
    for args in [
        &["bench", "stack9", "--engines", "crossdem,analytic"][..],
        &["converge", "stack9", "--engines", "analytic"][..],
    ] {
        let o = crossdem(args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(
            t.contains("possible values: crossdem, yade, liggghts"),
            "{args:?} must list the accepted values: {t}"
        );
    }
    let help = text(&crossdem(&["generate", "--help"]));
    assert!(
        !help.contains("crossdem:") && !help.contains("analytic"),
        "{help}"
    );
}

/// `against = "analytic"` where the exact solution gives no such metric (or no trace) is a
/// scene error at `check`, naming the field and what the exact solution of the scene gives.
#[test]
fn check_refuses_an_analytic_comparison_the_scene_has_no_solution_for() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/cases/oblique-stick.toml"
    ))
    .unwrap();
    let n = base.matches("[[tolerances]]").count();
    for (extra, field, says) in [
        (
            "metric = \"normal_impulse\"",
            format!("tolerances[{n}].against"),
            "gives only `impulse_ratio` (metric `normal_impulse` asked)",
        ),
        (
            "quantity = \"a.x\"",
            format!("tolerances[{n}].against"),
            "has a trace only for a sphere dropped on a plane",
        ),
    ] {
        let path = dir.path().join("scene.toml");
        std::fs::write(
            &path,
            format!(
                "{base}\n[[tolerances]]\n{extra}\nagainst = \"analytic\"\nabs = 1e-3\nreason = \"x\"\n"
            ),
        )
        .unwrap();
        let o = crossdem(&["check", path.to_str().unwrap()]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(
            t.contains(&format!("field `{field}`")) && t.contains(says),
            "{t}"
        );
    }
}
