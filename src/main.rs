//! The `crossdem` command line: parse, run, print, exit with a documented code
//! (0 success, 1 a check out of tolerance, 2 an error).

use clap::{Parser, Subcommand};
use crossdem::engine::External;
use crossdem::run::{Engine, RunOptions};
use crossdem::{cases, run, verify, Error};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Standard output that ends the command quietly (exit 0) when the reader has gone, as
/// `crossdem cases | head -1` does, instead of panicking like `println!`.
macro_rules! out {
    ($($a:tt)*) => {
        write!(std::io::stdout(), $($a)*).map_err(stdout_error)?
    };
}
macro_rules! outln {
    ($($a:tt)*) => {
        writeln!(std::io::stdout(), $($a)*).map_err(stdout_error)?
    };
}
/// Standard error that never panics: a closed stderr loses the message, not the exit code.
macro_rules! errln {
    ($($a:tt)*) => {{
        let _ = writeln!(std::io::stderr(), $($a)*);
    }};
}

fn stdout_error(e: std::io::Error) -> Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        Error::BrokenPipe
    } else {
        Error::io("(standard output)", e)
    }
}

/// The longest `--timeout` accepted, s (30 days): beyond it a typo is likelier than intent, and
/// far beyond it the value no longer fits a clock.
/// The most MPI ranks `--mpi` starts: each is a LIGGGHTS process with its own copy of the
/// domain's bookkeeping; this bounds what a typo can start.
const MAX_MPI_RANKS: usize = 256;

const MAX_TIMEOUT_S: f64 = 30.0 * 86_400.0;

/// A `--timeout` value as a duration, or a usage error naming the allowed range.
fn timeout_arg(flag: &str, seconds: f64) -> Result<std::time::Duration, Error> {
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
fn threads_arg(threads: Option<usize>) -> Result<Option<usize>, Error> {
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
fn bound_arg(flag: &str, v: Option<f64>) -> Result<Option<f64>, Error> {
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
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Flags for the external engines.
#[derive(clap::Args, Clone, Default)]
struct ExternalArgs {
    /// YADE's floating-point build.
    #[arg(long, value_enum, default_value = "double")]
    precision: crossdem::adapters::yade::Precision,
    /// Keep the engine's work directory (script, packing, raw output) and print where it is.
    #[arg(long)]
    keep: bool,
    /// Kill an external engine after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// Run LIGGGHTS under `mpirun -np N`.
    #[arg(long)]
    mpi: Option<usize>,
}

impl ExternalArgs {
    fn options(&self) -> Result<crossdem::adapters::AdapterOptions, Error> {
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
struct LimitArgs {
    /// Refuse a run estimated to need more memory than this (e.g. 16G, 512M; default 4 GB).
    #[arg(long, value_parser = crossdem::resources::parse_size, value_name = "SIZE")]
    max_memory: Option<u64>,
    /// Refuse a run whose trace file could exceed this (default 16 GB).
    #[arg(long, value_parser = crossdem::resources::parse_size, value_name = "SIZE")]
    max_disk: Option<u64>,
}

impl LimitArgs {
    fn limits(&self) -> crossdem::resources::Limits {
        let d = crossdem::resources::Limits::default();
        crossdem::resources::Limits {
            memory: self.max_memory.unwrap_or(d.memory),
            disk: self.max_disk.unwrap_or(d.disk),
        }
    }
}

#[derive(Subcommand)]
enum Command {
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
struct CheckArgs {
    /// Case name or path to a .toml scene.
    scene: String,
    #[command(flatten)]
    limits: LimitArgs,
}

#[derive(clap::Args)]
struct RunArgs {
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
    as_engine: Option<External>,
    /// Write the core's final state (positions, radii, masses, velocities, spins) to FILE as
    /// a packing a scene can start from (`[packing] file = "FILE"`); every number round-trips.
    #[arg(long, value_name = "FILE")]
    write_packing: Option<PathBuf>,
    /// Write every trace row's particles as ParaView files into DIR (VTK XML PolyData,
    /// DIR/<engine>_NNNNNN.vtp, and the time collection DIR/<engine>.pvd); for YADE and
    /// LIGGGHTS from their own per-particle dumps, so two engines' runs sit side by side.
    #[arg(long, value_name = "DIR")]
    vtk: Option<PathBuf>,
    #[command(flatten)]
    external: ExternalArgs,
    #[command(flatten)]
    limits: LimitArgs,
}

#[derive(clap::Args)]
struct GenerateArgs {
    case: String,
    #[arg(long, value_enum)]
    engine: External,
    /// Directory to write every generated file into; without it the main file is printed.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct CompareArgs {
    a: PathBuf,
    b: PathBuf,
    /// Columns to compare (default: every column both traces have, except t).
    #[arg(long, value_delimiter = ',')]
    columns: Vec<String>,
    /// Absolute bound on |Δ|.
    #[arg(long)]
    abs: Option<f64>,
    /// Bound on |Δ| relative to the largest |value| of B's column.
    #[arg(long)]
    rel: Option<f64>,
    /// Only rows with T0 ≤ t ≤ T1, given as T0,T1 in s.
    #[arg(long, value_name = "T0,T1")]
    window: Option<String>,
}

#[derive(clap::Args)]
struct RefreshReferencesArgs {
    /// Cases (default: all canonical ones).
    cases: Vec<String>,
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [External::Yade, External::Liggghts])]
    engines: Vec<External>,
    #[arg(long, default_value = "reference")]
    dir: PathBuf,
}

#[derive(clap::Args)]
struct VerifyArgs {
    cases: Vec<String>,
    #[arg(long, default_value = "out/verify")]
    out: PathBuf,
    #[arg(long)]
    threads: Option<usize>,
    /// Stored references to fall back on (default: ./reference).
    #[arg(long)]
    references: Option<PathBuf>,
    /// Engines to include (default: all), comma-separated.
    #[arg(long, value_delimiter = ',')]
    engines: Vec<Engine>,
    /// Include the long cases (the full 6,750-sphere biaxial specimen).
    #[arg(long)]
    full: bool,
    /// Kill any external engine run after this many seconds (default: 600 s plus the
    /// scene's size at the slowest measured rate).
    #[arg(long)]
    timeout: Option<f64>,
    #[command(flatten)]
    limits: LimitArgs,
}

#[derive(clap::Args)]
struct DiffArgs {
    /// Case name or path to a .toml scene (at most 64 spheres).
    case: String,
    /// Side A: crossdem, crossdem@yade, crossdem@liggghts, yade, liggghts; `SIDE:unclamped`
    /// runs it with every rule's no-tension clamp off.
    a: String,
    /// Side B: as side A.
    b: String,
    /// Relative bound, of each quantity's largest |value| over the window.
    #[arg(long, default_value_t = 1e-12)]
    rel: f64,
    /// Absolute bound, added to the relative one.
    #[arg(long, default_value_t = 0.0)]
    abs: f64,
    /// Simulated-time window T0,T1 in s (the runs stop at T1); default the whole run.
    #[arg(long)]
    window: Option<String>,
    /// Output folder (default out/diff/<case>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Kill an external engine run after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// Keep the engines' work directories (scripts, decks, contact dumps) and say where.
    #[arg(long)]
    keep: bool,
}

#[derive(clap::Args)]
struct ConvergeArgs {
    /// Case name or path to a .toml scene.
    case: String,
    /// Engines, comma-separated (the exact solution is the reference, not an engine).
    #[arg(long, value_delimiter = ',', default_value = "crossdem", value_parser = runnable())]
    engines: Vec<Engine>,
    /// Core variants (integrator schemes): default, accurate. The engines run default only.
    #[arg(long, value_delimiter = ',', default_values_t = ["default".to_string()])]
    variants: Vec<String>,
    /// The ladder, s (e.g. 1e-3,5e-4,2.5e-4); each below the stable step.
    #[arg(long, value_delimiter = ',')]
    dt: Vec<f64>,
    /// Default ladder: from half the stable step down to this many halvings past the case's
    /// dt (default 2, at most 10).
    #[arg(long)]
    halvings: Option<u32>,
    /// Runs per dt with the first contact's start moved by fractions of a step (drops).
    #[arg(long, default_value_t = 1)]
    phases: usize,
    /// Simulated time of every run instead of the case's, s (e.g. just the first bounce).
    #[arg(long)]
    duration: Option<f64>,
    /// Output folder (default out/converge/<case>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Kill an external engine run after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    limits: LimitArgs,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Case name or path to a .toml scene.
    #[arg(default_value = "biaxial")]
    case: String,
    /// Steps every configuration runs, 1 to the scene's own (default: 10,000, or the scene's
    /// own steps if fewer).
    #[arg(long)]
    steps: Option<u64>,
    /// Engines to include (default: all three), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "crossdem,liggghts,yade", value_parser = runnable())]
    engines: Vec<Engine>,
    /// Wall-clock limit of one external run, s.
    #[arg(long, default_value_t = 3600)]
    timeout: u64,
    /// Rounds: every configuration runs this many times, each round all of them one after
    /// another; the table gives medians (ratios: of each round's own) and the wall times' range.
    /// On a shared or noisy machine, 5 rounds say more than one.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
}

/// The engines that run a scene (`bench`, `converge`): every `Engine` but the exact solution,
/// so that `--help` lists only what the flag accepts.
fn runnable() -> impl clap::builder::TypedValueParser<Value = Engine> {
    use clap::builder::TypedValueParser as _;
    use clap::ValueEnum as _;
    clap::builder::PossibleValuesParser::new(
        [Engine::Crossdem, Engine::Yade, Engine::Liggghts]
            .map(|e| e.to_possible_value().expect("every Engine has a value")),
    )
    .map(|s| Engine::from_str(&s, false).expect("one of the listed values"))
}

fn main() -> ExitCode {
    crossdem::lifecycle::install();
    let cli = Cli::parse();
    // A panic is a bug of crossdem's, never an answer to input; should one happen all the same,
    // unwinding runs every guard (engines killed, work directories and partial files removed)
    // and the documented exit code 2 is kept instead of Rust's 101.
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_cli(cli)));
    crossdem::lifecycle::settle();
    let Ok(result) = result else {
        errln!(
            "crossdem: internal error (a bug in crossdem, not in the input): see the panic above"
        );
        return ExitCode::from(2);
    };
    match result {
        Ok(code) => code,
        // The reader of our output has gone (`crossdem cases | head -1`): nothing is wrong.
        Err(Error::BrokenPipe) => ExitCode::SUCCESS,
        Err(e) => {
            let mut shown = e.to_string();
            errln!("crossdem: error: {shown}");
            // Most messages already end with their cause ("out: File exists"): a cause is
            // printed only if it says something the lines above do not.
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                let cause = s.to_string();
                if !shown.contains(&cause) {
                    errln!("  caused by: {cause}");
                    shown.push_str(&cause);
                }
                src = s.source();
            }
            ExitCode::from(2)
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode, Error> {
    match cli.command {
        Command::Cases => cmd_cases(),
        Command::Check(args) => cmd_check(args),
        Command::Run(args) => cmd_run(args),
        Command::Generate(args) => cmd_generate(args),
        Command::Compare(args) => cmd_compare(args),
        Command::Regenerate => cmd_regenerate(),
        Command::Bench(args) => cmd_bench(args),
        Command::Diff(args) => cmd_diff(args),
        Command::Converge(args) => cmd_converge(args),
        Command::Doctor => cmd_doctor(),
        Command::RefreshReferences(args) => cmd_refresh_references(args),
        Command::Verify(args) => cmd_verify(args),
    }
}

fn cmd_cases() -> Result<ExitCode, Error> {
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

fn cmd_check(args: CheckArgs) -> Result<ExitCode, Error> {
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

fn cmd_run(args: RunArgs) -> Result<ExitCode, Error> {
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

fn cmd_generate(args: GenerateArgs) -> Result<ExitCode, Error> {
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

fn cmd_compare(args: CompareArgs) -> Result<ExitCode, Error> {
    let CompareArgs {
        a,
        b,
        columns,
        abs,
        rel,
        window,
    } = args;
    use crossdem::compare::{aligned, column_diff, first_exceeding, Bound, Unfit};
    let abs = bound_arg("--abs", abs)?;
    let rel = bound_arg("--rel", rel)?;
    // The same T0,T1 that `diff --window` takes (clap's two-value form rejected the
    // comma the docs show).
    let window = window
        .as_deref()
        .map(crossdem::diff::parse_window)
        .transpose()?;
    if let Some((lo, hi)) = window {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(Error::Usage(format!(
                "--window: must be T0,T1 with T0 ≤ T1, finite, in s; got {lo},{hi}"
            )));
        }
    }
    // A NaN compares as no difference at all and an infinity as an infinite one: a broken
    // trace is an error before any verdict, as it is in `verify`.
    let read = |path: &std::path::PathBuf| -> Result<crossdem::trace::Trace, Error> {
        let t = crossdem::trace::Trace::read_csv(path)?;
        crossdem::integrity::finite(&t).map_err(|d| Error::Trace {
            path: path.clone(),
            message: d.to_string(),
        })?;
        Ok(t)
    };
    let (ta, tb) = (read(&a)?, read(&b)?);
    let al = aligned(&ta, &tb, window).map_err(|why| match why {
        Unfit::Time { which, row, t } => Error::Trace {
            path: [&a, &b][which].clone(),
            message: format!(
                "row {row}: time {t} is not finite or not after the row before; a trace's \
                 times must increase"
            ),
        },
        Unfit::NoOverlap => Error::Usage(format!(
            "{} and {} do not overlap in time",
            a.display(),
            b.display()
        )),
        Unfit::EmptyWindow {
            window: (lo, hi),
            shared: (s0, s1),
        } => Error::Usage(format!(
            "--window: no row of both traces has {lo} ≤ t ≤ {hi} s (they share t = {s0} to {s1} s)"
        )),
    })?;
    let exact = al.pairs.len();
    let names: Vec<String> = if columns.is_empty() {
        ta.names()
            .into_iter()
            .filter(|n| *n != "t" && tb.get(n).is_some())
            .map(String::from)
            .collect()
    } else {
        columns
    };
    if names.is_empty() {
        // Nothing compared would print an empty table and pass.
        let list = |t: &crossdem::trace::Trace| {
            let n: Vec<&str> = t.names().into_iter().filter(|n| *n != "t").collect();
            if n.is_empty() {
                "none".to_string()
            } else {
                n.join(", ")
            }
        };
        return Err(Error::Usage(format!(
            "{} and {} have no column in common besides t, so there is nothing to compare \
             (A has {}; B has {})",
            a.display(),
            b.display(),
            list(&ta),
            list(&tb)
        )));
    }
    let bound = Bound {
        abs,
        rel,
        decade_s: None,
    };
    if al.interpolated() {
        outln!(
            "{exact} rows of A; B interpolated linearly at A's times (the traces do not \
             share their sample times)"
        );
    } else {
        outln!("{exact} rows at common times");
    }
    let mut failed = 0;
    let checked = abs.is_some() || rel.is_some();
    for gap in crossdem::compare::shortfalls(&ta, &tb, window) {
        let (path, label) = [(&a, "A"), (&b, "B")][gap.which];
        outln!(
            "{}: {label} ({}) has t = {} to {} s of the {} to {} s compared: cut short, or \
             another run; rows are compared only where both traces have them",
            if checked { "FAIL" } else { "note" },
            path.display(),
            gap.has.0,
            gap.has.1,
            gap.span.0,
            gap.span.1
        );
        if checked {
            failed += 1;
        }
    }
    outln!(
        "{:<28} {:>13} {:>13} {:>13} {:>13}  verdict",
        "column",
        "max |Δ|",
        "at t",
        "rms",
        "scale"
    );
    for n in &names {
        let Some(d) = column_diff(&ta, &tb, &al, n, window) else {
            return Err(Error::Usage(format!("column `{n}` is not in both traces")));
        };
        let verdict = if abs.is_none() && rel.is_none() {
            "-".to_string()
        } else {
            match first_exceeding(&ta, &tb, &al, n, window, &bound, d.scale) {
                None => "pass".into(),
                Some(t) => {
                    failed += 1;
                    format!("FAIL (first at t = {t} s)")
                }
            }
        };
        outln!(
            "{:<28} {:>13.6e} {:>13.6e} {:>13.6e} {:>13.6e}  {verdict}",
            n,
            d.max_abs,
            d.at,
            d.rms,
            d.scale
        );
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn cmd_regenerate() -> Result<ExitCode, Error> {
    for path in crossdem::adapters::regenerate_committed(std::path::Path::new("."))? {
        outln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `bench --repeat`'s bound: a hundred rounds of a full bench is days already.
const MAX_REPEAT: usize = 100;

fn cmd_bench(args: BenchArgs) -> Result<ExitCode, Error> {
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

fn cmd_diff(args: DiffArgs) -> Result<ExitCode, Error> {
    let DiffArgs {
        case,
        a,
        b,
        rel,
        abs,
        window,
        out,
        timeout,
        keep,
    } = args;
    use crossdem::diff;
    let (a, b): (diff::Side, diff::Side) = (a.parse()?, b.parse()?);
    for (name, v) in [("--rel", rel), ("--abs", abs)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::Usage(format!(
                "{name}: must be a finite number ≥ 0, got {v}"
            )));
        }
    }
    let window = window.as_deref().map(diff::parse_window).transpose()?;
    let setup = cases::load(&case)?;
    let opts = diff::Options {
        rel,
        abs,
        window,
        out: out.unwrap_or_else(|| diff::default_out(&case)),
        timeout: timeout_arg("--timeout", timeout)?,
        reduce: true,
        keep,
    };
    let o = diff::diff(&setup, a, b, &opts)?;
    out!("{}", o.report);
    Ok(if o.parting.is_some() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn cmd_converge(args: ConvergeArgs) -> Result<ExitCode, Error> {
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

fn cmd_doctor() -> Result<ExitCode, Error> {
    out!("{}", crossdem::adapters::doctor());
    Ok(ExitCode::SUCCESS)
}

fn cmd_refresh_references(args: RefreshReferencesArgs) -> Result<ExitCode, Error> {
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

fn cmd_verify(args: VerifyArgs) -> Result<ExitCode, Error> {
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
