//! The engine-neutral scene: a TOML file ([`format`]) validated into a [`Setup`] that every
//! engine consumes. Validation happens before any step runs; each error names the file, the
//! field (a dotted path as in the TOML) and the allowed range.

pub mod bodies;
mod checker;
pub mod columns;
pub mod format;
mod grid;
mod hertz;
pub mod packing;
pub mod precision;
pub mod resolve;
pub mod setup;
pub mod stability;
mod strict;
mod text;
pub mod tolerance;
mod validate;

pub use format::{
    Conventions, Field, HistoryAtStep0, HistoryUpdate, Integrator, MindlinSpring, OnViolation,
    RestitutionRule, RollingHistory, SceneFile, TouchAtZero, WallRollingSpin, WallTorqueArm,
};
pub use grid::SplitMix64;
pub use setup::{
    Body, Material, MaterialPair, Plane, ResolvedSummary, Setup, Specimen, Sphere, Stage,
    Thresholds, Track, WallControl,
};
pub use text::{check_name, shown, Num, NAME_PATTERN};
pub use tolerance::{Criterion, Subject, Tolerance};
pub use validate::CRITICAL_STEP_SAFETY_NOTE;

use crate::error::SceneError;
use std::io::Read;
use std::path::Path;

/// Largest scene file read, in bytes. The largest canonical case is a few kB; the limit keeps
/// `check /dev/zero` (or a multi-gigabyte file given by mistake) from reading without end.
pub const MAX_SCENE_BYTES: u64 = 4 * 1024 * 1024;

/// Reads, parses and validates a scene file.
pub fn load(path: &Path) -> Result<Setup, SceneError> {
    load_with(path, &crate::resources::Limits::default())
}

/// [`load`] with the memory and disk limits a run is held to (`--max-memory`, `--max-disk`).
pub fn load_with(path: &Path, limits: &crate::resources::Limits) -> Result<Setup, SceneError> {
    let text = read_bounded(path)?;
    parse_with(&text, path, limits)
}

/// Reads and parses a scene file without validating it: what `converge` and `diff` derive
/// their variant scenes from (a [`Setup`] keeps only what validation resolved).
pub fn load_file(path: &Path) -> Result<SceneFile, SceneError> {
    let text = read_bounded(path)?;
    parse_file(&text, path)
}

/// The file's text, at most [`MAX_SCENE_BYTES`] of it: one byte more is read through
/// `Read::take` to tell a file of exactly the limit from a longer one, never more.
fn read_bounded(path: &Path) -> Result<String, SceneError> {
    let err = |message: String| SceneError {
        file: path.to_path_buf(),
        field: "(file)".into(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let mut bytes = Vec::new();
    file.take(MAX_SCENE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| err(format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_SCENE_BYTES {
        return Err(err(format!(
            "larger than the limit of {} MiB ({MAX_SCENE_BYTES} bytes) for a scene file",
            MAX_SCENE_BYTES >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        err(format!(
            "not UTF-8 text: invalid byte at offset {at} (line {line}); a scene is a TOML file"
        ))
    })
}

/// Parses and validates scene text; `path` is only used in messages.
pub fn parse(text: &str, path: &Path) -> Result<Setup, SceneError> {
    parse_with(text, path, &crate::resources::Limits::default())
}

/// [`parse`] with the limits a run is held to.
pub fn parse_with(
    text: &str,
    path: &Path,
    limits: &crate::resources::Limits,
) -> Result<Setup, SceneError> {
    let file = parse_file(text, path)?;
    validate::validate(file, path, limits)
}

/// Validates an already parsed (possibly programmatically modified) scene.
pub fn validate(file: SceneFile, path: &Path) -> Result<Setup, SceneError> {
    validate::validate(file, path, &crate::resources::Limits::default())
}

/// serde names the Rust type it wanted (`expected usize`); a scene's author is told the
/// range of values the field takes instead.
fn plain_types(message: &str) -> String {
    const PLAIN: [(&str, &str); 4] = [
        ("usize", "a whole number ≥ 0"),
        ("u64", "a whole number from 0 to 18446744073709551615"),
        ("u32", "a whole number from 0 to 4294967295"),
        ("f64", "a number"),
    ];
    for (rust, plain) in PLAIN {
        if let Some(head) = message.strip_suffix(&format!("expected {rust}")) {
            return format!("{head}expected {plain}");
        }
    }
    message.to_string()
}

/// Parses without validating (used by generators that need the raw structure).
pub fn parse_file(text: &str, path: &Path) -> Result<SceneFile, SceneError> {
    let de = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        let span = inner.span();
        let at = span.as_ref().map(|s| s.start);
        let line_of = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
        let location = span
            .clone()
            .map(|s| format!(" (line {})", line_of(s.start)))
            .unwrap_or_default();
        let mut message = plain_types(&text::one_line(inner.message()));
        if message.is_empty() {
            // toml 0.8 says nothing for some syntax errors (a file ending in `key = `); its
            // Display has only the position, which `location` already gives.
            message = match span {
                Some(s) if text[s.start.min(text.len())..].trim().is_empty() => {
                    "invalid TOML: the file ends where a value or key is expected".into()
                }
                Some(s) => {
                    let at = s.start.min(text.len());
                    let start = text[..at].rfind('\n').map_or(0, |k| k + 1);
                    let column = text[start..at].chars().count() + 1;
                    let line = text[start..].lines().next().unwrap_or("");
                    format!("invalid TOML at column {column} of {}", text::shown(line))
                }
                None => "invalid TOML".into(),
            };
        }
        let top = field == "." || field.is_empty();
        // A missing key is named by serde at the table that lacks it, with that table's span:
        // the field is the table's path and the key, never what the table's first line holds.
        let missing = inner
            .message()
            .strip_prefix("missing field `")
            .and_then(|rest| rest.split_once('`'))
            .map(|(key, _)| key.to_string());
        let location = if missing.is_some() {
            String::new()
        } else {
            location
        };
        if missing.is_some() {
            // serde's span is the table's: at the top level that is the whole file.
            message = if top {
                "required, but missing".into()
            } else {
                format!(
                    "required, but missing (in the table at line {})",
                    line_of(at.unwrap_or(0))
                )
            };
        }
        let field = match missing {
            Some(key) if top => key,
            Some(key) => format!("{field}.{key}"),
            // A value the TOML parser itself refuses (an integer beyond 64 bits, a string left
            // open, a key given twice) comes without a path; the key is then read off the line.
            None if top => at
                .and_then(|at| key_at(text, at))
                .unwrap_or_else(|| "(top level)".into()),
            None => field,
        };
        SceneError {
            file: path.to_path_buf(),
            field: text::one_line_field(&field),
            message: format!("{message}{location}"),
        }
    })
}

/// The dotted key at byte `at` of a scene's text, read from the text itself: the table header
/// above its line (an array of tables' `[[name]]` counted to its index) and the bare key before
/// that line's `=`. `None` where the line has no `key =` (a table header, a line inside a
/// multi-line array), and the error stays at the top level with its line number.
fn key_at(text: &str, at: usize) -> Option<String> {
    let at = at.min(text.len());
    let start = text[..at].rfind('\n').map_or(0, |k| k + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let bare = |k: &str| {
        let parts: Vec<&str> = k.split('.').map(str::trim).collect();
        parts
            .iter()
            .all(|p| {
                !p.is_empty()
                    && p.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            })
            .then(|| parts.join("."))
    };
    let key = bare(line.split_once('=')?.0.trim())?;
    // Header lines start `[` then a key character; an array continued on its own line
    // (`[0.0, 1.0],`, `["a", "b"]`) does not.
    let header = |l: &str| {
        let t = l.trim_start();
        let (open, close) = if t.starts_with("[[") {
            ("[[", "]]")
        } else {
            ("[", "]")
        };
        let inner = t.strip_prefix(open)?.split(close).next()?;
        let first = inner.trim_start().chars().next()?;
        (first.is_ascii_alphabetic() || first == '_')
            .then(|| bare(inner.trim()).map(|n| (open.len() == 2, n)))
            .flatten()
    };
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    let mut table = None;
    for l in text[..start].lines() {
        if let Some((array, name)) = header(l) {
            table = Some(if array {
                let n = seen.entry(name.clone()).or_insert(0);
                *n += 1;
                format!("{name}[{}]", *n - 1)
            } else {
                name
            });
        }
    }
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key,
    })
}

#[cfg(test)]
mod tests {
    use super::key_at;

    /// The key under its table, an array of tables counted to its index; lines that are not
    /// `key = …` (a header, an array continued on its own line) name nothing.
    #[test]
    fn a_parse_error_s_key_is_read_off_its_line() {
        let text = "version = 1\n[[materials]]\nname = \"a\"\n[[materials]]\nname = \"b\"\n\
                    density = 1e99999\n[time]\ndt = 1e-4\nbetween = [\n  [\"a\", \"b\"],\n]\n\
                    [output]\nevery = 99999999999999999999\n";
        let at = |needle: &str| text.find(needle).unwrap();
        assert_eq!(key_at(text, at("1\n")).as_deref(), Some("version"));
        assert_eq!(
            key_at(text, at("1e99999")).as_deref(),
            Some("materials[1].density")
        );
        assert_eq!(key_at(text, at("1e-4")).as_deref(), Some("time.dt"));
        // Inside a multi-line array: no `key =` on the line, and the `[` line is no header.
        assert_eq!(key_at(text, at("[\"a\"")), None);
        assert_eq!(
            key_at(text, at("9999999999")).as_deref(),
            Some("output.every")
        );
        assert_eq!(key_at(text, at("[time]")), None);
        assert_eq!(key_at("a b = 1\n", 0), None);
    }
}
