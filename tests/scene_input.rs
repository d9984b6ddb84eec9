//! Scene files as untrusted input, for what the table in `tests/bad_scenes/` cannot hold: files
//! too large or endless, bytes that are not text, values too long to keep in a file, and the
//! shape of every message (one line, bounded, naming the file and a field).

use crossdem::error::SceneError;
use crossdem::scene::{self, MAX_SCENE_BYTES};
use std::path::Path;
use std::time::{Duration, Instant};

/// A valid scene; tests replace one part of it.
const VALID: &str = r#"version = 1
name = "valid"
description = "one ball above a floor"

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
name = "ball"
material = "ball"
radius = 0.5
position = [0.0, 0.0, 0.75]

[[planes]]
name = "floor"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"#;

fn refused(text: &str) -> SceneError {
    let e = scene::parse(text, Path::new("x.toml")).expect_err("should be refused");
    let shown = e.to_string();
    assert!(!shown.contains('\n'), "not one line: {shown}");
    assert!(shown.len() < 600, "{} characters: {shown}", shown.len());
    assert!(!e.field.is_empty() && !e.message.is_empty(), "{shown}");
    e
}

fn with(old: &str, new: &str) -> String {
    assert!(VALID.contains(old), "{old}");
    VALID.replacen(old, new, 1)
}

#[test]
fn the_base_scene_is_valid() {
    scene::parse(VALID, Path::new("x.toml")).unwrap();
}

#[test]
fn an_endless_file_is_refused_within_a_second() {
    let start = Instant::now();
    let e = scene::load(Path::new("/dev/zero")).unwrap_err();
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(e.field, "(file)");
    assert!(e.message.contains("larger than the limit of 4 MiB"), "{e}");
    assert!(e.message.contains(&MAX_SCENE_BYTES.to_string()), "{e}");
}

#[test]
fn a_file_over_the_limit_is_refused_and_one_at_the_limit_is_read() {
    let dir = tempfile::tempdir().unwrap();
    // Padded with a comment to exactly the limit: read, parsed and valid.
    let pad = MAX_SCENE_BYTES as usize - VALID.len() - 2;
    let at_limit = format!("{VALID}#{}\n", "x".repeat(pad));
    assert_eq!(at_limit.len() as u64, MAX_SCENE_BYTES);
    let p = dir.path().join("at-limit.toml");
    std::fs::write(&p, &at_limit).unwrap();
    scene::load(&p).unwrap();
    let p = dir.path().join("over.toml");
    std::fs::write(&p, format!("{at_limit} ")).unwrap();
    let e = scene::load(&p).unwrap_err();
    assert!(e.message.contains("larger than the limit"), "{e}");
}

#[test]
fn bytes_that_are_not_utf8_are_refused_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("latin1.toml");
    let mut bytes = VALID.as_bytes().to_vec();
    let at = VALID.find("one ball").unwrap();
    bytes[at] = 0xE9;
    std::fs::write(&p, bytes).unwrap();
    let e = scene::load(&p).unwrap_err();
    assert_eq!(e.field, "(file)");
    assert!(
        e.message.contains("not UTF-8") && e.message.contains("(line 3)"),
        "{e}"
    );
}

#[test]
fn a_missing_file_names_the_file() {
    let e = scene::load(Path::new("/nonexistent/x.toml")).unwrap_err();
    assert!(e
        .to_string()
        .starts_with("/nonexistent/x.toml: field `(file)`: cannot read"));
}

#[test]
fn a_very_long_value_is_shown_cut() {
    let long = "n".repeat(200_000);
    let e = refused(&with("name = \"valid\"", &format!("name = \"{long}\"")));
    assert_eq!(e.field, "name");
    assert!(
        e.message.contains("(200000 characters) is not a name"),
        "{e}"
    );
    // Also in serde's own messages: an unknown key, a string where a number belongs.
    let e = refused(&with("[time]", &format!("{long} = 1\n[time]")));
    assert!(e.message.contains("(200000 characters)"), "{e}");
    assert!(e.message.contains("expected one of `version`"), "{e}");
    let e = refused(&with("radius = 0.5", &format!("radius = \"{long}\"")));
    assert_eq!(e.field, "spheres[0].radius");
    assert!(e.message.contains("(200000 characters)"), "{e}");
    let e = refused(&with(
        "material = \"ball\"",
        &format!("material = \"{long}\""),
    ));
    assert!(e.message.contains("unknown material `nnnn"), "{e}");
}

#[test]
fn control_characters_in_values_are_escaped() {
    let e = refused(&with("[time]", "\"a\\nb\\u001b[31m\" = 1\n[time]"));
    assert!(e.message.contains("a\\nb\\u{1b}[31m"), "{e}");
    let e = refused(&with(
        "material = \"ball\"\nradius",
        "material = \"b\\ral\\tl\"\nradius",
    ));
    assert!(e.message.contains("`b\\ral\\tl`"), "{e}");
}

#[test]
fn a_file_ending_after_the_equals_sign_says_so() {
    let e = refused(&format!("{VALID}description = "));
    // The parser gives no path; the key is read off the line, under its table.
    assert!(e.field.ends_with("description"), "{e}");
    assert!(e.message.contains("the file ends where a value"), "{e}");
    assert!(e.message.contains("(line 31)"), "{e}");
    // Cut in the middle of a line, the message quotes the line.
    let e = refused(&with("duration = 0.01", "duration = = 0.01"));
    assert!(!e.message.trim().is_empty(), "{e}");
    assert!(e.message.contains("(line 7)"), "{e}");
}

#[test]
fn a_multi_line_parser_message_becomes_one_line() {
    let e = refused(&with("[time]", "[time"));
    assert!(e.message.contains("invalid table header; expected"), "{e}");
}

#[test]
fn integers_are_numbers_in_vectors() {
    let s = scene::parse(
        &with("position = [0.0, 0.0, 0.75]", "position = [0, 0, 1]"),
        Path::new("x.toml"),
    )
    .unwrap();
    assert_eq!(s.spheres[0].position.z, 1.0);
}

/// The observed case: trailing elements of every type after three good ones.
#[test]
fn trailing_elements_are_refused() {
    let e = refused(&with(
        "position = [0.0, 0.0, 0.75]",
        "position = [0, 0, 0.75, nan, \"junk\", {x = 1}]",
    ));
    assert_eq!(e.field, "spheres[0].position");
    assert!(e.message.contains("found 6 elements"), "{e}");
}

#[test]
fn a_grid_past_the_memory_limit_is_refused_before_it_is_generated() {
    let grid = |n: usize| {
        format!(
            "[[grids]]\nmaterial = \"ball\"\norigin = [0, 0, 2]\ncounts = [{n}, {n}, {n}]\n\
             spacing = 1.0\nradius_min = 0.1\nradius_max = 0.2\nseed = 1\n"
        )
    };
    // 1e9 spheres, the issue's abort: refused at once, with the estimate and the knob.
    let start = Instant::now();
    let e = refused(&format!("{VALID}\n{}", grid(1000)));
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(e.field, "grids[0].counts");
    assert!(
        e.message.contains("1000 × 1000 × 1000 spheres is too many")
            && e.message.contains("--max-memory")
            && e.message.contains("5.500 TB"),
        "{e}"
    );
    // A limit raised on the command line lets a larger grid through; the default refuses it.
    let rule =
        "[[contacts]]\nbetween = [\"ball\", \"ball\"]\nnormal = { model = \"linear\", kn = 1e7 }\n";
    let text = format!("{VALID}\n{rule}\n{}", grid(50));
    let path = Path::new("big.toml");
    if let Err(e) = scene::parse(&text, path) {
        panic!("{e}");
    }
    let tight = crossdem::resources::Limits {
        memory: 1_000_000,
        ..Default::default()
    };
    let e = scene::parse_with(&text, path, &tight).unwrap_err();
    assert!(e.message.contains("above the limit of 1.000 MB"), "{e}");
}
