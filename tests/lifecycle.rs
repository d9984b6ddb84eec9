//! Processes, files and locks (issue 12): a signal to crossdem stops every engine process it
//! started, removes its work directory and partial outputs, and exits 128 + the signal; a
//! timeout kills grandchildren too; a second run into a locked `--out` refuses; a SIGKILLed
//! run's leftovers are recognised and swept by the next run.
//!
//! The live tests run YADE and LIGGGHTS (and LIGGGHTS under `mpirun -np 2`) on a scene that
//! runs for minutes, interrupted after it started. Where an engine is absent they say so
//! loudly and skip; under `CI` a missing engine fails. The fake-engine tests need only `sh`.

mod common;
use crossdem::adapters::{liggghts, yade, AdapterOptions};
use std::collections::BTreeSet;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

fn in_ci() -> bool {
    std::env::var_os("CI").is_some()
}

/// Whether the engine can run here; in CI it must.
fn engine_here(engine: &str, mpi: bool) -> bool {
    let opts = AdapterOptions::from_env();
    let found = match engine {
        "yade" => yade::locate(yade::Precision::Double, &opts).map(|_| ()),
        _ => liggghts::locate(&opts).map(|_| ()),
    };
    let found = found.and_then(|()| {
        if mpi {
            liggghts::mpirun().map(|_| ())
        } else {
            Ok(())
        }
    });
    match found {
        Ok(()) => true,
        Err(e) => {
            assert!(!in_ci(), "CI must have {engine} (mpi: {mpi}): {e}");
            eprintln!("!!! {engine} NOT FOUND (mpi: {mpi}): lifecycle test not run ({e})");
            false
        }
    }
}

/// 1,000 spheres settling for 757,546 steps: minutes in either engine, so still running
/// whenever a test interrupts it. Output every 100,000 steps keeps the engines' files small.
const GRID: &str = r#"version = 1
name = "lifecycle-grid"
description = "1000 spheres settling in a box for far longer than a test waits"
gravity = [0.0, 0.0, -9.81]

[time]
dt_fraction = 0.1
duration = 1000.0

[[materials]]
name = "grain"
density = 2600.0

[[materials]]
name = "wall"

[[contacts]]
between = ["grain", "grain"]
normal = { model = "linear", kn = 1e6 }
damping = { model = "ratio", zeta = 0.05 }
tangential = { model = "none" }
rolling = { model = "none" }

[[contacts]]
between = ["grain", "wall"]
normal = { model = "linear", kn = 1e6 }
damping = { model = "ratio", zeta = 0.05 }
tangential = { model = "none" }
rolling = { model = "none" }

[[grids]]
material = "grain"
origin = [0.25, 0.25, 0.25]
counts = [10, 10, 10]
spacing = 0.5
radius_min = 0.2
radius_max = 0.2
seed = 1

[[planes]]
name = "bottom"
material = "wall"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[output]
every = 100000
"#;

/// A process as `/proc` shows it.
#[derive(Debug, Clone)]
struct Proc {
    pid: i32,
    ppid: i32,
    pgid: i32,
    start: u64,
    zombie: bool,
    comm: String,
}

fn stat(pid: i32) -> Option<Proc> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let close = s.rfind(')')?;
    let comm = s.get(s.find('(')? + 1..close)?.to_string();
    let f: Vec<&str> = s[close + 1..].split_whitespace().collect();
    Some(Proc {
        pid,
        ppid: f[1].parse().ok()?,
        pgid: f[2].parse().ok()?,
        start: f[19].parse().ok()?,
        zombie: matches!(f[0], "Z" | "X"),
        comm,
    })
}

fn all_procs() -> Vec<Proc> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse().ok())
        .filter_map(stat)
        .collect()
}

fn cwd(pid: i32) -> Option<PathBuf> {
    std::fs::read_link(format!("/proc/{pid}/cwd")).ok()
}

/// Whether this very process (pid and start time) still runs (a zombie does not).
fn alive(p: &Proc) -> bool {
    stat(p.pid).is_some_and(|q| q.start == p.start && !q.zombie)
}

fn descends_from(p: &Proc, root: i32, procs: &[Proc]) -> bool {
    let mut cur = p.ppid;
    for _ in 0..64 {
        if cur == root {
            return true;
        }
        match procs.iter().find(|q| q.pid == cur) {
            Some(q) if q.ppid > 1 => cur = q.ppid,
            _ => return false,
        }
    }
    false
}

/// Kills what a failed test may leave, so that one failure does not leave sleepers behind.
struct Cleanup(Vec<Proc>);

impl Drop for Cleanup {
    fn drop(&mut self) {
        for p in &self.0 {
            if alive(p) {
                // SAFETY: kill(2) on a process this test started (checked by start time).
                unsafe {
                    libc::kill(p.pid, libc::SIGKILL);
                }
            }
        }
    }
}

fn crossdem(args: &[&str], env: &[(&str, &Path)]) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crossdem"));
    c.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().expect("crossdem starts")
}

fn wait_within(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

fn output_of(child: Child) -> String {
    let o = child.wait_with_output().unwrap();
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The engine processes of a crossdem run: descendants of `crossdem` working in its
/// `crossdem-<label>-*` work directory. Waits until at least `n` of them run.
fn engine_of(crossdem: i32, label: &str, n: usize) -> (Vec<Proc>, PathBuf) {
    let prefix = format!("crossdem-{label}-");
    let tmp = std::env::temp_dir().canonicalize().unwrap();
    let start = Instant::now();
    loop {
        let procs = all_procs();
        let mut found: Vec<(Proc, PathBuf)> = Vec::new();
        for p in &procs {
            if p.zombie || !descends_from(p, crossdem, &procs) {
                continue;
            }
            let Some(c) = cwd(p.pid) else { continue };
            let Ok(rest) = c.strip_prefix(&tmp) else {
                continue;
            };
            let Some(first) = rest.components().next() else {
                continue;
            };
            let name = first.as_os_str().to_string_lossy();
            if name.starts_with(&prefix) {
                found.push((p.clone(), tmp.join(&*name)));
            }
        }
        if found.len() >= n {
            let dir = found[0].1.clone();
            return (found.into_iter().map(|f| f.0).collect(), dir);
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "no {n} engine processes of crossdem {crossdem} in a {prefix}* directory after 90 s \
             (found {found:?})"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every file and folder below `dir`, relative; none where `dir` is gone (a run's lock takes
/// the output folder it made, when nothing was written into it).
fn tree(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    if !dir.exists() {
        return out;
    }
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            out.insert(p.strip_prefix(dir).unwrap().display().to_string());
            if e.file_type().unwrap().is_dir() {
                stack.push(p);
            }
        }
    }
    out
}

/// A finished output set from an earlier run, to see that an interrupted run leaves it whole.
fn seed_old_set(out: &Path, engine: &str) {
    let d = out.join(engine);
    std::fs::create_dir_all(&d).unwrap();
    for f in ["trace.csv", "summary.json", "meta.json"] {
        std::fs::write(d.join(f), format!("old {f}\n")).unwrap();
    }
}

fn assert_old_set_whole(out: &Path, engine: &str) {
    let expected: BTreeSet<String> = [
        engine.to_string(),
        format!("{engine}/meta.json"),
        format!("{engine}/summary.json"),
        format!("{engine}/trace.csv"),
    ]
    .into_iter()
    .collect();
    // No partial file, no staging folder, no lock: only the old set.
    assert_eq!(tree(out), expected, "left in {}", out.display());
    for f in ["trace.csv", "summary.json", "meta.json"] {
        let text = std::fs::read_to_string(out.join(engine).join(f)).unwrap();
        assert_eq!(text, format!("old {f}\n"));
    }
}

fn assert_all_gone(engine: &[Proc], workdir: &Path) {
    let left: Vec<&Proc> = engine.iter().filter(|p| alive(p)).collect();
    assert!(left.is_empty(), "engine processes still running: {left:?}");
    // Reaped too: crossdem is its descendants' subreaper, and one it leaves unreaped becomes a
    // zombie of init, which on a machine whose init does not reap (a container's) stays for good.
    let unreaped: Vec<&Proc> = engine
        .iter()
        .filter(|p| stat(p.pid).is_some_and(|q| q.start == p.start))
        .collect();
    assert!(
        unreaped.is_empty(),
        "engine processes killed but never reaped (zombies): {unreaped:?}"
    );
    let groups: BTreeSet<i32> = engine.iter().map(|p| p.pgid).collect();
    let procs = all_procs();
    let strays: Vec<&Proc> = procs
        .iter()
        .filter(|p| !p.zombie)
        .filter(|p| groups.contains(&p.pgid) || cwd(p.pid).is_some_and(|c| c.starts_with(workdir)))
        .collect();
    assert!(
        strays.is_empty(),
        "processes left in the engines' groups or work directory: {strays:?}"
    );
    assert!(
        !workdir.exists(),
        "work directory {} left",
        workdir.display()
    );
}

/// Runs the grid in `engine` (with `extra` flags), interrupts crossdem with `sig` once the
/// engine processes run, and checks that crossdem exits 128 + sig within seconds, leaving no
/// process, no work directory, no partial output and the earlier output set whole.
fn interrupt_live(engine: &str, extra: &[&str], sig: i32, label: &str, engine_procs: usize) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("grid.toml");
    std::fs::write(&scene, GRID).unwrap();
    let out = dir.path().join("out");
    seed_old_set(&out, engine);
    let mut args = vec![
        "run",
        scene.to_str().unwrap(),
        "--engine",
        engine,
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    let mut child = crossdem(&args, &[]);
    let pid = child.id() as i32;
    let (_, workdir) = engine_of(pid, &format!("{engine}-lifecycle-grid"), engine_procs);
    // Let the engine get into its run loop.
    std::thread::sleep(Duration::from_millis(500));
    // libyade's own directory in /tmp, which the launcher named in the work directory.
    let yade_tmp = (engine == "yade").then(|| yade_outside(&workdir));
    if engine == "liggghts" {
        // Open MPI's session directory, which it never removes by itself, is in the work
        // directory (the engine's TMPDIR), so it goes with it.
        let tmp = workdir.join(crossdem::adapters::process::ENGINE_TMP);
        let names: Vec<String> = std::fs::read_dir(&tmp)
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        assert!(
            names.iter().any(|n| n.starts_with("ompi.")),
            "{label}: no Open MPI session directory in {}: {names:?}",
            tmp.display()
        );
    }
    // Everything crossdem started by now, in the work directory or not (a LIGGGHTS outside
    // mpirun starts an `orted` of its own).
    let snapshot = all_procs();
    let procs: Vec<Proc> = snapshot
        .iter()
        .filter(|p| !p.zombie && descends_from(p, pid, &snapshot))
        .cloned()
        .collect();
    let _cleanup = Cleanup(procs.clone());
    let sent = Instant::now();
    // SAFETY: kill(2) on the crossdem this test started; only crossdem, not its group.
    unsafe {
        libc::kill(pid, sig);
    }
    let status = wait_within(&mut child, Duration::from_secs(10));
    let took = sent.elapsed();
    let text = output_of(child);
    let status = status.unwrap_or_else(|| panic!("{label}: crossdem did not exit in 10 s"));
    eprintln!(
        "=== {label}: exit {:?} {:.0} ms after the signal; processes crossdem had started: {} \
         ({}) ===\n{}",
        status.code(),
        took.as_secs_f64() * 1e3,
        procs.len(),
        procs
            .iter()
            .map(|p| format!("{} {}", p.comm, p.pid))
            .collect::<Vec<_>>()
            .join(", "),
        text.trim()
    );
    assert_eq!(status.code(), Some(128 + sig), "{label}: {text}");
    assert!(text.contains("crossdem: stopped by SIG"), "{text}");
    assert!(text.contains("removed 1 work directory"), "{text}");
    assert_all_gone(&procs, &workdir);
    if let Some(d) = yade_tmp {
        assert!(!d.exists(), "{label}: yade's {} left", d.display());
    }
    assert_old_set_whole(&out, engine);
    assert!(took < Duration::from_secs(5), "{label}: took {took:?}");
}

/// The directory that libyade made in /tmp for the run in `workdir`, as the launcher named
/// it there (`lifecycle::OUTSIDE_FILE`) once yade was imported; it exists while the run does.
fn yade_outside(workdir: &Path) -> PathBuf {
    let note = workdir.join(crossdem::lifecycle::OUTSIDE_FILE);
    let start = Instant::now();
    let text = loop {
        match std::fs::read_to_string(&note) {
            Ok(t) => break t,
            Err(e) if start.elapsed() > Duration::from_secs(60) => {
                panic!("the launcher wrote no {} in 60 s: {e}", note.display())
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    let dir = PathBuf::from(text.trim());
    assert!(
        dir.starts_with("/tmp") && dir.is_dir(),
        "{} names {}",
        note.display(),
        dir.display()
    );
    dir
}

/// A YADE run stopped by its timeout leaves no directory in /tmp either: the launcher never
/// gets to remove it, the harness does, from the work directory's note (kept here with
/// `--keep`, so that the test can read which directory it was).
#[test]
fn a_yade_timeout_leaves_nothing_in_tmp() {
    if !engine_here("yade", false) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("grid.toml");
    std::fs::write(&scene, GRID).unwrap();
    let out = dir.path().join("out");
    let args = [
        "run",
        scene.to_str().unwrap(),
        "--engine",
        "yade",
        "--timeout",
        "8",
        "--keep",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    let text = output_of(crossdem(&args, &[]));
    assert!(text.contains("engine hung: killed after 8 s"), "{text}");
    let workdir = common::kept_work_dir(&text);
    let note = workdir.join(crossdem::lifecycle::OUTSIDE_FILE);
    let named = std::fs::read_to_string(&note).unwrap_or_else(|e| panic!("{text}\n{e}"));
    let yade_tmp = PathBuf::from(named.trim());
    std::fs::remove_dir_all(&workdir).unwrap();
    assert!(yade_tmp.starts_with("/tmp"), "{}", yade_tmp.display());
    assert!(!yade_tmp.exists(), "yade's {} left", yade_tmp.display());
}

/// A YADE run stopped after libyade has made its directory but before the launcher has named
/// it (the 0.03 s of yade's import between the two, where a SIGINT 0.40–0.45 s into a run
/// landed) leaves nothing either: the kill lets the launcher name it first. A stand-in yade
/// holds that window open for 1.5 s, across the run's 1 s timeout, with its directory in the
/// temporary directory crossdem is given.
#[test]
fn a_yade_stopped_before_it_names_its_directory_leaves_nothing() {
    let Some(inst) = common::yade_here("naming-window test (it uses YADE's interpreter)") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (fake, tmp) = (dir.path().join("fake"), dir.path().join("tmp"));
    std::fs::create_dir_all(fake.join("yade")).unwrap();
    std::fs::create_dir(&tmp).unwrap();
    let tmp = tmp.canonicalize().unwrap();
    std::fs::write(
        fake.join("yade/__init__.py"),
        "import os, sys, time, types\n\
         made = os.path.join(os.environ['FAKE_YADE_TMP'], 'yade-fake')\n\
         os.mkdir(made)\n\
         time.sleep(1.5)\n\
         class _O:\n    def tmpFilename(self):\n        return os.path.join(made, 'tmp-0')\n\
         w = types.ModuleType('yade.wrapper')\nw.Omega = _O\nsys.modules['yade.wrapper'] = w\n\
         from yade import system\nO = _O()\ntime.sleep(60)\n",
    )
    .unwrap();
    std::fs::write(fake.join("yade/system.py"), "").unwrap();
    let args = [
        "run",
        "drop-elastic",
        "--engine",
        "yade",
        "--timeout",
        "1",
        "-q",
        "--out",
    ];
    let out = dir.path().join("out");
    let mut args = args.to_vec();
    args.push(out.to_str().unwrap());
    let text = output_of(crossdem(
        &args,
        &[
            ("CROSSDEM_YADE_PYTHON", &inst.python),
            ("CROSSDEM_YADE_MODULES", &fake),
            ("TMPDIR", &tmp),
            ("FAKE_YADE_TMP", &tmp),
        ],
    ));
    assert!(text.contains("engine hung: killed after 1 s"), "{text}");
    let left: Vec<_> = std::fs::read_dir(&tmp)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        left.is_empty(),
        "left in the temporary directory: {left:?}\n{text}"
    );
}

#[test]
fn sigint_stops_a_live_yade_run_and_cleans_up() {
    if engine_here("yade", false) {
        interrupt_live("yade", &[], libc::SIGINT, "yade SIGINT", 1);
    }
}

#[test]
fn sigterm_stops_a_live_liggghts_run_and_cleans_up() {
    if engine_here("liggghts", false) {
        interrupt_live("liggghts", &[], libc::SIGTERM, "liggghts SIGTERM", 1);
    }
}

#[test]
fn sigint_stops_liggghts_under_mpi_with_every_rank() {
    if engine_here("liggghts", true) {
        // mpirun and its two ranks, each rank in a process group of its own.
        interrupt_live(
            "liggghts",
            &["--mpi", "2"],
            libc::SIGINT,
            "liggghts --mpi 2 SIGINT",
            3,
        );
    }
}

#[test]
fn sigint_stops_the_core_and_releases_the_lock() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("grid.toml");
    std::fs::write(&scene, GRID).unwrap();
    let out = dir.path().join("out");
    seed_old_set(&out, "crossdem");
    let mut child = crossdem(
        &[
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-q",
        ],
        &[],
    );
    let lock = out.join(".crossdem.lock");
    let start = Instant::now();
    while !lock.exists() {
        assert!(start.elapsed() < Duration::from_secs(30), "no lock taken");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on the crossdem this test started.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = wait_within(&mut child, Duration::from_secs(5)).expect("exits at once");
    let text = output_of(child);
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(
        text.contains("no engine was running") && text.contains("1 lock"),
        "{text}"
    );
    assert_old_set_whole(&out, "crossdem");
}

/// A signal between two of the ParaView writer's collection writes (once a second) costs the
/// collection nothing: the cleanup writes it whole, listing exactly the frame files the run
/// finished, in order (before, a Ctrl-C after 4 s left 3,942 frames and a collection of the
/// first 2,825).
#[test]
fn sigint_during_vtk_output_leaves_the_whole_collection() {
    let dir = tempfile::tempdir().unwrap();
    let vtk = dir.path().join("vtk");
    let mut child = crossdem(
        &[
            "run",
            "drop-damped",
            "--vtk",
            vtk.to_str().unwrap(),
            "--out",
            dir.path().join("out").to_str().unwrap(),
            "-q",
        ],
        &[],
    );
    let frames = |d: &Path| {
        std::fs::read_dir(d).map_or(0, |e| {
            e.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(".vtp"))
                .count()
        })
    };
    // Past the first collection write, and then into the second before the next one.
    let start = Instant::now();
    while frames(&vtk) < 200 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no frames written"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: kill(2) on the crossdem this test started.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = wait_within(&mut child, Duration::from_secs(10)).expect("exits at once");
    let text = output_of(child);
    assert_eq!(status.code(), Some(130), "{text}");
    let pvd = vtk.join("crossdem.pvd");
    assert!(text.contains(&format!("wrote {}", pvd.display())), "{text}");
    let collection = std::fs::read_to_string(&pvd).unwrap();
    let listed: Vec<&str> = collection
        .lines()
        .filter_map(|l| l.split("file=\"").nth(1)?.split('"').next())
        .collect();
    let n = frames(&vtk);
    assert!(n > 200, "{n} frames");
    let expected: Vec<String> = (0..n).map(|k| format!("crossdem_{k:06}.vtp")).collect();
    assert_eq!(
        listed, expected,
        "the collection lists every finished frame, in order"
    );
    assert!(
        collection.trim_end().ends_with("</VTKFile>"),
        "{collection}"
    );
    let partials = std::fs::read_dir(&vtk)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".crossdem-partial")
        })
        .count();
    assert_eq!(
        partials, 0,
        "the frame being written when the signal came is removed"
    );
}

#[test]
fn a_second_run_into_a_locked_out_refuses_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("grid.toml");
    std::fs::write(&scene, GRID).unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let mut first = crossdem(&["run", scene.to_str().unwrap(), "--out", o, "-q"], &[]);
    let start = Instant::now();
    while !out.join(".crossdem.lock").exists() {
        assert!(start.elapsed() < Duration::from_secs(30), "no lock taken");
        std::thread::sleep(Duration::from_millis(10));
    }
    for args in [
        vec!["run", "drop-damped", "--out", o, "-q"],
        vec!["verify", "drop-damped", "--out", o],
    ] {
        let t = Instant::now();
        let second = Command::new(env!("CARGO_BIN_EXE_crossdem"))
            .args(&args)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&second.stderr).into_owned();
        assert_eq!(second.status.code(), Some(2), "{args:?}: {text}");
        assert!(
            text.contains(&format!(
                "{o} is in use by another crossdem (pid {}",
                first.id()
            )),
            "{text}"
        );
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "refused only after {:?}",
            t.elapsed()
        );
    }
    // Refused runs touch nothing: all there is belongs to the first one, its lock and the
    // output set its core is streaming into (named after its pid).
    let first_pid = format!(".crossdem-partial-{}.", first.id());
    for entry in tree(&out) {
        assert!(
            entry == ".crossdem.lock" || entry.starts_with(&first_pid),
            "{entry} is not the first run's"
        );
    }
    // SAFETY: kill(2) on the crossdem this test started.
    unsafe {
        libc::kill(first.id() as i32, libc::SIGTERM);
    }
    let status = wait_within(&mut first, Duration::from_secs(5)).expect("exits");
    assert_eq!(status.code(), Some(143));
    assert!(tree(&out).is_empty(), "{:?}", tree(&out));
    // Free again.
    let again = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args(["run", "drop-damped", "--out", o, "-q"])
        .output()
        .unwrap();
    assert!(again.status.success());
}

struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fake LIGGGHTS: records its pid and directory in `$FAKE_PIDS`, starts grandchildren that
/// leave its process group (`elsewhere` also its directory), then hangs. `FAKE_MODE=exit`
/// fails at once; `FAKE_MODE=in-dir` starts only the grandchild in its directory.
const FAKE: &str = r#"#!/bin/sh
d="$FAKE_PIDS"
pwd -P > "$d/workdir.tmp" && mv "$d/workdir.tmp" "$d/workdir"
[ "$FAKE_MODE" = exit ] && exit 1
setsid sh -c 'echo $$ > "$0/in-dir.tmp"; mv "$0/in-dir.tmp" "$0/in-dir"; exec sleep 300' "$d" &
if [ "$FAKE_MODE" != in-dir ]; then
  setsid sh -c 'cd /; echo $$ > "$0/elsewhere.tmp"; mv "$0/elsewhere.tmp" "$0/elsewhere"; exec sleep 300' "$d" &
fi
echo $$ > "$d/engine.tmp" && mv "$d/engine.tmp" "$d/engine"
exec sleep 300
"#;

struct Fake {
    _dir: tempfile::TempDir,
    bin: PathBuf,
    pids: PathBuf,
}

fn fake() -> Fake {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("liggghts");
    std::fs::write(&bin, FAKE).unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    let pids = dir.path().join("pids");
    std::fs::create_dir(&pids).unwrap();
    Fake {
        _dir: dir,
        bin,
        pids,
    }
}

impl Fake {
    fn env(&self) -> Vec<(&'static str, &Path)> {
        vec![("CROSSDEM_LIGGGHTS", &self.bin), ("FAKE_PIDS", &self.pids)]
    }
    /// The processes the fake wrote down, once all of `names` exist.
    fn wait_for(&self, names: &[&str]) -> Vec<Proc> {
        let start = Instant::now();
        while !names.iter().all(|n| self.pids.join(n).exists()) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "fake did not start"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        names
            .iter()
            .map(|n| {
                let pid: i32 = std::fs::read_to_string(self.pids.join(n))
                    .unwrap()
                    .trim()
                    .parse()
                    .unwrap();
                stat(pid).unwrap_or_else(|| panic!("{n} ({pid}) is not running"))
            })
            .collect()
    }
    fn workdir(&self) -> PathBuf {
        PathBuf::from(
            std::fs::read_to_string(self.pids.join("workdir"))
                .unwrap()
                .trim(),
        )
    }
}

#[test]
fn a_timeout_kills_the_engine_and_the_grandchildren_that_left_its_group() {
    let f = fake();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("out");
    let mut env = f.env();
    env.push(("FAKE_MODE", Path::new("hang")));
    let child = crossdem(
        &[
            "run",
            "drop-damped",
            "--engine",
            "liggghts",
            "--timeout",
            "2",
            "--out",
            o.to_str().unwrap(),
        ],
        &env,
    );
    let procs = f.wait_for(&["engine", "in-dir", "elsewhere"]);
    let _cleanup = Cleanup(procs.clone());
    // The grandchildren are in process groups of their own, one outside the work directory.
    assert!(procs[1].pgid != procs[0].pgid && procs[2].pgid != procs[0].pgid);
    let workdir = f.workdir();
    let o2 = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&o2.stderr);
    assert_eq!(o2.status.code(), Some(2), "{text}");
    assert!(text.contains("engine hung: killed after 2 s"), "{text}");
    // Off a terminal the engine's status line is not drawn at all.
    assert!(
        !text.contains('\r') && !text.contains("elapsed"),
        "a status line off a terminal: {text:?}"
    );
    for p in &procs {
        assert!(!alive(p), "{p:?} survived the timeout");
    }
    assert!(!workdir.exists());
    assert!(tree(&o).is_empty(), "{:?}", tree(&o));
}

#[test]
fn sighup_stops_a_fake_engine_with_its_grandchildren_and_keep_keeps_the_work_files() {
    let f = fake();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("out");
    let mut child = crossdem(
        &[
            "run",
            "drop-damped",
            "--engine",
            "liggghts",
            "--keep",
            "--out",
            o.to_str().unwrap(),
        ],
        &f.env(),
    );
    let procs = f.wait_for(&["engine", "in-dir", "elsewhere"]);
    let _cleanup = Cleanup(procs.clone());
    let workdir = f.workdir();
    // Kept on purpose, so this test removes it, also when an assertion fails.
    let _kept = RemoveOnDrop(workdir.clone());
    // SAFETY: kill(2) on the crossdem this test started.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGHUP);
    }
    let status = wait_within(&mut child, Duration::from_secs(5)).expect("exits");
    let text = output_of(child);
    assert_eq!(status.code(), Some(129), "{text}");
    for p in &procs {
        assert!(!alive(p), "{p:?} survived SIGHUP");
    }
    // The fake and its two grandchildren at least (a grandchild caught before it turned into
    // `sleep` is an `sh` with an `mv` of its own).
    let killed: usize = text
        .split("killed ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(killed >= 3, "{text}");
    assert!(
        text.contains(&format!("work files kept in {}", workdir.display())),
        "{text}"
    );
    // Kept as a user's folder: with the deck, and without the owner mark a sweep would act on.
    assert!(workdir.join("deck.in").exists());
    assert!(!workdir.join(".crossdem-owner").exists());
    assert!(tree(&o).is_empty(), "{:?}", tree(&o));
}

#[test]
fn what_a_sigkill_leaves_is_swept_by_the_next_run() {
    let f = fake();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("out");
    let mut env = f.env();
    env.push(("FAKE_MODE", Path::new("in-dir")));
    let mut child = crossdem(
        &[
            "run",
            "drop-damped",
            "--engine",
            "liggghts",
            "--out",
            o.to_str().unwrap(),
        ],
        &env,
    );
    let procs = f.wait_for(&["engine", "in-dir"]);
    let _cleanup = Cleanup(procs.clone());
    let workdir = f.workdir();
    // A partial output of a dead run, as a write cut short by SIGKILL leaves it.
    let mut dead = Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait().unwrap();
    let partial = o.join(format!(".crossdem-partial-{dead_pid}.1-trace.csv-0"));
    std::fs::write(&partial, "half a trace").unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    // The engine itself dies with crossdem (its death signal), even so.
    let start = Instant::now();
    while alive(&procs[0]) {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the engine outlived a SIGKILLed crossdem"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // The grandchild in the work directory and the directory itself are left, recognisably.
    assert!(alive(&procs[1]));
    assert!(workdir.join(".crossdem-owner").exists());
    // The next run that makes a work directory ends both; the next run into `out` removes the
    // partial file.
    std::fs::remove_file(f.pids.join("workdir")).unwrap();
    let next = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .args(["run", "drop-damped", "--engine", "liggghts", "--out"])
        .arg(&o)
        .envs(f.env())
        .env("FAKE_MODE", "exit")
        .output()
        .unwrap();
    assert_eq!(next.status.code(), Some(2));
    let start = Instant::now();
    while alive(&procs[1]) {
        assert!(start.elapsed() < Duration::from_secs(5), "grandchild left");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!workdir.exists(), "{} left", workdir.display());
    assert!(!partial.exists());
    assert!(tree(&o).is_empty(), "{:?}", tree(&o));
}

/// Runs `args` of crossdem on a terminal: a pseudo-terminal from util-linux `script`, which
/// copies what crossdem draws there to its own stdout. `None`, loudly, without `script`.
fn on_a_terminal(args: &[&str], env: &[(&str, &Path)]) -> Option<Child> {
    let script = ["/usr/bin/script", "/bin/script"]
        .into_iter()
        .find(|p| Path::new(p).exists());
    let Some(script) = script else {
        assert!(!in_ci(), "CI must have util-linux `script`");
        eprintln!("!!! `script` NOT FOUND: the status-line test on a terminal not run");
        return None;
    };
    let command: Vec<String> = std::iter::once(env!("CARGO_BIN_EXE_crossdem"))
        .chain(args.iter().copied())
        .map(|a| format!("'{a}'"))
        .collect();
    let mut c = Command::new(script);
    c.args(["-q", "-e", "-c", &command.join(" "), "/dev/null"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        c.env(k, v);
    }
    Some(c.spawn().expect("script starts"))
}

/// On a terminal an engine run shows which engine and case run and the elapsed time, redrawn
/// in place, and erases the line before the run's error: nothing is left half drawn. (Off a
/// terminal nothing of it is written: the timeout test above.)
#[test]
fn an_engine_run_on_a_terminal_shows_its_elapsed_time_and_erases_it() {
    let f = fake();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("out");
    let mut env = f.env();
    env.push(("FAKE_MODE", Path::new("hang")));
    let args = [
        "run",
        "drop-damped",
        "--engine",
        "liggghts",
        "--timeout",
        "3",
        "--out",
        o.to_str().unwrap(),
    ];
    let Some(on) = on_a_terminal(&args, &env) else {
        return;
    };
    let procs = f.wait_for(&["engine", "in-dir", "elsewhere"]);
    let _cleanup = Cleanup(procs);
    let text = output_of(on);
    let erase = "\r\x1b[2K";
    for s in ["0:01", "0:02"] {
        let line = format!("{erase}liggghts drop-damped: running, {s} elapsed");
        assert!(text.contains(&line), "no {line:?} in {text:?}");
    }
    let last = text.rfind("elapsed").expect("a status line");
    let after = &text[last + "elapsed".len()..];
    assert!(
        after.starts_with(erase),
        "the line is not erased: {after:?}"
    );
    assert!(after.contains("engine hung: killed after 3 s"), "{text:?}");
}

/// A Ctrl-C while the status line is drawn: the cleanup's line replaces it (and the echoed
/// ^C) instead of following half of it, and the engine is killed as off a terminal.
#[test]
fn ctrl_c_on_a_terminal_erases_the_status_line_before_its_own() {
    let f = fake();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("out");
    let args = [
        "run",
        "drop-damped",
        "--engine",
        "liggghts",
        "--out",
        o.to_str().unwrap(),
    ];
    let Some(on) = on_a_terminal(&args, &f.env()) else {
        return;
    };
    let procs = f.wait_for(&["engine", "in-dir", "elsewhere"]);
    let _cleanup = Cleanup(procs.clone());
    // Past the first redraw, at one second.
    std::thread::sleep(Duration::from_millis(1600));
    // SAFETY: kill(2) on the crossdem this test started, the fake engine's parent.
    unsafe {
        libc::kill(procs[0].ppid, libc::SIGINT);
    }
    let text = output_of(on);
    let at = text
        .find("crossdem: stopped by SIGINT")
        .unwrap_or_else(|| panic!("{text:?}"));
    assert!(text[..at].contains("elapsed"), "no status line: {text:?}");
    assert!(text[..at].ends_with("\r\x1b[2K"), "{text:?}");
    for p in &procs {
        assert!(!alive(p), "{p:?} survived SIGINT");
    }
}
