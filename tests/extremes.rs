//! Issue 13's extremes table: every scene at a numerical extreme, with what the harness reports
//! for the core and for YADE and LIGGGHTS run live through the adapters. Each verdict is pinned,
//! so the table in docs/reliability.md ("The extremes table") stays what the code does; the test
//! prints the table (`cargo test --release --test extremes -- --nocapture`) and writes it to
//! `target/extremes.md`.
//!
//! The engines run where they are installed (CI installs them; there a missing one fails the
//! test); elsewhere their columns read "not installed", loudly.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::in_ci;

/// A canonical case's text without its tolerances (they name engines and metrics the variants
/// do not keep).
fn base(case: &str) -> String {
    let c = crossdem::cases::find(case).unwrap();
    c.text.split("[[tolerances]]").next().unwrap().to_string()
}

fn guard_scene(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/scenes/guards/{name}.toml")),
    )
    .unwrap()
}

/// Replaces `from` by `to` in `text`, which must contain it.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the scene");
    text.replacen(from, to, 1)
}

/// Adds `keys` to the scene's `[checks]` table, making one if it has none.
fn checks(text: &str, keys: &str) -> String {
    if text.contains("\n[checks]\n") {
        text.replacen("\n[checks]\n", &format!("\n[checks]\n{keys}\n"), 1)
    } else {
        format!("{text}\n[checks]\n{keys}\n")
    }
}

/// The stable step of a scene, read as the harness reads it.
fn stable_step(text: &str) -> f64 {
    let s = crossdem::scene::parse(text, Path::new("probe.toml")).unwrap();
    s.stability.stable_step()
}

/// A drop-damped variant at `f` of its stable step.
fn drop_at(f: f64) -> String {
    let t = base("drop-damped");
    let dt = f * stable_step(&t);
    edit(&t, "dt = 1e-4", &format!("dt = {dt:e}"))
}

struct Extreme {
    name: &'static str,
    what: &'static str,
    text: String,
    /// Core, YADE, LIGGGHTS: the verdict each must get (see `verdict`).
    expect: [&'static str; 3],
}

fn extremes() -> Vec<Extreme> {
    let drop_el = base("drop-elastic");
    let drop_da = base("drop-damped");
    let mut v = vec![
        Extreme {
            name: "kn-1e2",
            what: "k_n = 1e2 N/m: the static overlap m·g/k_n = 133 m is 267 R",
            text: edit(&drop_el, "kn = 1e7", "kn = 1e2")
                .replace("duration = 8.0", "duration = 2.0"),
            // The centre reaches the plane as the overlap reaches R: tunnelling is named first.
            expect: [
                "stopped: tunnelling",
                "error: guard tunnelling",
                "error: guard tunnelling",
            ],
        },
        Extreme {
            name: "kn-1e13",
            what: "k_n = 1e13 N/m at dt_fraction 0.05 (0.5 s in 428,000 steps)",
            text: edit(
                &edit(&drop_el, "kn = 1e7", "kn = 1e13"),
                "dt = 1e-4",
                "dt_fraction = 0.05",
            )
            .replace("duration = 8.0", "duration = 0.5"),
            expect: ["ran", "ran", "ran"],
        },
        Extreme {
            name: "mass-1e6",
            what: "mass ratio 1e6: a 1 kg sphere hits a 1e6 kg one at 1 m/s",
            text: mass_ratio(),
            expect: ["ran", "ran", "ran"],
        },
        Extreme {
            name: "radius-1e-6",
            what: "R = 1e-6 m (m = 1.1e-14 kg, k_n = 1e3 N/m): a micro-sphere landing at 1 mm/s",
            text: micro(),
            // Its static overlap, 1.1e-16 m, keeps 5.7 digits at 1e-6 m: a precision warning.
            expect: ["ran, warned"; 3],
        },
        Extreme {
            name: "radius-1e3",
            what: "R = 1e3 m (m = 1.1e13 kg, k_n = 1e12 N/m): a drop of 250 m",
            text: giant(),
            expect: ["ran", "ran", "ran"],
        },
        Extreme {
            name: "pair-200",
            what: "two spheres meeting at 200 m/s",
            text: guard_scene("pair-200"),
            expect: [
                "stopped: overlap",
                "error: guard overlap",
                "error: guard overlap",
            ],
        },
        Extreme {
            name: "plane-1e4",
            what: "a ball at 1e4 m/s into a plane",
            text: guard_scene("plane-1e4"),
            expect: [
                "stopped: tunnelling",
                "error: guard tunnelling",
                "error: guard tunnelling",
            ],
        },
    ];
    for (f, e) in [
        // steps-per-contact needs the contact's state, which a trace does not carry: the
        // engines' runs are judged by the guards a trace allows (energy growth from 0.9 on).
        (
            0.5,
            ["stopped: steps-per-contact", "ran, warned", "ran, warned"],
        ),
        (
            0.9,
            [
                "stopped: steps-per-contact",
                "error: guard energy-growth",
                "error: guard energy-growth",
            ],
        ),
        (
            0.99,
            [
                "stopped: steps-per-contact",
                "error: guard energy-growth",
                "error: guard energy-growth",
            ],
        ),
        (1.01, ["refused: time.dt"; 3]),
    ] {
        v.push(Extreme {
            name: Box::leak(format!("drop-dt{f}").into_boxed_str()),
            what: Box::leak(format!("drop-damped at {f} of its stable step").into_boxed_str()),
            text: drop_at(f),
            expect: e,
        });
    }
    // With the steps-per-contact guard off, what the step itself does (restitution above 1 near
    // the limit is what the contact-gain guard is for).
    v.push(Extreme {
        name: "drop-dt0.99-unguarded",
        what: "the same at 0.99, with min_steps_per_contact = 0",
        text: checks(&drop_at(0.99), "min_steps_per_contact = 0"),
        // The growth during the contact is past 0.5 before the contact ends, where contact-gain
        // is counted.
        expect: [
            "stopped: energy-growth",
            "error: guard energy-growth",
            "error: guard energy-growth",
        ],
    });
    v.push(Extreme {
        name: "zeta-0",
        what: "ζ = 0 (drop-elastic) at dt_fraction 0.1",
        text: edit(&drop_el, "dt = 1e-4", "dt_fraction = 0.1"),
        expect: ["ran", "ran", "ran"],
    });
    v.push(Extreme {
        name: "zeta-0.999",
        what: "ζ = 0.999 at dt_fraction 0.42 (its damped stable step is 0.414)",
        text: edit(
            &edit(&drop_da, "zeta = 0.05", "zeta = 0.999"),
            "dt = 1e-4",
            "dt_fraction = 0.42",
        ),
        expect: ["refused: time.dt_fraction"; 3],
    });
    v.push(Extreme {
        name: "zeta-0.999-warn",
        what: "the same, accepted with checks.stable_step = \"warn\" and the step guard off",
        text: checks(
            &edit(
                &edit(&drop_da, "zeta = 0.05", "zeta = 0.999"),
                "dt = 1e-4",
                "dt_fraction = 0.42",
            ),
            "stable_step = \"warn\"\nmin_steps_per_contact = 0",
        ),
        // The growth during the contact is past 0.5 before the contact ends, where contact-gain
        // is counted.
        expect: [
            "stopped: energy-growth",
            "error: guard energy-growth",
            "error: guard energy-growth",
        ],
    });
    let lattice = guard_scene("lattice-dt09").replace("duration = 1.0", "duration = 0.3");
    for (f, e) in [
        (
            0.6,
            ["stopped: steps-per-contact", "ran, warned", "ran, warned"],
        ),
        (0.75, ["refused: time.dt_fraction"; 3]),
        (0.9, ["refused: time.dt_fraction"; 3]),
    ] {
        let text = edit(&lattice, "dt_fraction = 0.9", &format!("dt_fraction = {f}"))
            .replace("stable_step = \"warn\"", "");
        v.push(Extreme {
            name: Box::leak(format!("lattice-{f}").into_boxed_str()),
            what: Box::leak(
                format!("a dense 65-sphere lattice at dt_fraction {f} (stable below ≈ 0.725)")
                    .into_boxed_str(),
            ),
            text,
            expect: e,
        });
    }
    v.push(Extreme {
        name: "lattice-0.9-warn",
        what: "the lattice at 0.9, accepted with checks.stable_step = \"warn\", step guard off",
        text: checks(
            &lattice.replace("stable_step = \"warn\"", ""),
            "stable_step = \"warn\"\nmin_steps_per_contact = 0",
        ),
        expect: [
            "stopped: energy-growth",
            "error: guard energy-growth",
            "error: guard energy-growth",
        ],
    });
    v.push(Extreme {
        name: "offset-1e8",
        what: "drop-damped moved 1e8 m up (4.8 digits of the static overlap left)",
        text: edit(
            &edit(
                &drop_da,
                "position = [0.0, 0.0, 0.75]",
                "position = [0.0, 0.0, 100000000.75]",
            ),
            "point = [0.0, 0.0, 0.0]",
            "point = [0.0, 0.0, 100000000.0]",
        ),
        expect: ["ran, warned", "ran, warned", "ran, warned"],
    });
    v
}

fn mass_ratio() -> String {
    let t = guard_scene("pair-200");
    let t = edit(
        &t,
        "velocity = [-200.0, 0.0, 0.0]",
        "velocity = [-1.0, 0.0, 0.0]\nmass = 1.0",
    );
    let t = edit(
        &t,
        "position = [0.0, 0.0, 0.0]",
        "position = [0.0, 0.0, 0.0]\nmass = 1e6",
    );
    edit(&t, "dt = 1e-4", "dt_fraction = 0.05").replace("duration = 0.06", "duration = 0.6")
}

fn micro() -> String {
    let t = base("drop-damped");
    let t = edit(&t, "kn = 1e7", "kn = 1e3");
    let t = edit(&t, "radius = 0.5", "radius = 1e-6");
    let t = edit(
        &t,
        "position = [0.0, 0.0, 0.75]",
        "position = [0.0, 0.0, 1.001e-6]\nvelocity = [0.0, 0.0, -1e-3]",
    );
    let t = edit(&t, "dt = 1e-4", "dt_fraction = 0.05");
    t.replace("duration = 8.0", "duration = 2e-6")
}

fn giant() -> String {
    let t = base("drop-elastic");
    let t = edit(&t, "kn = 1e7", "kn = 1e12");
    let t = edit(&t, "radius = 0.5", "radius = 1e3");
    let t = edit(
        &t,
        "position = [0.0, 0.0, 0.75]",
        "position = [0.0, 0.0, 1250.0]",
    );
    let t = edit(&t, "dt = 1e-4", "dt_fraction = 0.05");
    t.replace("duration = 8.0", "duration = 40.0")
}

/// What the harness says of one run, in a few words: `refused: FIELD`, `stopped: GUARD` (the
/// core), `error: guard GUARD` (an engine's trace guard), `error: …` (another engine error),
/// `unsupported`, `ran` / `ran, warned`.
fn verdict(code: Option<i32>, stderr: &str) -> String {
    let first_error = stderr
        .lines()
        .find(|l| l.starts_with("crossdem: error:"))
        .unwrap_or("");
    let guard = |s: &str| {
        s.split("guard `")
            .nth(1)
            .and_then(|r| r.split('`').next())
            .map(str::to_string)
    };
    match code {
        Some(0) if stderr.contains("crossdem: warning:") => "ran, warned".into(),
        Some(0) => "ran".into(),
        Some(2) if first_error.contains(": field `") => {
            let f = first_error
                .split("field `")
                .nth(1)
                .and_then(|r| r.split('`').next())
                .unwrap_or("?");
            format!("refused: {f}")
        }
        Some(2) if first_error.contains("cannot run") => "unsupported".into(),
        Some(2) if first_error.starts_with("crossdem: error: crossdem run") => {
            format!(
                "stopped: {}",
                guard(first_error).unwrap_or_else(|| "?".into())
            )
        }
        Some(2) => match guard(first_error) {
            Some(g) => format!("error: guard {g}"),
            None => format!(
                "error: {}",
                first_error.trim_start_matches("crossdem: error: ")
            ),
        },
        c => format!("exit {c:?}"),
    }
}

fn engine_present(engine: &str) -> bool {
    use crossdem::adapters::{liggghts, yade, AdapterOptions};
    let found = match engine {
        "yade" => yade::locate(yade::Precision::Double, &AdapterOptions::default()).map(|_| ()),
        _ => liggghts::locate(&AdapterOptions::default()).map(|_| ()),
    };
    match found {
        Ok(()) => true,
        Err(e) => {
            assert!(!in_ci(), "CI must have {engine}: {e}");
            eprintln!("!!! {engine} NOT FOUND, its column is not measured: {e}");
            false
        }
    }
}

/// The measured value beside a verdict: the step a guard fired at, or for a run that completed
/// its first restitution (a drop) or its largest relative energy deviation.
fn measured(stderr: &str, summary: &Path) -> String {
    if let Some(step) = stderr
        .lines()
        .find(|l| l.starts_with("crossdem: error:"))
        .and_then(|l| l.split(" fired at step ").nth(1))
        .and_then(|r| r.split(' ').next())
    {
        return format!("step {step}");
    }
    let Ok(text) = std::fs::read_to_string(summary) else {
        return String::new();
    };
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let m = &json["metrics"];
    match (
        m["restitution_1"].as_f64(),
        m["energy_max_rel_dev"].as_f64(),
    ) {
        (Some(e), _) => format!("e₁ = {e:.4}"),
        (None, Some(d)) => format!("ΔE/E ≤ {d:.1e}"),
        _ => String::new(),
    }
}

/// How long one engine run may take before the harness calls it hung. The longest run here,
/// YADE's 428,000 steps of `kn-1e13`, takes 37 s wall (28.7 s user) on a lightly loaded core
/// but passed 120 s on this 2-core machine with two other builds running: the limit is for a
/// hang, not a measure of speed.
const RUN_TIMEOUT_S: &str = "600";

/// The verdict and the measured value of one run.
fn run(scene: &Path, engine: &str, out: &Path) -> (String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .arg("run")
        .arg(scene)
        .args([
            "--engine",
            engine,
            "-q",
            "--timeout",
            RUN_TIMEOUT_S,
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    (
        verdict(o.status.code(), &stderr),
        measured(&stderr, &out.join(engine).join("summary.json")),
    )
}

#[test]
fn the_extremes_table() {
    let dir = tempfile::tempdir().unwrap();
    let engines = ["crossdem", "yade", "liggghts"];
    let present: Vec<bool> = engines
        .iter()
        .map(|e| *e == "crossdem" || engine_present(e))
        .collect();
    let mut table =
        String::from("| scene | extreme | crossdem | YADE | LIGGGHTS |\n|---|---|---|---|---|\n");
    let mut wrong = Vec::new();
    for x in extremes() {
        let path: PathBuf = dir.path().join(format!("{}.toml", x.name));
        std::fs::write(&path, &x.text).unwrap();
        let mut cells = Vec::new();
        for (k, engine) in engines.iter().enumerate() {
            let (got, value) = if present[k] {
                run(&path, engine, &dir.path().join("out").join(x.name))
            } else {
                ("not installed".into(), String::new())
            };
            if present[k] && got != x.expect[k] {
                wrong.push(format!(
                    "{} in {engine}: expected `{}`, got `{got}`",
                    x.name, x.expect[k]
                ));
            }
            cells.push(if value.is_empty() {
                got
            } else {
                format!("{got} ({value})")
            });
        }
        table.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            x.name, x.what, cells[0], cells[1], cells[2]
        ));
    }
    println!("{table}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _ = std::fs::write(root.join("target/extremes.md"), &table);
    assert!(wrong.is_empty(), "{}\n{table}", wrong.join("\n"));
    // The documented table (docs/reliability.md; the README links to it) is this one, row for
    // row, where every engine was measured.
    if present.iter().all(|&p| p) {
        let doc = "docs/reliability.md";
        let text = std::fs::read_to_string(root.join(doc)).unwrap();
        let stale: Vec<&str> = table.lines().filter(|l| !text.contains(l)).collect();
        assert!(
            stale.is_empty(),
            "{doc} lacks these rows of the extremes table (paste target/extremes.md):\n{}",
            stale.join("\n")
        );
    }
}
