//! `crossdem verify`: every case's declared tolerances, checked.
//!
//! Each case goes through three steps: [`plan`] (which of its resolved tolerances the chosen
//! engines allow, and why the others are skipped), obtain (every engine the plan needs: the
//! core and the core under another engine's conventions live, an external engine live where it
//! is installed and from `reference/` where it is not, the exact solution where there is one)
//! and [`check()`] (a pure function of one tolerance and its two sides). The typed [`Check`]s
//! are what [`crate::report`] renders; nothing here writes text for a report to read back.

mod check;
mod stats;

pub use check::{check, order, seed_means, Check, CheckSource, Detail, Differences, Obtained};
pub use stats::student_quantile;

use crate::analytic::{drop_params, metrics as analytic_metrics};
use crate::cases;
use crate::engine::{EngineId, External};
use crate::error::Result;
use crate::reference::{live_or_stored, Source};
use crate::run::{self, Engine, RunOptions};
use crate::scene::tolerance::{Criterion, Tolerance};
use crate::scene::Setup;
use crate::summary::Summary;
use crate::trace::Trace;
use std::collections::BTreeMap;
use std::path::Path;

/// A declared check the chosen engines did not allow.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub tolerance: Tolerance,
    /// The engines it needs that `--engines` left out.
    pub missing: Vec<EngineId>,
}

/// Everything verify learnt about one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: String,
    pub description: String,
    /// crossdem first, then analytic (if it has a trace), then the other engines the
    /// tolerances name.
    pub engines: Vec<Obtained>,
    pub checks: Vec<Check>,
    /// Checks `--engines` left out.
    pub skipped: Vec<Skipped>,
    /// Engines that could not be obtained, with the error.
    pub errors: Vec<(EngineId, String)>,
}

/// The whole verification run, input to the reports.
#[derive(Debug, Clone)]
pub struct VerifyReport {
    pub crossdem_version: String,
    pub cases: Vec<CaseResult>,
}

impl VerifyReport {
    pub fn checks(&self) -> impl Iterator<Item = &Check> {
        self.cases.iter().flat_map(|c| c.checks.iter())
    }
    pub fn skipped(&self) -> impl Iterator<Item = &Skipped> {
        self.cases.iter().flat_map(|c| c.skipped.iter())
    }
    /// 0 all within tolerance, 1 a check out of tolerance, 2 an engine error.
    pub fn exit_code(&self) -> u8 {
        if self.cases.iter().any(|c| !c.errors.is_empty()) {
            2
        } else if self.checks().any(|c| !c.pass) {
            1
        } else {
            0
        }
    }
}

/// What verify will do for one case: the tolerances to check, those skipped, and the engines
/// the checks need beside the core (in the order they are first named).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub checks: Vec<Tolerance>,
    pub skipped: Vec<Skipped>,
    pub engines: Vec<EngineId>,
}

/// The plan for `setup` with the engines `wanted` (every engine if empty). The core is always
/// wanted, under any engine's conventions: it is what is verified.
pub fn plan(setup: &Setup, wanted: &[EngineId]) -> Plan {
    let ok = |e: EngineId| wanted.is_empty() || e.is_core() || wanted.contains(&e);
    let mut p = Plan {
        checks: Vec::new(),
        skipped: Vec::new(),
        engines: Vec::new(),
    };
    for t in &setup.tolerances {
        // An order runs its own ladder in its engine; it needs no other side obtained.
        let order = matches!(t.criterion, Criterion::Order(_));
        let missing: Vec<EngineId> = t.engines().filter(|e| !ok(*e)).collect();
        if !missing.is_empty() {
            p.skipped.push(Skipped {
                tolerance: t.clone(),
                missing,
            });
            continue;
        }
        for e in t.engines().filter(|e| *e != EngineId::Crossdem && !order) {
            if !p.engines.contains(&e) {
                p.engines.push(e);
            }
        }
        p.checks.push(t.clone());
    }
    p
}

/// The runner of an external engine.
fn runner(e: External) -> Engine {
    match e {
        External::Yade => Engine::Yade,
        External::Liggghts => Engine::Liggghts,
    }
}

/// Obtains one engine's results for `setup` (never the core's own, which the caller has).
fn obtain(
    setup: &Setup,
    engine: EngineId,
    core: &Obtained,
    opts: &RunOptions,
    references: &Path,
) -> std::result::Result<Obtained, String> {
    let live = |(trace, summary): (Trace, Summary), version: String| Obtained {
        engine,
        source: Source::Live,
        version,
        trace,
        summary,
    };
    match engine {
        EngineId::Crossdem => Ok(core.clone()),
        // The core as another engine runs live, like the core itself, up to its checks'
        // horizon; a run cut short has no metrics (its summary's would be of a partial path,
        // and another case's ensemble must not read them).
        EngineId::CrossdemAs(e) => {
            let s = within_horizon(setup, engine);
            let cut = s.steps < setup.steps;
            run::run_core_as(&s, runner(e), opts)
                .map(|(trace, mut summary)| {
                    if cut {
                        summary.metrics.clear();
                    }
                    live(
                        (trace, summary),
                        format!("{} (conventions of {e})", env!("CARGO_PKG_VERSION")),
                    )
                })
                .map_err(|e| e.to_string())
        }
        EngineId::Analytic => Ok(exact(setup, core)),
        EngineId::External(e) => live_or_stored(setup, runner(e), opts, references)
            .map(|o| Obtained {
                engine,
                source: o.source,
                version: o.provenance.as_ref().map_or("unknown".into(), |p| {
                    format!("{} ({})", p.engine_version, p.variant)
                }),
                trace: o.trace,
                summary: o.summary,
            })
            .map_err(|e| e.to_string()),
    }
}

/// The last time a check of `setup` reads of `engine`, if every check naming it compares a
/// column in a window (and no ensemble names it): the core under another engine's conventions is
/// there to follow that engine step by step while the trajectories are still the same, which on
/// a chaotic specimen is the first window only, so its run need not go further. A dense biaxial
/// case sheared 15 % spends 150,000 steps of which its `crossdem@ENGINE` checks read 1,000.
fn horizon(setup: &Setup, engine: EngineId) -> Option<f64> {
    let ensemble = setup.ensemble.iter().flat_map(|en| en.checks.iter());
    let mut end: Option<f64> = None;
    for t in setup.tolerances.iter().chain(ensemble) {
        if !t.engines().any(|e| e == engine) {
            continue;
        }
        match (&t.criterion, t.column()) {
            (Criterion::Within(_), Some((_, Some((_, t1))))) => {
                end = Some(end.map_or(t1, |e| e.max(t1)))
            }
            _ => return None,
        }
    }
    end
}

/// `setup` ending at the [`horizon`] of `engine` (the step at or after it), or unchanged.
fn within_horizon(setup: &Setup, engine: EngineId) -> std::borrow::Cow<'_, Setup> {
    match horizon(setup, engine) {
        Some(t1) => {
            let steps = ((t1 / setup.dt).ceil() as u64).max(1);
            if steps >= setup.steps {
                return std::borrow::Cow::Borrowed(setup);
            }
            let mut s = setup.clone();
            s.steps = steps;
            std::borrow::Cow::Owned(s)
        }
        None => std::borrow::Cow::Borrowed(setup),
    }
}

/// The exact solution's side: the drop solution's trace and summary where it applies, else
/// no trace and the exact metrics physics gives ([`analytic_metrics`]; none where it gives
/// none, so a comparison has nothing to compare with and fails saying so).
fn exact(setup: &Setup, core: &Obtained) -> Obtained {
    let (trace, mut summary) = match run::run_analytic(setup) {
        Ok(r) => r,
        Err(_) => (
            Trace::new(&[("t".into(), "s".into())]),
            core.summary.clone(),
        ),
    };
    summary.run.engine = "analytic".into();
    summary.exact = analytic_metrics(setup).unwrap_or_default();
    Obtained {
        engine: EngineId::Analytic,
        source: Source::Live,
        version: "exact".into(),
        trace,
        summary,
    }
}

/// Runs one case and checks its plan; writes each run's outputs under `out/<case>/`.
/// The files `verify` writes into its output folder beside the cases' folders
/// (`report::write_all`). A case's folder is named as the case, so no case may be named as
/// one of these: its outputs would take the report's place, or the report theirs.
pub const REPORT_FILES: [&str; 5] = [
    "report.html",
    "report.md",
    "summary.json",
    "junit.xml",
    "verify.json",
];

/// Loads every case before any runs, so that a bad scene stops `verify` at once rather than
/// after the others' runs, and so that two cases that would write one folder are refused: two
/// scene files of one name, or one case given twice, would each overwrite the other's traces
/// while the report showed both.
fn load_cases(names: &[String], limits: &crate::resources::Limits) -> Result<Vec<Setup>> {
    let mut given: BTreeMap<String, &str> = BTreeMap::new();
    let mut setups = Vec::with_capacity(names.len());
    for n in names {
        let setup = cases::load_with(n, limits)?;
        if REPORT_FILES.contains(&setup.name.as_str()) {
            return Err(crate::error::SceneError {
                file: setup.source.clone(),
                field: "name".into(),
                message: format!(
                    "`{}` is the name of a file `verify` writes beside the cases' folders ({}); \
                     a case's outputs go to a folder of its name, so choose another",
                    setup.name,
                    REPORT_FILES.join(", ")
                ),
            }
            .into());
        }
        if let Some(first) = given.insert(setup.name.clone(), n) {
            return Err(crate::Error::Usage(format!(
                "case `{}` is given twice ({first} and {n}): each case's outputs go to \
                 OUT/{}/, so the cases of one verify need different names",
                setup.name, setup.name
            )));
        }
        setups.push(setup);
    }
    Ok(setups)
}

/// A verify that would check nothing is refused before anything runs: its report would say
/// "0 failed" and exit 0, a pass that verified nothing. A case without tolerances (a scene
/// written for `run`, or a benchmark case) is named with the field it lacks; `--engines`
/// leaving out every check of every case is named with what it left out.
fn refuse_nothing_to_check(names: &[String], setups: &[Setup], wanted: &[EngineId]) -> Result<()> {
    if let Some((given, s)) = names
        .iter()
        .zip(setups)
        .find(|(_, s)| s.tolerances.is_empty() && s.ensemble.is_none())
    {
        return Err(crate::error::SceneError {
            file: s.source.clone(),
            field: "tolerances".into(),
            message: format!(
                "`{}` declares no [[tolerances]], so `verify` has nothing to check on it; \
                 `crossdem run {}` runs it, `crossdem bench` times it, and a \
                 [[tolerances]] entry (docs/scene-format.md, \"Tolerances\") makes it a case \
                 `verify` can judge",
                s.name, given
            ),
        }
        .into());
    }
    let ensembles: usize = setups
        .iter()
        .filter_map(|s| s.ensemble.as_ref())
        .map(|e| e.checks.len())
        .sum();
    let plans: Vec<Plan> = setups.iter().map(|s| plan(s, wanted)).collect();
    if ensembles == 0 && plans.iter().all(|p| p.checks.is_empty()) {
        let mut missing: Vec<String> = Vec::new();
        for e in plans
            .iter()
            .flat_map(|p| p.skipped.iter().flat_map(|k| &k.missing))
        {
            if !missing.contains(&e.to_string()) {
                missing.push(e.to_string());
            }
        }
        let wanted: Vec<String> = wanted.iter().map(ToString::to_string).collect();
        return Err(crate::Error::Usage(format!(
            "--engines {}: every check of {} also needs {}, which it leaves out, so `verify` \
             would check nothing; add the engine, or leave out --engines",
            wanted.join(","),
            setups
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            missing.join(" or ")
        )));
    }
    Ok(())
}

fn verify_case(
    setup: &Setup,
    out: &Path,
    opts: &RunOptions,
    references: &Path,
    wanted: &[EngineId],
) -> Result<CaseResult> {
    let dir = crate::lifecycle::confined(out, &setup.name)?;
    let plan = plan(setup, wanted);
    let (trace, summary) = match run::run_core(setup, opts) {
        Ok(core) => core,
        // The core failing one case (a diverging run) is that case's error; the others go on.
        Err(e) => return Ok(failed_case(setup, plan, &e.to_string())),
    };
    run::write_outputs(&dir, &trace, &summary)?;
    let core = Obtained {
        engine: EngineId::Crossdem,
        source: Source::Live,
        version: env!("CARGO_PKG_VERSION").into(),
        trace,
        summary,
    };
    let mut engines = vec![core.clone()];
    let mut errors = Vec::new();
    let mut sides: BTreeMap<EngineId, std::result::Result<Obtained, String>> = BTreeMap::new();
    sides.insert(EngineId::Crossdem, Ok(core.clone()));
    // The drop solution's trace is shown beside the others whenever analytic is wanted.
    let mut needed = plan.engines.clone();
    let analytic_wanted = wanted.is_empty() || wanted.contains(&EngineId::Analytic);
    if drop_params(setup).is_ok() && analytic_wanted && !needed.contains(&EngineId::Analytic) {
        needed.insert(0, EngineId::Analytic);
    }
    needed.sort_by_key(|e| (*e != EngineId::Analytic, e.to_string()));
    for e in needed {
        let got = obtain(setup, e, &core, opts, references);
        match &got {
            Ok(o) if !o.trace.is_empty() => {
                run::write_outputs(&dir, &o.trace, &o.summary)?;
                engines.push(o.clone());
            }
            Ok(_) => {}
            Err(why) => errors.push((e, why.clone())),
        }
        sides.insert(e, got);
    }
    let checks = plan
        .checks
        .iter()
        .map(|t| check_planned(setup, t, &sides, opts))
        .collect();
    Ok(CaseResult {
        case: setup.name.clone(),
        description: setup.description.clone(),
        engines,
        checks,
        skipped: plan.skipped,
        errors,
    })
}

/// One planned tolerance: an order on its ladder, any other on its two obtained sides (an
/// engine that crashed or whose reference is missing fails its checks with the reason).
fn check_planned(
    setup: &Setup,
    t: &Tolerance,
    sides: &BTreeMap<EngineId, std::result::Result<Obtained, String>>,
    opts: &RunOptions,
) -> Check {
    if matches!(t.criterion, Criterion::Order(_)) {
        let start = std::time::Instant::now();
        let mut c = order(&setup.name, t, ladder(setup, t, opts));
        c.time_s = start.elapsed().as_secs_f64();
        return c;
    }
    let side = |e: EngineId| match sides.get(&e) {
        Some(Ok(o)) => Ok(o),
        Some(Err(why)) => Err(why.clone()),
        None => Err(format!("{e} was not obtained")),
    };
    match (side(t.of), side(t.against.unwrap_or(t.of))) {
        (Ok(a), Ok(b)) => Check {
            case: setup.name.clone(),
            ..check(t, a, b)
        },
        (Err(e), _) | (_, Err(e)) => Check::unevaluated(&setup.name, t, CheckSource::Error(e)),
    }
}

/// Runs an order tolerance's ladder ([`crate::converge`]) and fits the metric's order: the
/// order and the range of the successive halvings', or why there is none.
fn ladder(
    setup: &Setup,
    t: &Tolerance,
    opts: &RunOptions,
) -> std::result::Result<(f64, f64, f64), String> {
    let (Criterion::Order(l), Some(m)) = (&t.criterion, t.metric()) else {
        return Err(format!("`{}` is not an order", t.label()));
    };
    let engine = match t.of {
        EngineId::External(e) => runner(e),
        _ => Engine::Crossdem,
    };
    let mut dts = l.dts.clone();
    dts.sort_by(|a, b| b.total_cmp(a));
    let plan = crate::converge::Plan {
        engines: vec![engine],
        variants: vec![crate::scene::Integrator::Default],
        dts,
        phases: l.phases,
        duration: l.duration,
        metrics: vec![m.to_string()],
    };
    let opts = RunOptions {
        threads: Some(1),
        trace_file: None,
        ..opts.clone()
    };
    let runs = crate::converge::run_plan(setup, &plan, &opts, |_| {}).map_err(|e| e.to_string())?;
    if let Some(f) = runs.iter().find_map(|r| r.failed.as_ref()) {
        return Err(f.to_string());
    }
    let (_, _, fits) = crate::converge::analyse(&runs, &plan);
    fits.iter()
        .find(|f| f.metric == m)
        .map(|f| (f.order, f.order_lo, f.order_hi))
        .ok_or_else(|| {
            format!("no order for `{m}`: the metric has no value or no reference on this ladder")
        })
}

/// A case whose core run failed: every planned check is an error naming it.
fn failed_case(setup: &Setup, plan: Plan, error: &str) -> CaseResult {
    let source = CheckSource::Error(format!("crossdem: {error}"));
    CaseResult {
        case: setup.name.clone(),
        description: setup.description.clone(),
        engines: Vec::new(),
        checks: plan
            .checks
            .iter()
            .map(|t| Check::unevaluated(&setup.name, t, source.clone()))
            .collect(),
        skipped: plan.skipped,
        errors: vec![(EngineId::Crossdem, error.to_string())],
    }
}

/// The stored references: `./reference` when run from a checkout, else the crate's own.
pub fn default_references() -> std::path::PathBuf {
    if Path::new("reference").is_dir() {
        Path::new("reference").to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("reference")
    }
}

/// Runs the named cases (all canonical ones if empty) with the named engines (all if empty) and
/// checks every declared tolerance whose engines are among them.
pub fn verify(
    names: &[String],
    out: &Path,
    opts: &RunOptions,
    references: &Path,
    engines: &[EngineId],
) -> Result<VerifyReport> {
    // The engines are a filter on what each case's checks name; `crossdem@ENGINE` runs
    // wherever its external engine's checks do.
    if let Some(e) = engines
        .iter()
        .find(|e| matches!(e, EngineId::CrossdemAs(_)))
    {
        return Err(crate::Error::Usage(format!(
            "--engines: `{e}` is not an engine to select; choose from crossdem, yade, liggghts, \
             analytic"
        )));
    }
    let wanted = engines.to_vec();
    let names: Vec<String> = if names.is_empty() {
        cases::default_names(false)
    } else {
        names.to_vec()
    };
    let setups = load_cases(&names, &opts.limits)?;
    refuse_nothing_to_check(&names, &setups, &wanted)?;
    // Independent cases run in parallel; each case's own engines run one after another.
    let bar = if opts.progress && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let pb = indicatif::ProgressBar::new(names.len() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template("verify [{bar:30}] {pos}/{len} cases {msg}")
                .expect("static template")
                .progress_chars("=> "),
        );
        pb
    } else {
        indicatif::ProgressBar::hidden()
    };
    let inner = RunOptions {
        progress: false,
        ..opts.clone()
    };
    // On threads of their own, one case at a time each, taking the next case as they finish:
    // not rayon's pool. A rayon worker that waits for a core run in that run's own pool
    // (`ThreadPool::install`) runs other queued jobs meanwhile, and so took a second case,
    // a long YADE run, on top of the first's stack. The first case's own finished result, and
    // every case queued behind it, then waited for it while the other worker slept: CI's
    // `verify` ran one engine at a time for minutes (seen in gdb, 2026-12-25).
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<CaseResult>>>> =
        setups.iter().map(|_| std::sync::Mutex::new(None)).collect();
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(setups.len())
        .max(1);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(setup) = setups.get(i) else { break };
                let r = verify_case(setup, out, &inner, references, &wanted);
                bar.inc(1);
                bar.set_message(setup.name.clone());
                *slots[i]
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(r);
            });
        }
    });
    let results = slots.into_iter().map(|m| {
        m.into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .expect("every case ran")
    });
    bar.finish_and_clear();
    let mut report = VerifyReport {
        crossdem_version: env!("CARGO_PKG_VERSION").into(),
        cases: Vec::new(),
    };
    for r in results {
        report.cases.push(r?);
    }
    ensemble_checks(&mut report);
    Ok(report)
}

/// The checks of every case that declares an `[ensemble]` whose members all ran: per engine
/// and metric, the mean over the members against the core's mean (see
/// [`crate::scene::format::EnsembleSpec`]). Appended to the declaring case.
fn ensemble_checks(report: &mut VerifyReport) {
    let mut added: Vec<(usize, Check)> = Vec::new();
    for (ci, case) in report.cases.iter().enumerate() {
        let Ok(setup) = cases::load(&case.case) else {
            continue;
        };
        let Some(en) = &setup.ensemble else {
            continue;
        };
        let members: Vec<&CaseResult> = en
            .members
            .iter()
            .filter_map(|m| report.cases.iter().find(|c| &c.case == m))
            .collect();
        if members.len() != en.members.len() {
            continue; // not all seeds were asked for
        }
        // The members an engine ran (the full specimen's extra seeds may be core-only).
        let values = |engine: EngineId, metric: &str| -> Option<(Vec<f64>, Vec<Source>)> {
            let mut v = Vec::new();
            let mut sources = Vec::new();
            for m in &members {
                if let Some(e) = m.engines.iter().find(|e| e.engine == engine) {
                    v.push(e.summary.metrics.get(metric).copied().flatten()?);
                    if !sources.contains(&e.source) {
                        sources.push(e.source.clone());
                    }
                }
            }
            (!v.is_empty()).then_some((v, sources))
        };
        for t in &en.checks {
            let m = t.metric().unwrap_or_default();
            let a = values(t.of, m).map(|(v, sources)| {
                let stored: Vec<String> = sources
                    .iter()
                    .filter_map(|s| match s {
                        Source::Stored { reason } => Some(reason.clone()),
                        Source::Live => None,
                    })
                    .collect();
                let src = if stored.is_empty() {
                    CheckSource::Live
                } else {
                    CheckSource::Stored(stored)
                };
                (v, src)
            });
            let b = values(EngineId::Crossdem, m).map(|(v, _)| v);
            added.push((ci, seed_means(&case.case, t, a, b)));
        }
    }
    for (ci, c) in added {
        report.cases[ci].checks.push(c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// biaxial-small reads crossdem@liggghts over its first 0.1 s only, so that run stops
    /// there; rolling-pair reads crossdem@yade over the whole trace, so that one runs in full.
    #[test]
    fn the_core_as_an_engine_runs_as_far_as_its_checks_read() {
        let s = cases::load("biaxial-small").unwrap();
        let e = EngineId::CrossdemAs(External::Liggghts);
        assert_eq!(horizon(&s, e), Some(0.1));
        assert_eq!(within_horizon(&s, e).steps, 1000);
        assert_eq!(
            horizon(&s, EngineId::Crossdem),
            None,
            "the core's metrics are read"
        );
        let r = cases::load("rolling-pair").unwrap();
        let y = EngineId::CrossdemAs(External::Yade);
        assert_eq!(horizon(&r, y), None);
        assert_eq!(within_horizon(&r, y).steps, r.steps);
    }
}
