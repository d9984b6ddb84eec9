//! The `crossdem` command line: parse, run, print, exit with a documented code
//! (0 success, 1 a check out of tolerance, 2 an error).

use clap::{Parser, Subcommand};
use crossdem::run::{Engine, RunOptions};
use crossdem::{cases, run, verify, Error};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "crossdem",
    version,
    about = "DEM core and cross-validation harness against YADE and LIGGGHTS"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the canonical cases.
    Cases,
    /// Validate a scene and print what it resolves to (dt, critical step, bodies, contacts).
    Check {
        /// Case name or path to a .toml scene.
        scene: String,
    },
    /// Run one case in one engine; writes DIR/<engine>/trace.csv and summary.json.
    Run {
        /// Case name, `analytic:NAME` for the exact solution, or a path to a .toml scene.
        case: String,
        #[arg(long, value_enum, default_value = "crossdem")]
        engine: Engine,
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Override the scene's time step (s); checked against the critical step.
        #[arg(long)]
        dt: Option<f64>,
        /// Threads for the core (default: one per core). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Run the canonical cases (or the named ones) and check every declared tolerance.
    Verify {
        cases: Vec<String>,
        #[arg(long, default_value = "out/verify")]
        out: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn main() -> ExitCode {
    match run_cli(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("crossdem: error: {e}");
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                eprintln!("  caused by: {s}");
                src = s.source();
            }
            ExitCode::from(2)
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode, Error> {
    match cli.command {
        Command::Cases => {
            for c in cases::CANONICAL {
                let s = cases::load(c.name)?;
                println!("{:<14} {}", c.name, s.description);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { scene } => {
            let s = cases::load(&scene)?;
            println!("scene        {} ({})", s.name, s.source.display());
            println!("spheres      {}", s.spheres.len());
            println!("planes       {}", s.planes.len());
            println!("rules        {}", s.rules.len());
            println!("dt           {:e} s", s.dt);
            println!(
                "critical dt  {:e} s (dt/critical = {:.4})",
                s.dt_critical,
                s.dt / s.dt_critical
            );
            println!(
                "contact      {:e} s shortest duration (dt/duration = {:.4e})",
                s.contact_duration,
                s.dt / s.contact_duration
            );
            println!("steps        {}", s.steps);
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            case,
            engine,
            out,
            dt,
            threads,
            quiet,
        } => {
            if threads == Some(0) {
                return Err(Error::Usage("--threads must be ≥ 1".into()));
            }
            let (name, engine) = match case.strip_prefix("analytic:") {
                Some(n) => (n.to_string(), Engine::Analytic),
                None => (case, engine),
            };
            let mut setup = cases::load(&name)?;
            if let Some(dt) = dt {
                setup = setup.with_dt(dt)?;
            }
            let opts = RunOptions {
                threads,
                progress: !quiet,
            };
            let (trace, summary) = run::run(&setup, engine, &opts)?;
            run::write_outputs(&out, &trace, &summary)?;
            println!(
                "{} {}: {} steps, {:.3} s wall, {:.3e} particle-steps/s → {}",
                summary.run.engine,
                summary.run.case,
                summary.run.steps,
                summary.run.wall_time_s,
                summary.run.particle_steps_per_s,
                out.join(engine.name()).display()
            );
            for (k, v) in &summary.metrics {
                match v {
                    Some(v) => println!("  {k:<22} {v:.12e}"),
                    None => println!("  {k:<22} (undefined)"),
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Verify {
            cases,
            out,
            threads,
        } => {
            let opts = RunOptions {
                threads,
                progress: true,
            };
            let checks = verify::verify(&cases, &out, &opts)?;
            let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.6e}"));
            println!(
                "{:<14} {:<20} {:<22} {:>14} {:>14} {:>12}  {:<28} verdict",
                "case", "metric", "pair", "value", "reference", "|Δ|", "tolerance"
            );
            for c in &checks {
                println!(
                    "{:<14} {:<20} {:<22} {:>14} {:>14} {:>12}  {:<28} {}",
                    c.case,
                    c.metric,
                    c.pair,
                    fmt(c.value),
                    fmt(c.reference),
                    fmt(c.difference),
                    c.tolerance,
                    if c.pass { "pass" } else { "FAIL" }
                );
            }
            let failed = checks.iter().filter(|c| !c.pass).count();
            println!(
                "{} checks, {} passed, {} failed; details in {}",
                checks.len(),
                checks.len() - failed,
                failed,
                out.join("verify.json").display()
            );
            Ok(if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
