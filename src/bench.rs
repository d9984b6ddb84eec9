//! `crossdem bench CASE`: the same scene and the same steps in the core (1 and 2 threads),
//! LIGGGHTS (1 and 2 MPI ranks) and YADE (1 and 2 OpenMP threads), measured one after another
//! in one run, as particle-steps per second and as ratios to the core on one thread.
//!
//! Each engine's time is its whole process (start-up, reading the packing, the generated
//! script's per-step servo and stage logic included), which is what a user waits for; the
//! core's is its run, trace writing excluded. Beside it, where the engine reports one, is its
//! own time in its time-step loops (LIGGGHTS' `Loop time` lines; the core's run, whose
//! set-up is milliseconds) and the core's ratio to that: the kernels against each other,
//! without LIGGGHTS' start-up. A scene with stages runs its first `steps` steps whatever stage
//! that reaches.
//!
//! Where a benchmark case has a hand-written plain script or deck (`benches/plain/<case>.py`,
//! `.in`: what a user writes for the scene, nothing per step), each engine configuration is
//! followed at once by the plain one on the same steps, and the generated/plain ratio of their
//! whole-process times is the harness's overhead (issue 15: at most [`YADE_BOUND`] for YADE,
//! [`LIGGGHTS_BOUND`] for LIGGGHTS).

use crate::adapters::{liggghts, yade, AdapterOptions, PlainRun};
use crate::error::{Error, Result};
use crate::run::{run_core, Engine, RunOptions};
use crate::scene::Setup;
use std::time::Duration;

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct Row {
    pub engine: String,
    /// Threads or MPI ranks.
    pub workers: usize,
    pub steps: u64,
    pub wall_s: Option<f64>,
    /// The engine's own time in its time-step loops, where it reports one: the core's run
    /// (its set-up included, 3 ms on `lattice`), LIGGGHTS' summed `Loop time` lines (which
    /// leave out its start-up, 0.45 s on `lattice`); none for YADE.
    pub loop_s: Option<f64>,
    /// Why there is no time (an engine missing or failing).
    pub failure: Option<String>,
    /// An external run's CPU time, user and system, of every process it started (reaped
    /// children's rusage): unlike the wall time, barely changed by other work on the machine.
    pub cpu_s: Option<f64>,
    /// A run of the hand-written plain script or deck, not of the generated files.
    pub plain: bool,
    /// Which round of `--repeat` it ran in, from 0.
    pub round: usize,
    /// What the run ended in: a generated run's last trace row (kinetic energy, plane forces),
    /// a plain one's closing line. For seeing that both ran the same scene.
    pub said: Option<String>,
}

/// The bound on a YADE harness run's whole-process time over the plain script's.
pub const YADE_BOUND: f64 = 1.5;
/// The bound on a LIGGGHTS harness run's whole-process time over the plain deck's.
pub const LIGGGHTS_BOUND: f64 = 1.2;

/// Issue 15's speed goals, set on `lattice` at 5,000 steps and judged by `bench` when it runs
/// that case by name: the core on one thread against LIGGGHTS on one rank, the core's second
/// thread, and the core on two threads against LIGGGHTS on two ranks.
pub const GOALS_CASE: &str = "lattice";
pub const GOALS_STEPS: u64 = 5000;
pub const ONE_CORE_GOAL: f64 = 2.0;
pub const SECOND_THREAD_GOAL: f64 = 1.6;
pub const TWO_CORE_GOAL: f64 = 2.0;

/// The hand-written plain script and deck of a benchmark case (`benches/plain/`), the
/// baseline a user's own script sets.
#[derive(Debug, Clone, Copy)]
pub struct Plain {
    pub case: &'static str,
    /// `benches/plain/<case>.py`.
    pub yade: Option<&'static str>,
    /// `benches/plain/<case>.in`.
    pub liggghts: Option<&'static str>,
}

/// Every file in `benches/plain/`, built in like the case files (tests/bench.rs checks that
/// this list and the directory agree).
pub const PLAIN: &[Plain] = &[Plain {
    case: "lattice",
    yade: Some(include_str!("../benches/plain/lattice.py")),
    liggghts: Some(include_str!("../benches/plain/lattice.in")),
}];

/// The plain script and deck of `case` when it names a benchmark case that has them (a scene
/// given by path has none: its scene may be anything).
pub fn plain_for(case: &str) -> Option<&'static Plain> {
    PLAIN.iter().find(|p| p.case == case)
}

impl Plain {
    /// The plain file of an engine, and its path in the repository.
    pub fn of(&self, engine: &str) -> Option<(&'static str, String)> {
        match engine {
            "yade" => self
                .yade
                .map(|t| (t, format!("benches/plain/{}.py", self.case))),
            "liggghts" => self
                .liggghts
                .map(|t| (t, format!("benches/plain/{}.in", self.case))),
            _ => None,
        }
    }
}

/// The bound for an engine's generated/plain ratio.
pub fn bound(engine: &str) -> Option<f64> {
    match engine {
        "yade" => Some(YADE_BOUND),
        "liggghts" => Some(LIGGGHTS_BOUND),
        _ => None,
    }
}

impl Row {
    pub fn rate(&self, spheres: usize) -> Option<f64> {
        self.wall_s.map(|w| self.steps as f64 * spheres as f64 / w)
    }
}

/// The scene cut to `steps` steps.
pub fn cut(setup: &Setup, steps: u64) -> Setup {
    let mut s = setup.clone();
    s.steps = steps.min(setup.steps);
    // Output every 1,000 steps at most, so that no engine's time is its trace.
    s.output_every = s.output_every.max(1000).min(s.steps.max(1) as usize);
    s
}

/// Runs every configuration of `engines` (crossdem, liggghts, yade) on `setup`, `rounds`
/// times over: each round runs every configuration once, in the same order, so that a
/// machine's slow spell falls on one round of every configuration rather than on all of one.
/// With `plain`, each engine configuration is followed by the plain script or deck on the same
/// steps.
pub fn bench(
    setup: &Setup,
    engines: &[Engine],
    timeout: Duration,
    plain: Option<&Plain>,
    rounds: usize,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for round in 0..rounds {
        let start = rows.len();
        bench_round(setup, engines, timeout, plain, &mut rows);
        rows[start..].iter_mut().for_each(|r| r.round = round);
    }
    rows
}

fn bench_round(
    setup: &Setup,
    engines: &[Engine],
    timeout: Duration,
    plain: Option<&Plain>,
    rows: &mut Vec<Row>,
) {
    let steps = setup.steps;
    type Measured = (f64, Option<f64>, Option<String>);
    let row = |engine: &str, workers, plain, cpu, r: Result<Measured>| match r {
        Ok((wall, loop_s, said)) => Row {
            engine: engine.into(),
            workers,
            steps,
            wall_s: Some(wall),
            loop_s,
            failure: None,
            cpu_s: cpu,
            plain,
            round: 0,
            said,
        },
        Err(e) => Row {
            engine: engine.into(),
            workers,
            steps,
            wall_s: None,
            loop_s: None,
            failure: Some(e.to_string()),
            cpu_s: None,
            plain,
            round: 0,
            said: None,
        },
    };
    for workers in [1usize, 2] {
        if engines.contains(&Engine::Crossdem) {
            let opts = RunOptions {
                threads: Some(workers),
                ..Default::default()
            };
            let r = run_core(setup, &opts)
                .map(|(_, s)| (s.run.wall_time_s, Some(s.run.wall_time_s), None));
            rows.push(row("crossdem", workers, false, None, r));
        }
    }
    for (id, engine) in [(Engine::Liggghts, "liggghts"), (Engine::Yade, "yade")] {
        if !engines.contains(&id) {
            continue;
        }
        for workers in [1usize, 2] {
            let mut opts = AdapterOptions::from_env();
            opts.timeout = Some(timeout);
            // One run at a time: its status line shows on a terminal while it goes.
            opts.progress = true;
            if engine == "liggghts" {
                opts.mpi = (workers > 1).then_some(workers);
            } else {
                opts.yade_threads = Some(workers);
            }
            let cpu = children_cpu();
            let run = if engine == "liggghts" {
                liggghts::run(setup, &opts)
            } else {
                yade::run(setup, &opts)
            };
            let cpu = cpu.zip(children_cpu()).map(|(a, b)| b - a);
            let r = run.map(|r| {
                let looped = r.loop_time.map(|d| d.as_secs_f64());
                (r.wall.as_secs_f64(), looped, Some(last_row(&r.trace)))
            });
            rows.push(row(engine, workers, false, cpu, r));
            // Right after the generated run, on the same machine in the same state.
            if let Some((text, _)) = plain.and_then(|p| p.of(engine)) {
                let cpu = children_cpu();
                let run = if engine == "liggghts" {
                    liggghts::run_plain(setup, text, &opts)
                } else {
                    yade::run_plain(setup, text, &opts)
                };
                let cpu = cpu.zip(children_cpu()).map(|(a, b)| b - a);
                let r = run.map(|r: PlainRun| {
                    let looped = r.loop_time.map(|d| d.as_secs_f64());
                    (r.wall.as_secs_f64(), looped, Some(r.done))
                });
                rows.push(row(engine, workers, true, cpu, r));
            }
        }
    }
}

/// User and system CPU seconds of every child process crossdem has waited for so far (each
/// one's own waited-for descendants included: MPI ranks count through mpirun). The bench runs
/// one engine at a time, so the difference across a run is that run's.
fn children_cpu() -> Option<f64> {
    let mut u = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage(2) writes one rusage into the pointer it is given, which is valid.
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, u.as_mut_ptr()) } != 0 {
        return None;
    }
    // SAFETY: getrusage returned 0, so the struct is written (and zeroed before anyway).
    let u = unsafe { u.assume_init() };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(secs(u.ru_utime) + secs(u.ru_stime))
}

/// A trace's last row as a plain script reports its end: the kinetic energy (translational
/// and rotational) and each plane's normal force.
fn last_row(trace: &crate::trace::Trace) -> String {
    let last = |c: &str| trace.get(c).and_then(|v| v.last().copied());
    let mut parts = Vec::new();
    if let Some(t) = last("t") {
        parts.push(format!("t = {t} s"));
    }
    if let (Some(a), Some(b)) = (last("e_kin_trans"), last("e_kin_rot")) {
        parts.push(format!("kinetic energy {} J", a + b));
    }
    for name in trace.names() {
        if name.ends_with(".fn") {
            if let Some(f) = last(name) {
                parts.push(format!("{name} {f} N"));
            }
        }
    }
    parts.join(", ")
}

/// The median, the mean of the middle two of an even count; `None` of nothing.
fn median(mut x: Vec<f64>) -> Option<f64> {
    x.sort_by(f64::total_cmp);
    let m = x.len() / 2;
    match x.len() {
        0 => None,
        n if n % 2 == 1 => Some(x[m]),
        _ => Some(0.5 * (x[m - 1] + x[m])),
    }
}

/// How many rounds the rows come from.
fn rounds(rows: &[Row]) -> usize {
    rows.iter().map(|r| r.round + 1).max().unwrap_or(0)
}

/// One configuration's runs, in round order.
fn runs<'a>(rows: &'a [Row], engine: &str, workers: usize, plain: bool) -> Vec<&'a Row> {
    rows.iter()
        .filter(|r| r.engine == engine && r.workers == workers && r.plain == plain)
        .collect()
}

/// The median over the rounds of `f` of two configurations' runs of the same round, where it
/// gives a value: a ratio of two runs made minutes apart, not of two medians.
fn per_round(a: &[&Row], b: &[&Row], f: impl Fn(&Row, &Row) -> Option<f64>) -> Option<f64> {
    let pairs = a
        .iter()
        .filter_map(|x| b.iter().find(|y| y.round == x.round).map(|y| (*x, *y)));
    median(pairs.filter_map(|(x, y)| f(x, y)).collect())
}

/// [`per_round`] of `of(a) / of(b)`, where the divisor is a positive time.
fn per_round_ratio(a: &[&Row], b: &[&Row], of: fn(&Row) -> Option<f64>) -> Option<f64> {
    per_round(a, b, |a, b| {
        let (x, y) = (of(a)?, of(b)?);
        (y > 0.0).then(|| x / y)
    })
}

/// The table `crossdem bench` prints: every configuration's time and rate, then, with plain
/// files, the overhead of the generated ones. Over several rounds each time is the median of
/// the rounds and each ratio the median of the rounds' own ratios.
pub fn table(setup: &Setup, rows: &[Row], plain: Option<&Plain>) -> String {
    use std::fmt::Write as _;
    let n = setup.spheres.len();
    let rounds = rounds(rows);
    let core = runs(rows, "crossdem", 1, false);
    let mut s = String::new();
    let how = if rounds <= 1 {
        "every configuration run once, one after another".to_string()
    } else {
        format!(
            "every configuration run {rounds} times, in {rounds} rounds of one after another; \
             each time is the median of the rounds and each ratio the median of the rounds' \
             ratios, the wall time's range last"
        )
    };
    let _ = writeln!(
        s,
        "bench {}: {n} spheres, {} steps of dt = {} s, {how}",
        setup.name, setup.steps, setup.dt
    );
    let _ = writeln!(
        s,
        "{:<10} {:>8} {:>10} {:>20} {:>22} {:>10} {:>19}{}",
        "engine",
        "workers",
        "wall [s]",
        "particle-steps/s",
        "core (1 thread) / this",
        "loop [s]",
        "core / this, loops",
        if rounds > 1 { "   wall range [s]" } else { "" }
    );
    let mut configs: Vec<(&str, usize)> = Vec::new();
    for r in rows.iter().filter(|r| !r.plain) {
        if !configs.contains(&(r.engine.as_str(), r.workers)) {
            configs.push((r.engine.as_str(), r.workers));
        }
    }
    for (engine, workers) in configs {
        let these = runs(rows, engine, workers, false);
        let unit = unit(engine, workers);
        let walls: Vec<f64> = these.iter().filter_map(|r| r.wall_s).collect();
        let failures: Vec<&str> = these.iter().filter_map(|r| r.failure.as_deref()).collect();
        let Some(w) = median(walls.clone()) else {
            let why = failures.first().copied().unwrap_or("no time");
            let _ = writeln!(s, "{engine:<10} {workers:>2} {unit:<7} failed: {why}");
            continue;
        };
        let rate = setup.steps as f64 * n as f64 / w;
        let ratio = per_round(&core, &these, |b, t| Some(b.rate(n)? / t.rate(n)?));
        let ratio = ratio.map_or("-".to_string(), |x| format!("{x:.2}"));
        let looped = median(these.iter().filter_map(|r| r.loop_s).collect());
        let loop_ratio = per_round_ratio(&these, &core, |r| r.loop_s);
        let looped = looped.map_or("-".to_string(), seconds);
        let loop_ratio = loop_ratio.map_or("-".to_string(), |x| format!("{x:.2}"));
        let mut line = format!(
            "{engine:<10} {workers:>2} {unit:<7} {:>8} {rate:>20.4e} {ratio:>22} {looped:>10} \
             {loop_ratio:>19}",
            seconds(w)
        );
        if rounds > 1 {
            let (lo, hi) = walls
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            line.push_str(&format!("   {}–{}", seconds(lo), seconds(hi)));
            if let Some(f) = failures.first() {
                let k = failures.len();
                line.push_str(&format!(" ({k} of {rounds} runs failed: {f})"));
            }
        }
        let _ = writeln!(s, "{line}");
    }
    if rows.iter().any(|r| r.engine != "crossdem" && !r.plain) {
        let _ = writeln!(
            s,
            "(wall: the whole process of an engine, start-up included; the core's run. loop: the \
             engine's own time in its time-step loops, LIGGGHTS' `Loop time` lines, which leave \
             out its start-up; YADE reports none)"
        );
    }
    if plain.is_some_and(|p| p.case == GOALS_CASE) {
        s.push_str(&goals(setup, rows));
    }
    s.push_str(&overhead(setup, rows, plain));
    s
}

/// Issue 15's three goals, each ratio the median of the rounds' own ratios, judged on the
/// whole process and, where LIGGGHTS printed its loop times, loop to loop as well: a goal is
/// met only where both are, since the whole-process ratio holds LIGGGHTS' start-up.
fn goals(setup: &Setup, rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let core = |w| runs(rows, "crossdem", w, false);
    let lig = |w| runs(rows, "liggghts", w, false);
    let whole = |a: &[&Row], b: &[&Row]| per_round(a, b, |a, b| Some(a.wall_s? / b.wall_s?));
    let looped = |a: &[&Row], b: &[&Row]| per_round_ratio(a, b, |r| r.loop_s);
    let judge = |goal: f64, whole: Option<f64>, looped: Option<f64>| -> String {
        let Some(w) = whole else {
            return "not measured (no run of both)".into();
        };
        let mut said = format!("{w:.2}× whole process");
        if let Some(l) = looped {
            said.push_str(&format!(", {l:.2}× loop to loop"));
        }
        let met = w >= goal && looped.is_none_or(|l| l >= goal);
        format!(
            "{said:<44} goal ≥ {goal}: {}",
            if met { "met" } else { "NOT met" }
        )
    };
    let mut s = String::new();
    let _ = writeln!(s);
    let steps = if setup.steps == GOALS_STEPS {
        String::new()
    } else {
        format!(
            "; they are set on {GOALS_STEPS} steps and this run has {}, so start-up weighs \
             differently",
            setup.steps
        )
    };
    let _ = writeln!(
        s,
        "issue 15's goals on {GOALS_CASE}, each the median of the rounds' own ratios{steps}:"
    );
    let (c1, c2, l1, l2) = (core(1), core(2), lig(1), lig(2));
    let lines = [
        (
            "one core against LIGGGHTS on 1 rank",
            judge(ONE_CORE_GOAL, whole(&l1, &c1), looped(&l1, &c1)),
        ),
        (
            "the core's second thread",
            judge(SECOND_THREAD_GOAL, whole(&c1, &c2), None),
        ),
        (
            "two threads against LIGGGHTS on 2 ranks",
            judge(TWO_CORE_GOAL, whole(&l2, &c2), looped(&l2, &c2)),
        ),
    ];
    for (what, verdict) in lines {
        let _ = writeln!(s, "  {what:<40} {verdict}");
    }
    s
}

/// A time in s for the tables: two decimals from 1 s up (as the docs quote them), three
/// significant digits below, so that a short run's 3 ms does not print as "0.00" beside a
/// ratio computed from it.
fn seconds(x: f64) -> String {
    if !(x.is_finite() && x > 0.0) || x >= 1.0 {
        return format!("{x:.2}");
    }
    let digits = (2 - x.log10().floor() as i64).clamp(2, 9) as usize;
    format!("{x:.digits$}")
}

/// What an engine's workers are, in the number `workers` takes: "1 thread", "2 ranks".
pub fn unit(engine: &str, workers: usize) -> &'static str {
    match (engine == "liggghts", workers == 1) {
        (true, true) => "rank",
        (true, false) => "ranks",
        (false, true) => "thread",
        (false, false) => "threads",
    }
}

/// The overhead section: per engine and worker count the generated and the plain run's
/// whole-process times, their ratio and the bound; then what each pair ended in.
fn overhead(setup: &Setup, rows: &[Row], plain: Option<&Plain>) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let engines: Vec<&str> = ["liggghts", "yade"]
        .into_iter()
        .filter(|e| rows.iter().any(|r| r.engine == *e))
        .collect();
    if engines.is_empty() {
        return s;
    }
    let files: Vec<String> = engines
        .iter()
        .filter_map(|e| plain.and_then(|p| p.of(e)).map(|f| f.1))
        .collect();
    let _ = writeln!(s);
    if files.is_empty() {
        let name = &setup.name;
        if plain_for(name).is_some() {
            let _ = writeln!(
                s,
                "overhead not measured: the scene was given by its path, and may differ from the \
                 case `{name}` whose plain script and deck benches/plain/ holds; name the case \
                 (`crossdem bench {name}`) to time the generated files against them"
            );
        } else {
            let cases: Vec<String> = PLAIN.iter().map(|p| format!("`{}`", p.case)).collect();
            let _ = writeln!(
                s,
                "overhead not measured: there is no plain user script or deck of `{name}` to \
                 time the generated files against (benches/plain/ has them for {} only)",
                cases.join(", ")
            );
        }
        return s;
    }
    let _ = writeln!(
        s,
        "overhead of the generated files over a plain user script of the same scene ({}):",
        files.join(", ")
    );
    let _ = writeln!(
        s,
        "whole process each (start-up, set-up and the run), the same {} steps, on this machine, \
         the plain run right after the generated one",
        setup.steps
    );
    let _ = writeln!(
        s,
        "(the verdict is on the wall times; the CPU time, user + system of every process the run \
         started, is barely changed by other work on the machine, which the wall time is)"
    );
    let _ = writeln!(
        s,
        "{:<10} {:>8} {:>13} {:>10} {:>16}  {:<21} CPU generated/plain [s]",
        "engine", "workers", "generated [s]", "plain [s]", "generated/plain", "issue 15 bound"
    );
    let mut failures = Vec::new();
    for engine in &engines {
        let Some(bound) = bound(engine) else { continue };
        if plain.and_then(|p| p.of(engine)).is_none() {
            let _ = writeln!(s, "{engine:<10} no plain file in benches/plain/");
            continue;
        }
        for workers in [1usize, 2] {
            let (g, p) = (
                runs(rows, engine, workers, false),
                runs(rows, engine, workers, true),
            );
            if g.is_empty() || p.is_empty() {
                continue;
            }
            let lead = format!("{engine:<10} {workers:>2} {:<7}", unit(engine, workers));
            let wall = |x: &[&Row]| median(x.iter().filter_map(|r| r.wall_s).collect());
            let ratio = per_round(&g, &p, |g, p| Some(g.wall_s? / p.wall_s?));
            match (wall(&g), wall(&p), ratio) {
                (Some(gw), Some(pw), Some(ratio)) => {
                    let verdict = if ratio <= bound {
                        format!("pass: {ratio:.2} ≤ {bound}")
                    } else {
                        format!("FAIL: {ratio:.2} > {bound}")
                    };
                    let cpu = |x: &[&Row]| median(x.iter().filter_map(|r| r.cpu_s).collect());
                    let cpu_ratio = per_round_ratio(&g, &p, |r| r.cpu_s);
                    let cpu = match (cpu(&g), cpu(&p), cpu_ratio) {
                        (Some(gc), Some(pc), Some(cr)) => {
                            format!("{} / {} = {cr:.2}", seconds(gc), seconds(pc))
                        }
                        _ => "-".into(),
                    };
                    let _ = writeln!(
                        s,
                        "{lead} {:>11} {:>10} {ratio:>16.2}  {verdict:<21} {cpu}",
                        seconds(gw),
                        seconds(pw)
                    );
                }
                (gw, pw, _) => {
                    let which = match (gw, pw) {
                        (None, None) => "generated and plain failed",
                        (None, _) => "generated failed",
                        (_, None) => "plain failed",
                        _ => "no round ran both",
                    };
                    let _ = writeln!(s, "{lead} no ratio: {which} (below)");
                }
            }
            for r in g.iter().chain(&p) {
                if let Some(f) = &r.failure {
                    let kind = if r.plain { "plain" } else { "generated" };
                    failures.push(format!("{lead} {kind}: {f}"));
                }
            }
        }
    }
    for f in &failures {
        let _ = writeln!(s, "{f}");
    }
    // The same scene: what the generated run's last trace row and the plain run's closing line
    // say (one worker, the first round).
    let ended: Vec<&Row> = rows
        .iter()
        .filter(|r| r.workers == 1 && r.round == 0 && r.said.is_some() && r.engine != "crossdem")
        .collect();
    if ended.iter().any(|r| r.plain) {
        let _ = writeln!(
            s,
            "what the one-worker runs ended in (the same scene; YADE's plain script reports its \
             half-step velocities and the previous step's force, the generated trace the \
             synchronous ones):"
        );
        for r in ended {
            let kind = if r.plain { "plain" } else { "generated" };
            let _ = writeln!(
                s,
                "  {:<10} {kind:<10} {}",
                r.engine,
                r.said.as_deref().unwrap_or("")
            );
        }
    }
    s
}

/// Steps a bench runs when `--steps` is not given, or the scene's own steps if fewer.
pub const DEFAULT_STEPS: u64 = 10_000;

/// Loads a case or scene and cuts it to `steps` (default [`DEFAULT_STEPS`] or fewer). More steps
/// than the scene has are refused rather than silently cut to its length: a table that says
/// 5,000 steps when 10⁸ were asked for would be read as the run that was asked for.
pub fn setup_for(case: &str, steps: Option<u64>) -> Result<Setup> {
    let setup = crate::cases::load(case)?;
    let steps = match steps {
        None => DEFAULT_STEPS.min(setup.steps),
        Some(n) if (1..=setup.steps).contains(&n) => n,
        Some(n) => {
            return Err(Error::Usage(format!(
                "--steps: must be 1 to {} for `{}` (its duration over its dt), got {n}",
                setup.steps, setup.name
            )))
        }
    };
    Ok(cut(&setup, steps))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_times_keep_three_significant_digits() {
        assert_eq!(seconds(3.1749), "3.17");
        assert_eq!(seconds(12.0), "12.00");
        assert_eq!(seconds(0.42), "0.420");
        assert_eq!(seconds(0.0031234), "0.00312");
        assert_eq!(seconds(0.0), "0.00");
    }

    fn row(engine: &str, workers: usize, plain: bool, round: usize, wall: Option<f64>) -> Row {
        Row {
            engine: engine.into(),
            workers,
            steps: 100,
            wall_s: wall,
            loop_s: wall.map(|w| 0.9 * w),
            failure: wall.is_none().then(|| "boom".to_string()),
            cpu_s: wall,
            plain,
            round,
            said: None,
        }
    }

    /// A bench runs the steps asked for or refuses: never fewer without a word.
    #[test]
    fn steps_beyond_the_scene_are_refused_and_the_default_fits_the_scene() {
        assert_eq!(setup_for("lattice", None).unwrap().steps, 5000);
        assert_eq!(setup_for("biaxial", None).unwrap().steps, DEFAULT_STEPS);
        assert_eq!(setup_for("lattice", Some(5000)).unwrap().steps, 5000);
        for n in [0, 5001, u64::MAX] {
            let e = setup_for("lattice", Some(n)).unwrap_err().to_string();
            assert!(
                e.contains("--steps") && e.contains("1 to 5000") && e.contains(&format!("got {n}")),
                "{e}"
            );
        }
    }

    fn line<'a>(table: &'a str, lead: &str) -> &'a str {
        table
            .lines()
            .find(|l| l.starts_with(lead))
            .unwrap_or_else(|| panic!("no `{lead}` in\n{table}"))
    }

    /// Over rounds: times are medians, ratios the medians of each round's own ratio (here 1.5,
    /// where the ratio of the medians would be 1.1), a failed round is named, and the overhead's
    /// verdict is on the median of the rounds' generated/plain ratios.
    #[test]
    fn rounds_give_medians_and_per_round_ratios() {
        let setup = setup_for("lattice", Some(100)).unwrap();
        let mut rows = Vec::new();
        for (k, (core, lig, two, gen, pl)) in [
            (1.0, 1.5, Some(1.0), 3.0, 2.0),
            (3.0, 6.3, None, 4.0, 2.0),
            (2.0, 2.2, Some(1.2), 2.0, 2.0),
        ]
        .into_iter()
        .enumerate()
        {
            rows.push(row("crossdem", 1, false, k, Some(core)));
            rows.push(row("liggghts", 1, false, k, Some(lig)));
            rows.push(row("liggghts", 2, false, k, two));
            rows.push(row("yade", 1, false, k, Some(gen)));
            rows.push(row("yade", 1, true, k, Some(pl)));
        }
        let t = table(&setup, &rows, plain_for("lattice"));
        assert!(t.contains("run 3 times, in 3 rounds"), "{t}");
        let cells = |lead: &str| {
            line(&t, lead)[lead.len()..]
                .split_whitespace()
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        // wall, rate, ratio, loop, loop ratio, range.
        let c = cells("crossdem    1 thread  ");
        assert_eq!(
            [&c[0], &c[2], &c[4], &c[5]],
            ["2.00", "1.00", "1.00", "1.00–3.00"]
        );
        let l = cells("liggghts    1 rank    ");
        assert_eq!(
            [&l[0], &l[2], &l[3], &l[4], &l[5]],
            ["2.20", "1.50", "1.98", "1.50", "1.50–6.30"]
        );
        let two = line(&t, "liggghts    2 ranks   ");
        assert!(
            two.contains("1.10") && two.contains("(1 of 3 runs failed: boom)"),
            "{two}"
        );
        // Generated/plain by round: 1.5, 2.0, 1.0 → 1.5 (the medians' ratio would be 1.5 too;
        // the wall cells are the medians 3.00 and 2.00).
        let y = line(&t, "yade        1 thread ").to_string();
        let o = t
            .lines()
            .rfind(|l| l.starts_with("yade        1 thread "))
            .unwrap();
        assert_ne!(y, o, "the overhead row is the second yade row");
        let oc: Vec<&str> = o.split_whitespace().collect();
        assert_eq!(oc[3..8], ["3.00", "2.00", "1.50", "pass:", "1.50"], "{o}");
    }

    /// The goals are judged on both the whole process and the loops: a whole-process ratio
    /// above its goal with a loop ratio below is not met (LIGGGHTS' start-up is in the first),
    /// and a goal whose configurations did not both run is not measured.
    #[test]
    fn goals_are_met_only_where_whole_and_loop_ratios_both_are() {
        let setup = setup_for("lattice", Some(5000)).unwrap();
        let mut lig = row("liggghts", 1, false, 0, Some(2.2));
        lig.loop_s = Some(1.7);
        let rows = vec![
            row("crossdem", 1, false, 0, Some(1.0)),
            row("crossdem", 2, false, 0, Some(0.6)),
            lig,
        ];
        let t = table(&setup, &rows, plain_for("lattice"));
        let goal = |lead: &str| line(&t, &format!("  {lead}")).to_string();
        let one = goal("one core against LIGGGHTS on 1 rank");
        assert!(
            one.contains("2.20× whole process, 1.89× loop to loop")
                && one.ends_with("goal ≥ 2: NOT met"),
            "{one}"
        );
        let second = goal("the core's second thread");
        assert!(
            second.contains("1.67× whole process") && second.ends_with("goal ≥ 1.6: met"),
            "{second}"
        );
        let two = goal("two threads against LIGGGHTS on 2 ranks");
        assert!(two.ends_with("not measured (no run of both)"), "{two}");
        assert!(!t.contains("they are set on"), "{t}");
        // A scene given by its path, or another case, is judged against nothing.
        assert!(!table(&setup, &rows, None).contains("goals"));
        let short = setup_for("lattice", Some(100)).unwrap();
        let t = table(&short, &rows, plain_for("lattice"));
        assert!(t.contains("set on 5000 steps and this run has 100"), "{t}");
    }

    /// One round prints as it always has: no range column, "run once".
    #[test]
    fn one_round_prints_no_range() {
        let setup = setup_for("lattice", Some(100)).unwrap();
        let rows = vec![
            row("crossdem", 1, false, 0, Some(1.0)),
            row("crossdem", 2, false, 0, Some(0.6)),
        ];
        let t = table(&setup, &rows, None);
        assert!(
            t.contains("every configuration run once, one after another"),
            "{t}"
        );
        assert!(!t.contains("range"), "{t}");
        let two = line(&t, "crossdem    2 threads ");
        assert_eq!(two.split_whitespace().count(), 8, "{two}");
    }

    /// Where no plain script is timed, the table says why: the case has none, or the scene was
    /// given by its path and may not be the case the plain files are of.
    #[test]
    fn an_unmeasured_overhead_says_why() {
        let rows = vec![row("liggghts", 1, false, 0, Some(1.0))];
        let drop = setup_for("drop-elastic", Some(10)).unwrap();
        let t = overhead(&drop, &rows, None);
        assert!(
            t.contains("no plain user script or deck of `drop-elastic`")
                && t.contains("has them for `lattice` only"),
            "{t}"
        );
        let lattice = setup_for("lattice", Some(10)).unwrap();
        let t = overhead(&lattice, &rows, None);
        assert!(
            t.contains("given by its path") && t.contains("(`crossdem bench lattice`)"),
            "{t}"
        );
    }
}
