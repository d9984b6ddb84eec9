//! LIGGGHTS adapter: scene → input deck ([`deck`]) → `liggghts -in … -log …`
//! (optionally under `mpirun -np N`) → thermo log and pair dump → trace ([`parse`]).
//!
//! LIGGGHTS opens no sockets and needs no environment; what it needs is care with its
//! defaults (`limitForce` off, tangential damping on, `absolute_damping` off), with the
//! precision of its output (`thermo_modify format float %.17g` + `thermo_log`, each column a
//! self-contained formula) and with how it fails: errors go to the log (not stderr) as
//! `ERROR: …` lines with exit status 1, and a SIGTERM makes it write a restart file and exit 0,
//! which only the last step of the thermo log reveals.

pub mod deck;
mod hertz;
pub mod parse;
pub mod plan;
pub mod staged;

use super::{capture, engine_error, failure_text, process, run_error, AdapterOptions, ExternalRun};
use super::{Generated, Provenance, WorkDir};
use crate::error::{Error, Result};
use crate::scene::{
    Conventions, HistoryAtStep0, HistoryUpdate, MindlinSpring, RollingHistory, Setup, TouchAtZero,
    WallRollingSpin, WallTorqueArm,
};
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use plan::{Plan, DECK, LOG, PACKING, PAIRS, THERMO};

pub const ENGINE: &str = "liggghts";

/// LIGGGHTS' conventions: the tangential history projected onto the new tangent plane
/// (`tangential_model_history.h`), wall torque arm R − δ/2, no spring history stored in the
/// set-up pass (`shearupdate = 0`), the `epsd2` rolling moment never turned, and a wall contact's
/// spin scaled by (R − δ/2)/(R − δ) (`surface_model_default.h`), and the Mindlin spring's
/// elongation kept as its history (`tangential history`), and δ = 0 a contact on its walls
/// (`deltan <= 0` in `fix_wall_gran.cpp`, primitive and mesh) but not between spheres
/// (`rsq < radsum²` in the pair style; measured).
pub fn conventions(_scene: Conventions) -> Conventions {
    Conventions {
        tangential_history: HistoryUpdate::Project,
        wall_torque_arm: WallTorqueArm::RMinusHalfDelta,
        history_at_step0: HistoryAtStep0::Skip,
        rolling_history: RollingHistory::Keep,
        wall_rolling_spin: WallRollingSpin::OmegaArmRatio,
        mindlin_spring: MindlinSpring::Total,
        touch_at_zero: TouchAtZero::Planes,
    }
}

/// The deck and packing of a scene, or why LIGGGHTS cannot run it exactly.
pub fn generate(setup: &Setup) -> Result<Generated> {
    let plan = plan(setup)?;
    Ok(render(setup, &plan))
}

/// Builds the plan of a scene, or why LIGGGHTS cannot run it exactly: a Hertz scene's is the
/// linear skeleton's, rewritten.
pub fn plan(setup: &Setup) -> Result<Plan> {
    if hertz::any(setup) {
        return hertz::plan(setup);
    }
    deck::plan_linear(setup)
}

/// The deck and packing of a planned scene.
pub fn render(setup: &Setup, plan: &Plan) -> Generated {
    if hertz::any(setup) {
        return hertz::render(setup, plan);
    }
    deck::render_linear(setup, plan)
}

/// Where the binary is and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Installation {
    pub binary: PathBuf,
    pub found_by: String,
}

fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).find_map(|d| {
        let p = d.join(name);
        let meta = std::fs::metadata(&p).ok()?;
        use std::os::unix::fs::PermissionsExt;
        (meta.is_file() && meta.permissions().mode() & 0o111 != 0).then_some(p)
    })
}

/// Finds the LIGGGHTS binary: `opts.liggghts_binary` (from `CROSSDEM_LIGGGHTS`) if given, else
/// `liggghts` on PATH.
pub fn locate(opts: &AdapterOptions) -> std::result::Result<Installation, String> {
    if let Some(b) = &opts.liggghts_binary {
        if !b.is_file() {
            return Err(format!(
                "binary {} (given by CROSSDEM_LIGGGHTS) does not exist",
                b.display()
            ));
        }
        return Ok(Installation {
            binary: b.clone(),
            found_by: "given (CROSSDEM_LIGGGHTS)".into(),
        });
    }
    on_path("liggghts")
        .map(|binary| Installation {
            binary,
            found_by: "on PATH".into(),
        })
        .ok_or_else(|| {
            "no `liggghts` on PATH: is Debian's liggghts installed? (apt-get install liggghts), \
             or point CROSSDEM_LIGGGHTS at the binary"
                .into()
        })
}

/// The version text inside `LIGGGHTS (Version …)`, e.g.
/// `LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit unknown`.
fn version_in(text: &str) -> Option<String> {
    text.lines().find_map(|l| {
        let rest = l.trim().strip_prefix("LIGGGHTS (")?;
        let rest = rest.strip_suffix(')').unwrap_or(rest);
        Some(rest.strip_prefix("Version ").unwrap_or(rest).to_string())
    })
}

/// LIGGGHTS' version, asked from the binary with an empty input on stdin (`-log none`: it
/// writes no file; `-h` would exit 1 and leave `log.liggghts` behind).
pub fn version(inst: &Installation) -> std::result::Result<String, String> {
    let dir = WorkDir::new(ENGINE, "version", false).map_err(|e| e.to_string())?;
    let inv = process::Invocation {
        program: inst.binary.clone(),
        args: vec!["-log".into(), "none".into()],
        env: vec![],
        dir: dir.path().to_path_buf(),
        timeout: Duration::from_secs(60),
    };
    let done = process::run(&inv).map_err(|f| failure_text(&f.failure))?;
    version_in(&done.stdout).ok_or_else(|| "no `LIGGGHTS (Version …)` line printed".into())
}

/// `mpirun` on PATH and its version line.
pub fn mpirun() -> std::result::Result<(PathBuf, String), String> {
    let p = on_path("mpirun").ok_or("no `mpirun` on PATH (apt-get install openmpi-bin)")?;
    let dir = WorkDir::new("mpirun", "version", false).map_err(|e| e.to_string())?;
    let inv = process::Invocation {
        program: p.clone(),
        args: vec!["--version".into()],
        env: vec![],
        dir: dir.path().to_path_buf(),
        timeout: Duration::from_secs(60),
    };
    let done = process::run(&inv).map_err(|f| failure_text(&f.failure))?;
    let v = done
        .stdout
        .lines()
        .next()
        .unwrap_or("unknown")
        .trim()
        .to_string();
    Ok((p, v))
}

/// Lines for `crossdem doctor`.
pub fn doctor() -> String {
    let mut out = String::new();
    match locate(&AdapterOptions::from_env()) {
        Ok(inst) => {
            let v = version(&inst).unwrap_or_else(|e| format!("unknown ({e})"));
            out.push_str(&format!(
                "liggghts       found: binary {} ({}); version {v}\n",
                inst.binary.display(),
                inst.found_by
            ));
        }
        Err(e) => out.push_str(&format!("liggghts       NOT FOUND: {e}\n")),
    }
    match mpirun() {
        Ok((p, v)) => out.push_str(&format!(
            "mpirun         found: {} ({v}); `--mpi N` runs LIGGGHTS on N ranks\n",
            p.display()
        )),
        Err(e) => out.push_str(&format!("mpirun         NOT FOUND: {e}\n")),
    }
    out
}

/// The first `ERROR…` line LIGGGHTS wrote, verbatim: to its log (an error all ranks agree on,
/// `Error::all`), else to the screen, i.e. the captured stdout (an error of one rank,
/// `ERROR on proc N: …`, which LIGGGHTS writes nowhere else), else stderr. The log and the
/// stdout capture are scanned as streams (either may be gigabytes) and decoded lossily:
/// LIGGGHTS 3.8 sometimes writes stray bytes after its ERROR line (seen: a repeated
/// "(./src/input.cpp:259)" preceded by garbage), and a strict UTF-8 read of such a log fails
/// and would hide the error. stdout and stderr are the runner's tails.
fn error_line(workdir: &Path, stdout: &str, stderr: &str) -> Option<String> {
    capture::first_line_starting(&workdir.join(LOG), "ERROR")
        .or_else(|| capture::first_line_starting(&workdir.join("stdout.txt"), "ERROR"))
        .or_else(|| {
            [stdout, stderr].iter().find_map(|t| {
                t.lines()
                    .map(str::trim)
                    .find(|l| l.starts_with("ERROR"))
                    .map(str::to_string)
            })
        })
}

/// The invocation: `liggghts -in deck.in -log log.lammps`, under `mpirun -np N` when asked.
/// Open MPI refuses to run as root unless told. No `-screen` option: LIGGGHTS 3.8 writes an
/// error that one rank finds alone (`ERROR on proc N: …`, `Error::one`, then `MPI_Abort`) to
/// that rank's screen only, never to the log, so under `-screen none` it is lost and only Open
/// MPI's abort notice reaches stderr (measured: a neighbour-list overflow under `mpirun -np 2`
/// and in one process alike). With the default screen every rank's is stdout, which the runner
/// captures, line-buffered. (The staged decks once needed `-screen /dev/null`: the STL reader segfaults under
/// `none`; stdout serves it too.)
fn invocation(
    inst: &Installation,
    opts: &AdapterOptions,
    dir: &Path,
    setup: &Setup,
) -> Result<process::Invocation> {
    invocation_of(inst, opts, dir, setup, DECK, &[])
}

/// [`invocation`] of any deck in `dir`, with `extra` arguments after `-log` (a plain deck's
/// `-var steps N`).
fn invocation_of(
    inst: &Installation,
    opts: &AdapterOptions,
    dir: &Path,
    setup: &Setup,
    deck: &str,
    extra: &[String],
) -> Result<process::Invocation> {
    // The screen (stdout, a file here) is block-buffered, and `MPI_Abort` does not flush it:
    // in one process the ERROR line was lost all the same. `stdbuf -oL` (coreutils) makes it
    // line-buffered; without stdbuf the run goes on as before.
    let mut command: Vec<String> = Vec::new();
    if let Some(sb) = on_path("stdbuf") {
        command.extend([sb.display().to_string(), "-oL".to_string()]);
    }
    command.push(inst.binary.display().to_string());
    command.extend(["-in", deck, "-log", LOG].map(String::from));
    command.extend(extra.iter().cloned());
    let timeout = super::timeout_for(setup, opts);
    match opts.mpi {
        None => Ok(process::Invocation {
            program: PathBuf::from(&command[0]),
            args: command[1..].to_vec(),
            env: vec![],
            dir: dir.to_path_buf(),
            timeout,
        }),
        Some(0) => Err(Error::Usage(
            "--mpi 0: the number of MPI ranks must be at least 1".into(),
        )),
        Some(n) => {
            let (mpi, _) = mpirun().map_err(|why| Error::EngineMissing {
                engine: "mpirun".into(),
                why,
            })?;
            let mut args = Vec::new();
            // SAFETY: geteuid(2) has no preconditions and touches no memory.
            if unsafe { libc::geteuid() } == 0 {
                args.push("--allow-run-as-root".to_string());
            }
            args.extend(["-np".to_string(), n.to_string()]);
            args.extend(command);
            Ok(process::Invocation {
                program: mpi,
                args,
                env: vec![],
                dir: dir.to_path_buf(),
                timeout,
            })
        }
    }
}

/// A finished run that exited 0 and wrote no `ERROR` line, with its work directory; or the
/// error, naming LIGGGHTS' own `ERROR` line where it wrote one (the work directory then
/// removed or kept).
fn finished(
    result: std::result::Result<process::Finished, process::Failed>,
    work: WorkDir,
    setup: &Setup,
) -> Result<(process::Finished, WorkDir)> {
    let dir = work.path().to_path_buf();
    let fail = |work: WorkDir, what: String, stderr: &str| {
        let kept = work.finish();
        engine_error(ENGINE, setup, what, stderr, kept.as_deref())
    };
    let done = match result {
        Err(f) => {
            if let process::Failure::Crashed(how) = &f.failure {
                if let Some(e) = error_line(&dir, &f.stdout, &f.stderr) {
                    let tail = if f.stderr.trim().is_empty() {
                        f.stdout.clone()
                    } else {
                        f.stderr.clone()
                    };
                    return Err(fail(work, format!("LIGGGHTS stopped ({how}): {e}"), &tail));
                }
            }
            let kept = work.finish();
            return Err(run_error(ENGINE, setup, &f, kept.as_deref()));
        }
        Ok(done) => done,
    };
    if let Some(e) = error_line(&dir, &done.stdout, &done.stderr) {
        return Err(fail(
            work,
            format!("LIGGGHTS reported (exit status 0): {e}"),
            &done.stderr,
        ));
    }
    Ok((done, work))
}

/// Runs a hand-written plain LIGGGHTS deck of `setup`'s scene (`benches/plain/<case>.in`) the
/// way [`run`] runs a generated one: the same binary, `mpirun -np N` for `opts.mpi`, work
/// directory, timeout and process lifecycle, as `liggghts -in plain.in -log log.lammps -var
/// steps STEPS` with `setup.steps`. The deck must end by printing `done: STEPS steps, …`.
pub fn run_plain(setup: &Setup, deck: &str, opts: &AdapterOptions) -> Result<super::PlainRun> {
    let inst = locate(opts).map_err(|why| Error::EngineMissing {
        engine: ENGINE.into(),
        why,
    })?;
    let work = WorkDir::new(ENGINE, &format!("plain-{}", setup.name), opts.keep)?;
    crate::trace::write_atomic(&work.path().join("plain.in"), deck.as_bytes())?;
    let extra = ["-var".to_string(), "steps".into(), setup.steps.to_string()];
    let inv = invocation_of(&inst, opts, work.path(), setup, "plain.in", &extra)?;
    // The screen's thermo rows (line-buffered, see `invocation_of`) carry the step.
    let screen = Some(work.path().join(process::STDOUT_FILE));
    let watched = process::run_watched(&inv, super::watch(ENGINE, setup, opts, screen));
    let (done, work) = finished(watched, work, setup)?;
    // Under MPI the screen is rank 0's; the log holds the closing line too.
    let loop_time = parse::loop_time(&work.path().join(LOG), setup.steps);
    super::plain_result(ENGINE, setup, "plain deck", &done, loop_time, work)
}

/// Generates, runs and reads back a scene in LIGGGHTS.
pub fn run(setup: &Setup, opts: &AdapterOptions) -> Result<ExternalRun> {
    let inst = locate(opts).map_err(|why| Error::EngineMissing {
        engine: ENGINE.into(),
        why,
    })?;
    let mut plan = plan(setup)?;
    plan.contacts = opts.contacts;
    plan.particles = opts.particles;
    let generated = render(setup, &plan);
    let work = WorkDir::new(ENGINE, &setup.name, opts.keep)?;
    generated.write_to(work.path())?;
    let inv = invocation(&inst, opts, work.path(), setup)?;
    let screen = Some(work.path().join(process::STDOUT_FILE));
    let result = process::run_watched(&inv, super::watch(ENGINE, setup, opts, screen));
    let dir = work.path().to_path_buf();
    let fail = |work: WorkDir, what: String, stderr: &str| {
        let kept = work.finish();
        engine_error(ENGINE, setup, what, stderr, kept.as_deref())
    };
    let (done, work) = finished(result, work, setup)?;
    // The version is the log's first line; the rest may be gigabytes.
    let log = capture::read_head(&dir.join(LOG), process::TAIL_BYTES);
    let version = version_in(&log).unwrap_or_else(|| "unknown".into());
    if !dir.join(THERMO).exists() {
        // Exit 0 and no thermo log: the run loop never started, e.g. a SIGTERM during set-up
        // (LIGGGHTS then exits 0 too). Nothing was computed, so the output is truncated at zero.
        return Err(fail(
            work,
            format!(
                "truncated output: {THERMO} was never written although LIGGGHTS exited 0 (stopped \
                 before its run loop, as a SIGTERM during set-up does)"
            ),
            &done.stderr,
        ));
    }
    let rows = match parse::read_thermo(&dir.join(THERMO), plan.thermo.len(), plan.staged) {
        Ok(r) => r,
        Err(e) if e.starts_with("truncated") => return Err(fail(work, e, &done.stderr)),
        Err(e) => return Err(fail(work, format!("unreadable output: {e}"), &done.stderr)),
    };
    let expected = setup.steps.div_ceil(setup.output_every as u64) + 1;
    let last = rows.last().map(|r| r[0] as u64);
    // A staged deck stops when its stages are done: complete when it reached the end or its
    // last row carries the index after the last stage.
    let complete = if plan.staged {
        let stage_col = plan
            .thermo
            .iter()
            .position(
                |(_, q)| matches!(q, plan::Quantity::Direct(c) if plan.columns[*c].0 == "stage"),
            )
            .expect("staged decks write the stage");
        last == Some(setup.steps)
            || rows
                .last()
                .is_some_and(|r| r[stage_col] == setup.stages.len() as f64)
    } else {
        last == Some(setup.steps) && rows.len() as u64 == expected
    };
    if !complete {
        return Err(fail(
            work,
            format!(
                "truncated output: {THERMO} has {} rows ending at step {}, expected {expected} \
                 rows ending at step {} (a LIGGGHTS stopped by SIGTERM writes a restart file \
                 and exits 0)",
                rows.len(),
                last.map_or("none".to_string(), |s| s.to_string()),
                setup.steps
            ),
            &done.stderr,
        ));
    }
    let pairs = if plan.pair_dump {
        match parse::read_pairs(&dir.join(PAIRS), &plan) {
            Ok(p) => Some(p),
            Err(e) => {
                return Err(fail(
                    work,
                    format!("truncated or unreadable output: {e}"),
                    &done.stderr,
                ))
            }
        }
    } else {
        None
    };
    let trace = match parse::assemble(setup, &plan, &rows, pairs.as_ref()) {
        Ok(t) => t,
        Err(e) => return Err(fail(work, format!("truncated output: {e}"), &done.stderr)),
    };
    let contacts = if plan.contacts {
        let steps: Vec<u64> = rows.iter().map(|r| r[0] as u64).collect();
        match parse::read_contacts(&dir, setup, &plan, &steps) {
            Ok(c) => Some(c),
            Err(e) => {
                return Err(fail(
                    work,
                    format!("truncated or unreadable contact output: {e}"),
                    &done.stderr,
                ))
            }
        }
    } else {
        None
    };
    if let Err(defect) = super::check_output(setup, &trace, &generated) {
        return Err(fail(
            work,
            format!("bad output (LIGGGHTS exited 0): {defect}"),
            &done.stderr,
        ));
    }
    let particles = if plan.particles {
        let steps: Vec<(u64, f64)> = rows
            .iter()
            .zip(trace.time())
            .map(|(r, &t)| (r[0] as u64, t))
            .collect();
        match parse::read_particles(&dir.join(plan::PARTICLES), setup, &steps) {
            Ok(p) => Some(p),
            Err(e) => {
                return Err(fail(
                    work,
                    format!("truncated or unreadable particle output: {e}"),
                    &done.stderr,
                ))
            }
        }
    } else {
        None
    };
    let guards = match super::guard_output(setup, &trace, ENGINE) {
        Ok(g) => g,
        Err(why) => {
            let said = capture::last_lines_starting(&dir.join(LOG), &["ERROR", "WARNING"], 3);
            let said = if said.is_empty() {
                String::new()
            } else {
                format!("; LIGGGHTS' last warnings in its log: {}", said.join(" | "))
            };
            return Err(fail(
                work,
                format!("its trace fails a run-time guard (LIGGGHTS exited 0): {why}{said}"),
                &done.stderr,
            ));
        }
    };
    let ranks = opts.mpi.unwrap_or(1);
    let variant = if ranks == 1 {
        "1 rank".into()
    } else {
        format!("{ranks} ranks")
    };
    let provenance = Provenance::of_run(ENGINE, version, variant, &generated, &inv);
    Ok(ExternalRun {
        trace,
        columns: generated.columns.clone(),
        wall: done.wall,
        loop_time: last.and_then(|s| parse::loop_time(&dir.join(LOG), s)),
        provenance,
        workdir: work.finish(),
        guards,
        contacts,
        particles,
    })
}
