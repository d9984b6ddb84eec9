//! The error-making helper every validation step shares, and the check that a summary's bodies
//! are tracked with the fields it reads.

use super::bodies::Track;
use super::format::{Field, Vec3};
use super::text::{check_name, shown, Num};
use crate::error::SceneError;
use nalgebra::Vector3;
use std::path::Path;

pub(super) struct Checker<'a> {
    pub(super) file: &'a Path,
}

impl Checker<'_> {
    pub(super) fn err(&self, field: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }
    pub(super) fn finite(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {}", Num(v))))
        }
    }
    pub(super) fn positive(&self, field: &str, v: f64, unit: &str) -> Result<f64, SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(
                field,
                format!("must be > 0 {unit} and finite, got {}", Num(v)).replace("  ", " "),
            ))
        }
    }
    pub(super) fn non_negative(&self, field: &str, v: f64, unit: &str) -> Result<f64, SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(
                field,
                format!("must be ≥ 0 {unit} and finite, got {}", Num(v)).replace("  ", " "),
            ))
        }
    }
    /// A name of something in the scene: see [`super::text::NAME_PATTERN`].
    pub(super) fn name(&self, field: &str, s: &str) -> Result<(), SceneError> {
        check_name(s).map_err(|m| self.err(field, m))
    }
    pub(super) fn vec3(&self, field: &str, v: Vec3) -> Result<Vector3<f64>, SceneError> {
        for (i, c) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *c)?;
        }
        Ok(Vector3::from(v))
    }
}

/// The summary needs `body` tracked with `fields`.
pub(super) fn need_fields(
    c: &Checker,
    names: &std::collections::HashMap<String, usize>,
    track: &[Track],
    body: &str,
    fields: &[Field],
    at: &str,
) -> Result<(), SceneError> {
    let b = names
        .get(body)
        .copied()
        .ok_or_else(|| c.err(at, format!("no sphere is named {}", shown(body))))?;
    let have: Vec<Field> = track
        .iter()
        .filter(|t| t.body == b)
        .flat_map(|t| t.fields.iter().copied())
        .collect();
    let missing: Vec<&str> = fields
        .iter()
        .filter(|f| !have.contains(f))
        .map(|f| f.name())
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(c.err(
            at,
            format!(
                "this summary needs {} tracked with field(s) {} in output.track",
                shown(body),
                missing.join(", ")
            ),
        ))
    }
}
