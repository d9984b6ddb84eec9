//! The commands that measure: `bench` (one scene's steps in every engine) and `converge`
//! (error against dt and against solver time).

use crate::cli::args::*;
use crossdem::run::{Engine, RunOptions};
use crossdem::{cases, Error};
use std::process::ExitCode;

/// `bench --repeat`'s bound: a hundred rounds of a full bench is days already.
pub(crate) const MAX_REPEAT: usize = 100;

pub(crate) fn cmd_bench(args: BenchArgs) -> Result<ExitCode, Error> {
    let BenchArgs {
        case,
        steps,
        engines,
        timeout,
        repeat,
    } = args;
    if !(1..=MAX_REPEAT).contains(&repeat) {
        return Err(Error::Usage(format!(
            "--repeat: must be 1 to {MAX_REPEAT}, got {repeat}"
        )));
    }
    let setup = crossdem::bench::setup_for(&case, steps)?;
    let plain = crossdem::bench::plain_for(&case);
    let timeout = timeout_arg("--timeout", timeout as f64)?;
    let rows = crossdem::bench::bench(&setup, &engines, timeout, plain, repeat);
    out!("{}", crossdem::bench::table(&setup, &rows, plain));
    // The table shows what did not run beside what did; the exit code says it too, so that a
    // script timing an engine that is missing or crashed does not read the run as done.
    let failed: Vec<&crossdem::bench::Row> = rows.iter().filter(|r| r.failure.is_some()).collect();
    if let Some(first) = failed.first() {
        errln!(
            "crossdem: error: bench {}: {} of {} runs failed; the table times the others (the \
             first: {} on {} {}: {})",
            setup.name,
            failed.len(),
            rows.len(),
            first.engine,
            first.workers,
            crossdem::bench::unit(&first.engine, first.workers),
            first.failure.as_deref().unwrap_or_default()
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_converge(args: ConvergeArgs) -> Result<ExitCode, Error> {
    let ConvergeArgs {
        case,
        engines,
        variants,
        dt,
        halvings,
        phases,
        duration,
        out,
        timeout,
        quiet,
        limits,
    } = args;
    use crossdem::converge;
    let limits = limits.limits();
    let mut list = Vec::new();
    for &engine in &engines {
        if !list.contains(&engine) {
            list.push(engine);
        }
    }
    let mut vars = Vec::new();
    for v in &variants {
        let Some(i) = crossdem::scene::Integrator::from_name(v) else {
            return Err(Error::Usage(format!(
                "--variants: unknown variant `{}`; choose from {}",
                v.escape_debug(),
                crossdem::scene::Integrator::ALL
                    .map(|i| i.name())
                    .join(", ")
            )));
        };
        if !vars.contains(&i) {
            vars.push(i);
        }
    }
    if phases == 0 || phases > converge::MAX_PHASES {
        return Err(Error::Usage(format!(
            "--phases: must be in 1..={}, got {phases}",
            converge::MAX_PHASES
        )));
    }
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::Usage(format!(
                "--duration: must be a finite number of seconds > 0, got {d}"
            )));
        }
    }
    let setup = cases::load_with(&case, &limits)?;
    let (dts, notes) = converge::ladder(&setup, &dt, halvings)?;
    let plan = converge::Plan {
        engines: list,
        variants: vars,
        dts,
        phases,
        duration,
        metrics: Vec::new(),
    };
    let out = match out {
        Some(o) => o,
        None => crossdem::lifecycle::confined(std::path::Path::new("out/converge"), &setup.name)?,
    };
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."))
        .to_path_buf();
    let _lock = crossdem::lifecycle::lock_dir(&parent)?;
    let opts = RunOptions {
        threads: Some(1),
        progress: false,
        adapter: crossdem::adapters::AdapterOptions {
            timeout: Some(timeout_arg("--timeout", timeout)?),
            ..crossdem::adapters::AdapterOptions::from_env()
        },
        trace_file: None,
        limits,
    };
    let total = plan.dts.len()
        * plan.phases
        * plan
            .engines
            .iter()
            .map(|e| {
                if *e == Engine::Crossdem {
                    plan.variants.len()
                } else {
                    1
                }
            })
            .sum::<usize>();
    let mut done = 0;
    let report = converge::converge(&setup, &plan, &opts, notes, |r| {
        done += 1;
        if !quiet {
            errln!(
                "[{done}/{total}] {} {} dt {:e} phase {}: {}",
                r.engine,
                r.variant,
                r.dt,
                r.phase,
                match &r.failed {
                    None => format!("{} steps, {:.3} s", r.steps, r.process_s),
                    Some(e) => format!("FAILED: {}", e.lines().next().unwrap_or("")),
                }
            );
        }
    })?;
    crossdem::report::write_converge(&out, &report)?;
    out!("{}", converge::table(&report));
    outln!("wrote {}", out.join("converge.json").display());
    let failed = report.runs.iter().filter(|r| r.failed.is_some()).count();
    if failed > 0 {
        errln!(
            "crossdem: error: {failed} of {} runs failed (listed above and in converge.json)",
            report.runs.len()
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
