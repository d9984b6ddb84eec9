//! Running a scene in an engine and writing `DIR/<engine>/trace.csv` and `summary.json`.

use crate::analytic::drop::DropSolution;
pub use crate::analytic::drop_params;
use crate::dem::{specimen, Energy, World};
use crate::error::{Error, Result};
pub use crate::scene::columns::columns;
use crate::scene::columns::EnergyColumns;
use crate::scene::{Field, Setup};
use crate::summary::{summarize, RunInfo, Summary, SCHEMA};
use crate::trace::{write_atomic, Recorder, Trace};
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

/// The engine a run targets; it lives in [`crate::engine`], below the adapters and the runner
/// alike, so that the adapters need not import the runner.
pub use crate::engine::Engine;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Size of the rayon pool; `None` uses rayon's default (one thread per core).
    pub threads: Option<usize>,
    /// Draw a progress bar (only when stderr is a terminal).
    pub progress: bool,
    /// Settings of the external engines.
    pub adapter: crate::adapters::AdapterOptions,
    /// The core streams its whole trace to this file as it runs and keeps in memory only the
    /// columns its summary reads ([`crate::summary::columns_needed`]); the caller moves the file
    /// into place. `None` keeps the whole trace in memory (what `verify` compares).
    pub trace_file: Option<std::path::PathBuf>,
    /// Memory and disk a run may be estimated to need before it is refused.
    pub limits: crate::resources::Limits,
}

/// The energy columns' values, in [`EnergyColumns::names`]' order.
impl EnergyColumns {
    fn values(&self, e: &Energy) -> Vec<f64> {
        self.names()
            .iter()
            .map(|n| match *n {
                "e_kin_trans" => e.kin_trans,
                "e_kin_rot" => e.kin_rot,
                "e_pot" => e.pot,
                "e_el_normal" => e.el_normal,
                "e_el_tangential" => e.el_tangential,
                "e_el_rolling" => e.el_rolling,
                "e_diss_normal" => e.diss_normal,
                "e_diss_tangential_dashpot" => e.diss_tangential_dashpot,
                "e_diss_tangential_slip" => e.diss_tangential_slip,
                "e_diss_rolling" => e.diss_rolling,
                "e_wall_work" => e.wall_work,
                "e_total" => e.total(),
                other => unreachable!("energy column {other} has no value"),
            })
            .collect()
    }
}

/// What running `setup` will cost ([`crate::resources`]): its spheres, up to
/// [`crate::resources::CONTACTS_PER_SPHERE`] contacts each (and one with a plane), the trace
/// rows its steps and `output.every` imply, all its columns in memory or, when `streaming`, only
/// those its summary reads.
pub fn estimate(setup: &Setup, streaming: bool) -> crate::resources::Estimate {
    let n = setup.spheres.len() as f64;
    let cols = columns(setup);
    let in_memory = if streaming {
        let keep = crate::summary::columns_needed(setup.summary.as_ref());
        cols.iter().filter(|(c, _)| keep.contains(c)).count()
    } else {
        cols.len()
    };
    let plane_contacts = if setup.planes.is_empty() { 0.0 } else { n };
    crate::resources::Estimate {
        spheres: n,
        contacts: n * crate::resources::CONTACTS_PER_SPHERE as f64 + plane_contacts,
        rows: (setup.steps.div_ceil(setup.output_every as u64) + 1) as f64,
        columns: cols.len() as f64,
        columns_in_memory: in_memory as f64,
    }
}

/// Refuses a run whose estimate exceeds `limits`, naming the scene field that lowers it.
pub fn check_resources(
    setup: &Setup,
    streaming: bool,
    limits: &crate::resources::Limits,
) -> Result<crate::resources::Estimate> {
    let e = estimate(setup, streaming);
    e.check(limits, setup.output_every as u64)
        .map_err(|(field, message)| {
            Error::Scene(crate::error::SceneError {
                file: setup.source.clone(),
                field: field.into(),
                message: format!("scene `{}` {message}", setup.name),
            })
        })?;
    Ok(e)
}

fn field_value(w: &World, body: usize, f: Field) -> f64 {
    use Field::*;
    let s = w.sphere(body);
    match f {
        X => s.position.x,
        Y => s.position.y,
        Z => s.position.z,
        Vx => s.velocity.x,
        Vy => s.velocity.y,
        Vz => s.velocity.z,
        Wx => s.spin.x,
        Wy => s.spin.y,
        Wz => s.spin.z,
        Fx => s.force.x,
        Fy => s.force.y,
        Fz => s.force.z,
    }
}

/// The specimen's row of a trace line, with the Love–Weber stress filled in.
fn as_row<'a>(
    w: &World,
    s: &'a mut Option<(specimen::Measures, f64, usize)>,
) -> Option<SpecimenRow<'a>> {
    s.as_mut().map(|(m, strain, stage)| {
        m.love_weber = specimen::love_weber(w, m);
        SpecimenRow {
            m,
            strain: *strain,
            stage: *stage,
        }
    })
}

/// The specimen's state at one step, for the trace and the stage controller.
struct SpecimenRow<'a> {
    m: &'a specimen::Measures,
    strain: f64,
    stage: usize,
}

/// Appends the world's state as a trace row. A non-finite value (a position or energy that
/// overflowed, a NaN from 0·∞) ends the run as diverged, naming the column and the step: the
/// row is never written, so no trace of the core carries one.
fn record(
    setup: &Setup,
    ecols: &EnergyColumns,
    w: &mut World,
    sp: Option<SpecimenRow>,
    trace: &mut Recorder,
    guards: &mut crate::guards::Monitor,
    acc: Option<&mut crate::accumulate::Accumulator>,
) -> Result<()> {
    let (row, e) = row_of(setup, ecols, w, sp);
    if let Some(a) = acc {
        a.push(w.step, &row);
    }
    if let Some(k) = row.iter().position(|v| !v.is_finite()) {
        return Err(Error::Diverged {
            step: w.step,
            t: w.time(),
            what: format!(
                "non-finite {} = {} in the recorded state (guard `non-finite`; dt = {} s; a \
                 scene whose numbers overflow f64, e.g. positions near 1e308 m, cannot be \
                 integrated)",
                columns(setup)[k].0,
                row[k],
                setup.dt
            ),
        });
    }
    guards.energy(w, &e)?;
    trace.push_row(&row)
}

/// The world's state as a trace row (every column), and its energy.
fn row_of(
    setup: &Setup,
    ecols: &EnergyColumns,
    w: &mut World,
    sp: Option<SpecimenRow>,
) -> (Vec<f64>, Energy) {
    let mut row = vec![w.time()];
    for t in &setup.track {
        for f in &t.fields {
            row.push(field_value(w, t.body, *f));
        }
    }
    row.extend_from_slice(&w.plane_force);
    row.push(w.contact_count() as f64);
    if let Some(SpecimenRow { m, strain, stage }) = sp {
        row.extend_from_slice(&m.sigma);
        // 0 while σ3 is (no wall touched yet), as the LIGGGHTS deck must write it.
        row.push(if m.sigma[0] == 0.0 {
            0.0
        } else {
            m.sigma[2] / m.sigma[0]
        });
        row.push(strain);
        row.extend_from_slice(&m.extents);
        row.extend([m.void_ratio, m.mean_speed, m.coordination]);
        row.extend_from_slice(&m.love_weber);
        row.push(stage as f64);
    }
    let e = w.energy();
    row.extend(ecols.values(&e));
    (row, e)
}

fn run_info(setup: &Setup, engine: &str, threads: usize, wall: f64) -> RunInfo {
    run_info_steps(setup, engine, threads, wall, setup.steps)
}

fn run_info_steps(setup: &Setup, engine: &str, threads: usize, wall: f64, steps: u64) -> RunInfo {
    RunInfo {
        engine: engine.into(),
        case: setup.name.clone(),
        dt: setup.dt,
        dt_over_critical: setup.dt / setup.dt_critical,
        dt_over_contact_duration: setup.dt / setup.contact_duration,
        stable_step: setup
            .stability
            .binding()
            .map(|_| setup.stability.stable_step()),
        stable_step_mode: setup.stability.binding().map(|m| m.kind.name().to_string()),
        dt_over_stable: setup
            .stability
            .binding()
            .map(|_| setup.dt / setup.stability.stable_step()),
        steps,
        particles: setup.spheres.len(),
        threads,
        wall_time_s: wall,
        stages: Vec::new(),
        guards: None,
        particle_steps_per_s: if wall > 0.0 {
            setup.spheres.len() as f64 * steps as f64 / wall
        } else {
            0.0
        },
    }
}

fn progress_bar(steps: u64, show: bool, label: &str) -> indicatif::ProgressBar {
    if show && std::io::stderr().is_terminal() {
        let pb = indicatif::ProgressBar::new(steps);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} steps ({eta} left)",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        pb.set_prefix(label.to_string());
        pb
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// Points the bar at stage `k`: its name, its number, and at most its max_time in steps.
fn show_stage(pb: &indicatif::ProgressBar, setup: &Setup, k: usize) {
    let Some(st) = setup.stages.get(k) else {
        return;
    };
    pb.set_length((st.until.max_time / setup.dt).ceil() as u64);
    pb.reset_elapsed();
    pb.set_position(0);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} steps at most ({elapsed} in this stage)",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    pb.set_prefix(format!(
        "{} stage {}/{} {}",
        setup.name,
        k + 1,
        setup.stages.len(),
        st.name
    ));
}

/// The scene under the core conventions that reproduce `engine` (see
/// [`crate::adapters::conventions_of`]), and the name its core run goes by, `crossdem@ENGINE`;
/// `None` for an engine without conventions (the core itself, the exact solution).
pub fn as_engine(setup: &Setup, engine: Engine) -> Option<(Setup, String)> {
    let conventions = crate::adapters::conventions_of(engine, setup.conventions)?;
    let mut s = setup.clone();
    s.conventions = conventions;
    Some((s, format!("crossdem@{}", engine.name())))
}

/// The core under the conventions of `engine`, named `crossdem@ENGINE` (see [`as_engine`]).
pub fn run_core_as(setup: &Setup, engine: Engine, opts: &RunOptions) -> Result<(Trace, Summary)> {
    let Some((s, name)) = as_engine(setup, engine) else {
        return run_core(setup, opts);
    };
    let (trace, mut summary) = run_core(&s, opts)?;
    summary.run.engine = name;
    Ok((trace, summary))
}

/// Whether the core accumulates its summary's metrics while it runs, so that they do not depend
/// on `output.every`.
pub fn accumulates_metrics(setup: &Setup) -> bool {
    crate::accumulate::covers(setup)
}

/// What a core run writes besides its trace: its final state as a packing (`run
/// --write-packing`), and every trace row's particles for ParaView (`run --vtk`).
#[derive(Debug, Default, Clone)]
pub struct Extras {
    pub packing: Option<std::path::PathBuf>,
    /// The directory, and the name of the collection in it (the run's engine name).
    pub vtk: Option<(std::path::PathBuf, String)>,
}

/// Runs the Rust core on a validated scene.
pub fn run_core(setup: &Setup, opts: &RunOptions) -> Result<(Trace, Summary)> {
    run_core_with(setup, opts, &Extras::default())
}

/// The particles of the world as a ParaView frame.
fn vtk_frame(w: &mut crate::vtk::Writer, world: &World, materials: &[usize]) -> Result<()> {
    w.frame(&crate::vtk::Frame {
        time: world.time(),
        position: &world.positions(),
        radius: &world.radii(),
        velocity: &world.velocities(),
        spin: Some(&world.spins()),
        force: Some(&world.forces()),
        material: materials,
    })
}

/// Bytes an engine's per-particle dump takes per sphere and row, at most: eleven numbers of up
/// to 25 characters (YADE's high-precision text) and their separators.
const ENGINE_DUMP_BYTES_PER_SPHERE: f64 = 300.0;

/// An engine's checked per-particle frames as ParaView files, beside the core's under the
/// engine's name. The engines' dumps carry no contact force per sphere; the materials are the
/// scene's (the frames are in its sphere order).
fn write_engine_frames(
    dir: &Path,
    stem: &str,
    setup: &Setup,
    frames: &[crate::adapters::ParticleFrame],
) -> Result<()> {
    let materials: Vec<usize> = setup.spheres.iter().map(|s| s.material).collect();
    let mut w = crate::vtk::Writer::new(dir, stem)?;
    for f in frames {
        w.frame(&crate::vtk::Frame {
            time: f.time,
            position: &f.position,
            radius: &f.radius,
            velocity: &f.velocity,
            spin: Some(&f.spin),
            force: None,
            material: &materials,
        })?;
    }
    w.finish()
}

/// Writes the world's state as a crossdem packing, whole or not at all.
pub fn write_packing(path: &Path, setup: &Setup, w: &World) -> Result<()> {
    let csv = crate::scene::packing::to_csv(setup.spheres.iter().enumerate().map(|(i, s)| {
        let now = w.sphere(i);
        crate::scene::packing::State {
            name: s.name.as_deref(),
            material: &setup.materials[s.material].name,
            radius: now.radius,
            mass: now.mass,
            position: now.position,
            velocity: now.velocity,
            spin: now.spin,
            fixed: s.fixed,
        }
    }));
    write_atomic(path, csv.as_bytes())
}

/// [`run_core`], writing the [`Extras`] asked for.
pub fn run_core_with(
    setup: &Setup,
    opts: &RunOptions,
    extras: &Extras,
) -> Result<(Trace, Summary)> {
    check_resources(setup, opts.trace_file.is_some(), &opts.limits)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Usage(format!("--threads: cannot build a thread pool: {e}")))?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let ecols = EnergyColumns::of(setup);
        let mut trace = match &opts.trace_file {
            None => Recorder::in_memory(&columns(setup)),
            Some(path) => Recorder::streaming(
                &columns(setup),
                &crate::summary::columns_needed(setup.summary.as_ref()),
                path,
            )?,
        };
        let pb = progress_bar(setup.steps, opts.progress, &setup.name);
        let start = Instant::now();
        let mut w = World::new(setup)?;
        let materials: Vec<usize> = setup.spheres.iter().map(|s| s.material).collect();
        let mut vtk = match &extras.vtk {
            Some((dir, stem)) => Some(crate::vtk::Writer::new(dir, stem)?),
            None => None,
        };
        let mut guards = crate::guards::Monitor::new(setup, "crossdem");
        guards.contacts(&w)?;
        let solid = specimen::solid_volume(setup);
        let mut ctl = specimen::Controller::new(setup, &mut w);
        // The servo needs the wall stresses every step; the stage checks, the mean speed and
        // the Love–Weber sum only at output rows.
        let mut specimen_row = |w: &mut World, out: bool| {
            let sp = setup.specimen.as_ref()?;
            let m = out.then(|| specimen::measure(w, sp, solid));
            let (strain, stage) = match ctl.as_mut() {
                Some(c) => {
                    c.update(setup, w, m.map(|m| m.mean_speed));
                    (c.axial_strain(w, sp), c.stage)
                }
                None => (0.0, 0),
            };
            m.map(|m| (m, strain, stage))
        };
        let staged = !setup.stages.is_empty();
        let mut s0 = specimen_row(&mut w, true);
        let r0 = as_row(&w, &mut s0);
        let mut acc = crate::accumulate::Accumulator::new(setup, &columns(setup));
        record(
            setup,
            &ecols,
            &mut w,
            r0,
            &mut trace,
            &mut guards,
            acc.as_mut(),
        )?;
        if let Some(v) = vtk.as_mut() {
            vtk_frame(v, &w, &materials)?;
        }
        // A staged run's bar counts the current stage toward its max_time (a stage usually
        // ends sooner, on its conditions), not toward the run's cap, which it never reaches.
        let (mut shown_stage, mut stage_from) = (0, 0);
        if staged {
            show_stage(&pb, setup, 0);
        }
        let every = setup.output_every as u64;
        let mut n = 0;
        let mut done = false;
        while n < setup.steps && !done {
            w.step()?;
            guards.contacts(&w)?;
            n += 1;
            let out = n % every == 0 || n == setup.steps;
            let mut s = if staged || out {
                specimen_row(&mut w, out)
            } else {
                None
            };
            // Stages end only at output rows, so `done` comes with a row.
            done = staged && s.as_ref().is_some_and(|s| s.2 >= setup.stages.len());
            if out {
                let r = as_row(&w, &mut s);
                record(
                    setup,
                    &ecols,
                    &mut w,
                    r,
                    &mut trace,
                    &mut guards,
                    acc.as_mut(),
                )?;
                if let Some(v) = vtk.as_mut() {
                    vtk_frame(v, &w, &materials)?;
                }
            } else if let Some(a) = acc.as_mut() {
                // The metrics read every step (crate::accumulate); the energy is at hand.
                let (row, e) = row_of(setup, &ecols, &mut w, None);
                a.push(w.step, &row);
                if n % crate::guards::ENERGY_EVERY == 0 {
                    guards.energy(&w, &e)?;
                }
            } else if n % crate::guards::ENERGY_EVERY == 0 {
                let e = w.energy();
                guards.energy(&w, &e)?;
            }
            if let Some(k) = s.as_ref().map(|s| s.2).filter(|&k| k != shown_stage) {
                stage_from = n;
                shown_stage = k;
                show_stage(&pb, setup, k);
            }
            if n % 1024 == 0 {
                pb.set_position(n - stage_from);
            }
        }
        pb.finish_and_clear();
        let wall = start.elapsed().as_secs_f64();
        if let Some(v) = vtk.as_mut() {
            v.finish()?;
        }
        if let Some(p) = &extras.packing {
            write_packing(p, setup, &w)?;
        }
        let trace = trace.finish()?;
        let mut info = run_info_steps(setup, "crossdem", threads, wall, n);
        info.stages = specimen::stage_ends(&ctl);
        info.guards = Some(guards.finish());
        let mut metrics = summarize(&trace, setup.summary.as_ref(), setup.dt);
        if let Some(a) = acc {
            a.finish(setup, &mut metrics);
        }
        Ok((
            trace,
            Summary {
                schema: SCHEMA.into(),
                run: info,
                metrics,
                exact: Default::default(),
            },
        ))
    })
}

/// Samples the exact solution at the scene's output times, in the core's columns.
pub fn run_analytic(setup: &Setup) -> Result<(Trace, Summary)> {
    let params = drop_params(setup)?;
    let start = Instant::now();
    let t_end = setup.steps as f64 * setup.dt;
    let sol = DropSolution::solve(params, t_end)?;
    let cols = columns(setup);
    let mut trace = Trace::new(&cols);
    let s0 = &setup.spheres[0];
    let every = setup.output_every as u64;
    let mut n = 0u64;
    let mut row = Vec::with_capacity(cols.len());
    loop {
        let t = n as f64 * setup.dt;
        let st = sol.state(t);
        let [kin, pot, el, diss] = sol.energy(t);
        row.clear();
        for (name, _) in &cols {
            let field = name.rsplit('.').next().unwrap_or("");
            let v = match (name.as_str(), field) {
                ("t", _) => t,
                ("contacts", _) => f64::from(st.force != 0.0 || st.z < params.radius),
                ("e_kin_trans", _) => kin,
                ("e_pot", _) => pot,
                ("e_el_normal", _) => el,
                ("e_diss_normal", _) => diss,
                ("e_total", _) => params.energy0(),
                (_, "fn") => st.force,
                (_, "z") => st.z,
                (_, "vz") => st.v,
                (_, "x") => s0.position.x,
                (_, "y") => s0.position.y,
                _ => 0.0,
            };
            row.push(v);
        }
        trace.push_row(&row);
        if n >= setup.steps {
            break;
        }
        n = (n + every).min(setup.steps);
    }
    let wall = start.elapsed().as_secs_f64();
    let mut info = run_info(setup, "analytic", 1, wall);
    info.particle_steps_per_s = 0.0;
    let metrics = summarize(&trace, setup.summary.as_ref(), setup.dt);
    Ok((
        trace,
        Summary {
            schema: SCHEMA.into(),
            run: info,
            metrics,
            exact: sol.metrics(),
        },
    ))
}

/// The outcome of one engine run: its trace and summary, and for an external engine the
/// provenance that goes into `meta.json`.
pub struct Outcome {
    pub trace: Trace,
    pub summary: Summary,
    pub provenance: Option<crate::adapters::Provenance>,
    pub workdir: Option<std::path::PathBuf>,
}

pub fn run(setup: &Setup, engine: Engine, opts: &RunOptions) -> Result<Outcome> {
    run_with(setup, engine, opts, &Extras::default())
}

/// [`run`], with the [`Extras`]: the external engines write ParaView files from their own
/// per-particle dumps; a packing only the core writes, so asking an engine for one is a usage
/// error, not a silent omission.
pub fn run_with(
    setup: &Setup,
    engine: Engine,
    opts: &RunOptions,
    extras: &Extras,
) -> Result<Outcome> {
    if engine != Engine::Crossdem && extras.packing.is_some() {
        return Err(Error::Usage(format!(
            "--write-packing writes the core's final state; {} runs do not write it (run the \
             core, or the core under that engine's conventions with --as; --vtk does show an \
             engine's states)",
            engine.name()
        )));
    }
    if engine == Engine::Analytic && extras.vtk.is_some() {
        return Err(Error::Usage(
            "--vtk writes particles' states; the analytic solution has none to write (run the \
             core or an engine)"
                .into(),
        ));
    }
    if extras.vtk.is_some() {
        let rows = setup.steps.div_ceil(setup.output_every as u64) + 1;
        let mut bytes = crate::vtk::estimate(setup.spheres.len(), rows);
        if matches!(engine, Engine::Yade | Engine::Liggghts) {
            // The engine's own dump sits in its work directory until the frames are written.
            bytes += rows as f64 * setup.spheres.len() as f64 * ENGINE_DUMP_BYTES_PER_SPHERE;
        }
        if bytes > opts.limits.disk as f64 {
            return Err(Error::Usage(format!(
                "--vtk: {rows} frames of {} spheres may take up to {}, above the disk limit of \
                 {} (--max-disk); raise output.every or --max-disk",
                setup.spheres.len(),
                crate::resources::Bytes(bytes),
                crate::resources::Bytes(opts.limits.disk as f64)
            )));
        }
    }
    if engine != Engine::Crossdem {
        // The engines' traces are read back whole (the core checks its own in run_core).
        check_resources(setup, false, &opts.limits)?;
    }
    let (trace, summary) = match engine {
        Engine::Crossdem => run_core_with(setup, opts, extras)?,
        Engine::Analytic => run_analytic(setup)?,
        Engine::Yade | Engine::Liggghts => {
            // The engine's status line stands in for the core's progress bar.
            let adapter = crate::adapters::AdapterOptions {
                progress: opts.progress,
                particles: extras.vtk.is_some(),
                ..opts.adapter.clone()
            };
            let ext = match engine {
                Engine::Yade => crate::adapters::yade::run(setup, &adapter)?,
                _ => crate::adapters::liggghts::run(setup, &adapter)?,
            };
            if let (Some((dir, stem)), Some(frames)) = (&extras.vtk, &ext.particles) {
                write_engine_frames(dir, stem, setup, frames)?;
            }
            let wall = ext.wall.as_secs_f64();
            let threads = opts
                .adapter
                .mpi
                .filter(|_| engine == Engine::Liggghts)
                .unwrap_or(1);
            let metrics = summarize(&ext.trace, setup.summary.as_ref(), setup.dt);
            // A staged run ends with its stages: its steps are its trace's.
            let steps = ext
                .trace
                .get("t")
                .and_then(|t| t.last().copied())
                .map_or(setup.steps, |t| (t / setup.dt).round() as u64);
            let mut info = run_info_steps(setup, engine.name(), threads, wall, steps);
            info.stages = specimen::stage_ends_of_trace(setup, &ext.trace);
            info.guards = Some(ext.guards);
            let summary = Summary {
                schema: SCHEMA.into(),
                run: info,
                metrics,
                exact: Default::default(),
            };
            return Ok(Outcome {
                trace: ext.trace,
                summary,
                provenance: Some(ext.provenance),
                workdir: ext.workdir,
            });
        }
    };
    Ok(Outcome {
        trace,
        summary,
        provenance: None,
        workdir: None,
    })
}

/// Writes an outcome: trace, summary and (external engines) `meta.json`, as one set.
pub fn write_outcome(dir: &Path, o: &Outcome) -> Result<()> {
    write_set(dir, &o.trace, &o.summary, o.provenance.as_ref())
}

/// Writes `dir/<engine>/trace.csv` and `summary.json` as one set.
pub fn write_outputs(dir: &Path, trace: &Trace, summary: &Summary) -> Result<()> {
    write_set(dir, trace, summary, None)
}

/// `dir/<engine>/` is replaced as a whole ([`crate::lifecycle::OutputSet`]): a reader never
/// finds a new trace beside an old summary.
fn write_set(
    dir: &Path,
    trace: &Trace,
    summary: &Summary,
    provenance: Option<&crate::adapters::Provenance>,
) -> Result<()> {
    let set = crate::lifecycle::OutputSet::begin(&dir.join(&summary.run.engine))?;
    finish_set(set, Some(trace), summary, provenance)
}

/// Completes an output set and swaps it in: the trace (unless the run already streamed it into
/// the set's `trace.csv`), the summary and, for an external engine, `meta.json`.
pub fn finish_set(
    set: crate::lifecycle::OutputSet,
    trace: Option<&Trace>,
    summary: &Summary,
    provenance: Option<&crate::adapters::Provenance>,
) -> Result<()> {
    if let Some(trace) = trace {
        trace.write_csv(&set.path().join("trace.csv"))?;
    }
    let json = serde_json::to_string_pretty(summary).expect("summary serialises");
    write_atomic(
        &set.path().join("summary.json"),
        format!("{json}\n").as_bytes(),
    )?;
    if let Some(p) = provenance {
        let json = serde_json::to_string_pretty(p).expect("provenance serialises");
        write_atomic(
            &set.path().join("meta.json"),
            format!("{json}\n").as_bytes(),
        )?;
    }
    set.commit()
}
