//! Adapters to the reference engines. Each is scene → script or deck → external run → parsed
//! trace in the core's columns, so that the same summary and comparison code applies:
//!
//! * [`yade`]: a Python script run by Debian's interpreter with YADE imported as a module (no
//!   sockets);
//! * [`liggghts`]: an input deck run by `liggghts -in … -log …`.
//!
//! What the two share lives here: the work directory, the process runner ([`process`]) and the
//! readers of what it captured ([`capture`]), the provenance written beside every stored
//! reference, and the error that names the engine, the case and the stderr tail.

pub mod capture;
pub mod liggghts;
pub mod process;
pub mod progress;
pub mod quote;
pub mod yade;

use crate::contact::Damping;
use crate::error::{Error, Result};
use crate::scene::{Body, Conventions, Setup, TouchAtZero};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The core conventions under which it reproduces `engine` running this scene's generated
/// script or deck (docs/cases.md#the-contact-law; each convention's doc names the engine it
/// mimics). What the adapter takes from the scene (YADE's plane kind follows `wall_torque_arm`)
/// is kept.
pub fn conventions_of(engine: crate::engine::Engine, scene: Conventions) -> Option<Conventions> {
    use crate::engine::Engine;
    match engine {
        Engine::Yade => Some(yade::conventions(scene)),
        Engine::Liggghts => Some(liggghts::conventions(scene)),
        Engine::Crossdem | Engine::Analytic => None,
    }
}

/// The contacts that start exactly touching (δ = 0) with a dashpot and that the engine's
/// contact rule at δ = 0 counts where the scene's does not, or the other way round: there the
/// dashpot's c_n·δ̇ acts at t = 0 on one side only. A declared approximation, or `None` when the
/// rules agree on every such contact.
pub fn touch_at_zero_declared(setup: &Setup, engine_rule: TouchAtZero) -> Option<String> {
    let scene_rule = setup.conventions.touch_at_zero;
    let damped = |a: usize, b: usize| setup.rule(a, b).is_some_and(|r| r.damping != Damping::None);
    let called = |k: usize| Body::Sphere(k).describe(setup);
    let mut differ = Vec::new();
    if engine_rule.plane_touches(0.0) != scene_rule.plane_touches(0.0) {
        for (pi, p) in setup.planes.iter().enumerate() {
            for (k, sp) in setup.spheres.iter().enumerate() {
                let delta = sp.radius - (sp.position - p.point).dot(&p.normal);
                if delta == 0.0 && damped(sp.material, p.material) {
                    let on = Body::Plane(pi).describe(setup);
                    differ.push(format!("{} on {on}", called(k)));
                }
            }
        }
    }
    // A pair's δ = 0 is |d|² = r² for both rules (pair_touches), so one value decides.
    if engine_rule.pair_touches(1.0, 1.0) != scene_rule.pair_touches(1.0, 1.0) {
        let pos: Vec<_> = setup.spheres.iter().map(|s| s.position).collect();
        let rad: Vec<_> = setup.spheres.iter().map(|s| s.radius).collect();
        for (i, j) in crate::pairs::exactly_touching_pairs(&pos, &rad) {
            let (a, b) = (i as usize, j as usize);
            if damped(setup.spheres[a].material, setup.spheres[b].material) {
                differ.push(format!("{}–{}", called(a), called(b)));
            }
        }
    }
    if differ.is_empty() {
        return None;
    }
    let shown = if differ.len() > 6 {
        format!("{} and {} more", differ[..6].join(", "), differ.len() - 6)
    } else {
        differ.join(", ")
    };
    let says = |r: TouchAtZero| match r {
        TouchAtZero::None => "no contact at δ = 0",
        TouchAtZero::Planes => "a contact at δ = 0 on planes only",
        TouchAtZero::All => "a contact at δ = 0 everywhere",
    };
    Some(format!(
        "{shown} start(s) exactly touching (δ = 0) with a dashpot: the engine makes {}, the \
         scene (conventions.touch_at_zero = \"{}\") makes {}, so c_n·δ̇ acts at t = 0 on one side \
         only (set touch_at_zero to the engine's, or start with a small gap, to compare step \
         by step)",
        says(engine_rule),
        scene_rule.name(),
        says(scene_rule)
    ))
}

/// Trace columns a staged specimen's script and deck do not produce, and why.
pub const STAGED_OMITTED_WHY: &str = "a staged specimen's script and deck report the wall \
    forces, the specimen's measures and the kinetic energies; not the contact count, the \
    elastic energies or the Love–Weber stress (no per-contact output), nor the dashpots' and \
    the walls' work, which LIGGGHTS-PUBLIC 3.8.0 does not integrate";

/// The columns of the scene's tracked fields (`sphere.x`, …), in the core's order.
pub fn tracked_columns(setup: &Setup) -> Vec<String> {
    setup
        .track
        .iter()
        .flat_map(|t| {
            t.fields
                .iter()
                .map(move |f| format!("{}.{}", t.name, f.name()))
        })
        .collect()
}

/// The core columns of a staged specimen that YADE and LIGGGHTS write: time, the tracked
/// fields (none in a staged case's own file: `crossdem diff` tracks every sphere), plane
/// forces, the specimen's measures but the Love–Weber stress, the kinetic energies.
pub fn staged_columns(setup: &Setup) -> Vec<(String, String)> {
    let tracked = tracked_columns(setup);
    crate::scene::columns::columns(setup)
        .into_iter()
        .filter(|(n, _)| {
            n == "t"
                || tracked.contains(n)
                || n.ends_with(".fn")
                || matches!(
                    n.as_str(),
                    "sigma_xx"
                        | "sigma_yy"
                        | "sigma_zz"
                        | "stress_ratio"
                        | "eps11"
                        | "box_x"
                        | "box_y"
                        | "box_z"
                        | "void_ratio"
                        | "mean_speed"
                        | "coordination"
                        | "stage"
                        | "e_kin_trans"
                        | "e_kin_rot"
                )
        })
        .collect()
}

/// Default wall-clock limit of one external run, on top of its share by size.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(600);

/// Slowest throughput an engine may have before it counts as hung, particle-steps/s: a tenth of
/// the slowest measured here (YADE's staged script on 432 spheres, 1.4 M/s on this machine).
const SLOWEST_RATE: f64 = 1.4e5;

/// The wall-clock limit of a run: the option's, or [`DEFAULT_TIMEOUT`] plus the time the scene
/// takes at [`SLOWEST_RATE`] (a 6,750-sphere specimen may take an hour; a drop, seconds).
pub fn timeout_for(setup: &Setup, opts: &AdapterOptions) -> Duration {
    opts.timeout.unwrap_or_else(|| {
        let work = setup.steps as f64 * setup.spheres.len().max(1) as f64;
        DEFAULT_TIMEOUT + Duration::from_secs_f64(work / SLOWEST_RATE)
    })
}

/// The status line of a run of `setup` in `engine`, when `opts` asks for one; `screen` is the
/// engine's screen capture where its rows show the step reached ([`progress::Watch::screen`]).
pub fn watch(
    engine: &str,
    setup: &Setup,
    opts: &AdapterOptions,
    screen: Option<PathBuf>,
) -> Option<progress::Watch> {
    opts.progress.then(|| progress::Watch {
        label: format!("{engine} {}", setup.name),
        steps: setup.steps,
        at_most: !setup.stages.is_empty(),
        screen,
    })
}

/// Files an adapter generates for one scene: `(name, contents)`, the first one the entry point.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    pub files: Vec<(String, String)>,
    /// Approximations the engine needs for this scene, each a sentence a report shows. Empty
    /// when the mapping is exact.
    pub declared: Vec<String>,
    /// The trace columns (name, unit) a run of these files produces, in order: what its parsed
    /// output is checked against ([`crate::integrity`]).
    pub columns: Vec<(String, String)>,
}

impl Generated {
    pub fn main(&self) -> &str {
        &self.files[0].1
    }
    /// sha256 over every file, name and contents, in order.
    pub fn sha256(&self) -> String {
        let mut all = Vec::new();
        for (n, c) in &self.files {
            all.extend_from_slice(n.as_bytes());
            all.push(0);
            all.extend_from_slice(c.as_bytes());
            all.push(0);
        }
        process::sha256_hex(&all)
    }
    pub fn write_to(&self, dir: &Path) -> Result<()> {
        for (n, c) in &self.files {
            crate::trace::write_atomic(&dir.join(n), c.as_bytes())?;
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Default)]
pub struct AdapterOptions {
    pub timeout: Option<Duration>,
    /// Keep the work directory and say where it is.
    pub keep: bool,
    /// YADE's floating-point build.
    pub precision: yade::Precision,
    /// LIGGGHTS: run under `mpirun -np N`.
    pub mpi: Option<usize>,
    /// YADE: OpenMP threads (default 1; `crossdem bench` asks for 2).
    pub yade_threads: Option<usize>,
    /// YADE: use this interpreter and module directory instead of locating them (tests point
    /// these at missing or broken installations). The CLI fills them from
    /// `CROSSDEM_YADE_PYTHON` and `CROSSDEM_YADE_MODULES`.
    pub yade_python: Option<PathBuf>,
    pub yade_modules: Option<PathBuf>,
    /// LIGGGHTS: use this binary instead of `liggghts` on PATH (`CROSSDEM_LIGGGHTS`).
    pub liggghts_binary: Option<PathBuf>,
    /// Write and read back every contact's state every step (`crossdem diff`): the generated
    /// files get the per-contact output only when this is asked, so a normal run's script or
    /// deck is the same file it always was.
    pub contacts: bool,
    /// Write and read back every sphere's radius, position, velocity and spin on every trace
    /// row (`run --vtk`), as `contacts`: only a run that asks gets the extra output.
    pub particles: bool,
    /// Show the run's status line on stderr while the engine runs, when stderr is a terminal
    /// ([`progress`]): off where several engines run at once (`verify`) or output is quiet.
    pub progress: bool,
}

impl AdapterOptions {
    /// Options with the engine locations taken from the `CROSSDEM_*` environment variables.
    pub fn from_env() -> AdapterOptions {
        let var = |k: &str| std::env::var_os(k).map(PathBuf::from);
        AdapterOptions {
            yade_python: var("CROSSDEM_YADE_PYTHON"),
            yade_modules: var("CROSSDEM_YADE_MODULES"),
            liggghts_binary: var("CROSSDEM_LIGGGHTS"),
            ..Default::default()
        }
    }
}

/// Provenance of an external run, stored as `meta.json` beside a reference trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub engine: String,
    pub engine_version: String,
    /// e.g. YADE's precision build, LIGGGHTS' MPI ranks.
    pub variant: String,
    pub script_sha256: String,
    pub command: String,
    pub date: String,
    pub declared: Vec<String>,
    pub crossdem_version: String,
}

impl Provenance {
    /// The provenance of a run of `generated` by `inv`, made now.
    pub fn of_run(
        engine: &str,
        engine_version: String,
        variant: String,
        generated: &Generated,
        inv: &process::Invocation,
    ) -> Provenance {
        Provenance {
            engine: engine.into(),
            engine_version,
            variant,
            script_sha256: generated.sha256(),
            command: inv.display(),
            date: today(),
            declared: generated.declared.clone(),
            crossdem_version: env!("CARGO_PKG_VERSION").into(),
        }
    }
}

/// The result of an external run.
#[derive(Debug, Clone)]
pub struct ExternalRun {
    pub trace: Trace,
    /// The columns the generated files declare (see [`Generated::columns`]).
    pub columns: Vec<(String, String)>,
    pub wall: Duration,
    /// The engine's own time in its time-step loops, where it reports one: LIGGGHTS' `Loop
    /// time` lines ([`liggghts::parse::loop_time`]). YADE reports none.
    pub loop_time: Option<Duration>,
    pub provenance: Provenance,
    /// The kept work directory, if `keep` was asked.
    pub workdir: Option<PathBuf>,
    /// What the run-time guards found on the trace ([`crate::guards::check_trace`]).
    pub guards: crate::guards::GuardReport,
    /// Every contact's state at every step, when [`AdapterOptions::contacts`] asked for it.
    pub contacts: Option<ContactLog>,
    /// Every sphere at every trace row, when [`AdapterOptions::particles`] asked for it.
    pub particles: Option<Vec<ParticleFrame>>,
}

/// Every sphere's state at one trace row as an engine wrote it, in the scene's sphere order
/// (the engine's own ids mapped back; wall and mesh bodies are not spheres and not here).
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleFrame {
    pub step: u64,
    /// The trace row's time, s.
    pub time: f64,
    pub radius: Vec<f64>,
    pub position: Vec<nalgebra::Vector3<f64>>,
    /// Synchronous velocities v_n (YADE's half-step ones advanced by a_n·dt/2, as its trace).
    pub velocity: Vec<nalgebra::Vector3<f64>>,
    pub spin: Vec<nalgebra::Vector3<f64>>,
}

/// The numbers of one line of an engine's output, each parsed and finite, or what the first
/// bad cell is: every text reader of engine output checks its numbers this one way, and
/// prefixes the file and line.
pub fn finite_cells(cells: &[&str]) -> std::result::Result<Vec<f64>, String> {
    cells
        .iter()
        .map(|c| match c.parse::<f64>() {
            Ok(y) if y.is_finite() => Ok(y),
            Ok(_) => Err(format!("`{c}` is not finite")),
            Err(_) => Err(format!("`{c}` is not a number")),
        })
        .collect()
}

/// Values per sphere of an engine's per-particle output: the scene's sphere index, radius,
/// position, velocity, spin.
pub const PARTICLE_VALUES: usize = 11;

/// An engine's per-particle output as frames, checked whole: one block per trace row (the
/// trace's steps, no more, no fewer), in each block exactly one entry per sphere of the scene,
/// every value finite and every radius positive. `blocks` holds per step the entries as the
/// engine wrote them, the first value the scene's sphere index; `rows` the trace's (step,
/// time). Anything else is a cut or garbled file and an error naming `path`. Each block is
/// dropped as its frame is made: a 6,750-sphere specimen's blocks are hundreds of MB.
pub fn particle_frames(
    path: &Path,
    mut blocks: std::collections::BTreeMap<u64, Vec<Vec<f64>>>,
    spheres: usize,
    rows: &[(u64, f64)],
) -> std::result::Result<Vec<ParticleFrame>, String> {
    use nalgebra::Vector3;
    let file = path.display();
    if let Some(extra) = blocks.keys().find(|s| !rows.iter().any(|(r, _)| r == *s)) {
        return Err(format!(
            "{file}: a block for step {extra}, which is not a row of the trace"
        ));
    }
    let mut frames = Vec::with_capacity(rows.len());
    for &(step, time) in rows {
        let Some(block) = blocks.remove(&step) else {
            return Err(format!(
                "{file}: no block for step {step}, which the trace has (a cut file)"
            ));
        };
        if block.len() != spheres {
            return Err(format!(
                "{file}: step {step} has {} entries, the scene {spheres} spheres",
                block.len()
            ));
        }
        let mut seen = vec![None; spheres];
        for e in &block {
            if e.len() != PARTICLE_VALUES {
                return Err(format!(
                    "{file}: step {step}: an entry of {} values, not {PARTICLE_VALUES}",
                    e.len()
                ));
            }
            if let Some(x) = e.iter().find(|x| !x.is_finite()) {
                return Err(format!("{file}: step {step}: `{x}` is not finite"));
            }
            let k = e[0] as usize;
            if e[0] != k as f64 || k >= spheres {
                return Err(format!(
                    "{file}: step {step}: sphere {} is not one of 0..{spheres}",
                    e[0]
                ));
            }
            if seen[k].is_some() {
                return Err(format!("{file}: step {step}: sphere {k} listed twice"));
            }
            if e[1] <= 0.0 {
                return Err(format!(
                    "{file}: step {step}: sphere {k} has radius {}, not > 0",
                    e[1]
                ));
            }
            seen[k] = Some(e);
        }
        // Every slot is filled: as many entries as spheres, none twice.
        let e: Vec<&Vec<f64>> = seen.into_iter().flatten().collect();
        let v3 = |i: usize| -> Vec<Vector3<f64>> {
            e.iter()
                .map(|x| Vector3::new(x[i], x[i + 1], x[i + 2]))
                .collect()
        };
        frames.push(ParticleFrame {
            step,
            time,
            radius: e.iter().map(|x| x[1]).collect(),
            position: v3(2),
            velocity: v3(5),
            spin: v3(8),
        });
    }
    Ok(frames)
}

/// Which bodies a contact joins, by identity (never by the order an engine lists it in): two
/// spheres, the lower index first, or a sphere and a plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ContactKey {
    Pair(usize, usize),
    Wall { sphere: usize, plane: usize },
}

/// One contact's state at one step as an engine writes it, turned to one convention: the
/// forces are those on the contact's second body (the higher-index sphere of a pair, the
/// sphere of a wall contact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState {
    /// Overlap δ, m.
    pub delta: f64,
    /// The normal force vector on the second body, N.
    pub normal: [f64; 3],
    /// The tangential force vector on the second body, N.
    pub tangential: [f64; 3],
    /// The tangential spring elongation, m, on the core's convention, where the engine writes
    /// it.
    pub spring: Option<[f64; 3]>,
    /// The rolling resistance's moment on the second body, N·m, where the engine writes it
    /// (YADE's `moment_bending`, LIGGGHTS' epsd2 history).
    pub rolling: Option<[f64; 3]>,
    /// Whether the forces are the ones the step applied (YADE's interactions) or an evaluation
    /// of the contact after the step (LIGGGHTS' `pair/gran/local`, `wall/gran/local`).
    pub applied: bool,
}

/// Each step's contacts, each once.
pub type ContactLog =
    std::collections::BTreeMap<u64, std::collections::BTreeMap<ContactKey, ContactState>>;

/// A run of a hand-written plain script or deck (`benches/plain/`, timed by `crossdem bench`
/// against the generated files of the same scene): its whole-process wall time and the line
/// it ended with.
#[derive(Debug, Clone)]
pub struct PlainRun {
    pub wall: Duration,
    /// As [`ExternalRun::loop_time`].
    pub loop_time: Option<Duration>,
    /// The script's closing line, `done: N steps, …`.
    pub done: String,
}

/// The closing line a plain script prints, `done: N steps, …`, with the step count it was
/// asked for: how a run that exited 0 shows that it ran to its end (a LIGGGHTS stopped by
/// SIGTERM exits 0 too).
pub(crate) fn plain_done(stdout: &str, steps: u64) -> std::result::Result<String, String> {
    let want = format!("done: {steps} steps");
    let last = stdout
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with("done:"));
    match last {
        Some(l) if l == want || l.starts_with(&format!("{want},")) => Ok(l.to_string()),
        Some(l) => Err(format!("it ended with `{l}`, expected `{want}, …`")),
        None => Err(format!(
            "exited 0 without its closing line `{want}, …`: it did not run to its end"
        )),
    }
}

/// A plain run that exited 0, judged by its closing line ([`plain_done`]): its time, or the
/// engine error naming `what` ("plain deck", "plain script"), the work directory kept if asked.
pub(crate) fn plain_result(
    engine: &str,
    setup: &Setup,
    what: &str,
    done: &process::Finished,
    loop_time: Option<Duration>,
    work: WorkDir,
) -> Result<PlainRun> {
    match plain_done(&done.stdout, setup.steps) {
        Ok(line) => {
            work.finish();
            Ok(PlainRun {
                wall: done.wall,
                loop_time,
                done: line,
            })
        }
        Err(why) => {
            let kept = work.finish();
            Err(engine_error(
                engine,
                setup,
                format!("{what}: {why}"),
                &done.stderr,
                kept.as_deref(),
            ))
        }
    }
}

/// A work directory that disappears unless kept, on every exit path: dropped, finished, or
/// swept by a signal's cleanup ([`crate::lifecycle::work_dir`]).
pub(crate) struct WorkDir {
    entry: crate::lifecycle::WorkDirEntry,
}

impl WorkDir {
    pub fn new(engine: &str, case: &str, keep: bool) -> Result<WorkDir> {
        Ok(WorkDir {
            entry: crate::lifecycle::work_dir(&format!("{engine}-{case}"), keep)?,
        })
    }
    pub fn path(&self) -> &Path {
        self.entry.path()
    }
    /// Ends the work directory's life: kept (and returned) or removed.
    pub fn finish(self) -> Option<PathBuf> {
        self.entry.finish()
    }
}

/// Checks an engine's parsed trace against the columns its generated files declare and the
/// rows its scene implies ([`crate::integrity`]): nothing unchecked reaches a comparison.
pub fn check_output(
    setup: &Setup,
    trace: &Trace,
    generated: &Generated,
) -> std::result::Result<(), crate::integrity::Defect> {
    crate::integrity::check(
        trace,
        &crate::integrity::Expected {
            columns: generated.columns.clone(),
            rows: crate::integrity::RowPlan::of(setup),
        },
    )
}

/// The run-time guards computable from an engine's trace, with the scene's thresholds: the
/// report, or (when the scene says `on_violation = "error"`) the message of the first that
/// fired, for an engine error.
pub fn guard_output(
    setup: &Setup,
    trace: &Trace,
    engine: &str,
) -> std::result::Result<crate::guards::GuardReport, String> {
    crate::guards::check_trace(setup, trace, engine).map_err(|e| match e {
        Error::Guard { message, .. } => message,
        other => other.to_string(),
    })
}

/// The error for a failed external run: engine, case, what happened, the stderr tail.
pub(crate) fn engine_error(
    engine: &str,
    setup: &Setup,
    what: impl Into<String>,
    stderr: &str,
    workdir: Option<&Path>,
) -> Error {
    let mut what = what.into();
    if let Some(d) = workdir {
        what.push_str(&format!(" (work files kept in {})", d.display()));
    }
    Error::Engine {
        engine: engine.into(),
        case: setup.name.clone(),
        what,
        stderr_tail: process::tail(stderr, process::TAIL_LINES),
    }
}

/// A failed run as an error: a program that could not be started is *missing*, anything else
/// a failure of the run.
pub(crate) fn run_error(
    engine: &str,
    setup: &Setup,
    f: &process::Failed,
    workdir: Option<&Path>,
) -> Error {
    if let process::Failure::Missing(why) = &f.failure {
        return Error::EngineMissing {
            engine: engine.into(),
            why: why.clone(),
        };
    }
    let stderr = if f.stderr.trim().is_empty() {
        &f.stdout
    } else {
        &f.stderr
    };
    engine_error(engine, setup, failure_text(&f.failure), stderr, workdir)
}

pub(crate) fn failure_text(f: &process::Failure) -> String {
    match f {
        process::Failure::Missing(m) => format!("engine missing: {m}"),
        process::Failure::Crashed(m) => format!("engine crashed: {m}"),
        process::Failure::TimedOut(d) => format!("engine hung: killed after {} s", d.as_secs_f64()),
    }
}

/// The generated files of a scene for an external engine.
pub fn generate(setup: &Setup, engine: crate::engine::Engine) -> Result<Generated> {
    use crate::engine::Engine;
    if setup.integrator != crate::scene::Integrator::Default
        && matches!(engine, Engine::Yade | Engine::Liggghts)
    {
        return Err(Error::Unsupported {
            engine: engine.name().into(),
            case: setup.name.clone(),
            why: format!(
                "integrator.scheme = \"{}\" is the core's own; the engines integrate with \
                 the default scheme only",
                setup.integrator.name()
            ),
        });
    }
    match engine {
        Engine::Yade => yade::generate(setup),
        Engine::Liggghts => liggghts::generate(setup),
        Engine::Crossdem | Engine::Analytic => Err(Error::Usage(format!(
            "`{}` runs in-process and has no script; generate is for yade and liggghts",
            engine.name()
        ))),
    }
}

/// Where the committed generated files of a case and engine live.
pub fn committed_dir(root: &Path, engine: crate::engine::Engine, case: &str) -> PathBuf {
    match engine {
        crate::engine::Engine::Liggghts => root.join("liggghts_inputs").join(case),
        _ => root.join("yade_scripts").join(case),
    }
}

/// The engines whose generated files are committed.
pub const COMMITTED_ENGINES: [crate::engine::Engine; 2] =
    [crate::engine::Engine::Yade, crate::engine::Engine::Liggghts];

/// Rewrites `yade_scripts/<case>/` and `liggghts_inputs/<case>/` for every canonical case whose
/// scene the engine can express. Returns the files written.
pub fn regenerate_committed(root: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for c in crate::cases::CANONICAL {
        let setup = crate::cases::load(c.name)?;
        for engine in COMMITTED_ENGINES {
            let g = match generate(&setup, engine) {
                Ok(g) => g,
                Err(Error::Unsupported { .. }) => continue,
                Err(e) => return Err(e),
            };
            let dir = committed_dir(root, engine, c.name);
            g.write_to(&dir)?;
            written.extend(g.files.iter().map(|(n, _)| dir.join(n)));
        }
    }
    Ok(written)
}

/// What `crossdem doctor` prints: each external engine, where it was found and its version.
pub fn doctor() -> String {
    let mut out = String::new();
    for p in [
        yade::Precision::Double,
        yade::Precision::Long,
        yade::Precision::Float128,
        yade::Precision::Mpfr150,
    ] {
        match yade::locate(p, &AdapterOptions::from_env()) {
            Ok(inst) => {
                let version = yade::version(&inst).unwrap_or_else(|e| format!("unknown ({e})"));
                out.push_str(&format!(
                    "yade {:<9} found: interpreter {}, modules {} ({}); version {}\n",
                    p.name(),
                    inst.python.display(),
                    inst.module_dir.display(),
                    inst.found_by,
                    version
                ));
            }
            Err(e) => out.push_str(&format!("yade {:<9} NOT FOUND: {e}\n", p.name())),
        }
    }
    out.push_str(&liggghts::doctor());
    out
}

/// Today's date in UTC as YYYY-MM-DD, without a calendar crate (civil-from-days, H. Hinnant).
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// Formats a number so that the engine reads back the same f64 (shortest round trip), and
/// never as a raw string from the scene: the value went through validation as an f64.
pub fn num(x: f64) -> String {
    let s = format!("{x:?}");
    debug_assert!(
        x.is_finite(),
        "generators only see validated, finite numbers"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::plain_done;

    #[test]
    fn a_plain_run_shows_its_end_by_its_closing_line() {
        let out = "Using python version: 3.11\ndone: 20 steps, kinetic energy 8.8 J\n";
        assert_eq!(
            plain_done(out, 20).unwrap(),
            "done: 20 steps, kinetic energy 8.8 J"
        );
        assert_eq!(
            plain_done("done: 20 steps\n\n", 20).unwrap(),
            "done: 20 steps"
        );
        // Another step count, a longer number, no closing line at all.
        assert!(plain_done("done: 19 steps, x\n", 20)
            .unwrap_err()
            .contains("ended with"));
        assert!(plain_done("done: 200 steps, x\n", 20).is_err());
        assert!(plain_done("Setting up run\n", 20)
            .unwrap_err()
            .contains("did not run to its end"));
    }
}
