//! ParaView output: one VTK XML PolyData file (`.vtp`) per trace row with every sphere as a
//! point, and a `.pvd` collection that orders them in time (docs/outputs.md, "ParaView").
//!
//! ASCII, every number in shortest round-trip form: ParaView reads it as it reads binary, a
//! reader of our own (the tests) needs no base64 or compression, and a row of a small scene
//! stays diffable. Each file is written whole or not at all (a partial file and a rename), and
//! the collection is rewritten at most once a second and when the writer is done, so a run that
//! stops leaves a collection of the frames it finished, never a half-written one. Frames are not
//! synced one by one; the collection's write syncs their filesystem first, so after a crash of
//! the machine the collection on disk names only frames that are on disk.

use crate::error::{Error, Result};
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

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
    /// Each frame's time and file name; shared with the signal's cleanup, which writes their
    /// collection if a signal stops the run between two of the writer's own.
    frames: Arc<Mutex<Vec<(f64, String)>>>,
    _on_signal: crate::lifecycle::OnSignal,
    /// When the collection was last written, and whether frames came after it.
    written_at: Option<Instant>,
    pending: bool,
}

/// Least time between two writes of the collection during a run: each write holds every frame
/// so far, so writing it after each of n frames writes n²/2 entries (3·10⁹ for the 80,000 rows
/// of `drop-damped`); once a second bounds that by the run's seconds times n, and a run that
/// a signal stops has its collection written by the signal's cleanup
/// ([`crate::lifecycle::write_on_signal`]).
const COLLECTION_INTERVAL: Duration = Duration::from_secs(1);

impl Writer {
    /// `stem` names the collection (`DIR/<stem>.pvd`) and prefixes its frames. Frames of an
    /// earlier run of the same stem in `DIR` (`<stem>_NNNNNN.vtp`, the names this writer
    /// gives) are removed first, so that a shorter run leaves none of the longer one's frames
    /// beside its own; nothing else in `DIR` is touched.
    pub fn new(dir: &Path, stem: &str) -> Result<Writer> {
        let io = |source| Error::Io {
            path: dir.to_path_buf(),
            source,
        };
        crate::lifecycle::make_dir(dir)?;
        for entry in std::fs::read_dir(dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            let ours = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| {
                    n.strip_prefix(stem)?
                        .strip_prefix('_')?
                        .strip_suffix(".vtp")
                })
                .is_some_and(|k| k.len() >= 6 && k.bytes().all(|c| c.is_ascii_digit()));
            if ours {
                std::fs::remove_file(&path).map_err(|source| Error::Io { path, source })?;
            }
        }
        let frames = Arc::new(Mutex::new(Vec::new()));
        let shared = Arc::clone(&frames);
        let on_signal = crate::lifecycle::write_on_signal(&collection_path(dir, stem), move || {
            // The writer's thread holds this lock only to push a name or to render the text,
            // never while it waits for anything: it lets go within moments, so a few tries
            // find it free (and a writer that somehow does not leaves the last collection).
            for _ in 0..200 {
                if let Ok(frames) = shared.try_lock() {
                    return (!frames.is_empty()).then(|| collection(&frames));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            None
        });
        Ok(Writer {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            frames,
            _on_signal: on_signal,
            written_at: None,
            pending: false,
        })
    }

    /// Writes a frame's file, and the collection of every frame so far when it was last
    /// written [`COLLECTION_INTERVAL`] ago or never; [`Writer::finish`] (or dropping the
    /// writer) writes the rest.
    pub fn frame(&mut self, f: &Frame) -> Result<()> {
        let name = format!("{}_{:06}.vtp", self.stem, self.frames().len());
        // Written first, listed after: a collection never names a frame not yet whole. Listed
        // in the rename's hold of the lifecycle's lock, so that a signal's cleanup never finds
        // a frame on disk that its collection does not list.
        let path = self.dir.join(&name);
        let mut file = crate::lifecycle::PartialFile::create(&path)?;
        use std::io::Write as _;
        file.write_all(polydata(f).as_bytes())
            .map_err(|e| Error::io(&path, e))?;
        let frames = &self.frames;
        file.commit_unsynced_then(|| {
            frames
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push((f.time, name))
        })?;
        self.pending = true;
        if self
            .written_at
            .is_none_or(|t| t.elapsed() >= COLLECTION_INTERVAL)
        {
            self.finish()?;
        }
        Ok(())
    }

    /// Writes the collection of every frame written so far.
    pub fn finish(&mut self) -> Result<()> {
        // Rendered under the lock, written after it (the write registers with the lifecycle,
        // which a signal's cleanup holds while it takes this lock).
        let text = collection(&self.frames());
        // The collection commits the frames it lists: they were renamed into place unsynced,
        // and one sync of their filesystem makes them all durable before it names them.
        crate::lifecycle::sync_fs(&self.dir)?;
        write_atomic(&collection_path(&self.dir, &self.stem), &text)?;
        self.written_at = Some(Instant::now());
        self.pending = false;
        Ok(())
    }

    fn frames(&self) -> MutexGuard<'_, Vec<(f64, String)>> {
        self.frames.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

fn collection_path(dir: &Path, stem: &str) -> PathBuf {
    dir.join(format!("{stem}.pvd"))
}

/// A run that ends by an error (a guard's stop, a failed write) still leaves the collection of
/// the frames it wrote.
impl Drop for Writer {
    fn drop(&mut self) {
        if self.pending {
            let _ = self.finish();
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64) -> (f64, Vec<Vector3<f64>>) {
        (t, vec![Vector3::new(t, 0.0, 0.0)])
    }

    /// A new writer removes its stem's frames of an earlier run and nothing else; a writer
    /// dropped without `finish` (a run ended by an error) leaves the collection of every frame
    /// it wrote, even when the last write of the collection was under a second ago.
    #[test]
    fn a_run_replaces_its_own_old_frames_and_its_collection_holds_every_frame() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let old: Vec<String> = (0..10).map(|k| format!("crossdem_{k:06}.vtp")).collect();
        let others = [
            "yade_000000.vtp",
            "notes.txt",
            "crossdem_extra.vtp",
            "crossdem_1.vtp",
        ];
        for name in old.iter().map(String::as_str).chain(others) {
            std::fs::write(d.join(name), "x").unwrap();
        }
        {
            let mut w = Writer::new(d, "crossdem").unwrap();
            for name in &old {
                assert!(!d.join(name).exists(), "{name} left behind");
            }
            for name in others {
                assert!(d.join(name).exists(), "{name} removed");
            }
            let (r, m) = ([0.5], [0]);
            for k in 0..3 {
                let (t, p) = frame(k as f64);
                w.frame(&Frame {
                    time: t,
                    position: &p,
                    radius: &r,
                    velocity: &p,
                    spin: None,
                    force: None,
                    material: &m,
                })
                .unwrap();
            }
            // The first frame wrote the collection; the next two came within the second.
        }
        let pvd = std::fs::read_to_string(d.join("crossdem.pvd")).unwrap();
        assert_eq!(pvd.matches("<DataSet").count(), 3, "{pvd}");
        for k in 0..3 {
            assert!(
                pvd.contains(&format!("file=\"crossdem_{k:06}.vtp\"")),
                "{pvd}"
            );
            assert!(d.join(format!("crossdem_{k:06}.vtp")).exists());
        }
        assert!(!d.join("crossdem_000003.vtp").exists());
    }
}
