//! The table of bad scene inputs (in the manner of lumol's `tests/input`): every file in
//! `tests/bad_scenes/` is deliberately wrong in exactly one way and must be rejected by
//! `crossdem::scene::load` with a `SceneError` — never accepted, never a panic.
//!
//! Each file starts with one or more comment lines
//!
//! ```toml
//! # expect: field `contacts[0].normal.kn`
//! # expect: must be > 0 N/m
//! ```
//!
//! and the error's Display text (`{file}: field `{field}`: {message}`) must contain every one of
//! those substrings. All files are checked and every failure is reported at once.

use crossdem::error::SceneError;
use crossdem::scene::Setup;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Fewer files than this means the table lost entries (a bad glob, a moved directory).
const MIN_FILES: usize = 20;

const EXPECT: &str = "# expect:";

/// The last panic's message and location, recorded by the hook installed while checking.
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);
/// The panic hook is process-wide: tests that swap it take turns.
static HOOK_LOCK: Mutex<()> = Mutex::new(());

type Loader = fn(&Path) -> Result<Setup, SceneError>;

fn bad_scene_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes")
}

fn bad_scene_files() -> Vec<PathBuf> {
    let dir = bad_scene_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The `# expect:` substrings from the leading comment block of a file.
fn expectations(text: &str) -> Vec<String> {
    text.lines()
        .map(str::trim)
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix(EXPECT))
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// Checks one file; `Err` holds every problem found with it.
fn check(path: &Path, load: Loader) -> Result<(), Vec<String>> {
    let text = std::fs::read_to_string(path).map_err(|e| vec![format!("cannot read: {e}")])?;
    let expected = expectations(&text);
    if expected.is_empty() {
        return Err(vec![format!(
            "no `{EXPECT} <substring>` line at the top of the file"
        )]);
    }
    let result = catch_unwind(AssertUnwindSafe(|| load(path)));
    let err = match result {
        Err(_) => {
            let what = LAST_PANIC
                .lock()
                .map(|mut p| p.take())
                .unwrap_or_default()
                .unwrap_or_else(|| "(no message)".into());
            return Err(vec![format!(
                "panicked instead of returning a SceneError (never a panic): {what}"
            )]);
        }
        Ok(Ok(_)) => return Err(vec!["accepted, but it should be rejected".into()]),
        Ok(Err(e)) => e,
    };
    let shown = err.to_string();
    let mut problems = Vec::new();
    if err.field.trim().is_empty() {
        problems.push("the error names no field".to_string());
    }
    let file = path.display().to_string();
    if !shown.contains(&file) {
        problems.push(format!(
            "the message does not contain the file path `{file}`"
        ));
    }
    for e in &expected {
        if !shown.contains(e.as_str()) {
            problems.push(format!("missing expected substring `{e}`"));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        problems.push(format!("the message was: {shown}"));
        Err(problems)
    }
}

/// Checks every file and returns the failing ones with their problems.
fn check_all(files: &[PathBuf], load: Loader) -> Vec<(PathBuf, Vec<String>)> {
    let _turn = HOOK_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    // Panics are caught and reported per file with their message and location, instead of the
    // default hook printing each one in the middle of the output.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut p) = LAST_PANIC.lock() {
            *p = Some(info.to_string());
        }
    }));
    let failures = files
        .iter()
        .filter_map(|p| check(p, load).err().map(|problems| (p.clone(), problems)))
        .collect();
    std::panic::set_hook(hook);
    failures
}

#[test]
fn every_bad_scene_is_rejected_with_a_precise_message() {
    let files = bad_scene_files();
    assert!(
        files.len() >= MIN_FILES,
        "expected at least {MIN_FILES} bad scenes in {}, found {}",
        bad_scene_dir().display(),
        files.len()
    );

    let failures = check_all(&files, crossdem::scene::load);
    if !failures.is_empty() {
        let mut report = format!("{} of {} bad scenes failed:\n", failures.len(), files.len());
        for (path, problems) in &failures {
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            report.push_str(&format!("\n{name}:\n"));
            for p in problems {
                report.push_str(&format!("    {p}\n"));
            }
        }
        panic!("{report}");
    }
}

#[test]
fn expectations_are_read_from_the_leading_comments_only() {
    let text = concat!(
        "# expect: one\n",
        "#   expect: not this\n",
        "# expect:   two  \n",
        "# note\n",
        "version = 1\n",
        "# expect: three\n",
    );
    assert_eq!(expectations(text), ["one", "two"]);
}

/// A scene that passes validation: one ball above a floor, no contact at t = 0.
const VALID: &str = r#"
version = 1
name = "valid"
[time]
dt = 1e-4
duration = 0.01
[[materials]]
name = "ball"
density = 2600.0
[[materials]]
name = "wall"
[[contacts]]
between = ["ball", "wall"]
normal = { model = "linear", kn = 1e7 }
[[spheres]]
material = "ball"
radius = 0.5
position = [0.0, 0.0, 0.75]
[[planes]]
name = "floor"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"#;

/// The harness itself: a loader that panics, one that accepts and one with a vague message are
/// each reported, for every file, with the file name.
#[test]
fn the_harness_reports_panics_acceptance_and_vague_messages() {
    let files: Vec<PathBuf> = bad_scene_files().into_iter().take(3).collect();
    assert_eq!(files.len(), 3);

    let failures = check_all(&files, |_| panic!("deliberate panic"));
    assert_eq!(failures.len(), 3);
    for (path, problems) in &failures {
        assert!(files.contains(path));
        assert!(
            problems[0].contains("never a panic") && problems[0].contains("deliberate panic"),
            "{problems:?}"
        );
    }

    let accepted = check_all(&files, |p| crossdem::scene::parse(VALID, p));
    assert_eq!(accepted.len(), 3);
    assert!(accepted.iter().all(|(_, p)| p[0].contains("accepted")));

    let vague = check_all(&files, |_| {
        Err(SceneError {
            file: PathBuf::from("elsewhere.toml"),
            field: String::new(),
            message: "bad".into(),
        })
    });
    assert_eq!(vague.len(), 3);
    for (_, problems) in &vague {
        let all = problems.join("\n");
        assert!(all.contains("names no field"), "{all}");
        assert!(all.contains("does not contain the file path"), "{all}");
        assert!(all.contains("missing expected substring"), "{all}");
    }
}
