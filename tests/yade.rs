//! YADE against the core (issue 3, "must show"). Live where YADE is installed (in CI it is:
//! `.ci/run` installs it, and a missing YADE there fails these tests instead of skipping them);
//! against the stored `reference/` traces otherwise, saying so loudly.

use crossdem::adapters::{yade, AdapterOptions};
use crossdem::cases;
use crossdem::compare::{align, column_diff};
use crossdem::reference::{live_or_stored, Source};
use crossdem::run::Engine;
use crossdem::scene::Setup;
use crossdem::trace::Trace;
use crossdem::Error;
use std::path::Path;
use std::time::Duration;

mod common;
use common::{core_trace, engine_trace, opts, reference_root};

fn yade_trace(setup: &Setup, adapter: AdapterOptions) -> (Trace, Source) {
    engine_trace(setup, Engine::Yade, adapter)
}

/// Step-by-step agreement of a drop: the case's declared checks against YADE (z(t), the contact
/// force, the total energy over the whole run), and every energy term to 1e-9 of E0.
fn check_drop(name: &str, adapter: AdapterOptions) -> Source {
    let setup = cases::load(name).unwrap();
    let core = common::core_obtained(&setup);
    let yade = common::engine_obtained(&setup, Engine::Yade, adapter);
    let al = align(&core.trace, &yade.trace);
    assert!(
        al.pairs.len() >= yade.trace.len() - 1,
        "times do not line up"
    );
    // Same law, same integrator once YADE starts from v(−dt/2): only round-off separates the
    // two (measured 2.8e-14 m in z, 1.1e-12 of the peak force), far inside what the case states.
    assert_eq!(common::holds_declared(&setup, &core, &yade), 3, "{name}");
    // Energies: kinetic, potential and elastic terms to 1e-9 of E0, beyond the case's own.
    let e0 = core.trace.get("e_total").unwrap()[0];
    for k in ["e_kin_trans", "e_pot", "e_el_normal", "e_total"] {
        let d = column_diff(&core.trace, &yade.trace, &al, k, None).unwrap();
        assert!(
            d.max_abs <= 1e-9 * e0,
            "{name} {k}: |Δ| = {:e} J",
            d.max_abs
        );
    }
    yade.source
}

#[test]
fn drop_elastic_matches_the_core() {
    check_drop("drop-elastic", AdapterOptions::default());
}

#[test]
fn drop_damped_matches_the_core() {
    check_drop("drop-damped", AdapterOptions::default());
}

#[test]
fn drop_damped_dissipation_matches_the_core() {
    let setup = cases::load("drop-damped").unwrap();
    let core = core_trace(&setup);
    let (yade, _) = yade_trace(&setup, AdapterOptions::default());
    let al = align(&core, &yade);
    let e0 = core.get("e_total").unwrap()[0];
    // The script books the dashpot's trapezoidal work exactly as the core does.
    let d = column_diff(&core, &yade, &al, "e_diss_normal", None).unwrap();
    assert!(d.max_abs <= 1e-9 * e0, "|Δ e_diss| = {:e} J", d.max_abs);
}

/// stack9 is chaotic: the two codes separate ×10 per 0.5 s from 1e-14 m
/// (docs/engines.md#5-what-cannot-be-made-identical), so positions are compared over the first
/// 1.5 s only, where the separation is still ~1e-12 m.
#[test]
fn stack9_top_ball_and_energies_match_for_the_first_1_5_s() {
    let setup = cases::load("stack9").unwrap();
    let core = common::core_obtained(&setup);
    let yade = common::engine_obtained(&setup, Engine::Yade, AdapterOptions::default());
    // The case's own bounds over 0–1.5 s (the top ball's height, the energies).
    assert!(common::holds_declared(&setup, &core, &yade) >= 1);
    let al = align(&core.trace, &yade.trace);
    let window = Some((0.0, 1.5));
    let e0 = core.trace.get("e_total").unwrap()[0];
    for k in [
        "e_kin_trans",
        "e_kin_rot",
        "e_pot",
        "e_el_normal",
        "e_total",
    ] {
        let d = column_diff(&core.trace, &yade.trace, &al, k, window).unwrap();
        assert!(d.max_abs <= 1e-9 * e0, "{k}: |Δ|/E0 = {:e}", d.max_abs / e0);
    }
}

/// With YADE made unfindable, the same comparisons run against the stored references.
#[test]
fn stored_references_agree_with_the_core_when_yade_is_absent() {
    let missing = AdapterOptions {
        yade_python: Some("/nonexistent/python3".into()),
        ..Default::default()
    };
    // (case, column, window): the same bounds as the live tests.
    for (name, column, window) in [
        ("drop-elastic", "ball.z", None),
        ("drop-damped", "ball.z", None),
        ("stack9", "top.z", Some((0.0, 1.5))),
    ] {
        let setup = cases::load(name).unwrap();
        let o = live_or_stored(
            &setup,
            Engine::Yade,
            &opts(missing.clone()),
            &reference_root(),
        )
        .unwrap();
        let (trace, source) = (o.trace, o.source);
        eprintln!("=== {name}: source {source} ===");
        assert!(matches!(source, Source::Stored { .. }), "{source}");
        let core = core_trace(&setup);
        let al = align(&core, &trace);
        let z = column_diff(&core, &trace, &al, column, window).unwrap();
        assert!(z.max_abs <= 1e-9, "{name}: stored |Δz| = {:e}", z.max_abs);
        let e0 = core.get("e_total").unwrap()[0];
        let e = column_diff(&core, &trace, &al, "e_total", window).unwrap();
        assert!(
            e.max_abs <= 1e-9 * e0,
            "{name}: stored |ΔE| = {:e}",
            e.max_abs
        );
    }
}

#[test]
fn yade_opens_no_socket() {
    let Some(inst) = common::yade_here("socket test") else {
        return;
    };
    let setup = cases::load("stack9").unwrap();
    let dir = tempfile::tempdir().unwrap();
    yade::generate(&setup)
        .unwrap()
        .write_to(dir.path())
        .unwrap();
    // As the harness runs it: through the launcher (which opens nothing of its own).
    std::fs::write(dir.path().join("launch.py"), yade::LAUNCHER).unwrap();
    let mut cmd = std::process::Command::new(&inst.python);
    cmd.args(["launch.py", "script.py", "trace.csv"])
        .current_dir(dir.path());
    for (k, v) in inst.env() {
        cmd.env(k, v);
    }
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let fd_dir = format!("/proc/{}/fd", child.id());
    let (mut polls, mut sockets) = (0, Vec::new());
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if let Ok(entries) = std::fs::read_dir(&fd_dir) {
            polls += 1;
            for e in entries.flatten() {
                if let Ok(target) = std::fs::read_link(e.path()) {
                    let t = target.display().to_string();
                    if t.starts_with("socket:") {
                        sockets.push(t);
                    }
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success());
    // The import alone takes ~1 s and the run ~3 s: the process was watched throughout.
    assert!(polls > 20, "only {polls} polls");
    assert!(sockets.is_empty(), "YADE opened sockets: {sockets:?}");
    assert!(dir.path().join("trace.csv").exists());
}

/// `python launch.py SCRIPT ARGS` in `dir` with `env`: (exit code, stdout, stderr).
fn launch(
    python: &Path,
    dir: &Path,
    env: &[(String, String)],
    script: &str,
    args: &[&str],
) -> (Option<i32>, String, String) {
    std::fs::write(dir.join("launch.py"), yade::LAUNCHER).unwrap();
    let out = std::process::Command::new(python)
        .arg("launch.py")
        .arg(script)
        .args(args)
        .envs(env.iter().cloned())
        .current_dir(dir)
        .output()
        .unwrap();
    let text = |b: Vec<u8>| String::from_utf8(b).unwrap();
    (out.status.code(), text(out.stdout), text(out.stderr))
}

/// The launcher's contract, against a stand-in `yade` module whose `O.tmpFilename()` names a
/// directory of the test's: the script sees the argv, `__main__` and builtins module that
/// `python SCRIPT ARGS` gives it, its exit status and traceback come through, and yade's
/// directory is removed after it when empty, kept when not, left alone without yade.
#[test]
fn the_launcher_runs_a_script_as_python_does_then_removes_yade_s_directory() {
    let Some(inst) = common::yade_here("launcher test (it uses YADE's interpreter)") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (fake, tmp) = (dir.path().join("fake"), dir.path().join("yade-tmp"));
    std::fs::create_dir_all(fake.join("yade")).unwrap();
    // Shaped as yade's own import: the Omega class in yade.wrapper, then yade.system imported
    // (which the launcher's audit hook waits for), then O.
    std::fs::write(
        fake.join("yade/__init__.py"),
        "import os, sys, types\nclass _O:\n    def tmpFilename(self):\n        \
         return os.path.join(os.environ['FAKE_YADE_TMP'], 'tmp-0')\n\
         w = types.ModuleType('yade.wrapper')\nw.Omega = _O\nsys.modules['yade.wrapper'] = w\n\
         from yade import system\nO = _O()\n",
    )
    .unwrap();
    std::fs::write(
        fake.join("yade/system.py"),
        "import os\nnoted = os.path.exists('note')\n",
    )
    .unwrap();
    let env = [
        ("PYTHONPATH".to_string(), fake.display().to_string()),
        ("FAKE_YADE_TMP".to_string(), tmp.display().to_string()),
    ];
    let script = "import sys, yade\n\
                  print('argv', sys.argv, __name__, type(__builtins__).__name__, __file__)\n\
                  if sys.argv[1] == 'raise':\n    raise ValueError('boom')\n\
                  sys.exit(int(sys.argv[1]))\n";
    std::fs::write(dir.path().join("s.py"), script).unwrap();

    std::fs::create_dir(&tmp).unwrap();
    let (code, out, _) = launch(&inst.python, dir.path(), &env, "s.py", &["3", "x"]);
    assert_eq!(code, Some(3));
    assert_eq!(out.trim(), "argv ['s.py', '3', 'x'] __main__ module s.py");
    assert!(!tmp.exists(), "yade's empty directory was left");

    std::fs::create_dir(&tmp).unwrap();
    let (code, _, err) = launch(&inst.python, dir.path(), &env, "s.py", &["raise"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("ValueError: boom") && err.contains("s.py"),
        "{err}"
    );
    assert!(!tmp.exists(), "left after an error");

    std::fs::create_dir(&tmp).unwrap();
    std::fs::write(tmp.join("saved"), "kept").unwrap();
    let (code, _, _) = launch(&inst.python, dir.path(), &env, "s.py", &["0"]);
    assert_eq!(code, Some(0));
    assert!(
        tmp.join("saved").exists(),
        "a directory with files in it is not ours to empty"
    );

    std::fs::write(dir.path().join("plain.py"), "print('no yade')\n").unwrap();
    let (code, out, _) = launch(&inst.python, dir.path(), &env, "plain.py", &[]);
    assert_eq!((code, out.trim()), (Some(0), "no yade"));
    assert!(tmp.join("saved").exists());

    // As the harness runs it: the directory is named in the work directory while yade is
    // still being imported (by the time yade.system is), so before the script starts, for a
    // run that a signal or its timeout stops before the launcher's cleanup.
    std::fs::remove_dir_all(&tmp).unwrap();
    std::fs::create_dir(&tmp).unwrap();
    let mut noted = env.to_vec();
    noted.push(("CROSSDEM_YADE_OUTSIDE".to_string(), "note".to_string()));
    std::fs::write(
        dir.path().join("n.py"),
        "import yade.system\nprint(open('note').read().strip(), yade.system.noted)\n",
    )
    .unwrap();
    let (code, out, err) = launch(&inst.python, dir.path(), &noted, "n.py", &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(out.trim(), format!("{} True", tmp.display()));
    assert!(!tmp.exists() && !dir.path().join("note.pending").exists());
    // A yade that never imports yade.system is named once its import is done.
    std::fs::write(fake.join("yade/system.py"), "noted = None\n").unwrap();
    let init = std::fs::read_to_string(fake.join("yade/__init__.py")).unwrap();
    let init = init.replace("from yade import system\n", "");
    std::fs::write(fake.join("yade/__init__.py"), init).unwrap();
    std::fs::remove_file(dir.path().join("note")).unwrap();
    std::fs::create_dir(&tmp).unwrap();
    let (code, out, err) = launch(&inst.python, dir.path(), &noted, "n.py", &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(out.trim(), format!("{} None", tmp.display()));
    // A yade that cannot name its directory still runs the script: only the cleanup is lost.
    std::fs::write(
        fake.join("yade/__init__.py"),
        "class _O:\n    def tmpFilename(self):\n        raise RuntimeError('no tmp')\nO = _O()\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("r.py"), "print('ran')\n").unwrap();
    let (code, out, err) = launch(&inst.python, dir.path(), &noted, "r.py", &[]);
    assert_eq!((code, out.trim()), (Some(0), "ran"), "{err}");
    assert!(!tmp.exists() && !dir.path().join("note.part").exists());
    // However the naming ended, its pending mark (which makes a kill wait) is gone with it.
    assert!(!dir.path().join("note.pending").exists());
}

/// The real thing: the directory libyade makes at import is gone after a launched run, which
/// also imports yade (its engine labels need `__main__`'s builtins module, which `runpy` would
/// not give) and runs a step; the control run without the launcher leaves it.
#[test]
fn a_launched_yade_leaves_no_directory_in_tmp() {
    let Some(inst) = common::yade_here("/tmp test") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let script = "import os\nfrom yade import O\nO.run(1, True)\n\
                  print('TMP', os.path.dirname(O.tmpFilename()))\n";
    std::fs::write(dir.path().join("s.py"), script).unwrap();
    let tmp_of = |out: &str| {
        let line = out.lines().find_map(|l| l.strip_prefix("TMP ")).unwrap();
        std::path::PathBuf::from(line.trim())
    };
    let (code, out, err) = launch(&inst.python, dir.path(), &inst.env(), "s.py", &[]);
    assert_eq!(code, Some(0), "{err}");
    let made = tmp_of(&out);
    assert!(
        made.starts_with("/tmp") && !made.exists(),
        "{} left",
        made.display()
    );

    let control = std::process::Command::new(&inst.python)
        .arg("s.py")
        .envs(inst.env())
        .current_dir(dir.path())
        .output()
        .unwrap();
    let made = tmp_of(&String::from_utf8(control.stdout).unwrap());
    assert!(
        made.is_dir(),
        "without the launcher yade leaves {}",
        made.display()
    );
    std::fs::remove_dir(&made).unwrap();
}

#[test]
fn a_missing_interpreter_is_reported_as_missing() {
    let setup = cases::load("drop-elastic").unwrap();
    let a = AdapterOptions {
        yade_python: Some("/nonexistent/python3".into()),
        ..Default::default()
    };
    let e = yade::run(&setup, &a).unwrap_err();
    assert!(matches!(e, Error::EngineMissing { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/python3"), "{e}");
}

/// An interpreter without YADE's modules crashes at import: the error names the case and shows
/// the end of stderr.
#[test]
fn a_crash_is_reported_with_the_stderr_tail() {
    let setup = cases::load("drop-elastic").unwrap();
    let empty = tempfile::tempdir().unwrap();
    let a = AdapterOptions {
        yade_python: Some("/usr/bin/python3".into()),
        yade_modules: Some(empty.path().to_path_buf()),
        ..Default::default()
    };
    if !Path::new("/usr/bin/python3").exists() {
        eprintln!("!!! no /usr/bin/python3: crash test not run");
        return;
    }
    let e = yade::run(&setup, &a).unwrap_err().to_string();
    assert!(e.contains("crashed") && e.contains("`drop-elastic`"), "{e}");
    assert!(e.contains("No module named 'yade'"), "{e}");
}

#[test]
fn a_hung_run_is_killed_and_reported() {
    let setup = cases::load("stack9").unwrap();
    let Some(_) = common::yade_here("timeout test") else {
        return;
    };
    let a = AdapterOptions {
        timeout: Some(Duration::from_millis(800)),
        ..AdapterOptions::from_env()
    };
    let start = std::time::Instant::now();
    let e = yade::run(&setup, &a).unwrap_err().to_string();
    assert!(e.contains("hung") && e.contains("0.8 s"), "{e}");
    assert!(start.elapsed() < Duration::from_secs(10));
}

/// A "YADE" that exits cleanly but writes garbage instead of a trace.
#[test]
fn garbled_output_is_reported_as_unreadable() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("fake-python");
    std::fs::write(
        &fake,
        "#!/bin/sh\nprintf 'not a trace\\n1,2,x\\n' > trace.csv\n",
    )
    .unwrap();
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let setup = cases::load("drop-elastic").unwrap();
    let a = AdapterOptions {
        yade_python: Some(fake),
        ..Default::default()
    };
    let e = yade::run(&setup, &a).unwrap_err().to_string();
    assert!(
        e.contains("unreadable output") && e.contains("`drop-elastic`"),
        "{e}"
    );
}

#[test]
fn what_yade_cannot_express_is_refused_with_the_reason() {
    let c = cases::find("drop-damped").unwrap();
    let mut f = crossdem::scene::parse_file(c.text, Path::new(c.file)).unwrap();
    f.contacts[0].no_tension = false;
    let s = crossdem::scene::validate(f, Path::new(c.file)).unwrap();
    let e = yade::generate(&s).unwrap_err().to_string();
    assert!(e.contains("always clamps"), "{e}");
}
