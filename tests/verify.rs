//! `crossdem verify` end to end: exit codes, sources, and a perturbed engine caught.

use crossdem::cases;
use crossdem::reference::Meta;
use crossdem::run::{run_core, RunOptions};
use crossdem::scene;
use std::path::Path;
use std::process::Command;

fn crossdem(args: &[&str], envs: &[(&str, &str)]) -> (Option<i32>, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crossdem"));
    c.args(args);
    for (k, v) in envs {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

/// A "YADE" whose contact stiffness is 1 % off: its reference is the core run with
/// k_n × 1.01. Verify must exit 1 and name the case, the pair, the quantity and the first time
/// the tolerance broke (at the first impact, t ≈ 0.226 s).
#[test]
fn a_one_percent_stiffer_engine_fails_verify_at_the_first_impact() {
    let refs = tempfile::tempdir().unwrap();
    let c = cases::find("drop-damped").unwrap();
    let mut f = scene::parse_file(c.text, Path::new(c.file)).unwrap();
    match &mut f.contacts[0].normal {
        scene::format::NormalSpec::Linear { kn } => *kn *= 1.01,
        scene::format::NormalSpec::Hertz => unreachable!("drop-damped is linear"),
    }
    let perturbed = scene::validate(f, Path::new(c.file)).unwrap();
    let (trace, summary) = run_core(&perturbed, &RunOptions::default()).unwrap();
    let dir = refs.path().join("drop-damped").join("yade");
    trace.write_csv(&dir.join("trace.csv")).unwrap();
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string(&summary).unwrap(),
    )
    .unwrap();
    let stored = crossdem::reference::load(
        Path::new("reference"),
        "drop-damped",
        crossdem::run::Engine::Yade,
    )
    .unwrap();
    let meta = Meta {
        provenance: crossdem::adapters::Provenance {
            engine_version: "perturbed: crossdem with k_n × 1.01".into(),
            ..stored.meta.provenance
        },
        // Every row is kept: the stored trace is checked against the stride it declares.
        stride: 1,
        rows: trace.len(),
    };
    std::fs::write(dir.join("meta.json"), serde_json::to_string(&meta).unwrap()).unwrap();

    let out = tempfile::tempdir().unwrap();
    let (code, text) = crossdem(
        &[
            "verify",
            "drop-damped",
            "--out",
            out.path().to_str().unwrap(),
            "--references",
            refs.path().to_str().unwrap(),
        ],
        &[("CROSSDEM_YADE_PYTHON", "/nonexistent/python3")],
    );
    assert_eq!(code, Some(1), "{text}");
    let line = text
        .lines()
        .find(|l| l.starts_with("FAIL drop-damped crossdem vs yade ball.z"))
        .unwrap_or_else(|| panic!("no FAIL line for ball.z:\n{text}"));
    let t: f64 = line
        .split("first exceeded at t = ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no time in {line}"));
    // Free flight is identical; the stiffer spring shows within the first contact.
    assert!((0.2257..0.265).contains(&t), "first exceeded at {t}");
    assert!(
        text.contains("stored"),
        "the source must be labelled: {text}"
    );
}

#[test]
fn verify_passes_against_stored_references_without_engines() {
    let out = tempfile::tempdir().unwrap();
    let (code, text) = crossdem(
        &["verify", "--out", out.path().to_str().unwrap()],
        &[
            ("CROSSDEM_YADE_PYTHON", "/nonexistent/python3"),
            ("CROSSDEM_LIGGGHTS", "/nonexistent/liggghts"),
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("stored"), "{text}");
    assert!(!text.contains("FAIL"), "{text}");
}

/// No engine and no stored reference: the checks that need them are engine errors (exit 2),
/// and the message says both halves and how to make the reference, not just that a file is
/// missing.
#[test]
fn no_engine_and_no_reference_is_an_error_that_says_how_to_make_one() {
    let (out, refs) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (code, text) = crossdem(
        &[
            "verify",
            "drop-damped",
            "--out",
            out.path().to_str().unwrap(),
            "--references",
            refs.path().to_str().unwrap(),
        ],
        &[
            ("CROSSDEM_YADE_PYTHON", "/nonexistent/python3"),
            ("CROSSDEM_LIGGGHTS", "/nonexistent/liggghts"),
        ],
    );
    assert_eq!(code, Some(2), "{text}");
    for e in ["yade", "liggghts"] {
        let want = format!(
            "drop-damped/{e}: no stored reference here, and {e} is not installed to run live"
        );
        assert!(text.contains(&want), "no `{want}` in {text}");
        let how = format!("`crossdem refresh-references drop-damped --engines {e}`");
        assert!(text.contains(&how), "no `{how}` in {text}");
    }
    for line in text.lines() {
        let engine = line.contains("vs yade") || line.contains("vs liggghts");
        assert!(
            !(engine && line.ends_with(" pass")),
            "passed with no side: {line}"
        );
    }
}

/// The list of expected disagreements stays true: an entry whose engines actually agree fails,
/// one that really disagrees passes.
#[test]
fn an_expected_disagreement_that_disappears_fails() {
    let dir = tempfile::tempdir().unwrap();
    let case = std::fs::read_to_string("cases/drop-damped.toml").unwrap();
    let write = |name: &str, abs: &str| {
        let extra = format!(
            "\n[[tolerances]]\nquantity = \"ball.z\"\nagainst = \"yade\"\nabs = {abs}\n\
             expected_disagreement = true\nreason = \"test entry\"\n"
        );
        let p = dir.path().join(name);
        std::fs::write(&p, format!("{case}{extra}")).unwrap();
        p
    };
    let envs = [("CROSSDEM_YADE_PYTHON", "/nonexistent/python3")];
    let out = dir.path().join("out");
    // The engines agree to 3e-14 m: "expected to exceed 1e-9" is no longer true.
    let agree = write("agree.toml", "1e-9");
    let (code, text) = crossdem(
        &[
            "verify",
            agree.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--engines",
            "yade",
        ],
        &envs,
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("expected disagreement but within"), "{text}");
    // Below round-off they do differ: the listed disagreement holds.
    let differ = write("differ.toml", "1e-20");
    let (code, text) = crossdem(
        &[
            "verify",
            differ.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--engines",
            "yade",
        ],
        &envs,
    );
    assert_eq!(code, Some(0), "{text}");
}

#[test]
fn engines_flag_limits_the_checks_and_rejects_unknown_names() {
    let out = tempfile::tempdir().unwrap();
    let o = out.path().to_str().unwrap();
    let (code, text) = crossdem(
        &[
            "verify",
            "drop-elastic",
            "--out",
            o,
            "--engines",
            "analytic",
        ],
        &[],
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(
        !text.contains("vs yade") && !text.contains("vs liggghts"),
        "{text}"
    );
    assert!(text.contains("crossdem vs analytic"), "{text}");
    // What it left out, and why.
    for e in ["yade", "liggghts"] {
        let want = format!("need {e}, which --engines leaves out (drop-elastic)");
        assert!(text.contains(&want), "no `{want}` in {text}");
    }
    let (code, text) = crossdem(&["verify", "--out", o, "--engines", "yad"], &[]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("invalid value 'yad' for '--engines"),
        "{text}"
    );
    assert!(
        text.contains("possible values: crossdem, analytic, yade, liggghts"),
        "{text}"
    );
}

/// The plan keeps the checks whose engines `--engines` allows (the core under any engine's
/// conventions always), names the engines they need once each, and keeps every other check
/// with the engine it lacked.
#[test]
fn the_plan_keeps_what_the_engines_allow_and_says_what_it_skips() {
    use crossdem::engine::{EngineId, External};
    let (yade, liggghts) = (
        EngineId::External(External::Yade),
        EngineId::External(External::Liggghts),
    );
    let s = cases::load("oblique-slide").unwrap();
    let p = crossdem::verify::plan(&s, &[yade]);
    assert_eq!(p.checks.len() + p.skipped.len(), s.tolerances.len());
    assert!(!p.skipped.is_empty());
    // Only yade was asked for: liggghts and the exact solution are left out.
    let analytic = EngineId::Analytic;
    assert!(p
        .skipped
        .iter()
        .all(|k| k.missing == vec![liggghts] || k.missing == vec![analytic]));
    assert!(p.skipped.iter().any(|k| k.missing == vec![liggghts]));
    assert!(p.checks.iter().all(|t| t.engines().all(|e| e != liggghts)));
    assert!(p.engines.contains(&yade) && p.engines.contains(&EngineId::CrossdemAs(External::Yade)));
    assert!(!p.engines.contains(&liggghts));
    let mut once = p.engines.clone();
    once.dedup();
    assert_eq!(once, p.engines);
    let all = crossdem::verify::plan(&s, &[]);
    assert!(all.skipped.is_empty() && all.checks == s.tolerances);
}
