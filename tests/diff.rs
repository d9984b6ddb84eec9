//! `crossdem diff` on deliberately mismatched pairs (issue 16): each must part where the known
//! convention acts and name it; two engines that agree must exit 0. The engines run live.

mod common;

use std::process::Command;

fn diff(args: &[&str], out: &std::path::Path) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_crossdem"))
        .arg("diff")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("crossdem runs");
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    (o.status.code().unwrap_or(-1), format!("{text}{err}"))
}

/// The core's default (projected tangential history) against YADE (rotated): they part when
/// the contact normal turns, the tangential force first, and the switch that explains it is
/// `tangential_history`, which then reproduces YADE over the whole contact to round-off.
#[test]
fn core_against_yade_names_the_tangential_history() {
    if !common::have("yade", "diff oblique-stick crossdem yade") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &["oblique-stick", "crossdem", "yade", "--rel", "1e-12"],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 1"), "{text}");
    assert!(text.contains("`a.fy` first"), "{text}");
    assert!(
        text.contains("suggest: tangential_history = \"rotate\" reproduces yade to"),
        "{text}"
    );
    assert!(text.contains("(the whole window)"), "{text}");
    // Contact by contact (the core under each set): the tangential spring leads.
    assert!(
        text.contains("contact chain") && text.contains("tangential spring (step"),
        "{text}"
    );
    let reduced = dir.path().join("reduced.toml");
    assert!(reduced.exists(), "{text}");
    crossdem::scene::load(&reduced).expect("the reduced scene is a valid scene");
    assert!(
        text.contains("reproduces it") || text.contains("parts again"),
        "the reduced scene was diffed again: {text}"
    );
    assert!(dir.path().join("diff.txt").exists());
    let html = std::fs::read_to_string(dir.path().join("diff.html")).unwrap();
    assert!(
        html.contains("<svg") && html.contains("|Δ a.fy|"),
        "the plots are in the report"
    );
}

/// YADE stores the spring histories' increment of the set-up step, LIGGGHTS does not: on the
/// rolling ball they part at step 1, on its spin, and `history_at_step0` explains it.
#[test]
fn yade_against_liggghts_names_the_step0_history() {
    if !common::have("yade", "diff rolling-plane yade liggghts")
        || !common::have("liggghts", "diff rolling-plane yade liggghts")
    {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            "rolling-plane",
            "yade",
            "liggghts",
            "--rel",
            "1e-9",
            "--window",
            "0,0.01",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 1 "), "{text}");
    assert!(text.contains("`ball.wy` first"), "{text}");
    assert!(
        text.contains("suggest: history_at_step0 = \"skip\" reproduces liggghts to"),
        "{text}"
    );
    // The rolling spring's increment of the set-up step is where it begins.
    assert!(text.contains("(`ball`) rolling spring (step 0)"), "{text}");
}

/// The reduced scene of a finding: `rolling-pair` (a sphere spinning on a fixed one, in
/// contact at t = 0) parted from YADE at step 155 at 1e-9 under YADE's own conventions. Two
/// causes, each one step deep: YADE's first evaluation sees v(−dt/2), which the core's set-up
/// now sees too (`history_at_step0 = "store"`), and YADE twists the history about the previous
/// normal, not the new one. With both, the bodies and the contact agree to round-off: at 1e-12
/// over the first 200 steps (the set-up at v(0) parted at step 1 there, the new normal's twist
/// at step 6).
#[test]
fn core_under_yade_conventions_follows_yade_from_a_spinning_start() {
    if !common::have("yade", "diff rolling-pair crossdem@yade yade") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            "rolling-pair",
            "crossdem@yade",
            "yade",
            "--rel",
            "1e-12",
            "--window",
            "0,0.002",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("agree:"), "{text}");
    assert!(
        text.contains("every contact within the bound over the window"),
        "the sides' own contact output agrees too: {text}"
    );
}

/// The rolling moment as each engine stores it (LIGGGHTS' epsd2 history) is judged contact by
/// contact: the core's default turns the rolling spring with the contact frame, LIGGGHTS keeps
/// it unturned, so on the spinning pair the engine's own contact output parts first on the
/// rolling moment (step 2, its z part: the normal has turned once), before any body does, and
/// `rolling_history` explains it.
#[test]
fn core_against_liggghts_parts_on_the_stored_rolling_moment() {
    if !common::have("liggghts", "diff rolling-pair crossdem liggghts") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            "rolling-pair",
            "crossdem",
            "liggghts",
            "--rel",
            "1e-9",
            "--window",
            "0,0.01",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("`base–top` rolling moment parts first, at step 2"),
        "{text}"
    );
    assert!(text.contains("rolling moment z"), "{text}");
    assert!(
        text.contains("suggest: rolling_history = \"keep\" reproduces liggghts to"),
        "{text}"
    );
}

/// The same law under the same conventions: the core and LIGGGHTS agree to 1e-9 over the
/// whole damped drop (they agree to ~3e-13), and diff says so with exit 0.
#[test]
fn core_and_liggghts_agree_on_the_damped_drop() {
    if !common::have("liggghts", "diff drop-damped crossdem liggghts") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &["drop-damped", "crossdem", "liggghts", "--rel", "1e-9"],
        dir.path(),
    );
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("agree:"), "{text}");
}

/// The clamp as a diff option: the LIGGGHTS deck with every rule's clamp off (`limitForce
/// off`) against the core with it on, on the damped drop, where the dashpot pulls at the end of
/// the first bounce (measured: they agree to round-off until step 2626, where the clamped core
/// has f_n = 0 and the deck −45 N). Diff must part there, on the contact force, and name the
/// clamp; switching `no_tension` alone makes the core follow the deck to round-off.
#[test]
fn unclamped_deck_against_the_clamped_core_names_the_clamp() {
    if !common::have("liggghts", "diff drop-damped crossdem liggghts:unclamped") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            "drop-damped",
            "crossdem",
            "liggghts:unclamped",
            "--rel",
            "1e-9",
            "--window",
            "0,0.3",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 2626 "), "{text}");
    assert!(text.contains("`ball.fz` first"), "{text}");
    assert!(
        text.contains("suggest: no_tension = false reproduces liggghts:unclamped to"),
        "{text}"
    );
    assert!(text.contains("(the whole window)"), "{text}");
    // The clamp acts on the normal force, which leads the contact chain at that step.
    assert!(text.contains("(`ball`) normal force (step 2626)"), "{text}");
    // The unclamped side runs only where the engine can: YADE's ViscEl law always clamps.
    if common::have("yade", "diff drop-damped crossdem yade:unclamped") {
        let (code, text) = diff(
            &[
                "drop-damped",
                "crossdem",
                "yade:unclamped",
                "--window",
                "0,0.3",
            ],
            dir.path(),
        );
        assert_eq!(code, 2, "{text}");
        assert!(text.contains("always clamps"), "{text}");
    }
}

fn staged_scene() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/staged.toml").to_string()
}

/// The dense biaxial specimen (issue 18) in a 57-sphere corner: the packing's stored overlaps
/// spring it apart, contacts open and close again, and LIGGGHTS parts from the core under its
/// conventions at the first re-formed contact (step 22, sphere8–sphere25, apart over steps
/// 8–21), by starting it from the spring the pair had when it opened. The full specimen parts
/// the same way at step 17; this is why its first-window bounds against LIGGGHTS are not
/// round-off (cases/biaxial-small.toml).
#[test]
fn dense_packing_parts_where_liggghts_keeps_a_separated_pairs_spring() {
    if !common::have("liggghts", "diff biaxial-corner crossdem@liggghts liggghts") {
        return;
    }
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/scenes/biaxial-corner.toml"
    );
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            scene,
            "crossdem@liggghts",
            "liggghts",
            "--rel",
            "1e-9",
            "--window",
            "0,0.01",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 22 "), "{text}");
    assert!(
        text.contains("`sphere8–sphere25` tangential spring parts first, at step 22"),
        "{text}"
    );
    assert!(
        text.contains("(no contact on either side at step 21)"),
        "{text}"
    );
    assert!(
        text.contains(
            "history carried over: liggghts's spring at step 22 is the other side's plus the \
             spring liggghts had when the earlier `sphere8–sphere25` contact ended (step 7"
        ),
        "{text}"
    );
    assert!(text.contains("a new finding"), "{text}");
}

/// The 27-sphere staged specimen (servo-driven walls) through diff, every step over the first
/// 0.04 s: the core under LIGGGHTS' conventions follows LIGGGHTS to round-off until step 295,
/// where they part on two spheres at once with no convention option to explain it (the
/// frictional event that moves with LIGGGHTS' neighbour skin): a new finding, which the sides'
/// own contacts trace to a tangential history LIGGGHTS carried across a separation. YADE and LIGGGHTS
/// part earlier, at step 111, on the tangential history.
#[test]
fn staged_specimen_parts_at_liggghts_step_295_unexplained() {
    if !common::have("liggghts", "diff staged crossdem@liggghts liggghts") {
        return;
    }
    let scene = staged_scene();
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[
            &scene,
            "crossdem@liggghts",
            "liggghts",
            "--rel",
            "1e-9",
            "--window",
            "0,0.04",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 295 "), "{text}");
    assert!(text.contains("`sphere20.fx` first"), "{text}");
    assert!(text.contains("a new finding"), "{text}");
    assert!(!text.contains("suggest:"), "{text}");
    // LIGGGHTS' own contacts (pair/gran/local) against the core's: the contact that starts at
    // step 295 between sphere11 and sphere20 has the same overlap on both sides and a different
    // first spring increment.
    assert!(
        text.contains("`sphere11–sphere20` tangential spring parts first, at step 295"),
        "{text}"
    );
    assert!(
        text.contains("(no contact on either side at step 294)"),
        "{text}"
    );
    // The cause: LIGGGHTS' first spring of the new contact is the core's plus the spring of the
    // pair's previous contact (last touching at step 281), turned into the new tangent plane.
    assert!(
        text.contains(
            "history carried over: liggghts's spring at step 295 is the other side's plus the \
             spring liggghts had when the earlier `sphere11–sphere20` contact ended (step 281"
        ),
        "{text}"
    );
    assert!(
        text.contains("reduced scene: not written for a staged scene"),
        "{text}"
    );
    let html = std::fs::read_to_string(dir.path().join("diff.html")).unwrap();
    assert!(
        html.contains("|Δ| sphere11–sphere20 tangential spring"),
        "the first contact's plots are in the report"
    );
    if !common::have("yade", "diff staged yade liggghts") {
        return;
    }
    let (code, text) = diff(
        &[
            &scene, "yade", "liggghts", "--rel", "1e-9", "--window", "0,0.04",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 111 "), "{text}");
    assert!(
        text.contains("suggest: tangential_history = \"project\" reproduces liggghts to"),
        "{text}"
    );
    assert!(text.contains("up to step 295"), "{text}");
    // The core under YADE's set follows YADE over the whole window.
    let (code, text) = diff(
        &[
            &scene,
            "crossdem@yade",
            "yade",
            "--rel",
            "1e-9",
            "--window",
            "0,0.04",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{text}");
}

/// LIGGGHTS' own per-contact output, read back and matched by body identity, agrees with the
/// core's contacts where the bodies agree: the oblique impact's sphere pair (overlap and
/// tangential spring every step) and the damped drop's primitive wall (overlap).
#[test]
fn liggghts_contacts_agree_with_the_cores() {
    if !common::have("liggghts", "diff contacts crossdem@liggghts liggghts") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (case, window) in [("oblique-stick", "0,0.04"), ("drop-damped", "0,0.3")] {
        let (code, text) = diff(
            &[
                case,
                "crossdem@liggghts",
                "liggghts",
                "--rel",
                "1e-9",
                "--window",
                window,
            ],
            dir.path(),
        );
        assert_eq!(code, 0, "{text}");
        assert!(
            text.contains("contacts (each side's own output): every contact within the bound"),
            "{text}"
        );
        assert!(!text.contains("(0 contact-steps"), "{text}");
    }
}

/// YADE's own interactions (the diff-mode recorder's `O.interactions`), matched by body
/// identity, agree with the core's under YADE's conventions: the oblique impact's pair and the
/// staged specimen's spheres and walls, every step.
#[test]
fn yade_interactions_agree_with_the_cores() {
    if !common::have("yade", "diff contacts crossdem@yade yade") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let staged = staged_scene();
    for (case, window) in [("oblique-stick", "0,0.04"), (staged.as_str(), "0,0.04")] {
        let (code, text) = diff(
            &[
                case,
                "crossdem@yade",
                "yade",
                "--rel",
                "1e-9",
                "--window",
                window,
            ],
            dir.path(),
        );
        assert_eq!(code, 0, "{text}");
        assert!(
            text.contains("contacts (each side's own output): every contact within the bound"),
            "{text}"
        );
        assert!(!text.contains("(0 contact-steps"), "{text}");
    }
}

/// Bad sides and oversized scenes are refused with exit 2, naming what is allowed.
#[test]
fn refusals_name_what_is_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(&["drop-damped", "crossdem", "lammps"], dir.path());
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("crossdem@yade"), "{text}");
    assert!(text.contains(":unclamped"), "{text}");
    let (code, text) = diff(&["drop-damped", "crossdem", "liggghts:clamped"], dir.path());
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("unknown side"), "{text}");
    let (code, text) = diff(&["lattice", "crossdem", "crossdem@yade"], dir.path());
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("at most 64"), "{text}");
    let (code, text) = diff(
        &[
            "drop-damped",
            "crossdem",
            "crossdem@yade",
            "--window",
            "0.5,0.1",
        ],
        dir.path(),
    );
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("--window"), "{text}");
}

fn touch_scene() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/scenes/touch-at-zero.toml"
    )
    .to_string()
}

/// The contact-detection rule at δ = 0, one contact and one step: LIGGGHTS' wall counts the
/// exactly touching ball, its pair style not the exactly touching pair. The core's default (no
/// contact at δ = 0) parts at step 0 on the ball's force, `touch_at_zero = "planes"` explains
/// it, and the core under LIGGGHTS' conventions then agrees to round-off (measured 1.5e-16).
#[test]
fn core_against_liggghts_names_the_touch_rule() {
    if !common::have("liggghts", "diff touch-at-zero crossdem liggghts") {
        return;
    }
    let scene = touch_scene();
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[&scene, "crossdem", "liggghts", "--rel", "1e-12"],
        dir.path(),
    );
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 0"), "{text}");
    assert!(text.contains("`ball.fz` first"), "{text}");
    assert!(
        text.contains("suggest: touch_at_zero = \"planes\" reproduces liggghts to"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[&scene, "crossdem@liggghts", "liggghts", "--rel", "1e-12"],
        dir.path(),
    );
    assert_eq!(code, 0, "{text}");
}

/// YADE makes both contacts at δ = 0 (the pair and the box): `touch_at_zero = "all"`, and
/// the core under YADE's conventions agrees within the bound (measured 6.4e-13 relative on the
/// box's overlap, 1.4e-16 with a `Wall`).
#[test]
fn core_against_yade_names_the_touch_rule() {
    if !common::have("yade", "diff touch-at-zero crossdem yade") {
        return;
    }
    let scene = touch_scene();
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(&[&scene, "crossdem", "yade", "--rel", "1e-12"], dir.path());
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("part at step 0"), "{text}");
    assert!(
        text.contains("suggest: touch_at_zero = \"all\" reproduces yade to"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (code, text) = diff(
        &[&scene, "crossdem@yade", "yade", "--rel", "1e-12"],
        dir.path(),
    );
    assert_eq!(code, 0, "{text}");
}
