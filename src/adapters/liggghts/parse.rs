//! Reading a LIGGGHTS run back: the thermo log (`thermo_log`, %.17g) and the local dump of
//! sphere–sphere overlaps, assembled into a trace with the core's column names and units.

use super::plan::{Plan, Quantity};
use crate::scene::Setup;
use crate::trace::Trace;
use std::collections::HashMap;
use std::io::BufRead;
use std::path::Path;

/// The numeric rows of a thermo log, each with `ncols` values (the step first).
///
/// The file holds a header line starting with `Step`, then one line per output step. A line
/// with the wrong number of fields or a non-number is reported with its line number: a run
/// that was killed mid-write leaves exactly that.
///
/// A `chunked` deck (staged specimens) runs many `run` commands, each of which prints the
/// header and its first step again; of rows with the same step the last one is kept (it holds
/// the stage set between the chunks).
pub fn read_thermo(path: &Path, ncols: usize, chunked: bool) -> Result<Vec<Vec<f64>>, String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("{} not written: {e}", path.display()))?;
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (n, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))?;
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if !header_seen {
            if t.starts_with("Step") {
                let k = t.split_whitespace().count();
                if k != ncols {
                    return Err(format!(
                        "{}: the header has {k} columns, the deck asked for {ncols}",
                        path.display()
                    ));
                }
                header_seen = true;
            }
            continue;
        }
        if t.starts_with("Step") && chunked {
            continue;
        }
        if t.starts_with("Step") {
            return Err(format!(
                "{}: line {}: a second thermo header (the deck has one run)",
                path.display(),
                n + 1
            ));
        }
        let vals: Result<Vec<f64>, _> = t.split_whitespace().map(str::parse::<f64>).collect();
        match vals {
            Ok(v) if v.len() == ncols => {
                if chunked && rows.last().is_some_and(|r: &Vec<f64>| r[0] == v[0]) {
                    rows.pop();
                }
                rows.push(v)
            }
            Ok(v) => {
                return Err(format!(
                    "truncated output: {}: line {} has {} fields, expected {ncols} (a partly \
                     written row)",
                    path.display(),
                    n + 1,
                    v.len()
                ))
            }
            Err(_) => {
                return Err(format!(
                    "{}: line {} is not a row of numbers: `{}`",
                    path.display(),
                    n + 1,
                    t
                ))
            }
        }
    }
    if !header_seen {
        return Err(format!(
            "{}: no thermo header line (`Step …`)",
            path.display()
        ));
    }
    Ok(rows)
}

/// Per dumped step: the number of sphere–sphere contacts with δ > 0 and Σ ½·k_n·δ² over them,
/// from the pair dump (atom IDs, δ), read whole and finite as [`read_dump`] reads.
pub fn read_pairs(path: &Path, plan: &Plan) -> Result<HashMap<u64, (usize, f64)>, String> {
    let natoms = plan.sphere_type.len();
    let id = |x: f64| -> Result<usize, String> {
        let i = x as usize;
        if x != i as f64 || i < 1 || i > natoms {
            return Err(format!("atom ID {x} is not one of 1..{natoms}"));
        }
        Ok(i)
    };
    let mut out = HashMap::new();
    each_block(
        path,
        3,
        |e| id(e[0]).and(id(e[1])).map(drop),
        |step, entries| {
            let mut pairs: Vec<(usize, usize, f64)> = entries
                .iter()
                .map(|e| {
                    let (a, b) = (e[0] as usize, e[1] as usize);
                    (a.min(b), a.max(b), e[2])
                })
                .collect();
            // Each pair once (ranks could both report one across their boundary), in the
            // core's order of summation: sorted by (a, b).
            pairs.sort_by_key(|x| (x.0, x.1));
            pairs.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
            let mut c = 0;
            let mut e = 0.0;
            for (a, b, d) in pairs {
                if d > 0.0 {
                    let kn = plan.kn[plan.sphere_type[a - 1] - 1][plan.sphere_type[b - 1] - 1];
                    c += 1;
                    e += 0.5 * kn * d * d;
                }
            }
            out.insert(step, (c, e));
        },
    )?;
    Ok(out)
}

/// The trace in the plan's columns (the core's names and units) from the thermo rows and the
/// pair dump.
pub fn assemble(
    setup: &Setup,
    plan: &Plan,
    rows: &[Vec<f64>],
    pairs: Option<&HashMap<u64, (usize, f64)>>,
) -> Result<Trace, String> {
    let col = |name: &str| plan.columns.iter().position(|c| c.0 == name);
    let plane_col: Vec<Option<usize>> = setup
        .planes
        .iter()
        .map(|p| col(&format!("{}.fn", p.name)))
        .collect();
    let (c_t, c_contacts) = (col("t"), col("contacts"));
    let (c_kin, c_rot, c_pot, c_el, c_total) = (
        col("e_kin_trans"),
        col("e_kin_rot"),
        col("e_pot"),
        col("e_el_normal"),
        col("e_total"),
    );
    let mut trace = Trace::new(&plan.columns);
    let mut row = vec![0.0; plan.columns.len()];
    for r in rows {
        row.iter_mut().for_each(|v| *v = 0.0);
        let step = r[0] as u64;
        let (mut contacts, mut el) = match pairs {
            Some(p) => {
                let (c, e) = p.get(&step).ok_or_else(|| {
                    format!("the pair dump has no block for step {step}, the thermo log has")
                })?;
                (*c as f64, *e)
            }
            None => (0.0, 0.0),
        };
        let (mut kin, mut rot, mut pot) = (0.0, 0.0, 0.0);
        for ((_, q), v) in plan.thermo.iter().zip(r) {
            match q {
                Quantity::Step => {}
                Quantity::Field(c) | Quantity::Direct(c) => row[*c] = *v,
                Quantity::WallForce(p) => {
                    let w = &plan.walls[*p];
                    if let Some(c) = plane_col[*p] {
                        // The stored force is on the sphere, along +axis; the core's f_n is
                        // along the plane's normal.
                        row[c] = w.sense * v;
                    }
                }
                Quantity::WallContacts(_) => contacts += v,
                Quantity::WallElastic(_) => el += v,
                Quantity::KinTrans => kin = *v,
                Quantity::KinRot => rot = *v,
                Quantity::Pot => pot = *v,
            }
        }
        if let Some(c) = c_t {
            row[c] = step as f64 * setup.dt;
        }
        // A staged deck writes every column whole (Direct).
        if plan.staged {
            trace.push_row(&row);
            continue;
        }
        if let Some(c) = c_contacts {
            row[c] = contacts;
        }
        for (c, v) in [(c_kin, kin), (c_rot, rot), (c_pot, pot), (c_el, el)] {
            if let Some(c) = c {
                row[c] = v;
            }
        }
        if let Some(c) = c_total {
            row[c] = kin + rot + pot + el;
        }
        trace.push_row(&row);
    }
    Ok(trace)
}

/// A dump's entries by timestep.
pub type DumpBlocks = std::collections::BTreeMap<u64, Vec<Vec<f64>>>;

/// The blocks of a LIGGGHTS dump (`dump local`, or `dump custom` of per-atom values) by
/// timestep, each entry with exactly `fields` values, every one a finite number.
///
/// A chunked deck (staged) writes a step's block again at the next `run`'s set-up; the last
/// block of a step is kept, as of the thermo rows. Anything else is an error naming the line: a
/// short block, an entry of the wrong width or a non-number is what a run killed mid-write
/// leaves, and a verdict must never be drawn from it.
pub fn read_dump(path: &Path, fields: usize) -> Result<DumpBlocks, String> {
    let mut out = std::collections::BTreeMap::new();
    each_block(
        path,
        fields,
        |_| Ok(()),
        |step, entries| {
            out.insert(step, entries);
        },
    )?;
    Ok(out)
}

/// Reads a dump (local or per-atom) block by block, in the file's order, and hands each
/// block's step and entries to `block`. Every entry must have `fields` finite numbers and pass
/// `entry` (which says what is wrong with it); the header lines must be LAMMPS' own. Anything
/// else is an error naming the file and line, and no further block is read.
fn each_block(
    path: &Path,
    fields: usize,
    mut entry: impl FnMut(&[f64]) -> Result<(), String>,
    mut block: impl FnMut(u64, Vec<Vec<f64>>),
) -> Result<(), String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("{} not written: {e}", path.display()))?;
    let mut lines = std::io::BufReader::new(f).lines().enumerate();
    let bad = |n: usize, what: &str| format!("{}: line {}: {what}", path.display(), n + 1);
    let mut next = |what: &str| -> Result<(usize, String), String> {
        match lines.next() {
            Some((n, Ok(l))) => Ok((n, l)),
            Some((n, Err(e))) => Err(bad(n, &e.to_string())),
            None => Err(format!(
                "{}: ends inside a block, before {what}",
                path.display()
            )),
        }
    };
    while let Ok((n, l)) = next("") {
        if l.trim().is_empty() {
            continue;
        }
        if l.trim() != "ITEM: TIMESTEP" {
            return Err(bad(
                n,
                &format!("expected `ITEM: TIMESTEP`, found `{}`", l.trim()),
            ));
        }
        let (n, l) = next("the step number")?;
        let step: u64 = l
            .trim()
            .parse()
            .map_err(|_| bad(n, "step is not an integer"))?;
        let (n, l) = next("NUMBER OF ENTRIES")?;
        if !(l.starts_with("ITEM: NUMBER OF ENTRIES") || l.starts_with("ITEM: NUMBER OF ATOMS")) {
            return Err(bad(n, "expected `ITEM: NUMBER OF ENTRIES` or `ATOMS`"));
        }
        let (n, l) = next("the entry count")?;
        let count: usize = l
            .trim()
            .parse()
            .map_err(|_| bad(n, "entry count is not an integer"))?;
        let (n, l) = next("BOX BOUNDS")?;
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(bad(n, "expected `ITEM: BOX BOUNDS`"));
        }
        for _ in 0..3 {
            next("the box bounds")?;
        }
        let (n, l) = next("ENTRIES")?;
        if !(l.starts_with("ITEM: ENTRIES") || l.starts_with("ITEM: ATOMS")) {
            return Err(bad(n, "expected `ITEM: ENTRIES` or `ITEM: ATOMS`"));
        }
        // The count is the file's word: the entries' memory grows with what is really there.
        let mut entries = Vec::with_capacity(count.min(1 << 16));
        for _ in 0..count {
            let (n, l) = next("all entries")?;
            let v: Vec<&str> = l.split_whitespace().collect();
            if v.len() != fields {
                return Err(bad(
                    n,
                    &format!(
                        "an entry has {} fields, not {fields} (a partly written dump)",
                        v.len()
                    ),
                ));
            }
            let row = crate::adapters::finite_cells(&v).map_err(|w| bad(n, &w))?;
            entry(&row).map_err(|w| bad(n, &w))?;
            entries.push(row);
        }
        block(step, entries);
    }
    Ok(())
}

/// Every sphere on every thermo row from a `run --vtk` deck's dump ([`super::plan::PARTICLES`]),
/// checked whole ([`crate::adapters::particle_frames`]): atom ID i is the scene's sphere i − 1
/// (planes are wall fixes, not atoms). `rows` are the thermo rows' steps with the trace's times.
pub fn read_particles(
    path: &Path,
    setup: &Setup,
    rows: &[(u64, f64)],
) -> Result<Vec<crate::adapters::ParticleFrame>, String> {
    let mut blocks = read_dump(path, super::plan::PARTICLE_FIELDS)?;
    for e in blocks.values_mut().flatten() {
        e[0] -= 1.0;
    }
    crate::adapters::particle_frames(path, blocks, setup.spheres.len(), rows)
}

/// Every contact of every step `steps` lists, from a diff-mode deck's dumps (see
/// [`super::plan::CONTACTS`]), keyed by the bodies' identities and turned to the forces on the
/// second body. A step the thermo log has and a dump lacks is a truncated run, and an error.
pub fn read_contacts(
    dir: &Path,
    setup: &Setup,
    plan: &Plan,
    steps: &[u64],
) -> Result<crate::adapters::ContactLog, String> {
    use crate::adapters::{ContactKey, ContactState};
    let n = plan.contact_fields();
    let nat = setup.spheres.len();
    let mut log: crate::adapters::ContactLog =
        steps.iter().map(|&s| (s, Default::default())).collect();
    let sphere = |x: f64, what: &str| -> Result<usize, String> {
        let i = x as usize;
        if x != i as f64 || i < 1 || i > nat {
            return Err(format!("{what}: atom ID {x} is not one of 1..{nat}"));
        }
        Ok(i - 1)
    };
    let v3 = |r: &[f64], k: usize, sign: f64| [sign * r[k], sign * r[k + 1], sign * r[k + 2]];
    let mut sources: Vec<(std::path::PathBuf, DumpBlocks, usize)> = Vec::new();
    let pairs = dir.join(super::plan::CONTACTS);
    sources.push((pairs.clone(), read_dump(&pairs, n)?, 0));
    if plan.staged {
        let walls = dir.join(super::plan::WALL_CONTACTS);
        sources.push((walls.clone(), read_dump(&walls, n)?, 1));
    } else {
        for (k, w) in plan.walls.iter().enumerate() {
            let p = dir.join(format!("wall_{}.txt", w.id));
            sources.push((p.clone(), read_dump(&p, 5)?, 2 + k));
        }
    }
    for (path, blocks, kind) in &sources {
        for &step in steps {
            let Some(block) = blocks.get(&step) else {
                return Err(format!(
                    "truncated output: {} has no block for step {step}, which the thermo log has",
                    path.display()
                ));
            };
            let here = log.get_mut(&step).expect("every step is in the log");
            for r in block {
                let what = path.display().to_string();
                let (key, state) = match kind {
                    // Pair: force on the first atom listed; the second body is the higher index.
                    // LIGGGHTS stores the tangential spring as the displacement of the first
                    // atom relative to the second (f_t on it is −k_t·ξ), which on the second body
                    // is the core's elongation: the same vector with the pair's sign.
                    0 => {
                        let (a, b) = (sphere(r[0], &what)?, sphere(r[1], &what)?);
                        let sign = if a > b { 1.0 } else { -1.0 };
                        (
                            ContactKey::Pair(a.min(b), a.max(b)),
                            ContactState {
                                delta: r[n - 1],
                                normal: v3(r, 3, sign),
                                tangential: v3(r, 6, sign),
                                spring: Some(v3(r, 9, sign)),
                                // epsd2 keeps the rolling torque with the opposite sense:
                                // measured on rolling-pair, the history is the moment on the
                                // entry's second atom.
                                rolling: plan.rolling.then(|| v3(r, 12, -sign)),
                                applied: false,
                            },
                        )
                    }
                    // Mesh wall: mesh index (the walls' order), triangle, atom; force on the atom.
                    1 => {
                        let m = r[0] as usize;
                        let Some(w) = plan.walls.get(m).filter(|_| r[0] == m as f64) else {
                            return Err(format!("{what}: mesh {} is not one of the walls", r[0]));
                        };
                        (
                            ContactKey::Wall {
                                sphere: sphere(r[2], &what)?,
                                plane: w.plane,
                            },
                            ContactState {
                                delta: r[n - 1],
                                normal: v3(r, 3, 1.0),
                                tangential: v3(r, 6, 1.0),
                                // As a pair's first atom: f_t on the sphere is −k_t·ξ. (No case
                                // has a frictional mesh wall yet: diff ignores the spring of a
                                // contact whose rule has no tangential slot.)
                                spring: Some(v3(r, 9, 1.0)),
                                // As a pair's, with the wall as the second party (reasoned:
                                // no case has a mesh wall with rolling resistance).
                                rolling: plan.rolling.then(|| v3(r, 12, -1.0)),
                                applied: false,
                            },
                        )
                    }
                    // Primitive wall: every atom's δ and stored wall force; a contact where δ ≥ 0
                    // (the wall counts δ = 0) or a force acts.
                    k => {
                        let w = &plan.walls[k - 2];
                        let f = [r[2], r[3], r[4]];
                        if r[1] < 0.0 && f.iter().all(|&x| x == 0.0) {
                            continue;
                        }
                        let mut normal = [0.0; 3];
                        normal[w.axis] = f[w.axis];
                        let mut tangential = f;
                        tangential[w.axis] = 0.0;
                        (
                            ContactKey::Wall {
                                sphere: sphere(r[0], &what)?,
                                plane: w.plane,
                            },
                            ContactState {
                                delta: r[1],
                                normal,
                                tangential,
                                spring: None,
                                rolling: None,
                                // The wall fix's stored force is the one the step applied.
                                applied: true,
                            },
                        )
                    }
                };
                match here.get_mut(&key) {
                    // A sphere on both triangles of a mesh (its diagonal) is one contact of the
                    // plane: the forces add.
                    Some(s) if *kind == 1 => {
                        for i in 0..3 {
                            s.normal[i] += state.normal[i];
                            s.tangential[i] += state.tangential[i];
                        }
                        s.delta = s.delta.max(state.delta);
                        s.spring = None;
                    }
                    // A pair two ranks both report is one contact; listed twice with different
                    // values it is not one state, and no verdict can use it.
                    Some(s) if *s == state => {}
                    Some(_) => {
                        return Err(format!(
                            "{what}: step {step} lists one contact twice with different values"
                        ))
                    }
                    None => {
                        here.insert(key, state);
                    }
                }
            }
        }
    }
    Ok(log)
}

/// LIGGGHTS' own time in its time-step loops: the `Loop time of T on P procs for S steps with
/// A atoms` lines that each `run` writes to the log, summed. It leaves out what the process
/// spends before (start-up, reading the packing, the first neighbour lists) and after.
///
/// `None` unless every such line reads as one (a finite T ≥ 0, a whole S) and their steps add
/// up to `steps`: a log cut short or a deck that stopped early has no loop time for the run.
pub fn loop_time(log: &Path, steps: u64) -> Option<std::time::Duration> {
    let lines = crate::adapters::capture::lines_starting(log, "Loop time of ");
    let mut seconds = 0.0;
    let mut ran = 0u64;
    for line in &lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        let ok = w.len() >= 10 && w[4] == "on" && w[6] == "procs" && w[7] == "for";
        let t: f64 = w.get(3).filter(|_| ok)?.parse().ok()?;
        let s: u64 = w[8].parse().ok()?;
        if !(t.is_finite() && t >= 0.0) || w[9] != "steps" {
            return None;
        }
        seconds += t;
        ran = ran.checked_add(s)?;
    }
    (!lines.is_empty() && ran == steps).then(|| std::time::Duration::from_secs_f64(seconds))
}

#[cfg(test)]
mod tests {
    use super::{read_dump, read_pairs};

    #[test]
    fn the_loop_time_is_the_runs_loop_times_summed_when_they_cover_every_step() {
        use super::loop_time;
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("log.lammps");
        let text = "run 0\nLoop time of 0.001 on 2 procs for 0 steps with 8 atoms\n\
                    Step Atoms KinEng\n  Loop time of 3.5 on 2 procs for 4000 steps with 8 \
                    atoms, finish time Thu Dec 24\nLoop time of 0.5 on 2 procs for 1000 steps \
                    with 8 atoms\n";
        std::fs::write(&log, text).unwrap();
        let t = loop_time(&log, 5000).unwrap().as_secs_f64();
        assert!((t - 4.001).abs() < 1e-12, "{t}");
        // Steps that do not add up to the run's, a bad number, a cut line, no line, no log:
        // no time.
        assert_eq!(loop_time(&log, 4000), None);
        for bad in ["nan", "-1", "x", "inf"] {
            let b = text.replace("0.5 on", &format!("{bad} on"));
            std::fs::write(&log, b).unwrap();
            assert_eq!(loop_time(&log, 5000), None, "{bad}");
        }
        std::fs::write(&log, "Loop time of 0.5 on 2 procs for\n").unwrap();
        assert_eq!(loop_time(&log, 0), None);
        std::fs::write(&log, "Step Atoms\n").unwrap();
        assert_eq!(loop_time(&log, 0), None);
        assert_eq!(loop_time(&dir.path().join("none"), 0), None);
    }

    fn dump(text: &str) -> Result<super::DumpBlocks, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.txt");
        std::fs::write(&p, text).unwrap();
        read_dump(&p, 3)
    }

    fn particles(text: &str) -> Result<Vec<crate::adapters::ParticleFrame>, String> {
        let setup = crate::cases::load("oblique-stick").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("particles.txt");
        std::fs::write(&p, text).unwrap();
        super::read_particles(&p, &setup, &[(0, 0.0), (5, 5e-6)])
    }

    fn block(step: u64, atoms: &[&str]) -> String {
        format!(
            "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS mm mm mm\n\
             0 1\n0 1\n0 1\nITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz\n{}\n",
            atoms.len(),
            atoms.join("\n")
        )
    }

    /// The `--vtk` dump is read only whole: a frame from a cut block, a NaN, a missing or
    /// doubled atom, or a row the trace lacks would put a state in ParaView no engine had.
    #[test]
    fn a_particle_dump_is_whole_and_finite_or_an_error() {
        let a1 = "1 0.005 0 0 0.1 1 0 0 0 0 0";
        let a2 = "2 0.005 0.02 0 0.1 -1 0 0 0 0 3";
        let ok = particles(&(block(0, &[a2, a1]) + &block(5, &[a1, a2]))).unwrap();
        assert_eq!(ok.len(), 2);
        // ID 2 is the scene's sphere 1, whatever order the block lists it in.
        assert_eq!(ok[0].velocity[1].x, -1.0);
        assert_eq!(ok[1].spin[1].z, 3.0);
        assert_eq!(ok[1].time, 5e-6);
        let e = particles(&block(0, &[a1, a2])).unwrap_err();
        assert!(e.contains("no block for step 5"), "{e}");
        let cut = block(0, &[a1, a2]) + &block(5, &[a1, a2]);
        let e = particles(&cut[..cut.len() - 10]).unwrap_err();
        assert!(e.contains("particles.txt") && e.contains("not 11"), "{e}");
        let e = particles(&(block(0, &[a1, a2]) + &block(5, &[a1, a1]))).unwrap_err();
        assert!(e.contains("sphere 0 listed twice"), "{e}");
        let e = particles(&(block(0, &[a1, a2]) + &block(5, &[a1]))).unwrap_err();
        assert!(e.contains("1 entries, the scene 2 spheres"), "{e}");
        let nan = "2 0.005 nan 0 0.1 -1 0 0 0 0 3";
        let e = particles(&(block(0, &[a1, a2]) + &block(5, &[a1, nan]))).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        let e = particles(&(block(0, &[a1, "3 0.005 0 0 0 0 0 0 0 0 0"]) + &block(5, &[a1, a2])))
            .unwrap_err();
        assert!(e.contains("sphere 2 is not one of 0..2"), "{e}");
        let e = particles(&(block(0, &[a1, a2]) + &block(5, &[a1, a2]) + &block(7, &[a1, a2])))
            .unwrap_err();
        assert!(e.contains("step 7, which is not a row"), "{e}");
    }

    const HEAD: &str = "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ENTRIES\n2\nITEM: BOX BOUNDS mm mm mm\n\
                        0 1\n0 1\n0 1\nITEM: ENTRIES c_a[1] c_a[2] c_a[3]\n";

    /// The pair dump is read as the contact dumps are: whole and finite. A NaN δ is an error
    /// naming its line, not a pair left out of the count (`NaN > 0` is false).
    #[test]
    fn the_pair_dump_counts_each_touching_pair_once_and_refuses_a_nan() {
        let setup = crate::cases::load("stack9").unwrap();
        let plan = crate::adapters::liggghts::plan(&setup).unwrap();
        let kn = plan.kn[plan.sphere_type[0] - 1][plan.sphere_type[1] - 1];
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("pairs.txt");
        let read = |entries: &[&str]| {
            let head = HEAD.replace("\n2\nITEM: BOX", &format!("\n{}\nITEM: BOX", entries.len()));
            std::fs::write(&p, head + &entries.join("\n") + "\n").unwrap();
            read_pairs(&p, &plan)
        };
        // The same pair from two ranks, and one within the skin but apart.
        let ok = read(&["1 2 1e-3", "2 1 1e-3", "2 3 -5e-4"]).unwrap();
        assert_eq!(ok[&7], (1, 0.5 * kn * 1e-6));
        let e = read(&["1 2 1e-3", "2 3 nan"]).unwrap_err();
        assert!(e.contains("line 11") && e.contains("not finite"), "{e}");
        let e = read(&["1 2 1e-3", "2 10 1e-3"]).unwrap_err();
        assert!(
            e.contains("line 11") && e.contains("atom ID 10 is not one of 1..9"),
            "{e}"
        );
        let e = read(&["1.5 2 1e-3"]).unwrap_err();
        assert!(e.contains("atom ID 1.5"), "{e}");
        let e = read(&["1 2"]).unwrap_err();
        assert!(e.contains("has 2 fields, not 3"), "{e}");
    }

    /// A contact dump is read only whole: a verdict drawn from half a block, a NaN or a cut
    /// line would be a verdict on nothing.
    #[test]
    fn a_contact_dump_is_whole_and_finite_or_an_error() {
        let ok = dump(&format!("{HEAD}1 2 0.5\n2 3 1e-5\n")).unwrap();
        assert_eq!(ok[&7], vec![vec![1.0, 2.0, 0.5], vec![2.0, 3.0, 1e-5]]);
        let short = dump(&format!("{HEAD}1 2 0.5\n")).unwrap_err();
        assert!(short.contains("ends inside a block"), "{short}");
        let cut = dump(&format!("{HEAD}1 2 0.5\n2 3\n")).unwrap_err();
        assert!(cut.contains("has 2 fields, not 3"), "{cut}");
        for bad in ["nan", "inf", "-inf", "1e999", "0x1"] {
            let e = dump(&format!("{HEAD}1 2 0.5\n2 3 {bad}\n")).unwrap_err();
            assert!(e.contains("line 11"), "{bad}: {e}");
        }
    }
}
