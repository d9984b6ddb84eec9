//! LIGGGHTS against the core and against YADE (issue 4, "must show"). Live where LIGGGHTS is
//! installed (in CI it is: `.ci/run` installs it, and a missing LIGGGHTS there fails these tests
//! instead of skipping them); against the stored `reference/<case>/liggghts/` traces otherwise,
//! saying so loudly.

use crossdem::adapters::{liggghts, AdapterOptions};
use crossdem::cases;
use crossdem::compare::{align, column_diff};
use crossdem::reference::{live_or_stored, Source};
use crossdem::run::Engine;
use crossdem::scene::{self, SceneFile, Setup};
use crossdem::verify::Obtained;
use crossdem::Error;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod common;
use common::{case_file, core_trace, in_ci, opts, reference_root};

/// Whether LIGGGHTS can run here; in CI it must.
fn liggghts_here(what: &str) -> bool {
    common::have("liggghts", what)
}

/// Step-by-step agreement of two drop runs: the case's declared checks of `a` against `b`
/// (z(t), the plane force, energies: `holds_declared`), and every energy term both have to
/// 1e-9 of E0 = m·g·z0, round-off of ~1e4 J terms with five decades of margin.
fn compare_drop(setup: &Setup, a: &Obtained, b: &Obtained) {
    let label = format!(
        "{} {} vs {} ({} / {})",
        setup.name, a.engine, b.engine, a.source, b.source
    );
    let (ta, tb) = (&a.trace, &b.trace);
    let al = align(ta, tb);
    assert!(
        al.pairs.len() + 1 >= ta.len().min(tb.len()),
        "{label}: times do not line up ({} of {} rows)",
        al.pairs.len(),
        ta.len().min(tb.len())
    );
    // The same linear law and the same velocity Verlet: only round-off separates the engines
    // (measured ~1e-14 m in z, ~1e-12 of the peak force).
    assert!(
        common::holds_declared(setup, a, b) >= 1,
        "{label}: nothing declared"
    );
    let e0 = ta.get("e_pot").unwrap()[0];
    for k in [
        "e_kin_trans",
        "e_kin_rot",
        "e_pot",
        "e_el_normal",
        "e_total",
    ] {
        if let Some(d) = column_diff(ta, tb, &al, k, None) {
            eprintln!("{label}: {k} max |Δ|/E0 = {:.3e}", d.max_abs / e0);
            assert!(
                d.max_abs <= 1e-9 * e0,
                "{label} {k}: |Δ|/E0 = {:e} at t = {}",
                d.max_abs / e0,
                d.at
            );
        }
    }
}

fn check_drop_against_core(name: &str) {
    let setup = cases::load(name).unwrap();
    let core = common::core_obtained(&setup);
    let lig = common::engine_obtained(&setup, Engine::Liggghts, AdapterOptions::from_env());
    // The contact count too: both count δ > 0.
    let al = align(&core.trace, &lig.trace);
    let c = column_diff(&core.trace, &lig.trace, &al, "contacts", None).unwrap();
    assert_eq!(
        c.max_abs, 0.0,
        "{name}: contact counts differ at t = {}",
        c.at
    );
    compare_drop(&setup, &core, &lig);
}

#[test]
fn drop_elastic_matches_the_core() {
    check_drop_against_core("drop-elastic");
}

#[test]
fn drop_damped_matches_the_core() {
    check_drop_against_core("drop-damped");
}

/// stack9 is chaotic: two codes that differ by round-off separate ×10 per 0.5 s from ~1e-14 m
/// (docs/engines.md#5-what-cannot-be-made-identical), so the case compares positions over the
/// first 1.5 s only (`holds_declared`); every energy term over the same window to 1e-9 of
/// E0 = 540 732 J (sums of nine or ten round-off-level different numbers, the elastic one of
/// squared overlaps, ~1e-4 m, whose absolute error is ~k·δ·1e-12 m).
fn compare_stack9(setup: &Setup, a: &Obtained, b: &Obtained) {
    let label = format!(
        "stack9 {} vs {} ({} / {})",
        a.engine, b.engine, a.source, b.source
    );
    assert!(
        common::holds_declared(setup, a, b) >= 1,
        "{label}: nothing declared"
    );
    let (ta, tb) = (&a.trace, &b.trace);
    let al = align(ta, tb);
    let window = Some((0.0, 1.5));
    let e0 = ta.get("e_total").unwrap()[0];
    for k in [
        "e_kin_trans",
        "e_kin_rot",
        "e_pot",
        "e_el_normal",
        "e_total",
    ] {
        let d = column_diff(ta, tb, &al, k, window).unwrap();
        eprintln!("{label}: {k} max |Δ|/E0 = {:.3e}", d.max_abs / e0);
        assert!(
            d.max_abs <= 1e-9 * e0,
            "{label} {k}: |Δ|/E0 = {:e} at t = {}",
            d.max_abs / e0,
            d.at
        );
    }
}

#[test]
fn stack9_top_ball_and_energies_match_the_core_for_the_first_1_5_s() {
    let setup = cases::load("stack9").unwrap();
    let core = common::core_obtained(&setup);
    let lig = common::engine_obtained(&setup, Engine::Liggghts, AdapterOptions::from_env());
    let al = align(&core.trace, &lig.trace);
    // Contacts: touching (δ = 0) at t = 0 is no contact in either; once loaded, all nine.
    let c = column_diff(&core.trace, &lig.trace, &al, "contacts", Some((0.0, 1.5))).unwrap();
    assert_eq!(c.max_abs, 0.0, "contact counts differ at t = {}", c.at);
    compare_stack9(&setup, &core, &lig);
}

/// YADE's run: live, or stored; `None` (and loud) where neither exists outside CI.
fn yade_run(setup: &Setup) -> Option<Obtained> {
    if live_or_stored(
        setup,
        Engine::Yade,
        &opts(AdapterOptions::from_env()),
        &reference_root(),
    )
    .is_err()
    {
        assert!(!in_ci(), "CI must have YADE");
        eprintln!(
            "!!! YADE NEITHER LIVE NOR STORED for {}: LIGGGHTS vs YADE not compared",
            setup.name
        );
        return None;
    }
    Some(common::engine_obtained(
        setup,
        Engine::Yade,
        AdapterOptions::from_env(),
    ))
}

/// YADE against LIGGGHTS, as the cases declare them (`of = "yade"`, `against = "liggghts"`).
#[test]
fn liggghts_matches_yade_on_the_drops() {
    for name in ["drop-elastic", "drop-damped"] {
        let setup = cases::load(name).unwrap();
        let Some(yade) = yade_run(&setup) else {
            continue;
        };
        let lig = common::engine_obtained(&setup, Engine::Liggghts, AdapterOptions::from_env());
        compare_drop(&setup, &yade, &lig);
    }
}

#[test]
fn liggghts_matches_yade_on_stack9_for_the_first_1_5_s() {
    let setup = cases::load("stack9").unwrap();
    let Some(yade) = yade_run(&setup) else {
        return;
    };
    let lig = common::engine_obtained(&setup, Engine::Liggghts, AdapterOptions::from_env());
    compare_stack9(&setup, &yade, &lig);
}

/// With LIGGGHTS made unfindable, the comparisons with the core run against the stored
/// references, and say so.
#[test]
fn stored_references_agree_with_the_core_when_liggghts_is_absent() {
    let missing = AdapterOptions {
        liggghts_binary: Some("/nonexistent/liggghts".into()),
        ..Default::default()
    };
    for name in ["drop-elastic", "drop-damped", "stack9"] {
        let setup = cases::load(name).unwrap();
        let o = live_or_stored(
            &setup,
            Engine::Liggghts,
            &opts(missing.clone()),
            &reference_root(),
        )
        .unwrap();
        eprintln!("=== {name}: source {} ===", o.source);
        assert!(matches!(o.source, Source::Stored { .. }), "{}", o.source);
        let meta = o
            .provenance
            .expect("stored references carry their provenance");
        assert_eq!(meta.engine, "liggghts");
        // The stored run was made from the deck the generator writes now.
        assert_eq!(
            meta.script_sha256,
            liggghts::generate(&setup).unwrap().sha256(),
            "{name}: reference/{name}/liggghts is stale: cargo run --release -- \
             refresh-references --engines liggghts"
        );
        assert!(
            meta.engine_version.contains("3.8.0"),
            "{}",
            meta.engine_version
        );
        let core = common::core_obtained(&setup);
        let stored = Obtained {
            engine: Engine::Liggghts.into(),
            source: o.source,
            version: meta.engine_version,
            trace: o.trace,
            summary: o.summary,
        };
        if name == "stack9" {
            compare_stack9(&setup, &core, &stored);
        } else {
            compare_drop(&setup, &core, &stored);
        }
    }
}

// ---- the no-tension clamp ----

fn without_clamp(name: &str) -> Setup {
    let mut f = case_file(name);
    f.contacts[0].no_tension = false;
    scene::validate(f, Path::new("drop-damped-no-clamp")).unwrap()
}

#[test]
fn the_deck_says_limit_force_on_unless_the_scene_disables_the_clamp() {
    // The commands, without the header's explanations.
    let commands = |deck: &str| -> String {
        deck.lines()
            .filter(|l| !l.trim_start().starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n")
    };
    for c in cases::CANONICAL {
        let setup = cases::load(c.name).unwrap();
        let g = match liggghts::generate(&setup) {
            Ok(g) => g,
            // The `…-yade` Hertz cases: YADE's `en`, which LIGGGHTS does not take.
            Err(crossdem::Error::Unsupported { .. }) if c.name.ends_with("-yade") => continue,
            Err(e) => panic!("{}: {e}", c.name),
        };
        if setup.rules.iter().any(|r| r.hertz.is_some()) {
            // Hertz decks (issue 19): LIGGGHTS' own damping from e, the tensile tail where the
            // scene allows it (Chung & Ooi's test 3 needs it to return e).
            let deck = &commands(g.main());
            assert!(
                deck.contains("model hertz tangential history"),
                "{}",
                c.name
            );
            assert!(
                !deck.contains("hooke") && !deck.contains("absolute_damping"),
                "{}",
                c.name
            );
            let tail = setup.rules.iter().any(|r| !r.no_tension);
            assert_eq!(deck.contains("limitForce off"), tail, "{}", c.name);
            continue;
        }
        assert!(!g.main().contains("limitForce off"), "{}", c.name);
        let deck = &commands(g.main());
        // The pair style and one wall fix per plane; a staged deck's meshes share one fix.
        let wall_fixes = if setup.stages.is_empty() {
            setup.planes.len()
        } else {
            1
        };
        assert_eq!(
            deck.matches("limitForce on").count(),
            1 + wall_fixes,
            "{}",
            c.name
        );
        assert!(!deck.contains("limitForce off"), "{}", c.name);
        assert!(deck.contains("absolute_damping on"), "{}", c.name);
        assert!(deck.contains("tangential_damping off"), "{}", c.name);
    }
    let g = liggghts::generate(&without_clamp("drop-damped")).unwrap();
    let deck = &commands(g.main());
    // Only the plane's rule changed; the pair style has no damped rule (one sphere) and keeps
    // the clamp, which cannot act without a dashpot.
    assert_eq!(deck.matches("limitForce off").count(), 1);
    assert_eq!(deck.matches("limitForce on").count(), 1);
    assert!(deck.contains("primitive type 2 zplane 0.0 store_force yes absolute_damping on tangential_damping off limitForce off"));
}

#[test]
fn the_no_tension_clamp_changes_the_restitution_measurably() {
    if !liggghts_here("the no-tension clamp run") {
        return;
    }
    let run = |s: &Setup| {
        crossdem::run::run(s, Engine::Liggghts, &opts(AdapterOptions::from_env())).unwrap()
    };
    let clamped = run(&cases::load("drop-damped").unwrap());
    let free_setup = without_clamp("drop-damped");
    let free = run(&free_setup);
    let e = |o: &crossdem::run::Outcome| o.summary.metrics["restitution_1"].unwrap();
    let (ec, ef) = (e(&clamped), e(&free));
    eprintln!(
        "restitution_1: clamped {ec:.6}, unclamped {ef:.6}, Δ = {:.3e}",
        ec - ef
    );
    // The unclamped dashpot pulls at the end of the contact, so the ball leaves slower:
    // measured 0.85378 → 0.84448; 3e-3 is ten times the core's dt error on e (3e-4).
    assert!(ec - ef > 3e-3, "clamped {ec}, unclamped {ef}");
    // And LIGGGHTS without the clamp is still the core without the clamp.
    let free = Obtained {
        engine: Engine::Liggghts.into(),
        source: Source::Live,
        version: String::new(),
        trace: free.trace,
        summary: free.summary,
    };
    compare_drop(&free_setup, &common::core_obtained(&free_setup), &free);
}

// ---- MPI ----

#[test]
fn two_mpi_ranks_give_the_same_drop() {
    if !liggghts_here("the MPI run") {
        return;
    }
    if let Err(e) = liggghts::mpirun() {
        assert!(!in_ci(), "CI must have mpirun: {e}");
        eprintln!("!!! MPIRUN NOT FOUND: MPI test not run ({e})");
        return;
    }
    let setup = cases::load("drop-damped").unwrap();
    let one = liggghts::run(&setup, &AdapterOptions::from_env()).unwrap();
    let two = liggghts::run(
        &setup,
        &AdapterOptions {
            mpi: Some(2),
            ..AdapterOptions::from_env()
        },
    )
    .unwrap();
    assert_eq!(two.provenance.variant, "2 ranks");
    assert!(
        two.provenance.command.contains("-np 2"),
        "{}",
        two.provenance.command
    );
    let al = align(&one.trace, &two.trace);
    assert_eq!(al.pairs.len(), one.trace.len());
    // Domain decomposition changes nothing for one sphere and one wall: bound 1e-9 m as for
    // the engines (measured identical).
    let z = column_diff(&one.trace, &two.trace, &al, "ball.z", None).unwrap();
    eprintln!("drop-damped 1 vs 2 ranks: max |Δz| = {:.3e} m", z.max_abs);
    assert!(z.max_abs <= 1e-9, "|Δz| = {:e} m", z.max_abs);
}

// ---- sampled output: every > 1 with a last step off the stride ----

#[test]
fn a_coarse_output_stride_samples_the_same_steps_as_the_core() {
    if !liggghts_here("the output-stride run") {
        return;
    }
    let mut f = case_file("stack9");
    f.time.duration = 0.3001; // 3001 steps, not a multiple of 7
    f.output.every = 7;
    let setup = scene::validate(f, Path::new("stack9-every-7")).unwrap();
    let core = core_trace(&setup);
    let lig = liggghts::run(&setup, &AdapterOptions::from_env())
        .unwrap()
        .trace;
    assert_eq!(core.time(), lig.time(), "sampled times differ");
    // The pair dump is sampled on the same steps (dump_modify every v_dnext): the contact
    // count, which needs a dump block at every thermo row, agrees.
    let al = align(&core, &lig);
    let c = column_diff(&core, &lig, &al, "contacts", None).unwrap();
    assert_eq!(c.max_abs, 0.0, "contact counts differ at t = {}", c.at);
    assert_eq!(*lig.get("contacts").unwrap().last().unwrap(), 9.0);
    let core = common::core_obtained(&setup);
    let lig = Obtained {
        engine: Engine::Liggghts.into(),
        source: Source::Live,
        version: String::new(),
        trace: lig,
        summary: core.summary.clone(),
    };
    compare_stack9(&setup, &core, &lig);
}

// ---- failure modes ----

#[test]
fn a_missing_binary_is_reported_as_missing() {
    let setup = cases::load("drop-elastic").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some("/nonexistent/liggghts".into()),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err();
    assert!(matches!(e, Error::EngineMissing { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/liggghts"), "{e}");
}

/// A shell script standing in for LIGGGHTS.
fn fake_binary(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("fake-liggghts");
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

#[test]
fn an_error_line_is_surfaced_verbatim_with_the_case() {
    let dir = tempfile::tempdir().unwrap();
    let fake = fake_binary(
        dir.path(),
        "echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)'\n\
         echo 'ERROR: Unknown command: fixx integr all nve/sphere (./src/input.cpp:259)'\n\
         exit 1",
    );
    let setup = cases::load("drop-elastic").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some(fake),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    assert!(e.contains("`drop-elastic`"), "{e}");
    assert!(
        e.contains("ERROR: Unknown command: fixx integr all nve/sphere (./src/input.cpp:259)"),
        "{e}"
    );
}

/// The real LIGGGHTS on a deck corrupted on its way in: its own ERROR line comes through.
#[test]
fn a_real_liggghts_error_is_surfaced_verbatim() {
    let Ok(inst) = liggghts::locate(&AdapterOptions::from_env()) else {
        assert!(!in_ci(), "CI must have LIGGGHTS");
        eprintln!("!!! LIGGGHTS NOT FOUND: real-error test not run");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let wrapper = fake_binary(
        dir.path(),
        &format!(
            "sed -i 's/^fix             integr all nve\\/sphere/fixx integr all nve\\/sphere/' deck.in\n\
             exec {} \"$@\"",
            inst.binary.display()
        ),
    );
    let setup = cases::load("drop-damped").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some(wrapper),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    eprintln!("{e}");
    assert!(
        e.contains("`drop-damped`") && e.contains("exit status 1"),
        "{e}"
    );
    assert!(
        e.contains("ERROR: Unknown command: fixx integr all nve/sphere"),
        "{e}"
    );
}

#[test]
fn a_hung_run_is_killed_and_reported() {
    if !liggghts_here("the timeout test") {
        return;
    }
    let setup = cases::load("stack9").unwrap();
    let a = AdapterOptions {
        timeout: Some(Duration::from_millis(300)),
        ..AdapterOptions::from_env()
    };
    let start = std::time::Instant::now();
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    assert!(
        e.contains("hung") && e.contains("0.3 s") && e.contains("`stack9`"),
        "{e}"
    );
    assert!(start.elapsed() < Duration::from_secs(10));
}

/// Open MPI puts every rank in its own process group: a timeout must still leave none behind.
#[test]
fn a_hung_mpi_run_leaves_no_rank_behind() {
    if !liggghts_here("the MPI timeout test") {
        return;
    }
    if let Err(e) = liggghts::mpirun() {
        assert!(!in_ci(), "CI must have mpirun: {e}");
        eprintln!("!!! MPIRUN NOT FOUND: MPI timeout test not run ({e})");
        return;
    }
    // stack9 for 100 s: far longer than the timeout, however fast the machine.
    let mut f = case_file("stack9");
    f.time.duration = 100.0;
    let setup = scene::validate(f, Path::new("stack9-long")).unwrap();
    let a = AdapterOptions {
        timeout: Some(Duration::from_millis(1500)),
        mpi: Some(2),
        keep: true,
        ..AdapterOptions::from_env()
    };
    let e = match liggghts::run(&setup, &a) {
        Ok(_) => panic!("a 1-million-step run finished within 1.5 s"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("hung") && e.contains("`stack9`"), "{e}");
    let kept = common::kept_work_dir(&e).canonicalize().unwrap();
    let mut alive = Vec::new();
    for p in std::fs::read_dir("/proc").unwrap().flatten() {
        if p.file_name().to_string_lossy().parse::<u32>().is_err() {
            continue;
        }
        let cwd = std::fs::read_link(p.path().join("cwd")).ok();
        let state = std::fs::read_to_string(p.path().join("stat")).unwrap_or_default();
        // A zombie has finished; only its parent's wait is missing.
        let zombie = state
            .rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'));
        if cwd.as_deref() == Some(kept.as_path()) && !zombie {
            alive.push(p.file_name());
        }
    }
    std::fs::remove_dir_all(&kept).unwrap();
    assert!(
        alive.is_empty(),
        "ranks still running after the timeout: {alive:?}"
    );
}

#[test]
fn a_partial_thermo_log_is_reported_as_truncated() {
    let dir = tempfile::tempdir().unwrap();
    // Exit 0 after three rows, as a LIGGGHTS stopped by SIGTERM does.
    let fake = fake_binary(
        dir.path(),
        "printf '    Step t1 t2 fw1 nw1 ew1 ke rot pe\\n' > thermo.txt\n\
         printf '0 0.75 0 0 0 0 0 0 1\\n1 0.75 0 0 0 0 0 0 1\\n2 0.75 0 0 0 0 0 0 1\\n' >> thermo.txt\n\
         exit 0",
    );
    let setup = cases::load("drop-elastic").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some(fake.clone()),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    assert!(
        e.contains("truncated output") && e.contains("`drop-elastic`"),
        "{e}"
    );
    assert!(e.contains("ending at step 2") && e.contains("80000"), "{e}");
    // A row cut in the middle.
    let fake = fake_binary(
        dir.path(),
        "printf '    Step t1 t2 fw1 nw1 ew1 ke rot pe\\n0 0.75 0 0 0 0 0 0 1\\n1 0.7' > thermo.txt",
    );
    let a = AdapterOptions {
        liggghts_binary: Some(fake),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    assert!(
        e.contains("truncated output") && e.contains("partly written row"),
        "{e}"
    );
}

/// The real thing: LIGGGHTS sent SIGTERM mid-run writes a restart file and exits 0; only the
/// last step of its thermo log shows that the run is incomplete.
#[test]
fn a_terminated_liggghts_is_reported_as_truncated() {
    let Ok(inst) = liggghts::locate(&AdapterOptions::from_env()) else {
        assert!(!in_ci(), "CI must have LIGGGHTS");
        eprintln!("!!! LIGGGHTS NOT FOUND: SIGTERM test not run");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let wrapper = fake_binary(
        dir.path(),
        &format!(
            "{} \"$@\" &\npid=$!\nsleep 0.5\nkill -TERM $pid\nwait $pid\nexit $?",
            inst.binary.display()
        ),
    );
    let setup = cases::load("stack9").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some(wrapper),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    eprintln!("{e}");
    assert!(
        e.contains("truncated output") && e.contains("`stack9`"),
        "{e}"
    );
}

// ---- what LIGGGHTS cannot express ----

#[test]
fn what_liggghts_cannot_express_is_refused_with_the_reason() {
    let refused = |f: SceneFile, needle: &str| {
        let s = scene::validate(f, Path::new("variant")).unwrap();
        let e = liggghts::generate(&s).unwrap_err();
        assert!(matches!(e, Error::Unsupported { .. }), "{e}");
        assert!(e.to_string().contains(needle), "{e}");
    };
    let mut f = case_file("drop-damped");
    f.planes[0].normal = [0.0, 0.6, 0.8].into();
    f.spheres[0].position = [0.0, 0.6, 1.2].into();
    // The drop summary measures heights along z: it needs a horizontal plane. Its tolerances
    // name its metrics, so they go with it.
    f.summary = None;
    f.tolerances.clear();
    refused(f, "not along an axis");

    let mut f = case_file("drop-damped");
    f.contacts[0].tangential = scene::format::TangentialSpec::Spring {
        ks: 2e6,
        cs: 10.0,
        mu: 0.3,
    };
    refused(f, "tangential dashpot");

    let mut f = case_file("drop-damped");
    f.contacts[0].tangential = scene::format::TangentialSpec::Spring {
        ks: 2e6,
        cs: 0.0,
        mu: 0.3,
    };
    f.contacts[0].rolling = scene::format::RollingSpec::SpringSlider {
        kr: Some(1e5),
        mu_r: 0.1,
    };
    refused(f, "epsd2");

    // A damping ratio over 125 spheres of distinct masses: one atom type per mass.
    let mut f = case_file("drop-damped");
    f.grids.push(scene::format::GridSpec {
        material: "ball".into(),
        origin: [3.0, 3.0, 1.0].into(),
        counts: [5, 5, 5],
        spacing: 1.0,
        radius_min: 0.3,
        radius_max: 0.45,
        seed: 1,
        velocity: [0.0; 3].into(),
        jitter: 0.0,
    });
    let mut ball_ball = f.contacts[0].clone();
    ball_ball.between = ["ball".into(), "ball".into()];
    f.contacts.push(ball_ball);
    refused(f, "atom types");
}

#[test]
fn approximations_are_declared() {
    let g = liggghts::generate(&cases::load("drop-damped").unwrap()).unwrap();
    assert!(
        g.declared.iter().any(|d| d.contains("e_diss_normal")),
        "{:?}",
        g.declared
    );
    assert!(g.main().contains("DECLARED APPROXIMATION"));
    for name in ["stack9", "drop-elastic"] {
        let g = liggghts::generate(&cases::load(name).unwrap()).unwrap();
        assert!(g.declared.is_empty(), "{name}: {:?}", g.declared);
    }
    // A damped sphere that starts exactly on a plane: LIGGGHTS' wall counts δ = 0 as contact.
    let mut f = case_file("drop-damped");
    f.spheres[0].position = [0.0, 0.0, 0.5].into();
    f.spheres[0].velocity = [0.0, 0.0, -1.0].into();
    let g = liggghts::generate(&scene::validate(f, Path::new("touching")).unwrap()).unwrap();
    assert!(
        g.declared.iter().any(|d| d.contains("δ = 0")),
        "{:?}",
        g.declared
    );
    // The YADE convention for tangential history is only approximated.
    let mut f = case_file("drop-damped");
    f.contacts[0].tangential = scene::format::TangentialSpec::Spring {
        ks: 2e6,
        cs: 0.0,
        mu: 0.3,
    };
    f.conventions.tangential_history = scene::HistoryUpdate::Rotate;
    let g = liggghts::generate(&scene::validate(f, Path::new("rotate")).unwrap()).unwrap();
    assert!(
        g.declared.iter().any(|d| d.contains("projects")),
        "{:?}",
        g.declared
    );
}

#[test]
fn every_sphere_mass_is_written_explicitly() {
    let s = cases::load("drop-damped").unwrap();
    let g = liggghts::generate(&s).unwrap();
    let m = crossdem::adapters::num(s.spheres[0].mass);
    assert!(
        g.main()
            .contains(&format!("set             atom 1 mass {m}")),
        "{}",
        g.main()
    );
    let g = liggghts::generate(&cases::load("stack9").unwrap()).unwrap();
    assert!(g.main().contains("set             atom 1*9 mass 1361.0"));
    assert!(g
        .main()
        .contains("compute         pgl all pair/gran/local id delta"));
}

/// Regression: LIGGGHTS 3.8 sometimes writes stray non-UTF-8 bytes after its ERROR line; a
/// strict read of the log failed and the error came out as a bare "exit status 1" (flaky under
/// load). The log is read lossily now.
#[test]
fn an_error_line_followed_by_invalid_utf8_is_still_found() {
    let dir = tempfile::tempdir().unwrap();
    let fake = fake_binary(
        dir.path(),
        "printf 'ERROR: Unknown command: fixx integr all nve/sphere (./src/input.cpp:259)\\n \\170\\376\\176\\126 (./src/input.cpp:259)' > log.lammps\nexit 1",
    );
    let setup = cases::load("drop-damped").unwrap();
    let a = AdapterOptions {
        liggghts_binary: Some(fake),
        ..Default::default()
    };
    let e = liggghts::run(&setup, &a).unwrap_err().to_string();
    assert!(
        e.contains("ERROR: Unknown command: fixx integr all nve/sphere"),
        "{e}"
    );
}
