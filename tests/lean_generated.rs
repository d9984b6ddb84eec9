//! The generated YADE script and LIGGGHTS deck contain only what the scene uses (issue 15: "model
//! only what a scene requires"). One small scene, two spheres about to collide, in four variants:
//! normal only (no dashpot), normal + dashpot, + tangential spring–slider, + rolling
//! spring–slider. For each feature the test asserts the strings the generator writes for it
//! when the scene has it and their absence (or their zero values) when it has not: both
//! directions, so that neither can pass because the generator writes nothing at all.
//!
//! Generation only: no engine runs.
//!
//! What stays in a file whose scene does not use it, and why (each pinned below, so that
//! leaving it out later is a conscious change of the committed files and their references):
//!
//! * YADE: the script's body after `# ---- from here on the script is the same for every scene
//!   ----` is one fixed text for every scene, with both material branches (ViscElMat and
//!   CohFrictMat) and the dashpot and tangential bookkeeping behind `MATERIAL_KIND`,
//!   `HAS_DAMPING` and `HAS_TANGENTIAL`; the scene part above it selects. ViscElMat needs its
//!   `cn`, `ks`, `cs` and `frictionAngle` (0 when unused; its defaults are not 0), and
//!   `Law2_ScGeom_ViscElPhys_Basic` evaluates its dashpot and shear terms with them. The
//!   recorder `PyRunner` is called every step; without a dashpot it returns at once on a step
//!   that writes no row (no walk over bodies or interactions).
//! * LIGGGHTS: every deck uses `tangential history` with `kt` and `coefficientFriction`
//!   matrices (all 0 without a tangential slot), and `gamman_abs`/`gammat_abs` matrices (all 0
//!   without a dashpot; the wall fix asks for them in any case, docs/engines.md); the
//!   hooke/stiffness model has no switch that leaves the dashpot out. `tangential no_history`
//!   would drop the per-contact shear history of a frictionless scene, but the committed decks
//!   of drop-elastic, drop-damped and stack9 (hashed into reference/*/meta.json) would change.

use crossdem::adapters::generate;
use crossdem::run::Engine;
use crossdem::scene::{self, Setup};
use std::path::Path;

/// Which slots the scene's rule carries.
#[derive(Debug, Clone, Copy)]
struct Features {
    damping: bool,
    tangential: bool,
    rolling: bool,
}

const VARIANTS: [(&str, Features); 4] = [
    (
        "normal-only",
        Features {
            damping: false,
            tangential: false,
            rolling: false,
        },
    ),
    (
        "normal-damping",
        Features {
            damping: true,
            tangential: false,
            rolling: false,
        },
    ),
    (
        "tangential",
        Features {
            damping: false,
            tangential: true,
            rolling: false,
        },
    ),
    (
        "rolling",
        Features {
            damping: false,
            tangential: true,
            rolling: true,
        },
    ),
];

/// Two equal spheres, apart at t = 0 and approaching. No plane: YADE's CohFrictMat mapping
/// takes one alphaKr per material, which cannot give k_r = k_s·R*² both to a pair (R* = r/2)
/// and to a sphere on a plane (R* = r).
fn scene(name: &str, f: Features) -> Setup {
    let damping = if f.damping {
        r#"{ model = "ratio", zeta = 0.1 }"#
    } else {
        r#"{ model = "none" }"#
    };
    let tangential = if f.tangential {
        r#"{ model = "spring", ks = 2.5e6, mu = 0.5 }"#
    } else {
        r#"{ model = "none" }"#
    };
    let rolling = if f.rolling {
        r#"{ model = "spring-slider", mu_r = 0.1 }"#
    } else {
        r#"{ model = "none" }"#
    };
    let text = format!(
        r#"version = 1
name = "lean-{name}"
gravity = [0.0, 0.0, 0.0]
[time]
dt = 1e-4
duration = 0.01
[[materials]]
name = "grain"
density = 2600.0
[[contacts]]
between = ["grain", "grain"]
normal = {{ model = "linear", kn = 1e7 }}
damping = {damping}
tangential = {tangential}
rolling = {rolling}
[[spheres]]
name = "a"
material = "grain"
radius = 0.5
position = [0.0, 0.0, 0.0]
velocity = [0.5, 0.1, 0.0]
spin = [0.0, 0.0, 1.0]
[[spheres]]
name = "b"
material = "grain"
radius = 0.5
position = [1.002, 0.0, 0.0]
[output]
every = 10
track = [{{ body = "a", fields = ["x", "vx"] }}]
"#
    );
    scene::parse(&text, Path::new("tests/lean_generated.rs")).expect("test scene")
}

/// The entry file (script.py, deck.in) of a scene's generated files.
fn main_file(setup: &Setup, engine: Engine) -> String {
    generate(setup, engine)
        .unwrap_or_else(|e| panic!("{} {}: {e}", setup.name, engine.name()))
        .main()
        .to_string()
}

/// Asserts that `text` contains `needle` exactly when `expected`.
fn has(text: &str, needle: &str, expected: bool, what: &str) {
    assert_eq!(
        text.contains(needle),
        expected,
        "{what}: {needle:?} should be {} the generated file",
        if expected { "in" } else { "absent from" }
    );
}

/// The marker after which YADE's script is the same text for every scene.
const YADE_SHARED: &str = "# ---- from here on the script is the same for every scene ----";

#[test]
fn yade_script_holds_only_the_slots_the_scene_uses() {
    let mut bodies = Vec::new();
    for (name, f) in VARIANTS {
        let script = main_file(&scene(name, f), Engine::Yade);
        let at = script
            .find(YADE_SHARED)
            .expect("the script's shared body starts at its marker");
        let (own, body) = script.split_at(at);
        bodies.push(body.to_string());
        let what = |feature: &str| format!("yade, {name}, {feature}");

        // Rolling: CohFrictMat (its moment law and rolling parameters) only with a rolling slot.
        let w = what("rolling");
        has(own, "MATERIAL_KIND = 'cohfrict'", f.rolling, &w);
        has(own, "MATERIAL_KIND = 'viscel'", !f.rolling, &w);
        for needle in [
            "CohFrictMat",
            "Law2_ScGeom6D_CohFrictPhys_CohesionMoment",
            "alphaKr=",
            "etaRoll=",
        ] {
            has(own, needle, f.rolling, &w);
        }
        for needle in ["ViscElMat", "kn=real("] {
            has(own, needle, !f.rolling, &w);
        }

        // Damping: the per-step dashpot bookkeeping and its energy column only with a dashpot.
        let w = what("damping");
        has(own, "HAS_DAMPING = True", f.damping, &w);
        has(own, "HAS_DAMPING = False", !f.damping, &w);
        has(own, "c_n = 2ζ√(m*k_n)", f.damping, &w);
        has(own, "no dashpot", !f.damping, &w);
        has(own, "'e_diss_normal'", f.damping, &w);
        if !f.rolling {
            // ViscElMat needs a cn; without a dashpot it is 0 for every material.
            has(own, "cn=real('0.0')", !f.damping, &w);
        }

        // Tangential: the shear spring's energy and its constants only with a tangential slot.
        let w = what("tangential");
        has(own, "HAS_TANGENTIAL = True", f.tangential, &w);
        has(own, "HAS_TANGENTIAL = False", !f.tangential, &w);
        has(own, "no tangential spring", !f.tangential, &w);
        has(own, "k_s = ", f.tangential, &w);
        has(own, "'e_el_tangential'", f.tangential, &w);
        has(
            own,
            "tangential dissipation is not booked",
            f.tangential,
            &w,
        );
        has(own, "frictionAngle=real('0.0')", !f.tangential, &w);
        if !f.rolling {
            has(own, "ks=real('0.0')", !f.tangential, &w);
        }
        // The rolling spring's energy is never in the YADE trace.
        has(own, "e_el_rolling", false, &what("rolling energy"));
    }
    // The shared body is one text, and what it runs per scene is selected by the constants
    // above: the recorder walks the interactions on a step without a row only for a dashpot.
    for b in &bodies {
        assert_eq!(b, &bodies[0], "the script body differs between scenes");
    }
    for gate in [
        "if MATERIAL_KIND == 'viscel':",
        "    if not HAS_DAMPING and n % EVERY != 0 and n != NSTEPS:\n        return\n",
        "        if HAS_TANGENTIAL and i.phys.ks > 0:",
        "        if HAS_DAMPING:",
    ] {
        has(&bodies[0], gate, true, "yade body gate");
    }
}

/// The values of a `fix … property/global NAME peratomtypepair N` matrix of a deck.
fn matrix(deck: &str, name: &str) -> Vec<f64> {
    let head = format!("all property/global {name} peratomtypepair ");
    let start = deck
        .find(&head)
        .unwrap_or_else(|| panic!("no {name} matrix in the deck"));
    let mut values = Vec::new();
    let mut lines = deck[start + head.len()..].lines();
    let mut line = lines.next().expect("matrix line");
    let n: usize = line
        .split_whitespace()
        .next()
        .and_then(|t| t.parse().ok())
        .expect("matrix size");
    while line.trim_end().ends_with('&') {
        line = lines.next().expect("continuation line");
        for t in line.split_whitespace().filter(|t| *t != "&") {
            values.push(t.parse::<f64>().expect("matrix value"));
        }
    }
    assert_eq!(values.len(), n * n, "{name}: an {n} × {n} matrix");
    values
}

#[test]
fn liggghts_deck_holds_only_the_slots_the_scene_uses() {
    for (name, f) in VARIANTS {
        let deck = main_file(&scene(name, f), Engine::Liggghts);
        let what = |feature: &str| format!("liggghts, {name}, {feature}");
        let nonzero = |m: &str| matrix(&deck, m).iter().any(|&x| x != 0.0);

        // Rolling: the epsd2 model and its coefficient only with a rolling slot.
        let w = what("rolling");
        has(&deck, "rolling_friction epsd2", f.rolling, &w);
        has(&deck, "rolling_friction off", !f.rolling, &w);
        has(&deck, "coefficientRollingFriction", f.rolling, &w);
        has(&deck, "no rolling resistance", !f.rolling, &w);
        if f.rolling {
            assert!(nonzero("coefficientRollingFriction"), "{w}");
        }

        // Damping: c_n = 0 in every type pair without a dashpot (hooke/stiffness has no switch
        // that leaves the dashpot out, and the wall fix asks for the matrix).
        let w = what("damping");
        assert_eq!(nonzero("gamman_abs"), f.damping, "{w}: gamman_abs");
        assert!(!nonzero("gammat_abs"), "{w}: no tangential dashpot");
        has(&deck, "c_n = 2ζ√(m*·k_n) = ", f.damping, &w);
        has(&deck, "no dashpot", !f.damping, &w);
        has(&deck, "tangential_damping off", true, &w);
        has(&deck, "e_diss_normal", f.damping, &w);

        // Tangential: spring and friction coefficient 0 without a tangential slot; the
        // (history) model itself is the same in every deck (the module docs say why).
        let w = what("tangential");
        assert_eq!(nonzero("kt"), f.tangential, "{w}: kt");
        assert_eq!(nonzero("coefficientFriction"), f.tangential, "{w}: μ");
        has(&deck, "no tangential spring", !f.tangential, &w);
        has(&deck, "k_t = ", f.tangential, &w);
        has(&deck, "e_el_tangential", f.tangential, &w);
        has(&deck, "tangential history", true, &w);

        // The trace: only the slots present are named as missing from it.
        let any = f.damping || f.tangential || f.rolling;
        has(
            &deck,
            "# Not in the LIGGGHTS trace:",
            any,
            &what("omitted columns"),
        );
        has(
            &deck,
            "does not integrate dashpot or slider work",
            any,
            &what("declared"),
        );
    }
}
