//! A seeded mutation fuzzer over every canonical case and test scene: a scene file is untrusted
//! input, so whatever a mutant holds, `scene::parse` either accepts it or refuses it with a
//! `SceneError` that names a field in one short line, and a short core run of an accepted one
//! returns (an `Err` for a diverging run is fine) without a panic.
//!
//! Each mutant is one seed of SplitMix64 (the crate's own, so no dependency and the same
//! mutants on every platform): it picks a source file, then either edits the raw text
//! (truncates it at a random character, inserts a random character) or parses it to a
//! `toml::Value`, applies 1–3 structural mutations and writes it back. A failure prints the
//! mutant's index and writes its text under `target/fuzz-scenes/`;
//! `CROSSDEM_FUZZ_ONLY=INDEX` replays one mutant, `CROSSDEM_FUZZ_MUTANTS=N` and
//! `CROSSDEM_FUZZ_SEED=S` run another set.

use crossdem::error::SceneError;
use crossdem::run::{run_core, RunOptions};
use crossdem::scene::{self, SplitMix64};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use toml::Value;

/// Mutants a default run makes; CI runs these (the issue asks for at least 2,000).
const MUTANTS: u64 = 10_000;
const SEED: u64 = 0x5CE7_E5F0_2200_0012;
/// Core runs are clamped to this many steps.
const MAX_STEPS: u64 = 20;
/// Above this many sphere-steps a mutant's core run is skipped (and counted), to bound the time.
const MAX_SPHERE_STEPS: f64 = 2e6;
/// A message longer than this is not "one short line".
const MAX_MESSAGE: usize = 600;
/// Validation slower than this, plus [`SLOW_PER_SPHERE`] for each sphere it admits, is
/// reported: a mutant must not make `check` hang. Validation builds every sphere and every
/// contact at t = 0 (the stable-step estimate assembles them), linear work: a mutated lattice
/// of 450,000 spheres validates in 0.66 s idle and 1.28 s in CI's loaded run, where the bound
/// is 2.8 s; the same mutant took 35 s while the stable-step estimate's work was unbounded,
/// which this still catches.
const SLOW: Duration = Duration::from_secs(1);
const SLOW_PER_SPHERE: Duration = Duration::from_micros(4);

/// The scene format's top-level keys: every field path starts with one.
const TOP_LEVEL_KEYS: &[&str] = &[
    "version",
    "name",
    "description",
    "gravity",
    "time",
    "conventions",
    "materials",
    "contacts",
    "spheres",
    "grids",
    "planes",
    "output",
    "checks",
    "summary",
    "tolerances",
    "specimen",
    "servo",
    "ensemble",
    "stages",
    "packing",
    "integrator",
];

static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

fn sources() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["cases", "tests/scenes"] {
        let mut here: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .unwrap_or_else(|e| panic!("{dir}: {e}"))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        here.sort();
        files.extend(here);
    }
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect()
}

/// Strings a mutation writes: hostile names, the empty string, a long one.
fn hostile_string(rng: &mut SplitMix64) -> String {
    let pick = [
        "x' if __import__('os').system('touch F') else 'x",
        "floor\nshell touch F\n#",
        "../../ESCAPED",
        "/tmp/ESCAPED",
        "",
        "9lives",
        "a\"b\\c",
        "\u{202e}evil",
        "ball",
        "wall",
        "floor",
        "yade",
        "analytic",
    ];
    match rng.next_u64() % 16 {
        0 => "x".repeat(10_000),
        1 => "a".repeat(65),
        k => pick[k as usize % pick.len()].to_string(),
    }
}

fn number(rng: &mut SplitMix64) -> Value {
    match rng.next_u64() % 18 {
        0 => Value::Integer(0),
        1 => Value::Integer(-1),
        2 => Value::Float(-0.0),
        3 => Value::Float(1e308),
        4 => Value::Float(-1e308),
        5 => Value::Float(1e-308),
        6 => Value::Float(f64::NAN),
        7 => Value::Float(f64::INFINITY),
        8 => Value::Float(f64::NEG_INFINITY),
        9 => Value::Integer(i64::MAX),
        10 => Value::Integer(i64::MIN),
        11 => Value::Integer(1 << 53),
        12 => Value::Integer(1 << 32),
        13 => Value::Integer(1_000_000_000),
        14 => Value::String("1".into()),
        // Large but accepted as a grid count: 1000 × 10 × 10 spheres, the skipped-big runs.
        15 => Value::Integer(1000),
        16 => Value::Float(0.5),
        _ => Value::Integer(2),
    }
}

/// A value of a random kind, for changing an element's type or adding a key.
fn any_value(rng: &mut SplitMix64) -> Value {
    match rng.next_u64() % 6 {
        0 => number(rng),
        1 => Value::String(hostile_string(rng)),
        2 => Value::Boolean(true),
        3 => Value::Array(vec![Value::Integer(1), Value::String("junk".into())]),
        4 => {
            let mut t = toml::map::Map::new();
            t.insert("x".into(), Value::Integer(1));
            Value::Table(t)
        }
        _ => Value::Array(Vec::new()),
    }
}

/// Every node's path from the root, as indices into tables (by sorted key position) and arrays.
fn paths(v: &Value, here: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    out.push(here.clone());
    let children: Vec<&Value> = match v {
        Value::Table(t) => t.values().collect(),
        Value::Array(a) => a.iter().collect(),
        _ => return,
    };
    for (i, c) in children.into_iter().enumerate() {
        here.push(i);
        paths(c, here, out);
        here.pop();
    }
}

fn node<'a>(v: &'a mut Value, path: &[usize]) -> &'a mut Value {
    let Some((&first, rest)) = path.split_first() else {
        return v;
    };
    let child = match v {
        Value::Table(t) => {
            let key = t.keys().nth(first).cloned().expect("path");
            t.get_mut(&key).expect("path")
        }
        Value::Array(a) => &mut a[first],
        _ => unreachable!("paths only go through tables and arrays"),
    };
    node(child, rest)
}

/// One structural mutation of a random node; returns what it did, for the failure report.
fn mutate(doc: &mut Value, rng: &mut SplitMix64) -> String {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let path = all[(rng.next_u64() % all.len() as u64) as usize].clone();
    let target = node(doc, &path);
    let what = match target {
        Value::Integer(_) | Value::Float(_) if rng.next_u64().is_multiple_of(3) => {
            // Scaled rather than replaced: a plausible value pushed far, which validation is
            // likelier to accept and the core then has to survive.
            let v = target.as_float().or(target.as_integer().map(|i| i as f64));
            let k = (rng.next_u64() % 13) as i32 - 6;
            let sign = if rng.next_u64().is_multiple_of(4) {
                -1.0
            } else {
                1.0
            };
            *target = Value::Float(sign * v.unwrap_or(1.0) * 10f64.powi(k * 3));
            "number: scale"
        }
        Value::Integer(_) | Value::Float(_) => {
            *target = number(rng);
            "number"
        }
        Value::String(_) => {
            *target = if rng.next_u64().is_multiple_of(8) {
                number(rng)
            } else {
                Value::String(hostile_string(rng))
            };
            "string"
        }
        Value::Boolean(b) => {
            *b = !*b;
            "boolean"
        }
        Value::Datetime(_) => {
            *target = any_value(rng);
            "datetime"
        }
        Value::Array(a) => match rng.next_u64() % 6 {
            0 if !a.is_empty() => {
                let i = (rng.next_u64() % a.len() as u64) as usize;
                a.remove(i);
                "array: drop an element"
            }
            1 if !a.is_empty() => {
                // Duplicates an array-of-tables entry too (a second sphere, material, stage).
                let i = (rng.next_u64() % a.len() as u64) as usize;
                let e = a[i].clone();
                a.insert(i, e);
                "array: duplicate an element"
            }
            2 if !a.is_empty() => {
                let i = (rng.next_u64() % a.len() as u64) as usize;
                a[i] = any_value(rng);
                "array: change an element's type"
            }
            3 => {
                a.clear();
                "array: empty it"
            }
            _ => {
                let e = match a.last() {
                    Some(last) if rng.next_u64().is_multiple_of(2) => last.clone(),
                    _ => any_value(rng),
                };
                a.push(e);
                "array: add an element"
            }
        },
        Value::Table(t) => match rng.next_u64() % 3 {
            0 if !t.is_empty() => {
                let k = (rng.next_u64() % t.len() as u64) as usize;
                let key = t.keys().nth(k).cloned().expect("key");
                t.remove(&key);
                "table: delete a key"
            }
            1 => {
                t.insert("fuzz_unknown".into(), any_value(rng));
                "table: add an unknown key"
            }
            _ if !t.is_empty() => {
                let k = (rng.next_u64() % t.len() as u64) as usize;
                let key = t.keys().nth(k).cloned().expect("key");
                t.insert(key, any_value(rng));
                "table: replace a value"
            }
            _ => "table: nothing",
        },
    };
    format!("{what} at {path:?}")
}

/// Raw text edits: what a structural mutation cannot write (broken syntax, a cut file).
fn mutate_text(text: &str, rng: &mut SplitMix64) -> (String, String) {
    let at = |rng: &mut SplitMix64| {
        let mut i = (rng.next_u64() % (text.len() as u64 + 1)) as usize;
        while !text.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    if rng.next_u64().is_multiple_of(2) {
        let i = at(rng);
        (text[..i].to_string(), format!("text: truncate at byte {i}"))
    } else {
        let i = at(rng);
        let c = match rng.next_u64() % 4 {
            // A random ASCII byte, control characters included.
            0 | 1 => char::from((rng.next_u64() % 128) as u8),
            2 => ['"', '\'', '[', ']', '{', '}', '=', '\n', '#', '\\', '.']
                [(rng.next_u64() % 11) as usize],
            _ => char::from_u32((rng.next_u64() % 0x11_0000) as u32).unwrap_or('\u{fffd}'),
        };
        let mut t = text.to_string();
        t.insert(i, c);
        (t, format!("text: insert {c:?} at byte {i}"))
    }
}

/// The mutant of index `i`: its source, its text and what was done to it.
fn mutant(seed: u64, i: u64, sources: &[(PathBuf, String)]) -> (usize, String, Vec<String>) {
    let mut rng = SplitMix64::new(seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let src = (rng.next_u64() % sources.len() as u64) as usize;
    let text = &sources[src].1;
    if rng.next_u64().is_multiple_of(5) {
        let (t, what) = mutate_text(text, &mut rng);
        return (src, t, vec![what]);
    }
    let mut doc: Value = toml::from_str(text).expect("the sources parse");
    let n = 1 + rng.next_u64() % 3;
    let done = (0..n).map(|_| mutate(&mut doc, &mut rng)).collect();
    let out = toml::to_string(&doc).expect("a toml::Value serializes");
    (src, out, done)
}

/// What is wrong with a refusal, if anything.
fn bad_refusal(e: &SceneError, scene: &Path) -> Option<String> {
    let shown = e.to_string();
    if e.field.trim().is_empty() {
        return Some("names no field".into());
    }
    if e.message.trim().is_empty() {
        return Some("empty message".into());
    }
    if ["(top level)", "(file)"].contains(&e.field.as_str()) {
        if !e.message.contains("(line ") {
            return Some("a top-level error without a line number".into());
        }
    } else if e.file != scene {
        // A file the scene names (its packing): its own fields are its lines.
        if !e.field.starts_with("line ") {
            return Some(format!(
                "field `{}` is not a line of {}",
                e.field,
                e.file.display()
            ));
        }
    } else {
        let first = e.field.split(['.', '[', ' ']).next().unwrap_or("");
        // An unknown top-level key is its own field (serde_path_to_error's path).
        let unknown = e.message.starts_with("unknown field `");
        if !TOP_LEVEL_KEYS.contains(&first) && !unknown {
            return Some(format!("field `{}` is not a path into the scene", e.field));
        }
    }
    if shown.contains(['\n', '\r']) {
        return Some("not one line".into());
    }
    // The field and the message; the file's path is the user's, however long.
    let len = e.field.chars().count() + e.message.chars().count();
    if len >= MAX_MESSAGE {
        return Some(format!("{len} characters long"));
    }
    None
}

#[derive(Default, Debug)]
struct Counts {
    mutants: u64,
    refused: u64,
    accepted: u64,
    core_runs: u64,
    run_errors: u64,
    skipped_big: u64,
    panics: u64,
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|s| s.trim().parse().ok())
}

#[test]
fn mutated_scenes_are_refused_clearly_or_run_without_panic() {
    let sources = sources();
    assert!(sources.len() >= 20, "{} sources", sources.len());
    let seed = env_u64("CROSSDEM_FUZZ_SEED").unwrap_or(SEED);
    let indices: Vec<u64> = match env_u64("CROSSDEM_FUZZ_ONLY") {
        Some(i) => vec![i],
        None => (0..env_u64("CROSSDEM_FUZZ_MUTANTS").unwrap_or(MUTANTS)).collect(),
    };
    let fail_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-scenes");
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut p) = LAST_PANIC.lock() {
            *p = Some(info.to_string());
        }
    }));
    let opts = RunOptions {
        threads: Some(1),
        ..Default::default()
    };
    let start = Instant::now();
    let mut c = Counts::default();
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, 0u64);
    for &i in &indices {
        let (src, text, done) = mutant(seed, i, &sources);
        c.mutants += 1;
        let mut fail = |what: String| {
            let _ = std::fs::create_dir_all(&fail_dir);
            let file = fail_dir.join(format!("mutant-{i}.toml"));
            let _ = std::fs::write(&file, &text);
            failures.push(format!(
                "mutant {i} of {} ({}): {what}\n    text: {}",
                sources[src].0.display(),
                done.join("; "),
                file.display()
            ));
        };
        // Beside its source, so that the paths a scene names (a packing) resolve as they do
        // for the source; under its own name, which every refusal of the scene carries.
        let here = sources[src].0.with_file_name("fuzz.toml");
        let t0 = Instant::now();
        let parsed = catch_unwind(AssertUnwindSafe(|| scene::parse(&text, &here)));
        let took = t0.elapsed();
        if took > slowest.0 {
            slowest = (took, i);
        }
        let spheres = match &parsed {
            Ok(Ok(setup)) => setup.spheres.len() as u32,
            _ => 0,
        };
        let slow = SLOW + SLOW_PER_SPHERE * spheres;
        if took > slow {
            // Timed again before it counts: a loaded machine can stall one run.
            let t1 = Instant::now();
            let _ = catch_unwind(AssertUnwindSafe(|| scene::parse(&text, &here)));
            if t1.elapsed() > slow {
                fail(format!("validation took {took:?}, then {:?}", t1.elapsed()));
            }
        }
        let mut setup = match parsed {
            Err(_) => {
                c.panics += 1;
                let m = LAST_PANIC.lock().unwrap().take().unwrap_or_default();
                fail(format!("validation panicked: {m}"));
                continue;
            }
            Ok(Err(e)) => {
                c.refused += 1;
                if let Some(why) = bad_refusal(&e, &here) {
                    let shown: String = e.to_string().chars().take(300).collect();
                    fail(format!("refusal {why}: {shown:?}"));
                }
                continue;
            }
            Ok(Ok(s)) => s,
        };
        c.accepted += 1;
        setup.steps = setup.steps.min(MAX_STEPS);
        if setup.spheres.len() as f64 * setup.steps as f64 > MAX_SPHERE_STEPS {
            c.skipped_big += 1;
            continue;
        }
        c.core_runs += 1;
        match catch_unwind(AssertUnwindSafe(|| run_core(&setup, &opts))) {
            Err(_) => {
                c.panics += 1;
                let m = LAST_PANIC.lock().unwrap().take().unwrap_or_default();
                fail(format!("the core run panicked: {m}"));
            }
            Ok(Err(_)) => c.run_errors += 1,
            Ok(Ok(_)) => {}
        }
    }
    let _ = std::panic::take_hook();
    println!(
        "mutants {}, refused {}, accepted {}, core runs {}, run errors {}, skipped-big {}, \
         panics {} ({:.1} s; slowest validation {:?}, mutant {})",
        c.mutants,
        c.refused,
        c.accepted,
        c.core_runs,
        c.run_errors,
        c.skipped_big,
        c.panics,
        start.elapsed().as_secs_f64(),
        slowest.0,
        slowest.1
    );
    assert!(
        failures.is_empty(),
        "{} of {} mutants failed:\n{}",
        failures.len(),
        c.mutants,
        failures.join("\n")
    );
    assert_eq!(c.panics, 0);
    if indices.len() as u64 == MUTANTS {
        // A fuzzer that refuses or accepts everything tests nothing.
        assert!(
            c.accepted > c.mutants / 20 && c.refused > c.mutants / 4,
            "{c:?}"
        );
    }
}
