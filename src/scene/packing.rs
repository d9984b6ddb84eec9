//! Packings in and out: a scene may start from a file of spheres (`[packing]`), and `crossdem
//! run --write-packing FILE` writes the core's final state as one.
//!
//! Three formats are read (docs/scene-format.md, "Packings"):
//! - `crossdem`: the CSV that `--write-packing` writes, one sphere per row with every state
//!   variable in shortest round-trip form, so a packing read back is bit for bit the state
//!   written;
//! - `liggghts-data`: a LIGGGHTS data file of `atom_style granular` (what `write_data` writes):
//!   `Atoms` rows `id type diameter density x y z [ix iy iz]`, `Velocities` rows
//!   `id vx vy vz ωx ωy ωz`; the atom types map to scene materials by `types`;
//! - `yade-text`: YADE's `export.text` / `ymport.text` columns `x y z r`, one material for all.
//!
//! A packing file is untrusted input like the scene that names it: its size is bounded before
//! it is read, every number must be finite and in range, and an error names the file, the line
//! and the column.

use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::SceneError;
use nalgebra::Vector3;

/// What the scene says about its packing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingSpec {
    /// The file, relative to the scene file's directory.
    pub file: String,
    #[serde(default)]
    pub format: PackingFormat,
    /// `yade-text`: the material of every sphere (the format has none).
    pub material: Option<String>,
    /// `liggghts-data`: the material of atom type 1, 2, … in order.
    #[serde(default)]
    pub types: Vec<String>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PackingFormat {
    #[default]
    Crossdem,
    LiggghtsData,
    YadeText,
}

/// One sphere of a packing, before validation turns it into a [`super::Sphere`]. `mass` is
/// `None` where the format has none: the material's density gives it, or (LIGGGHTS) the
/// atom's own `density`, which must then be the material's if the material has one.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedSphere {
    pub name: Option<String>,
    pub material: String,
    pub radius: f64,
    pub mass: Option<f64>,
    pub density: Option<f64>,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub spin: Vector3<f64>,
    pub fixed: bool,
    /// 1-based line of the file it came from, for messages.
    pub line: usize,
}

/// The columns of the crossdem packing CSV, in order.
pub const COLUMNS: [&str; 14] = [
    "name", "material", "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz",
    "fixed",
];

/// Bytes per sphere a packing file may take before it is refused unread: a crossdem row of 14
/// shortest-round-trip numbers and two names is under 400 bytes.
const BYTES_PER_SPHERE: u64 = 1024;

/// Where the scene's packing file is: relative paths are taken from the scene's directory, as a
/// user who keeps the two side by side expects.
pub fn resolve(scene: &Path, file: &str) -> PathBuf {
    let p = Path::new(file);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        scene.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// Reads a packing file; `max_spheres` bounds its size before any of it is parsed.
pub fn read(
    path: &Path,
    spec: &PackingSpec,
    max_spheres: u64,
) -> Result<Vec<PackedSphere>, SceneError> {
    let err = |field: String, message: String| SceneError {
        file: path.to_path_buf(),
        field,
        message,
    };
    let file = std::fs::File::open(path)
        .map_err(|e| err("(file)".into(), format!("cannot read the packing: {e}")))?;
    let limit = max_spheres.saturating_mul(BYTES_PER_SPHERE);
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| err("(file)".into(), format!("cannot read the packing: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(err(
            "(file)".into(),
            format!(
                "larger than {limit} bytes, more than the {max_spheres} spheres this run's memory \
                 limit admits at {BYTES_PER_SPHERE} B per line (--max-memory)"
            ),
        ));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        err(
            format!("line {line}"),
            format!("not UTF-8 text: invalid byte at offset {at}; a packing is a text file"),
        )
    })?;
    let spheres = match spec.format {
        PackingFormat::Crossdem => read_crossdem(&text),
        PackingFormat::LiggghtsData => read_liggghts(&text, &spec.types),
        PackingFormat::YadeText => {
            let material = spec.material.clone().ok_or_else(|| {
                (
                    "packing.material".to_string(),
                    "a yade-text packing has no materials: name the material of its spheres"
                        .to_string(),
                )
            });
            material.and_then(|m| read_yade(&text, &m))
        }
    }
    .map_err(|(field, message)| err(field, message))?;
    if spheres.len() as u64 > max_spheres {
        return Err(err(
            "(file)".into(),
            format!(
                "{} spheres, more than the {max_spheres} this run's memory limit admits (--max-memory)",
                spheres.len()
            ),
        ));
    }
    if spheres.is_empty() {
        return Err(err("(file)".into(), "holds no spheres".into()));
    }
    Ok(spheres)
}

type Failure = (String, String);

/// A number of a packing file: finite, or an error naming the line and the column.
fn number(s: &str, line: usize, column: &str) -> Result<f64, Failure> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err((
            format!("line {line}, {column}"),
            format!("must be a finite number, got {v}"),
        )),
        Err(_) => Err((
            format!("line {line}, {column}"),
            format!("must be a number, got {:?}", shorten(s)),
        )),
    }
}

/// At most 40 characters of a bad field, so that a binary file does not flood the message.
fn shorten(s: &str) -> String {
    s.chars().take(40).collect()
}

fn read_crossdem(text: &str) -> Result<Vec<PackedSphere>, Failure> {
    let mut rows = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header: Vec<String> = rows
        .headers()
        .map_err(|e| ("header".to_string(), format!("not CSV: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if header != COLUMNS {
        return Err((
            "header".into(),
            format!(
                "the columns must be {} (what --write-packing writes), got {}",
                COLUMNS.join(","),
                shorten(&header.join(","))
            ),
        ));
    }
    let mut out = Vec::new();
    for rec in rows.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            (format!("line {line}"), format!("not a packing row: {e}"))
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let f = |k: usize| number(&rec[k], line, COLUMNS[k]);
        let v = |k: usize| -> Result<Vector3<f64>, Failure> {
            Ok(Vector3::new(f(k)?, f(k + 1)?, f(k + 2)?))
        };
        let fixed = match rec[13].trim() {
            "true" => true,
            "false" => false,
            other => {
                return Err((
                    format!("line {line}, fixed"),
                    format!("must be true or false, got {:?}", shorten(other)),
                ))
            }
        };
        out.push(PackedSphere {
            name: Some(rec[0].trim().to_string()).filter(|n| !n.is_empty()),
            material: rec[1].trim().to_string(),
            radius: f(2)?,
            mass: Some(f(3)?),
            density: None,
            position: v(4)?,
            velocity: v(7)?,
            spin: v(10)?,
            fixed,
            line,
        });
    }
    Ok(out)
}

/// A LIGGGHTS data file: a title line, header lines (`N atoms`, `N atom types`, the box), then
/// sections, each a keyword line, a blank line and its rows. Sections other than `Atoms` and
/// `Velocities` (none exist for `atom_style granular` without molecules) are refused, not
/// skipped: their meaning would be lost.
fn read_liggghts(text: &str, types: &[String]) -> Result<Vec<PackedSphere>, Failure> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .collect();
    let (atoms, mut i) = liggghts_header(&lines, types)?;
    let mut by_id: std::collections::BTreeMap<u64, PackedSphere> = Default::default();
    let mut velocities_seen = 0usize;
    while i < lines.len() {
        let (n, keyword) = lines[i];
        i += 1;
        if keyword.is_empty() {
            continue;
        }
        let atoms_section = match keyword {
            "Atoms" => true,
            "Velocities" => false,
            other => {
                return Err((
                    format!("line {n}"),
                    format!(
                        "section {:?}: only Atoms and Velocities (atom_style granular) are read",
                        shorten(other)
                    ),
                ))
            }
        };
        // The section's rows: `atoms` non-blank lines after the blank one.
        let mut rows = 0;
        while rows < atoms {
            let Some(&(n, l)) = lines.get(i) else {
                return Err((
                    format!("line {}", lines.len()),
                    format!("the {keyword} section ends after {rows} of {atoms} rows"),
                ));
            };
            i += 1;
            if l.is_empty() {
                continue;
            }
            rows += 1;
            let w: Vec<&str> = l.split_whitespace().collect();
            let id: u64 = w[0].parse().map_err(|_| {
                (
                    format!("line {n}, atom-ID"),
                    format!("must be a whole number, got {:?}", shorten(w[0])),
                )
            })?;
            if atoms_section {
                let s = liggghts_atom(n, &w, types)?;
                if by_id.insert(id, s).is_some() {
                    return Err((
                        format!("line {n}, atom-ID"),
                        format!("atom {id} appears twice"),
                    ));
                }
            } else {
                liggghts_velocity(n, &w, id, &mut by_id)?;
                velocities_seen += 1;
            }
        }
    }
    if by_id.len() != atoms {
        return Err((
            "Atoms".into(),
            format!(
                "the header says {atoms} atoms, the file lists {}",
                by_id.len()
            ),
        ));
    }
    if velocities_seen != 0 && velocities_seen != atoms {
        return Err((
            "Velocities".into(),
            format!("{velocities_seen} velocity rows for {atoms} atoms"),
        ));
    }
    // In atom-ID order: the order a user who wrote the file numbered them in, whatever order
    // the ranks wrote them in.
    Ok(by_id.into_values().collect())
}

/// The header, up to the first section keyword: the atom count, and the index of the line
/// after the header.
fn liggghts_header(lines: &[(usize, &str)], types: &[String]) -> Result<(usize, usize), Failure> {
    let mut atoms: Option<usize> = None;
    let mut i = 1; // the first line is the title
    while i < lines.len() {
        let (n, l) = lines[i];
        if l.is_empty() {
            i += 1;
            continue;
        }
        if l.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) {
            break;
        }
        let words: Vec<&str> = l.split_whitespace().collect();
        match words.as_slice() {
            [k, "atoms"] => {
                atoms = Some(k.parse().map_err(|_| {
                    (
                        format!("line {n}"),
                        format!("atom count must be a whole number, got {k:?}"),
                    )
                })?)
            }
            [k, "atom", "types"] => {
                let k: usize = k.parse().map_err(|_| {
                    (
                        format!("line {n}"),
                        format!("type count must be a whole number, got {k:?}"),
                    )
                })?;
                if k != types.len() {
                    return Err((
                        "packing.types".into(),
                        format!(
                            "the data file has {k} atom types (line {n}); give the material of \
                             each, in order, in packing.types (now {} given)",
                            types.len()
                        ),
                    ));
                }
            }
            // The box: the scene's planes bound the spheres, not the data file's box.
            [_, _, _, _] if words[2].ends_with("lo") => {}
            [_, _, _, "xy", "xz", "yz"] => {
                return Err((
                    format!("line {n}"),
                    "a triclinic box: only orthogonal, non-periodic packings are read".into(),
                ))
            }
            _ => {
                return Err((
                    format!("line {n}"),
                    format!("not a data file header line: {:?}", shorten(l)),
                ))
            }
        }
        i += 1;
    }
    let atoms = atoms.ok_or_else(|| ("header".to_string(), "no `N atoms` line".to_string()))?;
    Ok((atoms, i))
}

/// One `Atoms` row (line `n`, its fields `w`).
fn liggghts_atom(n: usize, w: &[&str], types: &[String]) -> Result<PackedSphere, Failure> {
    if w.len() != 7 && w.len() != 10 {
        return Err((
            format!("line {n}"),
            format!(
                "an atom_style granular row is `id type diameter density x y z \
                 [ix iy iz]`, got {} fields",
                w.len()
            ),
        ));
    }
    let ty: usize = w[1].parse().map_err(|_| {
        (
            format!("line {n}, atom-type"),
            format!("must be a whole number, got {:?}", shorten(w[1])),
        )
    })?;
    let material = types
        .get(ty.wrapping_sub(1))
        .ok_or_else(|| {
            (
                format!("line {n}, atom-type"),
                format!("must be 1 to {}, got {ty}", types.len()),
            )
        })?
        .clone();
    if w.len() == 10 && w[7..].iter().any(|f| *f != "0") {
        return Err((
            format!("line {n}, image flags"),
            "must be 0 0 0: periodic images are not read (the scenes have walls)".into(),
        ));
    }
    let d = number(w[2], n, "diameter")?;
    let rho = number(w[3], n, "density")?;
    Ok(PackedSphere {
        name: None,
        material,
        radius: 0.5 * d,
        mass: None,
        density: Some(rho),
        position: Vector3::new(
            number(w[4], n, "x")?,
            number(w[5], n, "y")?,
            number(w[6], n, "z")?,
        ),
        velocity: Vector3::zeros(),
        spin: Vector3::zeros(),
        fixed: false,
        line: n,
    })
}

/// One `Velocities` row, into the atom `id` an `Atoms` row made.
fn liggghts_velocity(
    n: usize,
    w: &[&str],
    id: u64,
    by_id: &mut std::collections::BTreeMap<u64, PackedSphere>,
) -> Result<(), Failure> {
    if w.len() != 7 {
        return Err((
            format!("line {n}"),
            format!(
                "an atom_style granular velocity row is `id vx vy vz ωx ωy ωz`, got {} fields",
                w.len()
            ),
        ));
    }
    let s = by_id.get_mut(&id).ok_or_else(|| {
        (
            format!("line {n}, atom-ID"),
            format!("atom {id} has a velocity but no Atoms row before it"),
        )
    })?;
    let f = |k: usize, c: &str| number(w[k], n, c);
    s.velocity = Vector3::new(f(1, "vx")?, f(2, "vy")?, f(3, "vz")?);
    s.spin = Vector3::new(f(4, "omegax")?, f(5, "omegay")?, f(6, "omegaz")?);
    Ok(())
}

/// YADE's text format: `x y z r` per line, `#` lines are comments (`#format x_y_z_r`).
fn read_yade(text: &str, material: &str) -> Result<Vec<PackedSphere>, Failure> {
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let n = i + 1;
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            if l.starts_with("#format") && l.split_whitespace().nth(1) != Some("x_y_z_r") {
                return Err((
                    format!("line {n}"),
                    format!("{:?}: only the x_y_z_r format is read", shorten(l)),
                ));
            }
            continue;
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() != 4 {
            return Err((
                format!("line {n}"),
                format!("a yade-text row is `x y z r`, got {} fields", w.len()),
            ));
        }
        out.push(PackedSphere {
            name: None,
            material: material.to_string(),
            radius: number(w[3], n, "r")?,
            mass: None,
            density: None,
            position: Vector3::new(
                number(w[0], n, "x")?,
                number(w[1], n, "y")?,
                number(w[2], n, "z")?,
            ),
            velocity: Vector3::zeros(),
            spin: Vector3::zeros(),
            fixed: false,
            line: n,
        });
    }
    Ok(out)
}

/// One sphere's state as the packing writer takes it.
pub struct State<'a> {
    pub name: Option<&'a str>,
    pub material: &'a str,
    pub radius: f64,
    pub mass: f64,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub spin: Vector3<f64>,
    pub fixed: bool,
}

/// The crossdem packing CSV of these spheres, every number in shortest round-trip form.
pub fn to_csv<'a>(spheres: impl Iterator<Item = State<'a>>) -> String {
    use std::fmt::Write;
    let mut s =
        String::from("# crossdem packing: one sphere per row, SI units, docs/scene-format.md\n");
    s.push_str(&COLUMNS.join(","));
    s.push('\n');
    for p in spheres {
        // Names and materials are validated identifiers: no comma, quote or newline to escape.
        let _ = write!(s, "{},{}", p.name.unwrap_or(""), p.material);
        for v in [p.radius, p.mass]
            .into_iter()
            .chain(p.position.iter().copied())
            .chain(p.velocity.iter().copied())
            .chain(p.spin.iter().copied())
        {
            let _ = write!(s, ",{v:?}");
        }
        let _ = writeln!(s, ",{}", p.fixed);
    }
    s
}
