//! ParaView output: one VTK XML PolyData file (`.vtp`) per trace row with every sphere as a
//! point, and a `.pvd` collection that orders them in time (docs/outputs.md, "ParaView").
//!
//! ASCII, every number in shortest round-trip form: ParaView reads it as it reads binary, a
//! reader of our own (the tests) needs no base64 or compression, and a row of a small scene
//! stays diffable. Each file is written whole or not at all (`trace::write_atomic`), and the
//! collection is rewritten after each frame, so a run that stops leaves a collection of the
//! frames it finished, never a half-written one.

use crate::error::{Error, Result};
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Bytes a frame takes per sphere, at most: thirteen shortest-round-trip numbers of up to 24
/// characters and three integers, each on its own indented line.
pub const BYTES_PER_SPHERE: u64 = 420;

/// The disk a run's frames may take: bounded before the run starts, like its trace.
pub fn estimate(spheres: usize, rows: u64) -> f64 {
    rows as f64 * (spheres as f64 * BYTES_PER_SPHERE as f64 + 4096.0)
}

/// The particles of one frame.
pub struct Frame<'a> {
    pub time: f64,
    pub position: &'a [Vector3<f64>],
    pub radius: &'a [f64],
    pub velocity: &'a [Vector3<f64>],
    /// Absent where the engine's dump has none.
    pub spin: Option<&'a [Vector3<f64>]>,
    /// The contact force on each sphere (the sum over its contacts), where known.
    pub force: Option<&'a [Vector3<f64>]>,
    pub material: &'a [usize],
}

/// Writes frames of one engine's run into a directory.
pub struct Writer {
    dir: PathBuf,
    stem: String,
    frames: Vec<(f64, String)>,
}

impl Writer {
    /// `stem` names the collection (`DIR/<stem>.pvd`) and prefixes its frames.
    pub fn new(dir: &Path, stem: &str) -> Result<Writer> {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Writer {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            frames: Vec::new(),
        })
    }

    /// Writes a frame of a running run and the collection with it, so that a run that stops
    /// leaves a collection of the frames it finished.
    pub fn frame(&mut self, f: &Frame) -> Result<()> {
        self.frame_deferred(f)?;
        self.finish()
    }

    /// Writes a frame's file only; [`Writer::finish`] writes the collection. For frames of a run
    /// that is over (an engine's): rewriting the collection after each of n frames writes
    /// n²/2 entries, 3·10⁹ for the 80,000 rows of `drop-damped`.
    pub fn frame_deferred(&mut self, f: &Frame) -> Result<()> {
        let name = format!("{}_{:06}.vtp", self.stem, self.frames.len());
        write_atomic(&self.dir.join(&name), &polydata(f))?;
        self.frames.push((f.time, name));
        Ok(())
    }

    /// Writes the collection of every frame written so far.
    pub fn finish(&self) -> Result<()> {
        write_atomic(
            &self.dir.join(format!("{}.pvd", self.stem)),
            &collection(&self.frames),
        )
    }

    pub fn frames(&self) -> usize {
        self.frames.len()
    }
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    crate::trace::write_atomic(path, text.as_bytes())
}

fn array3(s: &mut String, name: &str, v: &[Vector3<f64>]) {
    let _ = writeln!(
        s,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
    );
    for p in v {
        let _ = writeln!(s, "          {:?} {:?} {:?}", p.x, p.y, p.z);
    }
    s.push_str("        </DataArray>\n");
}

/// One frame as PolyData: the spheres as points with one vertex cell each (so that ParaView
/// draws them without a filter), radius and state as point data.
fn polydata(f: &Frame) -> String {
    let n = f.position.len();
    let mut s = String::with_capacity(200 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    s.push_str("  <PolyData>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    s.push_str("      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    s.push_str("        <DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n");
    for r in f.radius {
        let _ = writeln!(s, "          {r:?}");
    }
    s.push_str("        </DataArray>\n");
    array3(&mut s, "velocity", f.velocity);
    if let Some(w) = f.spin {
        array3(&mut s, "spin", w);
    }
    if let Some(fc) = f.force {
        array3(&mut s, "force", fc);
    }
    s.push_str("        <DataArray type=\"Int32\" Name=\"material\" format=\"ascii\">\n");
    for m in f.material {
        let _ = writeln!(s, "          {m}");
    }
    s.push_str("        </DataArray>\n");
    s.push_str("      </PointData>\n");
    s.push_str("      <Points>\n");
    array3(&mut s, "position", f.position);
    s.push_str("      </Points>\n");
    s.push_str("      <Verts>\n");
    s.push_str("        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..n {
        let _ = writeln!(s, "          {i}");
    }
    s.push_str("        </DataArray>\n");
    s.push_str("        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 1..=n {
        let _ = writeln!(s, "          {i}");
    }
    s.push_str("        </DataArray>\n");
    s.push_str("      </Verts>\n");
    s.push_str("    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s
}

/// The `.pvd` collection: each frame's file at its time. File names are ours
/// (`<stem>_NNNNNN.vtp`, the stem an engine id), so nothing in them needs escaping.
fn collection(frames: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, name) in frames {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{name}\"/>"
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}
