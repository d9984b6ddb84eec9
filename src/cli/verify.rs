//! The commands on the canonical cases and their references: `verify`,
//! `refresh-references`, `regenerate`, and `doctor` (which engines are here).

use crate::cli::args::*;
use crossdem::run::RunOptions;
use crossdem::{cases, verify, Error};
use std::process::ExitCode;

pub(crate) fn cmd_regenerate() -> Result<ExitCode, Error> {
    for path in crossdem::adapters::regenerate_committed(std::path::Path::new("."))? {
        outln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_doctor() -> Result<ExitCode, Error> {
    out!("{}", crossdem::adapters::doctor());
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_refresh_references(args: RefreshReferencesArgs) -> Result<ExitCode, Error> {
    let RefreshReferencesArgs {
        cases,
        engines,
        dir,
    } = args;
    let names: Vec<String> = if cases.is_empty() {
        cases::default_names(false)
    } else {
        cases
    };
    let _lock = crossdem::lifecycle::lock_dir(&dir)?;
    let mut failed = 0;
    for name in &names {
        let setup = cases::load(name)?;
        for &engine in &engines {
            match crossdem::reference::refresh(&setup, engine.into(), &dir) {
                Ok(p) => outln!("{name} {}: wrote {}", engine.name(), p.display()),
                // A case the engine cannot express has no reference to store.
                Err(e @ Error::Unsupported { .. }) => {
                    outln!("{name} {}: no reference ({e})", engine.name())
                }
                Err(e) => {
                    // One engine failing must not stop the others: report and go on.
                    failed += 1;
                    errln!("{name} {}: {e}", engine.name());
                }
            }
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    })
}

pub(crate) fn cmd_verify(args: VerifyArgs) -> Result<ExitCode, Error> {
    let VerifyArgs {
        cases,
        out,
        threads,
        references,
        engines,
        full,
        timeout,
        limits,
    } = args;
    let opts = RunOptions {
        trace_file: None,
        limits: limits.limits(),
        threads: threads_arg(threads)?,
        progress: true,
        adapter: crossdem::adapters::AdapterOptions {
            timeout: timeout.map(|t| timeout_arg("--timeout", t)).transpose()?,
            ..crossdem::adapters::AdapterOptions::from_env()
        },
    };
    let references = references.unwrap_or_else(verify::default_references);
    let cases = if cases.is_empty() {
        cases::default_names(full)
    } else {
        cases
    };
    let _lock = crossdem::lifecycle::lock_dir(&out)?;
    let engines: Vec<crossdem::engine::EngineId> = engines.into_iter().map(Into::into).collect();
    let report = verify::verify(&cases, &out, &opts, &references, &engines)?;
    crossdem::report::write_all(&out, &report)?;
    let text = crossdem::report::console::render(&report, &out.join("verify.json"));
    outln!("{}", text.trim_end());
    for line in crossdem::report::console::errors(&report) {
        errln!("{line}");
    }
    Ok(ExitCode::from(report.exit_code()))
}
