//! Packings in and out (issue 18): `run --write-packing` writes a state a scene starts from bit
//! for bit, `run --vtk` writes ParaView files that read back (the core's, and YADE's and
//! LIGGGHTS' from their own per-particle dumps, beside the core's), and the LIGGGHTS data and
//! YADE text readers take files those engines wrote themselves.

mod common;

use std::path::Path;
use std::process::Command;

fn crossdem(args: &[&str], dir: &Path) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "crossdem {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A small damped pile with friction settling on a floor: its final state has contacts with
/// real overlap, tangential springs and spins, everything a packing must carry.
const RULES: &str = r#"

[[materials]]
name = "grain"
density = 2600.0

[[materials]]
name = "floor"

[[contacts]]
between = ["grain", "grain"]
normal = { model = "linear", kn = 1e6 }
damping = { model = "ratio", zeta = 0.3 }
tangential = { model = "spring", ks = 2.5e5, mu = 0.5 }

[[contacts]]
between = ["grain", "floor"]
normal = { model = "linear", kn = 1e6 }
damping = { model = "ratio", zeta = 0.3 }
tangential = { model = "spring", ks = 2.5e5, mu = 0.5 }

[[planes]]
name = "floor"
material = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"#;

fn pile(duration: f64, body: &str) -> String {
    format!(
        "version = 1\nname = \"pile\"\ngravity = [0.0, 0.0, -9.81]\n[time]\ndt = 1e-5\nduration = {duration}\n{RULES}\n{body}\n[output]\nevery = 500\n"
    )
}

const GRID: &str = r#"
[[spheres]]
name = "thrown"
material = "grain"
radius = 0.009
position = [0.02, 0.015, 0.09]
velocity = [-0.3, 0.2, -1.0]
spin = [5.0, 30.0, -2.0]

[[grids]]
material = "grain"
origin = [0.0, 0.0, 0.011]
counts = [3, 3, 3]
spacing = 0.021
radius_min = 0.008
radius_max = 0.01
seed = 7
velocity = [0.1, 0.0, -0.5]
"#;

/// A packing CSV's rows as (radius, mass, x, y, z, vx, vy, vz, wx, wy, wz).
fn packing_rows(path: &Path) -> Vec<[f64; 11]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(
        lines.next().unwrap(),
        "name,material,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz,fixed"
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let mut r = [0.0; 11];
            for (k, v) in f[2..13].iter().enumerate() {
                r[k] = v.parse().unwrap();
            }
            r
        })
        .collect()
}

/// The named point-data (or point) array of a `.vtp` file, as rows of its components.
fn vtp_array(doc: &roxmltree::Document, name: &str) -> Vec<Vec<f64>> {
    let a = doc
        .descendants()
        .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
        .unwrap_or_else(|| panic!("no DataArray {name}"));
    let k: usize = a
        .attribute("NumberOfComponents")
        .map_or(1, |c| c.parse().unwrap());
    let v: Vec<f64> = a
        .text()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(v.len() % k, 0, "{name}: {} values, {k} components", v.len());
    v.chunks(k).map(|c| c.to_vec()).collect()
}

/// Reads a `.pvd` and each `.vtp` it names the way ParaView's XML readers need them: the
/// collection's files exist, each is `VTKFile type="PolyData"` with one `Piece` whose point
/// and vertex counts match its arrays. An engine's frames have no contact force (its dump has
/// none); the core's do.
fn read_collection(dir: &Path, stem: &str) -> Vec<(f64, String)> {
    let has_force = stem.starts_with("crossdem");
    let pvd = std::fs::read_to_string(dir.join(format!("{stem}.pvd"))).unwrap();
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    assert_eq!(doc.root_element().attribute("type"), Some("Collection"));
    let frames: Vec<(f64, String)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .map(|n| {
            (
                n.attribute("timestep").unwrap().parse().unwrap(),
                n.attribute("file").unwrap().to_string(),
            )
        })
        .collect();
    assert!(frames.windows(2).all(|w| w[0].0 < w[1].0), "times ascend");
    for (_, f) in &frames {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let root = doc.root_element();
        assert_eq!(root.attribute("type"), Some("PolyData"));
        let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
        let n: usize = piece.attribute("NumberOfPoints").unwrap().parse().unwrap();
        assert_eq!(
            piece.attribute("NumberOfVerts"),
            Some(n.to_string().as_str())
        );
        for name in ["position", "radius", "velocity", "spin", "material"] {
            assert_eq!(vtp_array(&doc, name).len(), n, "{f}: {name}");
        }
        let force = doc
            .descendants()
            .any(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some("force"));
        assert_eq!(force, has_force, "{f}: a force array exactly where known");
        assert_eq!(vtp_array(&doc, "connectivity").len(), n);
        assert_eq!(vtp_array(&doc, "offsets").last().unwrap()[0], n as f64);
    }
    frames
}

#[test]
fn a_written_packing_starts_a_run_in_exactly_that_state_and_vtk_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("pile.toml"), pile(0.05, GRID)).unwrap();
    crossdem(
        &[
            "run",
            "pile.toml",
            "-q",
            "--out",
            "o1",
            "--write-packing",
            "settled.csv",
            "--vtk",
            "v1",
        ],
        d,
    );
    let written = packing_rows(&d.join("settled.csv"));
    assert_eq!(written.len(), 28);
    // The pile has settled into contact: a packing with overlaps, moving and spinning.
    assert!(written.iter().any(|r| r[10] != 0.0 || r[8] != 0.0), "spins");
    let frames = read_collection(&d.join("v1"), "crossdem");
    assert_eq!(frames.len(), 11, "rows at 0, 500, …, 5,000 steps");

    // The last frame is the packing, bit for bit.
    let last = std::fs::read_to_string(d.join("v1").join(&frames.last().unwrap().1)).unwrap();
    let doc = roxmltree::Document::parse(&last).unwrap();
    let pos = vtp_array(&doc, "position");
    for (r, p) in written.iter().zip(&pos) {
        assert_eq!(&r[2..5], &p[..]);
    }

    // A scene that starts from it: its first frame is the packing's state, every bit.
    let from = "[packing]\nfile = \"settled.csv\"\n\n[checks]\ninitial_overlap_tolerance = 0.05\n";
    std::fs::write(d.join("restart.toml"), pile(0.01, from)).unwrap();
    crossdem(
        &["run", "restart.toml", "-q", "--out", "o2", "--vtk", "v2"],
        d,
    );
    let frames = read_collection(&d.join("v2"), "crossdem");
    let first = std::fs::read_to_string(d.join("v2").join(&frames[0].1)).unwrap();
    let doc = roxmltree::Document::parse(&first).unwrap();
    let (pos, vel, spin, radius) = (
        vtp_array(&doc, "position"),
        vtp_array(&doc, "velocity"),
        vtp_array(&doc, "spin"),
        vtp_array(&doc, "radius"),
    );
    for (i, r) in written.iter().enumerate() {
        assert_eq!(radius[i][0].to_bits(), r[0].to_bits(), "sphere {i} radius");
        for k in 0..3 {
            assert_eq!(pos[i][k].to_bits(), r[2 + k].to_bits(), "sphere {i} x{k}");
            assert_eq!(vel[i][k].to_bits(), r[5 + k].to_bits(), "sphere {i} v{k}");
            assert_eq!(spin[i][k].to_bits(), r[8 + k].to_bits(), "sphere {i} w{k}");
        }
    }
}

#[test]
fn a_bad_packing_is_a_scene_error_naming_the_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let from = "[packing]\nfile = \"bad.csv\"\n";
    std::fs::write(d.join("s.toml"), pile(0.01, from)).unwrap();
    let header = "name,material,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz,fixed\n";
    let cases = [
        (
            format!("{header},grain,0.01,1.0,0,0,0.5,0,0,0,0,0,NaN,false\n"),
            "line 2, wz",
        ),
        (
            format!("{header},grain,-0.01,1.0,0,0,0.5,0,0,0,0,0,0,false\n"),
            "line 2, radius",
        ),
        (
            format!("{header},sand,0.01,1.0,0,0,0.5,0,0,0,0,0,0,false\n"),
            "unknown material `sand`",
        ),
        (
            format!("{header},grain,0.01,1.0,0,0,0.5,0,0,0,0,0\n"),
            "bad.csv",
        ),
        ("radius,x\n1,2\n".to_string(), "the columns must be"),
        (
            format!("{header}print(1),grain,0.01,1.0,0,0,0.5,0,0,0,0,0,0,false\n"),
            "line 2, name",
        ),
    ];
    for (text, expect) in cases {
        std::fs::write(d.join("bad.csv"), &text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
            .args(["check", "s.toml"])
            .current_dir(d)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(expect), "{text}: wanted {expect:?} in {err}");
        assert!(err.contains("bad.csv"), "names the file: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// An atom of the LIGGGHTS test: ID, type, diameter, density, position, velocity, spin.
type Atom = (u32, u32, f64, f64, [f64; 3], [f64; 3], [f64; 3]);

const ATOMS: [Atom; 3] = [
    (
        1,
        1,
        0.3,
        2600.0,
        [0.1, 0.2, 0.3],
        [0.1, -0.2, 0.3],
        [1.5, 0.0, -2.0],
    ),
    (
        2,
        2,
        0.2,
        1000.0,
        [-0.5, 0.25, 0.125],
        [0.0, 0.0, 0.123_456_789_012_345_68],
        [0.0; 3],
    ),
    (
        3,
        1,
        0.25,
        2600.0,
        [0.6, -0.4, 1.0 / 3.0],
        [0.0; 3],
        [0.0, 2.0 / 3.0, 0.0],
    ),
];

#[test]
fn liggghts_write_data_reads_back_exactly() {
    if !common::have("liggghts", "the LIGGGHTS data-file reader test") {
        return;
    }
    let inst =
        crossdem::adapters::liggghts::locate(&crossdem::adapters::AdapterOptions::from_env())
            .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut data =
        String::from("LIGGGHTS data file for the packing test\n\n3 atoms\n2 atom types\n\n");
    data.push_str("-1 1 xlo xhi\n-1 1 ylo yhi\n-1 1.5 zlo zhi\n\nAtoms\n\n");
    for (id, ty, dia, rho, x, _, _) in ATOMS {
        data.push_str(&format!(
            "{id} {ty} {dia:?} {rho:?} {:?} {:?} {:?}\n",
            x[0], x[1], x[2]
        ));
    }
    data.push_str("\nVelocities\n\n");
    for (id, _, _, _, _, v, w) in ATOMS {
        data.push_str(&format!(
            "{id} {:?} {:?} {:?} {:?} {:?} {:?}\n",
            v[0], v[1], v[2], w[0], w[1], w[2]
        ));
    }
    std::fs::write(d.join("in.data"), data).unwrap();
    // The smallest deck that reads the atoms and has LIGGGHTS write them back: no step runs.
    let deck = "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\n\
        communicate single vel yes\nunits si\nread_data in.data\nneighbor 0.1 bin\n\
        pair_style gran model hertz tangential history\npair_coeff * *\n\
        fix m1 all property/global youngsModulus peratomtype 1e7 1e7\n\
        fix m2 all property/global poissonsRatio peratomtype 0.3 0.3\n\
        fix m3 all property/global coefficientRestitution peratomtypepair 2 0.5 0.5 0.5 0.5\n\
        fix m4 all property/global coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5\n\
        fix integr all nve/sphere\ntimestep 1e-5\nrun 0\nwrite_data written.data\n";
    std::fs::write(d.join("in.deck"), deck).unwrap();
    let out = Command::new(&inst.binary)
        .args([
            "-in", "in.deck", "-log", "none", "-echo", "none", "-screen", "none",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let written = std::fs::read_to_string(d.join("written.data")).unwrap();
    assert!(
        written.contains("write_data"),
        "LIGGGHTS wrote it: {written}"
    );

    // A scene whose two materials are the two atom types; grain has LIGGGHTS' density, light
    // has none, so each atom keeps its own.
    let scene = r#"version = 1
name = "from_liggghts"
[time]
dt = 1e-5
duration = 1e-5
[[materials]]
name = "grain"
density = 2600.0
[[materials]]
name = "light"
[[contacts]]
between = ["grain", "light"]
normal = { model = "linear", kn = 1e6 }
[[contacts]]
between = ["grain", "grain"]
normal = { model = "linear", kn = 1e6 }
[packing]
file = "written.data"
format = "liggghts-data"
types = ["grain", "light"]
"#;
    std::fs::write(d.join("s.toml"), scene).unwrap();
    crossdem(&["run", "s.toml", "-q", "--out", "o", "--vtk", "v"], d);
    let frames = read_collection(&d.join("v"), "crossdem");
    let text = std::fs::read_to_string(d.join("v").join(&frames[0].1)).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let (pos, vel, spin, radius, mat) = (
        vtp_array(&doc, "position"),
        vtp_array(&doc, "velocity"),
        vtp_array(&doc, "spin"),
        vtp_array(&doc, "radius"),
        vtp_array(&doc, "material"),
    );
    // In atom-ID order, whatever order LIGGGHTS wrote them in, every value exact: write_data
    // keeps 17 significant digits.
    for (i, (_, ty, dia, _, x, v, w)) in ATOMS.iter().enumerate() {
        assert_eq!(radius[i][0], 0.5 * dia, "atom {i}");
        assert_eq!(mat[i][0], (*ty - 1) as f64);
        assert_eq!(pos[i], x.to_vec(), "atom {i}");
        assert_eq!(vel[i], v.to_vec(), "atom {i}");
        assert_eq!(spin[i], w.to_vec(), "atom {i}");
    }
}

#[test]
fn yade_export_text_reads_back_to_its_six_digits() {
    let Some(inst) = common::yade_here("the YADE text reader test") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spheres = [
        ([0.123_456_789_012_345_68, 2.0 / 3.0, 0.5], 0.15),
        ([-0.5, 0.25, 0.125], 1.0 / 7.0),
    ];
    let mut script = String::from("from yade import *\nfrom yade import export, utils\n");
    for (x, r) in spheres {
        script.push_str(&format!(
            "O.bodies.append(utils.sphere(({:?}, {:?}, {:?}), {r:?}))\n",
            x[0], x[1], x[2]
        ));
    }
    script.push_str("export.text('written.txt')\n");
    std::fs::write(d.join("export.py"), script).unwrap();
    // As the adapter runs YADE: its module on the path, not YADE's own launcher, so no servers
    // start, and through crossdem's, so that yade's directory in /tmp goes when it ends.
    std::fs::write(d.join("launch.py"), crossdem::adapters::yade::LAUNCHER).unwrap();
    let out = Command::new(&inst.python)
        .args(["launch.py", "export.py"])
        .env("PYTHONPATH", &inst.module_dir)
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let written = std::fs::read_to_string(d.join("written.txt")).unwrap();
    assert!(written.starts_with("#format x_y_z_r"), "{written}");

    let scene = r#"version = 1
name = "from_yade"
[time]
dt = 1e-5
duration = 1e-5
[[materials]]
name = "grain"
density = 2600.0
[[contacts]]
between = ["grain", "grain"]
normal = { model = "linear", kn = 1e6 }
[packing]
file = "written.txt"
format = "yade-text"
material = "grain"
"#;
    std::fs::write(d.join("s.toml"), scene).unwrap();
    crossdem(&["run", "s.toml", "-q", "--out", "o", "--vtk", "v"], d);
    let frames = read_collection(&d.join("v"), "crossdem");
    let text = std::fs::read_to_string(d.join("v").join(&frames[0].1)).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let (pos, radius) = (vtp_array(&doc, "position"), vtp_array(&doc, "radius"));
    // YADE's export.text writes %g, six significant digits (measured: 0.123457 for
    // 0.12345678901234568): the reader takes exactly what the file holds, which is the
    // original to half a unit of the sixth significant digit (≤ 5e-6 relative) and no closer.
    let rows: Vec<Vec<f64>> = written
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    for (i, (x, r)) in spheres.iter().enumerate() {
        assert_eq!(
            pos[i],
            rows[i][..3].to_vec(),
            "sphere {i}: the file's values"
        );
        assert_eq!(radius[i][0], rows[i][3]);
        for k in 0..3 {
            assert!(
                (pos[i][k] - x[k]).abs() <= 5e-6 * x[k].abs(),
                "sphere {i} x{k}"
            );
        }
        assert!((radius[i][0] - r).abs() <= 5e-6 * r);
    }
}

/// A jittered grid: the same radii as the regular one (the jitter draws from its own stream),
/// every centre moved by at most a = jitter·(spacing − 2·r_max)/(2√3) along each axis, no two
/// spheres touching even at jitter = 1, and the same packing for the same seed.
#[test]
fn a_jittered_grid_keeps_its_radii_and_never_starts_in_contact() {
    let grid = |jitter: f64| {
        let body = GRID.replace("seed = 7", &format!("seed = 7\njitter = {jitter:?}"));
        crossdem::scene::parse(&pile(0.01, &body), Path::new("jitter.toml"))
    };
    let regular = grid(0.0).unwrap();
    let shaken = grid(1.0).unwrap();
    let again = grid(1.0).unwrap();
    let (spacing, rmax) = (0.021, 0.01);
    let a = (spacing - 2.0 * rmax) / (2.0 * 3f64.sqrt());
    let mut moved = 0;
    for ((r, s), t) in regular
        .spheres
        .iter()
        .zip(&shaken.spheres)
        .zip(&again.spheres)
    {
        assert_eq!(r.radius, s.radius);
        assert_eq!(s.position, t.position, "same seed, same packing");
        let d = s.position - r.position;
        assert!(d.iter().all(|c| c.abs() <= a), "{d:?} beyond {a}");
        moved += usize::from(d.norm() > 0.1 * a);
    }
    assert!(moved >= 20, "{moved} of 28 spheres moved visibly");
    let pos: Vec<_> = shaken.spheres.iter().map(|s| s.position).collect();
    let rad: Vec<_> = shaken.spheres.iter().map(|s| s.radius).collect();
    assert!(crossdem::pairs::overlapping_pairs(&pos, &rad).is_empty());
    for (bad, why) in [(1.5, "must be in [0, 1]"), (-0.1, "must be in [0, 1]")] {
        let e = grid(bad).unwrap_err().to_string();
        assert!(e.contains("grids[0].jitter") && e.contains(why), "{e}");
    }
    let touching = GRID
        .replace("spacing = 0.021", "spacing = 0.02")
        .replace("seed = 7", "seed = 7\njitter = 0.5");
    let e = crossdem::scene::parse(&pile(0.01, &touching), Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no room to jitter"), "{e}");
}

/// Every frame of a collection: (time, positions, velocities, radii).
type Frames = Vec<(f64, Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>)>;

fn frames_of(dir: &Path, stem: &str) -> Frames {
    read_collection(dir, stem)
        .into_iter()
        .map(|(t, f)| {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            let doc = roxmltree::Document::parse(&text).unwrap();
            (
                t,
                vtp_array(&doc, "position"),
                vtp_array(&doc, "velocity"),
                vtp_array(&doc, "radius"),
            )
        })
        .collect()
}

/// The largest |Δ| of positions and of velocities between two runs' frames of the same rows
/// (same times), over the rows with t ≤ `until`.
fn frame_gap(a: &Frames, b: &Frames, until: f64) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "the same rows");
    let gap = |x: &[Vec<f64>], y: &[Vec<f64>]| {
        assert_eq!(x.len(), y.len());
        x.iter()
            .zip(y)
            .flat_map(|(p, q)| p.iter().zip(q).map(|(u, v)| (u - v).abs()))
            .fold(0.0f64, f64::max)
    };
    let (mut dx, mut dv) = (0.0f64, 0.0f64);
    for (fa, fb) in a.iter().zip(b) {
        assert_eq!(fa.0, fb.0, "frames at the same times");
        assert_eq!(fa.3, fb.3, "the same radii, in the same order");
        if fa.0 <= until {
            dx = dx.max(gap(&fa.1, &fb.1));
            dv = dv.max(gap(&fa.2, &fb.2));
        }
    }
    (dx, dv)
}

/// stack9 shortened to 0.2 s (2,000 steps) with a row every 300 steps, so that the last row
/// (step 2,000) is not a multiple of the output interval and the engines must dump it anyway.
fn short_stack(d: &Path) {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/stack9.toml"))
            .unwrap();
    let text = text
        .replace("duration = 5.0", "duration = 0.2")
        .replace("every = 1\n", "every = 300\n");
    assert!(text.contains("duration = 0.2") && text.contains("every = 300"));
    std::fs::write(d.join("s9.toml"), text).unwrap();
}

/// `run --engine yade|liggghts --vtk DIR` writes the engine's states beside the core's: one
/// frame per trace row at the trace's times, the tracked sphere's z and v_z exactly the
/// trace's, and every sphere where the core has it to the scene's step-by-step bound.
#[test]
fn engine_runs_write_paraview_files_beside_the_cores() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    short_stack(d);
    crossdem(&["run", "s9.toml", "-q", "--out", "o", "--vtk", "v"], d);
    let core = frames_of(&d.join("v"), "crossdem");
    assert_eq!(core.len(), 8, "rows at 0, 300, …, 1,800 and 2,000 steps");
    for engine in ["yade", "liggghts"] {
        if !common::have(engine, "its --vtk frames") {
            continue;
        }
        crossdem(
            &[
                "run", "s9.toml", "-q", "--out", "o", "--engine", engine, "--vtk", "v",
            ],
            d,
        );
        let frames = frames_of(&d.join("v"), engine);
        let trace =
            crossdem::trace::Trace::read_csv(&d.join("o").join(engine).join("trace.csv")).unwrap();
        assert_eq!(frames.len(), trace.len(), "{engine}: a frame per trace row");
        let (t, z, vz) = (
            trace.get("t").unwrap(),
            trace.get("top.z").unwrap(),
            trace.get("top.vz").unwrap(),
        );
        for (k, f) in frames.iter().enumerate() {
            assert_eq!(f.0, t[k], "{engine}: frame {k} at the row's time");
            // The top sphere is the scene's ninth: the frames are in the scene's order.
            assert_eq!(
                f.1[8][2].to_bits(),
                z[k].to_bits(),
                "{engine}: top.z row {k}"
            );
            assert_eq!(
                f.2[8][2].to_bits(),
                vz[k].to_bits(),
                "{engine}: top.vz row {k}"
            );
            assert!(
                f.3.iter().all(|r| r[0] == 0.5),
                "{engine}: the scene's radii"
            );
        }
        // The scene holds top.z to 1e-9 m against both engines over [0, 1.5 s] (step by step,
        // before chaos); every sphere is held to the same here. The laws are the same linear
        // spring, so what is left is round-off: measured 3.6e-15 m (YADE), 0 (LIGGGHTS).
        let (dx, dv) = frame_gap(&core, &frames, f64::INFINITY);
        eprintln!("stack9, 0.2 s: crossdem vs {engine}: |Δx| ≤ {dx:e} m, |Δv| ≤ {dv:e} m/s");
        assert!(dx <= 1e-9, "{engine}: positions differ by {dx:e} m");
        // Velocities: measured 2.5e-13 m/s (YADE), 6e-16 (LIGGGHTS); held to the position
        // bound per unit of the run's 0.2 s, 5e-9 m/s.
        assert!(dv <= 5e-9, "{engine}: velocities differ by {dv:e} m/s");
    }
}

/// The staged specimen of tests/staged.rs (27 spheres, μ = 0 while the servo consolidates, the
/// rule's μ = 0.75 back for the compression), in each engine and in the core under that
/// engine's conventions, both with --vtk: the staged script's and deck's particle output, and
/// LIGGGHTS' friction change (its `run 0` set-up with half-step velocities) leaves no trace in
/// the frames.
#[test]
fn staged_engine_frames_follow_the_core_under_their_conventions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/staged.toml"),
    )
    .unwrap();
    let until = "until = { stress_tolerance = 0.01, mean_speed_below = 1e-6, max_time = 0.1 }\n";
    assert!(text.contains(until));
    let text = text.replace(
        until,
        &format!("{until}contacts = [{{ between = [\"grain\", \"grain\"], mu = 0.0 }}]\n"),
    );
    std::fs::write(d.join("st.toml"), text).unwrap();
    // Up to where tests/staged.rs compares each engine step by step: YADE the whole run, LIGGGHTS
    // until its neighbour-list event after 0.115 s.
    for (engine, until) in [("yade", f64::INFINITY), ("liggghts", 0.115)] {
        if !common::have(engine, "its staged --vtk frames") {
            continue;
        }
        crossdem(
            &[
                "run", "st.toml", "-q", "--out", "o", "--engine", engine, "--vtk", "v",
            ],
            d,
        );
        crossdem(
            &[
                "run", "st.toml", "-q", "--out", "o", "--as", engine, "--vtk", "v",
            ],
            d,
        );
        let frames = frames_of(&d.join("v"), engine);
        let core = frames_of(&d.join("v"), &format!("crossdem@{engine}"));
        let trace =
            crossdem::trace::Trace::read_csv(&d.join("o").join(engine).join("trace.csv")).unwrap();
        assert_eq!(frames.len(), trace.len(), "{engine}: a frame per trace row");
        assert_eq!(frames.len(), 26, "{engine}: 1,250 steps, a row every 50");
        // tests/staged.rs holds every column to 1e-9 (YADE) and 1e-8 (LIGGGHTS) of its largest
        // value; the positions here to 1e-9 of the 1.5 m specimen, the velocities to 1e-9 of
        // the 5.6 m/s the fastest sphere reaches. Measured: 1.7e-13 m and 4.8e-11 m/s (YADE),
        // 3.4e-14 m and 1.3e-11 m/s (LIGGGHTS, to 0.115 s), through the friction change at
        // 0.1 s.
        let (dx, dv) = frame_gap(&core, &frames, until);
        eprintln!("staged: crossdem@{engine} vs {engine}: |Δx| ≤ {dx:e} m, |Δv| ≤ {dv:e} m/s");
        assert!(dx <= 1.5e-9, "{engine}: positions differ by {dx:e} m");
        assert!(dv <= 5.6e-9, "{engine}: velocities differ by {dv:e} m/s");
    }
}

/// Only the core writes a packing; the analytic solution has no particles to show.
#[test]
fn vtk_and_packings_are_refused_where_nothing_writes_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    short_stack(d);
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_crossdem"))
            .args(args)
            .current_dir(d)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} must be refused");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = run(&["run", "analytic:s9.toml", "--vtk", "v"]);
    assert!(e.contains("--vtk") && e.contains("analytic"), "{e}");
    let e = run(&[
        "run",
        "s9.toml",
        "--engine",
        "yade",
        "--write-packing",
        "p.csv",
    ]);
    assert!(e.contains("--write-packing") && e.contains("yade"), "{e}");
}
