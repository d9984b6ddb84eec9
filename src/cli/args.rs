//! Every subcommand's flags (clap), and the checks that turn a flag's value into a typed
//! one or a usage error naming the flag and its allowed range.

use clap::{Parser, Subcommand};
use crossdem::engine::External;
use crossdem::run::Engine;
use crossdem::Error;
use std::path::PathBuf;

/// The most MPI ranks `--mpi` starts: each is a LIGGGHTS process with its own copy of the
/// domain's bookkeeping; this bounds what a typo can start.
pub(crate) const MAX_MPI_RANKS: usize = 256;

/// The longest `--timeout` accepted, s (30 days): beyond it a typo is likelier than intent, and
/// far beyond it the value no longer fits a clock.
pub(crate) const MAX_TIMEOUT_S: f64 = 30.0 * 86_400.0;

/// A `--timeout` value as a duration, or a usage error naming the allowed range.
pub(crate) fn timeout_arg(flag: &str, seconds: f64) -> Result<std::time::Duration, Error> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= MAX_TIMEOUT_S {
        Ok(std::time::Duration::from_secs_f64(seconds))
    } else {
        Err(Error::Usage(format!(
            "{flag}: must be a number of seconds in (0, {MAX_TIMEOUT_S}] (30 days), got {seconds}"
        )))
    }
}

/// The `--threads` value: at least 1, and at most the cores of this machine. More threads than
/// cores only add waiting (stack9 with 5,000 threads took 200× longer), and the results do not
/// depend on the count, so a larger value is capped with a note rather than refused.
pub(crate) fn threads_arg(threads: Option<usize>) -> Result<Option<usize>, Error> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match threads {
        Some(0) => Err(Error::Usage("--threads: must be ≥ 1".into())),
        Some(n) if n > cores => {
            errln!(
                "crossdem: note: --threads {n} capped at {cores}, the cores of this machine \
                 (results are the same for any count)"
            );
            Ok(Some(cores))
        }
        t => Ok(t),
    }
}

/// A tolerance given on the command line: a finite number ≥ 0 (a NaN bound would pass anything).
pub(crate) fn bound_arg(flag: &str, v: Option<f64>) -> Result<Option<f64>, Error> {
    match v {
        Some(x) if !(x.is_finite() && x >= 0.0) => Err(Error::Usage(format!(
            "{flag}: must be a finite number ≥ 0, got {x}"
        ))),
        v => Ok(v),
    }
}

#[derive(Parser)]
#[command(
    name = "crossdem",
    version,
    about = "DEM core and cross-validation harness against YADE and LIGGGHTS"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

/// Flags for the external engines.
#[derive(clap::Args, Clone, Default)]
pub(crate) struct ExternalArgs {
    /// YADE's floating-point build.
    #[arg(long, value_enum, default_value = "double")]
    pub(crate) precision: crossdem::adapters::yade::Precision,
    /// Keep the engine's work directory (script, packing, raw output) and print where it is.
    #[arg(long)]
    pub(crate) keep: bool,
    /// Kill an external engine after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    pub(crate) timeout: f64,
    /// Run LIGGGHTS under `mpirun -np N`.
    #[arg(long)]
    pub(crate) mpi: Option<usize>,
}

impl ExternalArgs {
    pub(crate) fn options(&self) -> Result<crossdem::adapters::AdapterOptions, Error> {
        let timeout = timeout_arg("--timeout", self.timeout)?;
        match self.mpi {
            Some(0) => return Err(Error::Usage("--mpi: must be ≥ 1".into())),
            Some(n) if n > MAX_MPI_RANKS => {
                return Err(Error::Usage(format!(
                    "--mpi: at most {MAX_MPI_RANKS} ranks, got {n}"
                )))
            }
            _ => {}
        }
        Ok(crossdem::adapters::AdapterOptions {
            timeout: Some(timeout),
            keep: self.keep,
            precision: self.precision,
            mpi: self.mpi,
            ..crossdem::adapters::AdapterOptions::from_env()
        })
    }
}

/// Bounds on what a run may be estimated to need (see `crossdem check`).
#[derive(clap::Args, Clone, Default)]
pub(crate) struct LimitArgs {
    /// Refuse a run estimated to need more memory than this (e.g. 16G, 512M; default 4 GB).
    #[arg(long, value_parser = crossdem::resources::parse_size, value_name = "SIZE")]
    pub(crate) max_memory: Option<u64>,
    /// Refuse a run whose trace file could exceed this (default 16 GB).
    #[arg(long, value_parser = crossdem::resources::parse_size, value_name = "SIZE")]
    pub(crate) max_disk: Option<u64>,
}

impl LimitArgs {
    pub(crate) fn limits(&self) -> crossdem::resources::Limits {
        let d = crossdem::resources::Limits::default();
        crossdem::resources::Limits {
            memory: self.max_memory.unwrap_or(d.memory),
            disk: self.max_disk.unwrap_or(d.disk),
        }
    }
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// List the canonical cases.
    Cases,
    /// Validate a scene and print what it resolves to (dt, critical step, bodies, contacts).
    Check(CheckArgs),
    /// Run one case in one engine; writes DIR/<engine>/trace.csv and summary.json.
    Run(RunArgs),
    /// Write the YADE script or LIGGGHTS deck for a case (to stdout, or all files into --out).
    Generate(GenerateArgs),
    /// Compare two stored traces column by column (for users' own scenes).
    Compare(CompareArgs),
    /// Rewrite the committed yade_scripts/ and liggghts_inputs/ from the generators.
    Regenerate,
    /// Say which external engines were found, where, and their versions.
    Doctor,
    /// Re-run the reference engines live and rewrite reference/<case>/<engine>/.
    RefreshReferences(RefreshReferencesArgs),
    /// Run the canonical cases (or the named ones) and check every declared tolerance.
    Verify(VerifyArgs),
    /// Find where two engines' runs of one scene part, which quantity led, and which convention
    /// option explains it; writes DIR/diff.txt and DIR/reduced.toml (the spheres one step
    /// before the parting, diffed again). Exit 0 when they agree, 1 when they part, 2 on error.
    Diff(DiffArgs),
    /// Run one case on a dt ladder in each engine and core variant: every summary metric's
    /// error against the best reference, the fitted order of convergence, and each run's cost.
    /// Writes DIR/converge.json, converge.html and <metric>-dt.svg / <metric>-time.svg.
    Converge(ConvergeArgs),
    /// Time one scene's first steps in the core (1 and 2 threads), LIGGGHTS (1 and 2 MPI
    /// ranks) and YADE (1 and 2 threads) in one run; print particle-steps/s and the ratios.
    /// A benchmark case with a plain script and deck in benches/plain/ also times those after
    /// each engine run and prints the generated/plain overhead against issue 15's bounds.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
pub(crate) struct CheckArgs {
    /// Case name or path to a .toml scene.
    pub(crate) scene: String,
    #[command(flatten)]
    pub(crate) limits: LimitArgs,
}

#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// Case name, `analytic:NAME` for the exact solution, or a path to a .toml scene.
    pub(crate) case: String,
    #[arg(long, value_enum, default_value = "crossdem")]
    pub(crate) engine: Engine,
    #[arg(long, default_value = "out")]
    pub(crate) out: PathBuf,
    /// Override the scene's time step (s); checked against the critical step.
    #[arg(long)]
    pub(crate) dt: Option<f64>,
    /// Threads for the core (default: one per core). Results do not depend on it.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    pub(crate) quiet: bool,
    /// Run the core under the conventions of this engine, `yade` or `liggghts` (tangential
    /// and rolling history, wall arm, step-0 history, wall rolling spin); the engine itself
    /// does not run. The output is named crossdem@ENGINE.
    // The values' own help describes the engines run through their scripts, which `--as`
    // does not do: hidden here, named in the text above.
    #[arg(
        long = "as",
        value_enum,
        value_name = "ENGINE",
        hide_possible_values = true
    )]
    pub(crate) as_engine: Option<External>,
    /// Write the core's final state (positions, radii, masses, velocities, spins) to FILE as
    /// a packing a scene can start from (`[packing] file = "FILE"`); every number round-trips.
    #[arg(long, value_name = "FILE")]
    pub(crate) write_packing: Option<PathBuf>,
    /// Write every trace row's particles as ParaView files into DIR (VTK XML PolyData,
    /// DIR/<engine>_NNNNNN.vtp, and the time collection DIR/<engine>.pvd); for YADE and
    /// LIGGGHTS from their own per-particle dumps, so two engines' runs sit side by side.
    #[arg(long, value_name = "DIR")]
    pub(crate) vtk: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) external: ExternalArgs,
    #[command(flatten)]
    pub(crate) limits: LimitArgs,
}

#[derive(clap::Args)]
pub(crate) struct GenerateArgs {
    pub(crate) case: String,
    #[arg(long, value_enum)]
    pub(crate) engine: External,
    /// Directory to write every generated file into; without it the main file is printed.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
}

#[derive(clap::Args)]
pub(crate) struct CompareArgs {
    pub(crate) a: PathBuf,
    pub(crate) b: PathBuf,
    /// Columns to compare (default: every column both traces have, except t).
    #[arg(long, value_delimiter = ',')]
    pub(crate) columns: Vec<String>,
    /// Absolute bound on |Δ|.
    #[arg(long)]
    pub(crate) abs: Option<f64>,
    /// Bound on |Δ| relative to the largest |value| of B's column.
    #[arg(long)]
    pub(crate) rel: Option<f64>,
    /// Only rows with T0 ≤ t ≤ T1, given as T0,T1 in s.
    #[arg(long, value_name = "T0,T1")]
    pub(crate) window: Option<String>,
}

#[derive(clap::Args)]
pub(crate) struct RefreshReferencesArgs {
    /// Cases (default: all canonical ones).
    pub(crate) cases: Vec<String>,
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [External::Yade, External::Liggghts])]
    pub(crate) engines: Vec<External>,
    #[arg(long, default_value = "reference")]
    pub(crate) dir: PathBuf,
}

#[derive(clap::Args)]
pub(crate) struct VerifyArgs {
    pub(crate) cases: Vec<String>,
    #[arg(long, default_value = "out/verify")]
    pub(crate) out: PathBuf,
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Stored references to fall back on (default: ./reference).
    #[arg(long)]
    pub(crate) references: Option<PathBuf>,
    /// Engines to include (default: all), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub(crate) engines: Vec<Engine>,
    /// Include the long cases (the full 6,750-sphere biaxial specimen).
    #[arg(long)]
    pub(crate) full: bool,
    /// Kill any external engine run after this many seconds (default: 600 s plus the
    /// scene's size at the slowest measured rate).
    #[arg(long)]
    pub(crate) timeout: Option<f64>,
    #[command(flatten)]
    pub(crate) limits: LimitArgs,
}

#[derive(clap::Args)]
pub(crate) struct DiffArgs {
    /// Case name or path to a .toml scene (at most 64 spheres).
    pub(crate) case: String,
    /// Side A: crossdem, crossdem@yade, crossdem@liggghts, yade, liggghts; `SIDE:unclamped`
    /// runs it with every rule's no-tension clamp off.
    pub(crate) a: String,
    /// Side B: as side A.
    pub(crate) b: String,
    /// Relative bound, of each quantity's largest |value| over the window.
    #[arg(long, default_value_t = 1e-12)]
    pub(crate) rel: f64,
    /// Absolute bound, added to the relative one.
    #[arg(long, default_value_t = 0.0)]
    pub(crate) abs: f64,
    /// Simulated-time window T0,T1 in s (the runs stop at T1); default the whole run.
    #[arg(long)]
    pub(crate) window: Option<String>,
    /// Output folder (default out/diff/<case>).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Kill an external engine run after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    pub(crate) timeout: f64,
    /// Keep the engines' work directories (scripts, decks, contact dumps) and say where.
    #[arg(long)]
    pub(crate) keep: bool,
}

#[derive(clap::Args)]
pub(crate) struct ConvergeArgs {
    /// Case name or path to a .toml scene.
    pub(crate) case: String,
    /// Engines, comma-separated (the exact solution is the reference, not an engine).
    #[arg(long, value_delimiter = ',', default_value = "crossdem", value_parser = runnable())]
    pub(crate) engines: Vec<Engine>,
    /// Core variants (integrator schemes): default, accurate. The engines run default only.
    #[arg(long, value_delimiter = ',', default_values_t = ["default".to_string()])]
    pub(crate) variants: Vec<String>,
    /// The ladder, s (e.g. 1e-3,5e-4,2.5e-4); each below the stable step.
    #[arg(long, value_delimiter = ',')]
    pub(crate) dt: Vec<f64>,
    /// Default ladder: from half the stable step down to this many halvings past the case's
    /// dt (default 2, at most 10).
    #[arg(long)]
    pub(crate) halvings: Option<u32>,
    /// Runs per dt with the first contact's start moved by fractions of a step (drops).
    #[arg(long, default_value_t = 1)]
    pub(crate) phases: usize,
    /// Simulated time of every run instead of the case's, s (e.g. just the first bounce).
    #[arg(long)]
    pub(crate) duration: Option<f64>,
    /// Output folder (default out/converge/<case>).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Kill an external engine run after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    pub(crate) timeout: f64,
    #[arg(long, short)]
    pub(crate) quiet: bool,
    #[command(flatten)]
    pub(crate) limits: LimitArgs,
}

#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// Case name or path to a .toml scene.
    #[arg(default_value = "biaxial")]
    pub(crate) case: String,
    /// Steps every configuration runs, 1 to the scene's own (default: 10,000, or the scene's
    /// own steps if fewer).
    #[arg(long)]
    pub(crate) steps: Option<u64>,
    /// Engines to include (default: all three), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "crossdem,liggghts,yade", value_parser = runnable())]
    pub(crate) engines: Vec<Engine>,
    /// Wall-clock limit of one external run, s.
    #[arg(long, default_value_t = 3600)]
    pub(crate) timeout: u64,
    /// Rounds: every configuration runs this many times, each round all of them one after
    /// another; the table gives medians (ratios: of each round's own) and the wall times' range.
    /// On a shared or noisy machine, 5 rounds say more than one.
    #[arg(long, default_value_t = 1)]
    pub(crate) repeat: usize,
}

/// The engines that run a scene (`bench`, `converge`): every `Engine` but the exact solution,
/// so that `--help` lists only what the flag accepts.
pub(crate) fn runnable() -> impl clap::builder::TypedValueParser<Value = Engine> {
    use clap::builder::TypedValueParser as _;
    use clap::ValueEnum as _;
    clap::builder::PossibleValuesParser::new(
        [Engine::Crossdem, Engine::Yade, Engine::Liggghts]
            .map(|e| e.to_possible_value().expect("every Engine has a value")),
    )
    .map(|s| Engine::from_str(&s, false).expect("one of the listed values"))
}
