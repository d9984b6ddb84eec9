//! `crossdem bench` with the plain scripts of `benches/plain/` (issue 15): the built-in copies
//! match the files, and a tiny bench of `lattice` times each plain script beside the
//! generated one and reports the overhead rows. This checks the reporting and that the plain
//! scripts run and model the same scene, never a speed: 20 steps are start-up alone.

use crossdem::adapters::{liggghts, yade, AdapterOptions};
use crossdem::bench::PLAIN;
use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_built_in_plain_files_are_those_in_benches_plain() {
    let dir = root().join("benches/plain");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut built_in = Vec::new();
    for p in PLAIN {
        assert!(
            crossdem::cases::BENCHMARKS.iter().any(|c| c.name == p.case),
            "benches/plain/{}.*: no benchmark case of that name",
            p.case
        );
        for (text, ext) in [(p.yade, "py"), (p.liggghts, "in")] {
            if let Some(text) = text {
                let name = format!("{}.{ext}", p.case);
                let file = std::fs::read_to_string(dir.join(&name)).unwrap();
                assert_eq!(text, file, "the built-in copy of {name} is stale: rebuild");
                built_in.push(name);
            }
        }
    }
    built_in.sort();
    assert_eq!(
        on_disk, built_in,
        "every file in benches/plain/ must be in crossdem::bench::PLAIN and the reverse"
    );
}

/// The engines present here; in CI both must be (a missing one fails instead of skipping).
fn engines_here() -> Vec<&'static str> {
    let ci = std::env::var_os("CI").is_some();
    let opts = AdapterOptions::from_env();
    let mut found = Vec::new();
    match yade::locate(yade::Precision::Double, &opts) {
        Ok(_) => found.push("yade"),
        Err(e) => {
            assert!(!ci, "CI must have YADE: {e}");
            eprintln!("!!! YADE NOT FOUND: its plain script is not benched here ({e})");
        }
    }
    match liggghts::locate(&opts).and_then(|_| liggghts::mpirun().map(|_| ())) {
        Ok(()) => found.push("liggghts"),
        Err(e) => {
            assert!(!ci, "CI must have LIGGGHTS and mpirun: {e}");
            eprintln!("!!! LIGGGHTS OR MPIRUN NOT FOUND: its plain deck is not benched here ({e})");
        }
    }
    found
}

/// The number after `label` in `line` (`kinetic energy 8.83 J`).
fn number_after(line: &str, label: &str) -> f64 {
    let rest = &line[line
        .find(label)
        .unwrap_or_else(|| panic!("no `{label}` in {line}"))
        + label.len()..];
    rest.split_whitespace()
        .next()
        .and_then(|w| w.trim_end_matches(',').parse().ok())
        .unwrap_or_else(|| panic!("no number after `{label}` in {line}"))
}

#[test]
fn bench_times_the_plain_scripts_beside_the_generated_ones() {
    let engines = engines_here();
    if engines.is_empty() {
        eprintln!("!!! NEITHER YADE NOR LIGGGHTS FOUND: the plain-script bench test ran nothing");
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args(["bench", "lattice", "--steps", "20", "--engines"])
        .arg(engines.join(","))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "bench failed");
    assert!(
        !stdout.contains("failed"),
        "an engine run or a plain script failed:\n{stdout}"
    );
    assert!(stdout.contains("overhead of the generated files over a plain user script"));
    assert!(stdout.contains("whole process each (start-up, set-up and the run), the same 20 steps"));
    let lines: Vec<&str> = stdout.lines().collect();
    // The first table: LIGGGHTS' own loop time beside its whole process, read from its log.
    let table_end = lines
        .iter()
        .position(|l| l.starts_with("overhead of the generated files"))
        .unwrap();
    for workers in [1, 2] {
        let lead = format!(
            "liggghts   {workers:>2} {:<7}",
            crossdem::bench::unit("liggghts", workers)
        );
        if !engines.contains(&"liggghts") {
            break;
        }
        let row = lines[..table_end]
            .iter()
            .find(|l| l.starts_with(&lead))
            .unwrap_or_else(|| panic!("no row `{lead}`"));
        let cells: Vec<&str> = row[lead.len()..].split_whitespace().collect();
        let (wall, looped): (f64, f64) = (cells[0].parse().unwrap(), cells[3].parse().unwrap());
        // Printed to 0.01 s: 20 steps of the loop take less than the start-up alone.
        assert!(looped >= 0.0 && looped < wall, "{row}");
        assert!(cells[4] == "-" || cells[4].parse::<f64>().is_ok(), "{row}");
    }
    if engines.contains(&"yade") {
        // YADE reports no loop time of its own.
        let lead = "yade        1 thread  ";
        let row = lines[..table_end]
            .iter()
            .find(|l| l.starts_with(lead))
            .unwrap_or_else(|| panic!("no row `{lead}`"));
        let cells: Vec<&str> = row[lead.len()..].split_whitespace().collect();
        assert_eq!(cells[3..], ["-", "-"], "{row}");
    }
    for engine in &engines {
        let (file, bound) = match *engine {
            "yade" => ("benches/plain/lattice.py", "1.5"),
            _ => ("benches/plain/lattice.in", "1.2"),
        };
        assert!(stdout.contains(file), "{file} not named");
        for workers in [1, 2] {
            let unit = crossdem::bench::unit(engine, workers);
            // engine, workers, generated [s], plain [s], ratio, then the verdict on the bound.
            let lead = format!("{engine:<10} {workers:>2} {unit:<7}");
            let row = lines
                .iter()
                .find(|l| l.starts_with(&lead) && (l.contains("pass:") || l.contains("FAIL:")))
                .unwrap_or_else(|| panic!("no overhead row `{lead}`"));
            let cells: Vec<&str> = row[lead.len()..].split_whitespace().collect();
            let (g, p, ratio): (f64, f64, f64) = (
                cells[0].parse().unwrap(),
                cells[1].parse().unwrap(),
                cells[2].parse().unwrap(),
            );
            assert!(g > 0.0 && p > 0.0, "{row}");
            // Times and ratio printed to 0.01, the ratio of the unrounded times.
            let rounding = 0.005 * (1.0 + g / p) / p + 0.005 + 1e-9;
            assert!((ratio - g / p).abs() <= rounding, "{row}");
            // The verdict, `pass: R ≤ B` or `FAIL: R > B` (R rounded, so only within 0.005 of
            // B may the printed R seem to disagree), then the CPU times `G / P = R`.
            let b: f64 = bound.parse().unwrap();
            let pass = cells[3] == "pass:";
            assert_eq!(
                [cells[3], cells[4], cells[5], cells[6]],
                [
                    if pass { "pass:" } else { "FAIL:" },
                    cells[2],
                    if pass { "≤" } else { ">" },
                    bound
                ],
                "{row}"
            );
            assert!(
                if pass {
                    ratio <= b + 0.005
                } else {
                    ratio >= b - 0.005
                },
                "{row}"
            );
            let (gc, pc, cr): (f64, f64, f64) = (
                cells[7].parse().unwrap(),
                cells[9].parse().unwrap(),
                cells[11].parse().unwrap(),
            );
            assert!(gc > 0.0 && pc > 0.0, "{row}");
            assert_eq!([cells[8], cells[10]], ["/", "="], "{row}");
            let rounding = 0.005 * (1.0 + gc / pc) / pc + 0.005 + 1e-9;
            assert!((cr - gc / pc).abs() <= rounding, "{row}");
        }
        // The plain run reached its end and reported the same scene as the generated one.
        let said = |kind: &str| {
            let lead = format!("  {engine:<10} {kind:<10} ");
            lines
                .iter()
                .find_map(|l| l.strip_prefix(&lead))
                .unwrap_or_else(|| panic!("no `{kind}` line of {engine}"))
        };
        let (generated, plain) = (said("generated"), said("plain"));
        assert!(plain.starts_with("done: 20 steps, "), "{plain}");
        let ek = |l: &str| number_after(l, "kinetic energy ");
        let (fg, fp) = (
            number_after(generated, "floor.fn "),
            number_after(plain, "floor force "),
        );
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        if *engine == "liggghts" {
            // The same algorithm from the same state: only round-off (measured 4e-16 and 7e-12,
            // the plain deck's floor force being a difference of two large sums).
            assert!(
                rel(ek(plain), ek(generated)) < 1e-9,
                "{plain} | {generated}"
            );
            assert!(rel(fp, fg) < 1e-9, "{plain} | {generated}");
        } else {
            // YADE's plain script starts at rest at t = −dt/2 and reports half-step velocities
            // and the previous step's force: measured 4e-6 in the kinetic energy and 5 % in the
            // floor force at step 20, where that force rises steeply.
            assert!(
                rel(ek(plain), ek(generated)) < 1e-4,
                "{plain} | {generated}"
            );
            assert!(rel(fp, fg) < 0.1, "{plain} | {generated}");
        }
    }
}

/// A run that failed (here an engine that is not there) is a row that says so, the others are
/// still timed, and the exit code is 2: a script timing an engine does not read the run as done.
#[test]
fn a_failed_run_is_shown_and_exits_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args([
            "bench",
            "drop-elastic",
            "--steps",
            "20",
            "--engines",
            "crossdem,yade",
        ])
        .env("CROSSDEM_YADE_PYTHON", "/nonexistent/python3")
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(2), "{stdout}{stderr}");
    assert!(stdout.contains("crossdem    1 thread  "), "{stdout}");
    assert!(
        stdout.contains("yade        1 thread  failed: yade not found"),
        "{stdout}"
    );
    assert!(
        stderr.contains("bench drop-elastic: 2 of 4 runs failed; the table times the others")
            && stderr.contains("(the first: yade on 1 thread: yade not found"),
        "{stderr}"
    );
}

/// `--repeat N` runs N rounds and says so; each row gets its wall times' range. Out of range,
/// it is a usage error naming the flag and what it allows.
#[test]
fn bench_repeat_runs_rounds() {
    let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args([
            "bench",
            "lattice",
            "--steps",
            "20",
            "--engines",
            "crossdem",
            "--repeat",
            "2",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("every configuration run 2 times, in 2 rounds"),
        "{stdout}"
    );
    for lead in ["crossdem    1 thread  ", "crossdem    2 threads "] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(lead))
            .unwrap_or_else(|| panic!("no `{lead}` in {stdout}"));
        let range = row.split_whitespace().last().unwrap();
        let (lo, hi) = range.split_once('–').unwrap_or_else(|| panic!("{row}"));
        let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
        assert!(0.0 <= lo && lo <= hi, "{row}");
    }
    for bad in ["0", "101"] {
        let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
            .args(["bench", "lattice", "--repeat", bad])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(&format!("--repeat: must be 1 to 100, got {bad}")),
            "{stderr}"
        );
    }
}
