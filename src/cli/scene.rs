//! The commands on one scene: `cases`, `check`, `run`, `generate`.

use crate::cli::args::*;
use crossdem::run::{Engine, RunOptions};
use crossdem::{cases, run, Error};
use std::process::ExitCode;

pub(crate) fn cmd_cases() -> Result<ExitCode, Error> {
    // Which engines can run each case: the core always; the exact solution where it
    // covers the scene; YADE and LIGGGHTS where their generator does not refuse it.
    let rows: Vec<(&str, String, String)> = cases::CANONICAL
        .iter()
        .map(|c| (c, false))
        .chain(cases::BENCHMARKS.iter().map(|c| (c, true)))
        .map(|(c, bench)| {
            let s = cases::load(c.name)?;
            let mut engines = vec!["crossdem"];
            if run::drop_params(&s).is_ok() || crossdem::analytic::hertz::metrics(&s).is_some() {
                engines.push("analytic");
            }
            for e in [Engine::Yade, Engine::Liggghts] {
                if crossdem::adapters::generate(&s, e).is_ok() {
                    engines.push(e.name());
                }
            }
            let what = if bench {
                format!("{} (crossdem bench {})", s.description, c.name)
            } else {
                s.description.clone()
            };
            Ok((c.name, engines.join(" "), what))
        })
        .collect::<crossdem::error::Result<_>>()?;
    let wn = rows.iter().map(|r| r.0.len()).max().unwrap_or(4).max(4);
    let we = rows.iter().map(|r| r.1.len()).max().unwrap_or(7).max(7);
    outln!("{:<wn$}  {:<we$}  description", "case", "engines");
    for (name, engines, what) in &rows {
        outln!("{name:<wn$}  {engines:<we$}  {what}");
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_check(args: CheckArgs) -> Result<ExitCode, Error> {
    let CheckArgs { scene, limits } = args;
    let limits = limits.limits();
    let s = cases::load_with(&scene, &limits)?;
    outln!("scene        {} ({})", s.name, s.source.display());
    outln!("spheres      {}", s.spheres.len());
    outln!("planes       {}", s.planes.len());
    outln!("rules        {}", s.rules.len());
    outln!("dt           {:e} s", s.dt);
    outln!(
        "critical dt  {:e} s (dt/critical = {:.4})",
        s.dt_critical,
        s.dt / s.dt_critical
    );
    let st = &s.stability;
    match st.binding() {
        None => outln!("stable dt    ∞ (no contact can form)"),
        Some(b) => {
            outln!(
                "stable dt    {:e} s (dt/stable = {:.4}), the {} mode",
                st.stable_step(),
                s.dt / st.stable_step(),
                b.kind.name()
            );
            for m in &st.modes {
                let mark = if std::ptr::eq(m, b) {
                    "← binding"
                } else {
                    ""
                };
                outln!(
                    "  {:<22} {:<26} limit {:.4e} s  dt/limit {:.4}  {mark}",
                    m.kind.name(),
                    m.bound_text(),
                    m.limit,
                    s.dt / m.limit
                );
                outln!("  {:<22} {}", "", m.source);
            }
        }
    }
    match &st.assembled {
        None => outln!("  coordination: no contacts at t = 0"),
        Some(a) => outln!(
            "  coordination: {} contacts at t = 0, λ_max = {:.6e} (Ritz {:.6e} ± {:.1e}, \
             {} Lanczos iterations{}), element bound {:.6e} (rad/s)², top-mode ζ = {}",
            a.contacts,
            a.lambda,
            a.ritz,
            a.residual,
            a.iterations,
            if a.converged { "" } else { ", not converged" },
            a.upper,
            crossdem::scene::stability::short(a.zeta)
        ),
    }
    if let Some(d) = &st.densest {
        outln!(
            "densest      {:e} s if the packing densifies to {} contacts per sphere \
             (bound: ω ≤ {:.4e} rad/s, ζ ≈ {}; dt/densest = {:.4})",
            d.limit,
            d.contacts_per_sphere,
            d.omega,
            crossdem::scene::stability::short(d.zeta),
            s.dt / d.limit
        );
    }
    for w in s.warnings() {
        errln!("crossdem: warning: {w}");
    }
    outln!(
        "contact      {:e} s shortest duration (dt/duration = {:.4e})",
        s.contact_duration,
        s.dt / s.contact_duration
    );
    for line in crossdem::contact::describe(&s.rules) {
        outln!("hertz        {line}");
    }
    outln!("steps        {}", s.steps);
    let run = run::estimate(&s, true);
    let verify = run::estimate(&s, false);
    outln!("run          {}", run.describe());
    outln!(
        "verify       memory ≤ {} (it holds whole traces to compare them)",
        crossdem::resources::Bytes(verify.memory())
    );
    outln!(
        "limits       memory {}, trace file {} (--max-memory, --max-disk)",
        crossdem::resources::Bytes(limits.memory as f64),
        crossdem::resources::Bytes(limits.disk as f64)
    );
    run::check_resources(&s, true, &limits)?;
    if run.disk() > crossdem::resources::NOTE_DISK as f64 {
        errln!(
            "crossdem: note: the trace file may take up to {}; {}",
            crossdem::resources::Bytes(run.disk()),
            run.knob(s.output_every as u64).1
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_run(args: RunArgs) -> Result<ExitCode, Error> {
    let RunArgs {
        case,
        engine,
        out,
        dt,
        threads,
        quiet,
        as_engine,
        write_packing,
        vtk,
        external,
        limits,
    } = args;
    let threads = threads_arg(threads)?;
    let (name, engine) = match case.strip_prefix("analytic:") {
        Some(n) => (n.to_string(), Engine::Analytic),
        None => (case, engine),
    };
    let limits = limits.limits();
    let mut setup = cases::load_with(&name, &limits)?;
    if let Some(dt) = dt {
        setup = setup.with_dt(dt)?;
    }
    for w in setup.warnings() {
        errln!("crossdem: warning: {w}");
    }
    let mut mimic = None;
    if let Some(e) = as_engine {
        if engine != Engine::Crossdem {
            return Err(Error::Usage(format!(
                "--as {} applies to the core (--engine crossdem), not to {}",
                e.name(),
                engine.name()
            )));
        }
        let (s, name) = run::as_engine(&setup, e.into())
            .ok_or_else(|| Error::Usage("--as: give yade or liggghts".into()))?;
        setup = s;
        mimic = Some(name);
    }
    let _lock = crossdem::lifecycle::lock_dir(&out)?;
    // The core streams its trace straight into the new output set (removed if the run
    // fails or is stopped), so a long run costs disk rather than memory.
    let set = match engine {
        Engine::Crossdem => Some(crossdem::lifecycle::OutputSet::begin(
            &out.join(mimic.as_deref().unwrap_or(engine.name())),
        )?),
        _ => None,
    };
    let opts = RunOptions {
        threads,
        progress: !quiet,
        adapter: external.options()?,
        trace_file: set.as_ref().map(|s| s.path().join("trace.csv")),
        limits,
    };
    let e = run::check_resources(&setup, set.is_some(), &opts.limits)?;
    if e.disk() > crossdem::resources::NOTE_DISK as f64 {
        errln!(
            "crossdem: note: the trace file may take up to {}; {}",
            crossdem::resources::Bytes(e.disk()),
            e.knob(setup.output_every as u64).1
        );
    }
    let extras = run::Extras {
        packing: write_packing.clone(),
        vtk: vtk.map(|d| (d, mimic.clone().unwrap_or(engine.name().into()))),
    };
    let mut outcome = run::run_with(&setup, engine, &opts, &extras)?;
    if let Some(p) = &write_packing {
        outln!("packing written to {}", p.display());
    }
    if let Some(name) = mimic {
        outcome.summary.run.engine = name;
    }
    match set {
        Some(set) => run::finish_set(set, None, &outcome.summary, None)?,
        None => run::write_outcome(&out, &outcome)?,
    }
    if let Some(d) = &outcome.workdir {
        outln!("work files kept in {}", d.display());
    }
    if let Some(p) = &outcome.provenance {
        for d in &p.declared {
            outln!("declared approximation: {d}");
        }
    }
    let summary = &outcome.summary;
    outln!(
        "{} {}: {} steps, {:.3} s wall, {:.3e} particle-steps/s → {}",
        summary.run.engine,
        summary.run.case,
        summary.run.steps,
        summary.run.wall_time_s,
        summary.run.particle_steps_per_s,
        out.join(&summary.run.engine).display()
    );
    for (k, v) in &summary.metrics {
        match v {
            Some(v) => outln!("  {k:<22} {v:.12e}"),
            None => outln!("  {k:<22} (undefined)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_generate(args: GenerateArgs) -> Result<ExitCode, Error> {
    let GenerateArgs { case, engine, out } = args;
    let setup = cases::load(&case)?;
    let generated = crossdem::adapters::generate(&setup, engine.into())?;
    match out {
        Some(dir) => {
            generated.write_to(&dir)?;
            for (n, _) in &generated.files {
                outln!("{}", dir.join(n).display());
            }
        }
        None => out!("{}", generated.main()),
    }
    Ok(ExitCode::SUCCESS)
}
