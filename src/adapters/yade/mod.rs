//! YADE adapter: scene → Python script → Debian's YADE run as a module → trace.
//!
//! `yade -x` always opens a TCP prompt and an XML-RPC server, so the harness never uses the
//! launcher to run: it reads the launcher only to learn which interpreter and which module
//! directory belong to each precision build, then runs that interpreter on the generated script
//! with `PYTHONPATH` set (docs/engines.md#1-running-the-engines). No socket is opened
//! (tests/yade.rs checks it).

use super::quote::{csv_field, python_comment, python_str, shell_word};
use super::{capture, ContactLog, Provenance, WorkDir};
use super::{
    engine_error, failure_text, num, process, run_error, AdapterOptions, ExternalRun, Generated,
};
use crate::contact::{ContactRule, Damping};
use crate::error::{Error, Result};
use crate::scene::{
    Conventions, Field, HistoryAtStep0, HistoryUpdate, MindlinSpring, RollingHistory, Setup,
    TouchAtZero, WallRollingSpin, WallTorqueArm,
};
use crate::trace::Trace;
use std::path::{Path, PathBuf};

mod hertz;

pub const ENGINE: &str = "yade";

const PRELUDE: &str = include_str!("prelude.py");
const BODY: &str = include_str!("body.py");
const BODY_STAGED: &str = include_str!("body_staged.py");
/// Where `body_staged.py`'s definitions end and its run begins.
const STAGED_RUN: &str = "\nbegin()\nO.run(";
/// A staged script whose stages change a rule's friction (`stages[].contacts`), put between the
/// body's definitions and its run: each stage start sets the materials' friction angles (what
/// the Ip2 gives the contacts made from then on) and every existing interaction's
/// `tangensOfFrictionAngle` (what the Law2 caps its shear force at on the next step; ViscElPhys
/// keeps it from FrictPhys), as the core's `set_friction`. `STAGE_FRICTION` has one entry more
/// than `STAGES`: the rules' own values, which the core restores after the last stage too.
const STAGED_FRICTION: &str = r#"
# ---- per-stage friction (stages[].contacts) ----
material_of_id = {m: k for k, m in enumerate(material_ids)}
body_material = {b.id: material_of_id[b.material.id] for b in O.bodies}
geometry_begin = begin


def begin():
    geometry_begin()
    f = STAGE_FRICTION[min(state['stage'], len(STAGES))]
    for k, angle in enumerate(f['angles']):
        O.materials[material_ids[k]].frictionAngle = angle
    for i in O.interactions:
        if i.isReal:
            mu = f['mu'].get((body_material[i.id1], body_material[i.id2]))
            if mu is not None:
                i.phys.tangensOfFrictionAngle = mu

"#;
/// A staged script's tracked fields (what `crossdem diff` asks), put between the body's
/// definitions and its run: each row gets them after the time, where the core's trace has them.
/// The state is the one `measures()` reads: x_n, the synchronous v_n and ω_n, the contact force.
const STAGED_TRACK: &str = r#"
# ---- tracked spheres (crossdem diff): position, synchronous velocity and spin, contact force
# after the time in each row, in the core's column order ----
specimen_row = row


def row(mean_speed, coordination, ek, er):
    specimen_row(mean_speed, coordination, ek, er)
    half = DT / 2
    cells = []
    for index, fields in TRACK:
        bid = spheres[index]
        s = O.bodies[bid].state
        f = O.forces.f(bid, sync=True)
        v = s.vel + (f / s.mass + GRAVITY) * half
        w = s.angVel + O.forces.t(bid, sync=True) / s.inertia[0] * half
        for name in fields:
            k = 'xyz'.index(name[-1])
            if len(name) == 1:
                cells.append(s.pos[k])
            elif name[0] == 'v':
                cells.append(v[k])
            elif name[0] == 'w':
                cells.append(w[k])
            else:
                cells.append(f[k])
    rows[-1][1:1] = cells

"#;

/// YADE's floating-point builds, all shipped by Debian's libyade.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Precision {
    #[default]
    Double,
    /// long double, 18 digits.
    Long,
    /// __float128, 33 digits.
    Float128,
    /// MPFR with 150 decimal digits.
    Mpfr150,
}

impl Precision {
    pub fn build(self) -> &'static str {
        match self {
            Precision::Double => "yade-double",
            Precision::Long => "yade-longdouble",
            Precision::Float128 => "yade-float128",
            Precision::Mpfr150 => "yade-mpfr150",
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Precision::Double => "double",
            Precision::Long => "long",
            Precision::Float128 => "float128",
            Precision::Mpfr150 => "mpfr150",
        }
    }
}

/// Where a YADE build lives.
#[derive(Debug, Clone, PartialEq)]
pub struct Installation {
    pub python: PathBuf,
    pub module_dir: PathBuf,
    pub precision: Precision,
    /// How it was found (for `crossdem doctor`).
    pub found_by: String,
}

impl Installation {
    pub fn env(&self) -> Vec<(String, String)> {
        vec![
            // YADE's OpenMP threads spin while idle: with two of them on two cores stack9 took
            // 212 s instead of 3 s. The results do not depend on it.
            ("OMP_NUM_THREADS".into(), "1".into()),
            ("PYTHONPATH".into(), self.module_dir.display().to_string()),
        ]
    }
}

/// Finds the interpreter and module directory of a YADE build.
///
/// `opts.yade_python` / `opts.yade_modules` override both (tests point them at a missing
/// interpreter to simulate a machine without YADE). Otherwise the Debian launcher
/// `/usr/bin/<build>` is read: its shebang names the interpreter that has YADE's dependencies
/// (not the first `python3` on PATH, which may lack them), and its `sys.path.insert` line the
/// module directory. Both are checked to exist.
pub fn locate(
    precision: Precision,
    opts: &AdapterOptions,
) -> std::result::Result<Installation, String> {
    if let Some(py) = &opts.yade_python {
        let inst = Installation {
            python: py.clone(),
            module_dir: opts.yade_modules.clone().unwrap_or_default(),
            precision,
            found_by: "given (CROSSDEM_YADE_PYTHON / CROSSDEM_YADE_MODULES)".into(),
        };
        if !inst.python.exists() {
            return Err(format!(
                "interpreter {} (given by CROSSDEM_YADE_PYTHON) does not exist",
                inst.python.display()
            ));
        }
        return Ok(inst);
    }
    let launcher = Path::new("/usr/bin").join(precision.build());
    let text = std::fs::read_to_string(&launcher).map_err(|e| {
        format!(
            "{} not readable ({e}): is Debian's yade installed? (apt-get install yade)",
            launcher.display()
        )
    })?;
    let python = text
        .lines()
        .next()
        .and_then(|l| l.strip_prefix("#!"))
        .map(|l| PathBuf::from(l.split_whitespace().next().unwrap_or("")))
        .ok_or_else(|| format!("{} has no #! interpreter line", launcher.display()))?;
    let module_dir = text
        .lines()
        .find_map(|l| {
            let l = l.trim();
            let rest = l.strip_prefix("sys.path.insert(1,")?;
            let q = rest.trim().trim_end_matches(')').trim();
            Some(PathBuf::from(q.trim_matches(|c| c == '\'' || c == '"')))
        })
        .ok_or_else(|| format!("{} has no sys.path.insert line", launcher.display()))?;
    if !python.exists() {
        return Err(format!(
            "interpreter {} named by {} does not exist",
            python.display(),
            launcher.display()
        ));
    }
    if !module_dir.join("yade").join("__init__.py").exists() {
        return Err(format!(
            "module directory {} named by {} has no yade/__init__.py",
            module_dir.display(),
            launcher.display()
        ));
    }
    Ok(Installation {
        python,
        module_dir,
        precision,
        found_by: format!("read from {}", launcher.display()),
    })
}

/// YADE's version string, asked from the build itself (about a second: the import).
pub fn version(inst: &Installation) -> std::result::Result<String, String> {
    let dir = WorkDir::new(ENGINE, "version", false).map_err(|e| e.to_string())?;
    let probe = "import yade.config as c\nprint('VERSION', c.version)\n";
    crate::trace::write_atomic(&dir.path().join("version.py"), probe.as_bytes())
        .map_err(|e| e.to_string())?;
    let timeout = std::time::Duration::from_secs(120);
    let inv = launched(inst, inst.env(), dir.path(), "version.py", vec![], timeout)
        .map_err(|e| e.to_string())?;
    let done = process::run(&inv).map_err(|f| failure_text(&f.failure))?;
    done.stdout
        .lines()
        .find_map(|l| l.strip_prefix("VERSION "))
        .map(|v| v.trim().to_string())
        .ok_or_else(|| "no version printed".into())
}

/// Per-material values whose series combination 1/k = 1/k_a + 1/k_b gives every rule's value,
/// or why none exist. `pairs` are (material a, material b, value) for the pairs that can form.
fn series_values(
    n: usize,
    pairs: &[(usize, usize, f64)],
    what: &str,
    names: &[String],
) -> std::result::Result<Vec<f64>, String> {
    if pairs.iter().all(|p| p.2 == 0.0) {
        return Ok(vec![0.0; n]);
    }
    if let Some(p) = pairs.iter().find(|p| p.2 == 0.0) {
        return Err(format!(
            "{what} is 0 between `{}` and `{}` but not everywhere; YADE's ViscElMat treats a \
             zero material value as absent, so mixed zero and non-zero {what} cannot be mapped",
            names[p.0], names[p.1]
        ));
    }
    // y = 1/x per material: y_a + y_b = 1/k_ab. Self pairs fix y directly; the rest propagate.
    let mut y: Vec<Option<f64>> = vec![None; n];
    for &(a, b, k) in pairs {
        if a == b {
            y[a] = Some(0.5 / k);
        }
    }
    loop {
        let mut changed = false;
        for &(a, b, k) in pairs {
            match (y[a], y[b]) {
                (Some(ya), None) => {
                    y[b] = Some(1.0 / k - ya);
                    changed = true;
                }
                (None, Some(yb)) => {
                    y[a] = Some(1.0 / k - yb);
                    changed = true;
                }
                _ => {}
            }
        }
        if !changed {
            // An unconstrained component (no self pair): split its first pair evenly.
            match pairs.iter().find(|p| y[p.0].is_none()) {
                Some(&(a, b, k)) => {
                    y[a] = Some(0.5 / k);
                    if b != a {
                        y[b] = Some(0.5 / k);
                    }
                }
                None => break,
            }
        }
    }
    for &(a, b, k) in pairs {
        let (ya, yb) = (y[a].unwrap_or(0.0), y[b].unwrap_or(0.0));
        if ya <= 0.0 || yb <= 0.0 || ((ya + yb) * k - 1.0).abs() > 1e-12 {
            return Err(format!(
                "YADE combines material {what} in series (1/k = 1/k_a + 1/k_b) and no per-material \
                 values reproduce this scene's rules (conflict at `{}`–`{}`)",
                names[a], names[b]
            ));
        }
    }
    Ok(y.into_iter().map(|v| v.map_or(0.0, |v| 1.0 / v)).collect())
}

/// Per-material values combined by the minimum (YADE's friction angle and rolling cap), or
/// why none exist. A material no rule gives a value to gets 0.
///
/// Each material takes the largest value of its pairs: any solution has v_a ≥ x_ab for all of
/// a's pairs, and where min(v_a, v_b) = x_ab the smaller of the two is then exactly x_ab, so
/// this choice is a solution whenever one exists (a frictionless wall next to frictional
/// spheres: the wall gets 0, the spheres their own angle).
fn min_values(
    n: usize,
    pairs: &[(usize, usize, f64)],
    what: &str,
    names: &[String],
) -> std::result::Result<Vec<f64>, String> {
    let mut v = vec![f64::NEG_INFINITY; n];
    for &(a, b, x) in pairs {
        v[a] = v[a].max(x);
        v[b] = v[b].max(x);
    }
    for &(a, b, x) in pairs {
        if v[a].min(v[b]) != x {
            return Err(format!(
                "YADE takes the smaller {what} of two materials; no per-material values give \
                 {x} between `{}` and `{}`",
                names[a], names[b]
            ));
        }
    }
    Ok(v.into_iter()
        .map(|x| if x.is_finite() { x } else { 0.0 })
        .collect())
}

/// The double whose tangent is μ exactly, where one exists next to atan(μ): YADE's cap is
/// tan(frictionAngle)·f_n, and atan(0.5) gives back 0.49999999999999994.
fn exact_angle(mu: f64) -> f64 {
    let phi = mu.atan();
    [phi, phi.next_up(), phi.next_down()]
        .into_iter()
        .find(|p| p.tan() == mu)
        .unwrap_or(phi)
}

/// CohFrictMat's per-material young, poisson, alphaKr and etaRoll.
struct CohFrictValues {
    young: Vec<f64>,
    poisson: Vec<f64>,
    alpha_kr: Vec<f64>,
    eta_roll: Vec<f64>,
}

/// Solves CohFrictMat's per-material values for a scene with rolling resistance.
///
/// `Ip2_CohFrictMat_CohFrictMat_CohFrictPhys` with `ScGeom6D` radii D_a, D_b (both the sphere
/// radius on a `Box`) gives k_n = H(E_a·D_a, E_b·D_b), k_s = H(E_a·D_a·ν_a, E_b·D_b·ν_b),
/// k_r = D_a·D_b·k_s·H(α_a, α_b) and the rolling cap min(η_a·D_a, η_b·D_b)·|f_n|, H the
/// harmonic mean 2xy/(x+y) = 2·(x in series with y). With every sphere of one radius r the
/// series solution of the ViscEl path carries over: E = x/(2r) for the k_n series values x,
/// ν from the k_s ones, α from k_r/(r²·k_s) and η = μ_r·R*/r.
fn cohfrict_values(
    setup: &Setup,
    declared: &mut Vec<String>,
    pairs: &[(usize, usize, ContactRule, Option<f64>, bool)],
    kn: &[f64],
    ks: &[f64],
    names: &[String],
) -> Result<CohFrictValues> {
    let r = setup.spheres.first().map_or(1.0, |s| s.radius);
    if setup.spheres.iter().any(|s| s.radius != r) {
        return Err(unsupported(
            setup,
            "rolling resistance between spheres of different radii: CohFrictMat's per-material \
             young, alphaKr and etaRoll cannot give k_n, k_r = k_s·R*² and the cap μ_r·R*·f_n \
             of every pair (they depend on the pair's radii); \
             docs/engines.md#5-what-cannot-be-made-identical",
        ));
    }
    if !setup.planes.is_empty() && setup.conventions.wall_torque_arm == WallTorqueArm::RMinusDelta {
        return Err(unsupported(
            setup,
            "rolling resistance needs Box planes in YADE (this build has no \
             Ig2_Wall_Sphere_ScGeom6D), whose torque arm is R − δ/2; the scene asks for R − δ \
             (set conventions.wall_torque_arm = \"r-minus-half-delta\")",
        ));
    }
    let nm = kn.len();
    let young: Vec<f64> = kn.iter().map(|x| x / (2.0 * r)).collect();
    let poisson: Vec<f64> = (0..nm)
        .map(|i| if kn[i] > 0.0 { ks[i] / kn[i] } else { 0.0 })
        .collect();
    let roll = |f: &dyn Fn(&ContactRule, f64, f64) -> f64| -> Vec<(usize, usize, f64)> {
        pairs
            .iter()
            .map(|(a, b, rule, _, wall)| {
                let r_star = if *wall { r } else { 0.5 * r };
                let ks = rule.tangential.map_or(0.0, |t| t.ks);
                (*a, *b, f(rule, r_star, ks))
            })
            .collect()
    };
    // LIGGGHTS' wall spin factor (R − δ/2)/(R − δ): YADE's rolling spring sees ω, so a stiffer
    // alphaKr stands in for it, exact while the overlap stays at its static value δs.
    let mut wall_factor = 1.0;
    let wall_rolling = pairs.iter().any(|p| p.4 && p.2.rolling.is_some());
    if wall_rolling && setup.conventions.wall_rolling_spin == WallRollingSpin::OmegaArmRatio {
        let m = setup.spheres[0].mass;
        let g = setup
            .planes
            .iter()
            .map(|p| -setup.gravity.dot(&p.normal))
            .fold(f64::NAN, f64::max);
        let kn_wall = pairs.iter().find(|p| p.4).map_or(0.0, |p| p.2.kn);
        if g.is_nan()
            || g <= 0.0
            || setup.spheres.iter().any(|s| s.mass != m)
            || setup.planes.len() != 1
        {
            return Err(unsupported(
                setup,
                "the scene feeds a plane's rolling spring ω·(R − δ/2)/(R − δ) (LIGGGHTS' wall \
                 spin); YADE's sees ω, and a constant alphaKr can stand in for the factor only \
                 at the static overlap of equal spheres on one plane under gravity",
            ));
        }
        let ds = m * g / kn_wall;
        wall_factor = (r - 0.5 * ds) / (r - ds);
        declared.push(format!(
            "the scene feeds a plane's rolling spring ω·(R − δ/2)/(R − δ) (LIGGGHTS' wall spin); \
             YADE's sees ω, so its sphere–plane alphaKr is (R − δs/2)/(R − δs) = {} at the \
             static overlap δs = m·g/k_n = {} m: exact while δ = δs, off by (δ − δs)/(2R) \
             relative in k_r otherwise",
            num(wall_factor),
            num(ds)
        ));
    }
    // α = k_r/(r²·k_s); H(α_a, α_b) = 2·series, so the series values are halved.
    let alpha_targets: Vec<(usize, usize, f64)> = roll(&|rule, r_star, ks| match rule.rolling {
        None => 0.0,
        Some(ro) => ro
            .kr
            .map_or(r_star * r_star / (r * r), |kr| kr / (r * r * ks)),
    })
    .into_iter()
    .zip(pairs)
    .map(|((a, b, x), p)| (a, b, if p.4 { x * wall_factor } else { x }))
    .collect();
    let alpha_kr: Vec<f64> = series_values(nm, &alpha_targets, "alphaKr", names)
        .map_err(|e| unsupported(setup, e))?
        .into_iter()
        .map(|x| 0.5 * x)
        .collect();
    let eta_targets: Vec<(usize, usize, f64)> = roll(&|rule, r_star, _| {
        rule.rolling
            .map_or(f64::INFINITY, |ro| ro.mu_r * r_star / r)
    })
    .into_iter()
    .filter(|p| p.2.is_finite())
    .collect();
    let eta_roll =
        min_values(nm, &eta_targets, "etaRoll", names).map_err(|e| unsupported(setup, e))?;
    Ok(CohFrictValues {
        young,
        poisson,
        alpha_kr,
        eta_roll,
    })
}

/// Parameters of one material in the generated script.
struct MaterialValues {
    kn: f64,
    cn: f64,
    ks: f64,
    cs: f64,
    friction_angle: f64,
}

fn unsupported(setup: &Setup, why: impl Into<String>) -> Error {
    Error::Unsupported {
        engine: ENGINE.into(),
        case: setup.name.clone(),
        why: why.into(),
    }
}

/// The pairs of materials that can touch ([`Setup::material_pairs`]), each with its rule and,
/// where every sphere of both materials has one mass, its reduced mass (YADE's dashpot mapping
/// needs one), in material order with a material's planes after its sphere pairs.
fn touching_pairs(setup: &Setup) -> Vec<TouchingPair> {
    let uniform = |m: usize| -> Option<f64> {
        let mut masses = setup
            .spheres
            .iter()
            .filter(|s| s.material == m)
            .map(|s| s.mass);
        let first = masses.next()?;
        masses.all(|x| x == first).then_some(first)
    };
    let mut pairs = setup.material_pairs();
    pairs.sort_by_key(|p| p.a);
    pairs
        .into_iter()
        .filter_map(|p| {
            let r = *setup.rule(p.a, p.b)?;
            let m_eff = match p.plane {
                Some(_) => uniform(p.a),
                None => uniform(p.a).zip(uniform(p.b)).map(|(x, y)| x * y / (x + y)),
            };
            Some((p.a, p.b, r, m_eff, p.plane.is_some()))
        })
        .collect()
}

fn axis_of(n: &nalgebra::Vector3<f64>) -> Option<(usize, i32)> {
    (0..3).find_map(|k| {
        let others_zero = (0..3).all(|j| j == k || n[j] == 0.0);
        if others_zero && n[k].abs() == 1.0 {
            Some((k, n[k].signum() as i32))
        } else {
            None
        }
    })
}

/// YADE's conventions for the generated script: the tangential and rolling histories rotated
/// with the contact frame (`ScGeom::rotate`, `ScGeom6D`), the wall arm of the plane kind the
/// scene's `wall_torque_arm` selects (`Box` R − δ/2, `Wall` R − δ), history stored from the
/// first step, the Mindlin shear force as the history (incremental), the scene's wall rolling
/// spin (ω exactly; LIGGGHTS' factor through alphaKr, exact at the static overlap), and δ = 0
/// a contact for pairs and walls (the interaction is made at δ = 0; measured).
pub fn conventions(scene: Conventions) -> Conventions {
    Conventions {
        tangential_history: HistoryUpdate::Rotate,
        wall_torque_arm: scene.wall_torque_arm,
        history_at_step0: HistoryAtStep0::Store,
        rolling_history: RollingHistory::AsTangential,
        // Omega exactly; the LIGGGHTS factor through alphaKr (declared, exact at δ = δs).
        wall_rolling_spin: scene.wall_rolling_spin,
        mindlin_spring: MindlinSpring::Incremental,
        touch_at_zero: TouchAtZero::All,
    }
}

/// `crossdem diff`'s interaction recorder: every real interaction at every iteration, after
/// the forces of t_n (a PyRunner just before the integrator, as the trace's recorder), written
/// as `step,A,B,δ,Fn,Fs` lines (`…,Fs,Mb` under CohFrictMat, with the bending moment) with the bodies as `sN` (sphere N) or `pN` (plane N) and one
/// `step,end` line closing each iteration, so that a cut file is seen as cut. Only a diff-mode
/// script has it ([`generate_for`]).
const CONTACT_RECORDER: &str = r#"
# ---- crossdem diff: every real interaction at every iteration, after the forces of t_n:
# the bodies (sN sphere, pN plane), penetrationDepth, normalForce and shearForce (on id2),
# and CohFrictPhys' moment_bending (on id2) where the law has it ----
sphere_of = dict((bid, k) for k, bid in enumerate(spheres))
plane_of = dict((pid, k) for k, pid in enumerate(planes))
contact_rows = []


def record_contacts():
    n = str(O.iter)
    for i in O.interactions:
        if not i.isReal:
            continue
        ends = ['s%d' % sphere_of[b] if b in sphere_of else 'p%d' % plane_of[b]
                for b in (i.id1, i.id2)]
        fn = i.phys.normalForce
        fs = i.phys.shearForce
        cells = [i.geom.penetrationDepth, fn[0], fn[1], fn[2], fs[0], fs[1], fs[2]]
        if hasattr(i.phys, 'moment_bending'):
            cells += list(i.phys.moment_bending)
        contact_rows.append(','.join([n] + ends + [text(x) for x in cells]))
    contact_rows.append(n + ',end')


O.engines = O.engines[:-1] + [PyRunner(command='record_contacts()', iterPeriod=1,
                                       initRun=True)] + O.engines[-1:]
"#;

/// Where a script's run starts (both bodies).
const RUN_LINE: &str = "\nO.run(NSTEPS + 1, True)";

/// Written after everything else: the interactions the recorder kept.
const CONTACT_WRITER: &str = r#"
with open('contacts.csv.part', 'w') as fh:
    for line in contact_rows:
        fh.write(line + '\n')
os.replace('contacts.csv.part', 'contacts.csv')
"#;

/// The interactions file of a diff-mode run.
pub const CONTACTS: &str = "contacts.csv";

/// `run --vtk`'s particle recorder: on each trace row, every sphere's radius, position x_n and
/// synchronous velocity and spin (the trace's own v_n = v_{n−1/2} + a_n·dt/2), as
/// `step,k,r,x,y,z,vx,vy,vz,wx,wy,wz` lines with k the scene's sphere index, and one `step,end`
/// line closing each row, so that a cut file is seen as cut. Written as the run goes (a
/// 6,750-sphere specimen's frames would not fit in memory), under a `.part` name until the run
/// is over. Put before the run; [`PARTICLE_HOOK`] or [`PARTICLE_HOOK_STAGED`] calls it.
const PARTICLE_RECORDER: &str = r#"
# ---- crossdem run --vtk: every sphere on each trace row: radius, position, synchronous
# velocity and spin, by the scene's sphere index ----
particle_file = open('particles.csv.part', 'w')


def record_particles():
    n = str(O.iter)
    half = DT / 2
    for k, bid in enumerate(spheres):
        b = O.bodies[bid]
        s = b.state
        if b.dynamic:
            v = s.vel + (O.forces.f(bid, sync=True) / s.mass + GRAVITY) * half
            w = s.angVel + O.forces.t(bid, sync=True) / s.inertia[0] * half
        else:
            v, w = s.vel, s.angVel
        cells = [b.shape.radius, s.pos[0], s.pos[1], s.pos[2], v[0], v[1], v[2], w[0], w[1], w[2]]
        particle_file.write(','.join([n, str(k)] + [text(x) for x in cells]) + '\n')
    particle_file.write(n + ',end\n')
"#;

/// The plain body's rows are appended by `record()`, which returns early on most steps: the
/// particles follow a row only where one was appended.
const PARTICLE_HOOK: &str = r#"
trace_record = record


def record():
    before = len(rows)
    trace_record()
    if len(rows) > before:
        record_particles()

"#;

/// The staged body writes a row in `row()`, and only there.
const PARTICLE_HOOK_STAGED: &str = r#"
particle_row = row


def row(*measured):
    particle_row(*measured)
    record_particles()

"#;

/// Written after everything else: the particle file closed and given its name.
const PARTICLE_WRITER: &str = r#"
particle_file.close()
os.replace('particles.csv.part', 'particles.csv')
"#;

/// The particle file of a `run --vtk` run.
pub const PARTICLES: &str = "particles.csv";

/// The script and packing for a scene, or why YADE cannot run it exactly.
pub fn generate(setup: &Setup) -> Result<Generated> {
    generate_for(setup, &AdapterOptions::default())
}

/// [`generate`], with the interaction recorder (`opts.contacts`, `crossdem diff`) and the
/// particle recorder (`opts.particles`, `run --vtk`) added as asked: a normal run's script is
/// the same file without them.
pub fn generate_for(setup: &Setup, opts: &AdapterOptions) -> Result<Generated> {
    let mut g = generate_plain(setup)?;
    if opts.particles {
        let script = &mut g.files[0].1;
        let (at, hook) = if setup.stages.is_empty() {
            let at = script
                .rfind(RUN_LINE)
                .expect("both script bodies start their run with O.run(NSTEPS + 1, True)");
            (at, PARTICLE_HOOK)
        } else {
            let at = script
                .rfind(STAGED_RUN)
                .expect("body_staged.py starts its run with begin()");
            (at, PARTICLE_HOOK_STAGED)
        };
        script.insert_str(at, &format!("{PARTICLE_RECORDER}{hook}"));
        script.push_str(PARTICLE_WRITER);
    }
    if opts.contacts {
        let script = &mut g.files[0].1;
        let at = script
            .rfind(RUN_LINE)
            .expect("both script bodies start their run with O.run(NSTEPS + 1, True)");
        script.insert_str(at, CONTACT_RECORDER);
        script.push_str(CONTACT_WRITER);
        if hertz::any(setup) {
            hertz::contact_recorder(script);
        }
    }
    Ok(g)
}

fn generate_plain(setup: &Setup) -> Result<Generated> {
    let plan = plan(setup)?;
    let script = render(&plan);
    Ok(Generated {
        files: vec![
            ("script.py".into(), script),
            ("packing.csv".into(), plan.packing),
        ],
        declared: plan.declared,
        columns: plan.trace_columns,
    })
}

/// A pair of materials that can touch: (a, b, rule, reduced mass if uniform, sphere–plane).
type TouchingPair = (usize, usize, ContactRule, Option<f64>, bool);

/// Everything the script says, decided before any of it is written.
struct Plan<'a> {
    setup: &'a Setup,
    names: Vec<String>,
    staged: bool,
    pairs: Vec<TouchingPair>,
    /// A rolling spring anywhere: every material maps onto CohFrictMat.
    rolling: bool,
    mats: Vec<MaterialValues>,
    cohfrict: Option<CohFrictValues>,
    /// The Hertz rules' values: the script runs YADE's Mindlin law.
    mindlin: Option<hertz::Mindlin>,
    has_damping: bool,
    has_tangential: bool,
    declared: Vec<String>,
    /// packing.csv: every sphere with its half-step velocities.
    packing: String,
    energy: Vec<String>,
    trace_columns: Vec<(String, String)>,
    /// `name [unit]` of each trace column, the script's header.
    columns: Vec<String>,
    /// "box" or "wall": the YADE body the planes become.
    plane_kind: &'static str,
    /// `STAGE_FRICTION` for the staged script, when a stage changes a rule's friction.
    stage_friction: Option<String>,
    centre: nalgebra::Vector3<f64>,
    box_half: f64,
}

/// A rolling spring exists in YADE only in CohFrictMat's law
/// (docs/engines.md#4-rolling-resistance-iwashitaoda-spring-and-slider), so a scene with
/// rolling resistance on any pair that can touch maps every material onto CohFrictMat, whose
/// interactions then all carry `moment_bending`.
fn maps_to_cohfrict(setup: &Setup) -> bool {
    touching_pairs(setup).iter().any(|p| p.2.rolling.is_some())
}

fn plan(setup: &Setup) -> Result<Plan<'_>> {
    let names: Vec<String> = setup.materials.iter().map(|m| m.name.clone()).collect();
    let staged = !setup.stages.is_empty();
    let pairs = touching_pairs(setup);
    if staged {
        check_staged(setup, &names, &pairs)?;
    }
    let rolling = maps_to_cohfrict(setup);
    let mut declared = Vec::new();
    let mindlin = if hertz::any(setup) {
        Some(hertz::plan(setup, &names, &pairs, &mut declared)?)
    } else {
        declared = check_pairs(setup, &names, &pairs, rolling)?;
        None
    };
    for p in &setup.planes {
        if axis_of(&p.normal).is_none() {
            return Err(unsupported(
                setup,
                format!(
                    "plane `{}` is not axis-aligned; the generator maps planes onto YADE Wall or \
                     Box bodies, which are",
                    p.name
                ),
            ));
        }
    }
    declared.extend(super::touch_at_zero_declared(
        setup,
        conventions(setup.conventions).touch_at_zero,
    ));
    let (mats, cohfrict, mindlin) = match mindlin {
        Some((m, mats)) => (mats, None, Some(m)),
        None => {
            let (mats, c) = material_values(setup, &mut declared, &pairs, &names, rolling)?;
            (mats, c, None)
        }
    };
    let has_damping = pairs.iter().any(|p| p.2.damping != Damping::None);
    let has_tangential = pairs.iter().any(|p| p.2.tangential.is_some());
    let packing = half_step_packing(setup)?;
    let (energy, trace_columns) = trace_layout(setup, &mut declared, staged, has_tangential);
    let columns: Vec<String> = trace_columns
        .iter()
        .map(|(n, u)| format!("{n} [{u}]"))
        .collect();

    // Planes: Box bodies (arm R − δ/2) or Wall bodies (arm R − δ), as the convention asks; a
    // staged specimen's walls are frictionless Walls (the arm never acts). A Hertz scene with
    // frictionless planes gets Walls too: a Box's δ comes from its centre, BOX_HALF away, and
    // carries that coordinate's round-off (measured 2e-16 m of δ = 5e-5 m on chung-ooi-2, 7e-12
    // of the force), a Wall's from its own plane.
    let frictionless_planes = pairs.iter().all(|p| !p.4 || p.2.tangential.is_none());
    let plane_kind = match setup.conventions.wall_torque_arm {
        _ if staged => "wall",
        _ if mindlin.is_some() && frictionless_planes => "wall",
        WallTorqueArm::RMinusHalfDelta => "box",
        WallTorqueArm::RMinusDelta => "wall",
    };
    let stage_friction = if staged && setup.staged_parameters() {
        Some(stage_friction_constants(setup, &names, &pairs)?)
    } else {
        None
    };
    let (mut lo, mut hi) = (
        nalgebra::Vector3::repeat(f64::INFINITY),
        nalgebra::Vector3::repeat(f64::NEG_INFINITY),
    );
    for s in &setup.spheres {
        lo = lo.inf(&s.position);
        hi = hi.sup(&s.position);
    }
    for p in &setup.planes {
        lo = lo.inf(&p.point);
        hi = hi.sup(&p.point);
    }
    Ok(Plan {
        setup,
        names,
        staged,
        pairs,
        rolling,
        mats,
        cohfrict,
        mindlin,
        has_damping,
        has_tangential,
        declared,
        packing,
        energy,
        trace_columns,
        columns,
        plane_kind,
        stage_friction,
        centre: (lo + hi) * 0.5,
        box_half: ((hi - lo).max() + 1.0) * 2.0,
    })
}

/// `STAGE_FRICTION`: per stage, and once more for after the last, each material's friction
/// angle (the Ip2 takes the smaller of two, so they are solved per stage as the scene's are)
/// and each material pair's μ, both orders, for the interactions that exist.
fn stage_friction_constants(
    setup: &Setup,
    names: &[String],
    pairs: &[TouchingPair],
) -> Result<String> {
    use std::fmt::Write as _;
    let mut s = String::from("STAGE_FRICTION = [  # per stage, then after the last\n");
    for k in 0..=setup.stages.len() {
        let mu = setup.stage_friction(k);
        let of = |a: usize, b: usize| setup.rule_index[a][b].and_then(|r| mu[r]);
        let list: Vec<(usize, usize, f64)> = pairs
            .iter()
            .map(|(a, b, ..)| (*a, *b, of(*a, *b).map_or(0.0, exact_angle)))
            .collect();
        let during = setup
            .stages
            .get(k)
            .map_or("after the last stage".to_string(), |st| {
                format!("stage `{}`", st.name)
            });
        let angles = min_values(names.len(), &list, "friction angle", names)
            .map_err(|e| unsupported(setup, format!("{during}: {e}")))?;
        let mut dict = Vec::new();
        for (a, b, ..) in pairs {
            if let Some(m) = of(*a, *b) {
                dict.push(format!("({a}, {b}): {}", real(m)));
                if a != b {
                    dict.push(format!("({b}, {a}): {}", real(m)));
                }
            }
        }
        let _ = writeln!(
            s,
            "    dict(angles=[{}], mu={{{}}}),  # {}",
            angles
                .iter()
                .map(|x| real(*x))
                .collect::<Vec<_>>()
                .join(", "),
            dict.join(", "),
            python_comment(&during)
        );
    }
    s.push(']');
    Ok(s)
}

/// What the staged script cannot do.
fn check_staged(setup: &Setup, names: &[String], pairs: &[TouchingPair]) -> Result<()> {
    if setup.spheres.iter().any(|s| s.fixed) {
        return Err(unsupported(
            setup,
            "fixed spheres in a staged scene: the staged script moves every sphere",
        ));
    }
    if let Some((a, b, ..)) = pairs
        .iter()
        .find(|p| p.4 && (p.2.tangential.is_some() || p.2.rolling.is_some()))
    {
        return Err(unsupported(
            setup,
            format!(
                "rule `{}`–`{}` gives a moving wall friction or rolling resistance; the \
                 staged script's Wall bodies take the torque arm R − δ and LIGGGHTS' mesh \
                 walls R − δ/2, so staged specimens need frictionless walls",
                names[*a], names[*b]
            ),
        ));
    }
    if pairs.iter().any(|p| p.2.rolling.is_some()) {
        return Err(unsupported(
            setup,
            "rolling resistance in a staged scene: YADE's only law with a rolling spring \
             (CohFrictMat's) has no normal dashpot, which a specimen needs to come to rest \
             (docs/engines.md#5-what-cannot-be-made-identical)",
        ));
    }
    Ok(())
}

/// The rules YADE's laws cannot express exactly (an error), and those it approximates (the
/// declared approximations returned).
fn check_pairs(
    setup: &Setup,
    names: &[String],
    pairs: &[TouchingPair],
    rolling: bool,
) -> Result<Vec<String>> {
    let mut declared = Vec::new();
    for (a, b, r, m_eff, _) in pairs {
        let pair = format!("`{}`–`{}`", names[*a], names[*b]);
        if rolling && r.damping != Damping::None {
            return Err(unsupported(
                setup,
                format!(
                    "the scene has rolling resistance, which YADE has only in CohFrictMat's \
                     law, and rule {pair} has a normal dashpot, which that law has not \
                     (docs/engines.md#5-what-cannot-be-made-identical)"
                ),
            ));
        }
        if rolling && r.tangential.is_some_and(|t| t.cs > 0.0) {
            return Err(unsupported(
                setup,
                format!(
                    "the scene has rolling resistance (CohFrictMat in YADE) and rule {pair} a \
                     tangential dashpot, which CohFrictMat's law has not"
                ),
            ));
        }
        if !r.no_tension && r.damping != Damping::None {
            return Err(unsupported(
                setup,
                format!(
                    "rule {pair} has a dashpot without the no-tension clamp; YADE's ViscEl law \
                     always clamps f_n ≥ 0"
                ),
            ));
        }
        if matches!(r.damping, Damping::Ratio { .. }) && setup.spheres.iter().any(|s| s.fixed) {
            return Err(unsupported(
                setup,
                format!(
                    "rule {pair} gives damping as a ratio in a scene with fixed spheres, whose \
                     contacts have the other sphere's mass as reduced mass; ViscElMat's c_n is \
                     per material (give the damping as `absolute`)"
                ),
            ));
        }
        if matches!(r.damping, Damping::Ratio { .. }) && m_eff.is_none() {
            return Err(unsupported(
                setup,
                format!(
                    "rule {pair} gives damping as a ratio over spheres of different masses; \
                     ViscElMat's c_n is per material, so a mass-dependent c_n = 2ζ√(m*k_n) \
                     cannot be expressed"
                ),
            ));
        }
        if r.tangential.is_some()
            && setup.conventions.tangential_history == crate::scene::HistoryUpdate::Project
        {
            declared.push(format!(
                "rule {pair}: YADE rotates the tangential history with the contact frame; the \
                 scene asks for projection (LIGGGHTS'), which agrees to ~1e-9 relative once \
                 contact normals turn (docs/engines.md §5)"
            ));
        }
    }
    Ok(declared)
}

/// Each material's values, solved so that YADE's per-pair combination gives every rule.
fn material_values(
    setup: &Setup,
    declared: &mut Vec<String>,
    pairs: &[TouchingPair],
    names: &[String],
    rolling: bool,
) -> Result<(Vec<MaterialValues>, Option<CohFrictValues>)> {
    let nm = names.len();
    let list = |f: &dyn Fn(&ContactRule, Option<f64>) -> f64| -> Vec<(usize, usize, f64)> {
        pairs
            .iter()
            .map(|(a, b, r, m, _)| (*a, *b, f(r, *m)))
            .collect()
    };
    let kn =
        series_values(nm, &list(&|r, _| r.kn), "k_n", names).map_err(|e| unsupported(setup, e))?;
    let cn = series_values(
        nm,
        &list(&|r, m| r.damping.cn(m.unwrap_or(0.0), r.kn).unwrap_or(0.0)),
        "c_n",
        names,
    )
    .map_err(|e| unsupported(setup, e))?;
    // A pair without a tangential slot gets friction angle 0 below (the minimum of its two
    // materials' is 0), which caps its shear force at 0 whatever k_s and c_s it mixes: only
    // the pairs with a slot constrain them.
    let tlist = |f: &dyn Fn(&crate::contact::Tangential) -> f64| -> Vec<(usize, usize, f64)> {
        pairs
            .iter()
            .filter_map(|(a, b, r, _, _)| r.tangential.map(|t| (*a, *b, f(&t))))
            .collect()
    };
    let ks =
        series_values(nm, &tlist(&|t| t.ks), "k_s", names).map_err(|e| unsupported(setup, e))?;
    let cs =
        series_values(nm, &tlist(&|t| t.cs), "c_s", names).map_err(|e| unsupported(setup, e))?;
    // Both Ip2s take the smaller friction angle of the two materials.
    let phi = min_values(
        nm,
        &list(&|r, _| r.tangential.map_or(0.0, |t| exact_angle(t.mu))),
        "friction angle",
        names,
    )
    .map_err(|e| unsupported(setup, e))?;
    let cohfrict = if rolling {
        Some(cohfrict_values(setup, declared, pairs, &kn, &ks, names)?)
    } else {
        None
    };
    let mats = (0..nm)
        .map(|i| MaterialValues {
            kn: kn[i],
            cn: cn[i],
            ks: ks[i],
            cs: cs[i],
            friction_angle: phi[i],
        })
        .collect();
    Ok((mats, cohfrict))
}

/// packing.csv with the initial half-step velocities v(−dt/2), from the core's set-up under
/// YADE's conventions, whose first evaluation is YADE's own (World::new): both see the same
/// velocities, so the first forces agree to round-off, damped, tangential and rolling ones
/// included. The set-up is evaluated in the scene's order (`World::new_as_listed`), so that
/// the script, and the stored references made with it, do not change with the core's own
/// sphere order.
fn half_step_packing(setup: &Setup) -> Result<String> {
    let mut as_yade = setup.clone();
    as_yade.conventions = conventions(setup.conventions);
    let w0 = crate::dem::World::new_as_listed(&as_yade)?;
    let (v_back, w_back) = w0.half_step_back(&as_yade);
    let mut packing = String::from("material,radius,mass,x,y,z,vx,vy,vz,wx,wy,wz\n");
    for (i, s) in setup.spheres.iter().enumerate() {
        let (v, w) = (v_back[i], w_back[i]);
        let cells = [
            s.radius,
            s.mass,
            s.position.x,
            s.position.y,
            s.position.z,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
        ];
        // The material's index, not its name: the data file carries numbers only.
        packing.push_str(&s.material.to_string());
        for c in cells {
            packing.push(',');
            packing.push_str(&num(c));
        }
        packing.push('\n');
    }
    Ok(packing)
}

/// The energy columns the script books and the trace columns it writes (name, unit).
fn trace_layout(
    setup: &Setup,
    declared: &mut Vec<String>,
    staged: bool,
    has_tangential: bool,
) -> (Vec<String>, Vec<(String, String)>) {
    let core_cols = crate::scene::columns::columns(setup);
    let energy: Vec<String> = core_cols
        .iter()
        .map(|c| c.0.as_str())
        .filter(|n| n.starts_with("e_"))
        .filter(|n| {
            matches!(
                *n,
                "e_kin_trans" | "e_kin_rot" | "e_pot" | "e_el_normal" | "e_diss_normal"
            ) || (*n == "e_el_tangential")
                || (*n == "e_total" && !has_tangential)
        })
        .map(str::to_string)
        .collect();
    if has_tangential {
        declared.push(
            "tangential dissipation is not booked in the YADE trace, so it has no \
             e_diss_tangential_* or e_total column"
                .into(),
        );
    }
    let mut trace_columns: Vec<(String, String)> = core_cols
        .iter()
        .filter(|c| !c.0.starts_with("e_"))
        .cloned()
        .collect();
    trace_columns.extend(energy.iter().map(|e| (e.clone(), "J".to_string())));
    if staged {
        let kept = super::staged_columns(setup);
        let omitted: Vec<&str> = core_cols
            .iter()
            .map(|c| c.0.as_str())
            .filter(|n| !kept.iter().any(|k| k.0 == *n))
            .collect();
        declared.retain(|d| !d.starts_with("tangential dissipation"));
        declared.push(format!(
            "the YADE trace has no {} column: {}",
            omitted.join(", "),
            super::STAGED_OMITTED_WHY
        ));
        trace_columns = kept;
    }
    (energy, trace_columns)
}

/// A real number in the script: YADE's `real` of the shortest round-trip text.
fn real(x: f64) -> String {
    format!("real({})", python_str(&num(x)))
}

fn line(s: &mut String, t: &str) {
    s.push_str(t);
    s.push('\n');
}

fn render(plan: &Plan) -> String {
    let mut s = String::new();
    render_header(plan, &mut s);
    s.push_str(PRELUDE);
    line(&mut s, "");
    render_scene(plan, &mut s);
    render_body(plan, &mut s);
    s
}

/// The comment block: where the script comes from, how to run it, what maps to what, and
/// the declared approximations.
fn render_header(plan: &Plan, s: &mut String) {
    let setup = plan.setup;
    line(
        s,
        // Not the scene file's path: the files (and their hash, which says whether a stored
        // reference is stale) depend on what the scene says, not on where it lies.
        &format!(
            "# YADE script for crossdem scene `{}`",
            python_comment(&setup.name)
        ),
    );
    line(
        s,
        &format!(
            "# Generated by crossdem {}; do not edit, regenerate with",
            env!("CARGO_PKG_VERSION")
        ),
    );
    line(
        s,
        &format!(
            "#   crossdem generate {} --engine yade --out DIR",
            python_comment(&shell_word(&setup.name))
        ),
    );
    line(s, "#");
    line(
        s,
        "# Run it as crossdem does, YADE as a plain module (no TCP prompt, no XML-RPC server):",
    );
    line(
        s,
        "#   OMP_NUM_THREADS=1 PYTHONPATH=/usr/lib/x86_64-linux-gnu/yade-double/py \\",
    );
    line(s, "#     /usr/bin/python3.11 script.py trace.csv");
    line(
        s,
        "# (other precisions: yade-longdouble, yade-float128, yade-mpfr150 in PYTHONPATH).",
    );
    line(s, "#");
    line(s, "# What maps to what:");
    if plan.mindlin.is_some() {
        for t in [
            "#   contact law      FrictMat + Ip2_FrictMat_FrictMat_MindlinPhys + Law2_ScGeom_MindlinPhys_Mindlin:",
            "#                    f_n = kno·δ^(3/2) − c_n·v_n clamped at f_n ≥ 0, kno = 4/3·E*·√R*; shear",
            "#                    force incremental, Δf_s = −kso·√δ·v_s·dt, capped at tan(frictionAngle)·|f_n|,",
            "#                    dashpot c_s·v_s only while it sticks; c = 2β·√(m̄·k) of the tangent",
            "#                    stiffnesses 3/2·kno·√δ and kso·√δ (the core's mindlin_spring = incremental)",
            "#   materials        young and poisson as the scene gives them (YADE mixes E*, Mindlin's G* and",
            "#                    R* per pair as the core does); frictionAngle the minimum of the two",
        ] {
            line(s, t);
        }
    } else if plan.rolling {
        for t in [
            "#   contact law      CohFrictMat + Ip2_CohFrictMat_CohFrictMat_CohFrictPhys (no cohesion) +",
            "#                    Law2_ScGeom6D_CohFrictPhys_CohesionMoment(always_use_moment_law=True,",
            "#                    useIncrementalForm=True), Ig2_*_ScGeom6D: f_n = k_n·δ (no dashpot),",
            "#                    incremental tangential spring with cap tan(frictionAngle)·f_n, rolling",
            "#                    spring k_r = D_a·D_b·k_s·alphaKr capped at etaRoll·D·f_n, no twist",
            "#                    (alphaKtw = 0); avoidGranularRatcheting=False puts the contact point",
            "#                    at the overlap's midpoint, as the core does",
            "#   materials        young, poisson and alphaKr combine as harmonic means over the ScGeom6D",
            "#                    radii D (the sphere radius on a Box), etaRoll·D and frictionAngle as the",
            "#                    minimum: each material below carries the value that makes every pair's",
            "#                    combination equal to the scene's rule",
        ] {
            line(s, t);
        }
    } else {
        for t in [
            "#   contact law      ViscElMat + Ip2_ViscElMat_ViscElMat_ViscElPhys + Law2_ScGeom_ViscElPhys_Basic:",
            "#                    f_n = k_n·δ + c_n·δ̇ clamped at f_n ≥ 0, incremental tangential spring with",
            "#                    Coulomb cap tan(frictionAngle)·f_n",
            "#   materials        YADE combines per-material kn, cn, ks, cs in series (1/k = 1/k_a + 1/k_b):",
            "#                    each material below carries the value that makes every pair's",
            "#                    combination equal to the scene's rule (2·k for a like pair)",
        ] {
            line(s, t);
        }
    }
    line(
        s,
        &format!(
            "#   planes           {} bodies ({})",
            if plan.plane_kind == "box" {
                "Box"
            } else {
                "Wall"
            },
            if plan.plane_kind == "box" {
                "torque arm R − δ/2"
            } else {
                "torque arm R − δ"
            }
        ),
    );
    line(
        s,
        "#   integrator       NewtonIntegrator(damping=0) leapfrog; velocities start at v(−dt/2) =",
    );
    line(
        s,
        "#                    v0 − a0·dt/2 (packing.csv) so that positions match velocity Verlet",
    );
    line(
        s,
        "#   trace            a PyRunner between InteractionLoop and NewtonIntegrator records",
    );
    line(s, "#                    synchronous velocities v_n = v_{n−1/2} + a_n·dt/2, the energies and t = iter·dt");
    for d in &plan.declared {
        line(
            s,
            &format!("# DECLARED APPROXIMATION: {}", python_comment(d)),
        );
    }
    line(s, "");
}

/// The scene's constants: time, gravity, the materials, planes, tracked bodies and columns.
fn render_scene(plan: &Plan, s: &mut String) {
    let setup = plan.setup;
    let r = real;
    line(s, "# ---- the scene ----");
    line(s, &format!("DT = {}", r(setup.dt)));
    line(s, &format!("NSTEPS = {}", setup.steps));
    line(s, &format!("EVERY = {}", setup.output_every));
    let g = setup.gravity;
    line(
        s,
        &format!("GRAVITY = Vector3({}, {}, {})", r(g.x), r(g.y), r(g.z)),
    );
    line(
        s,
        "PACKING = 'packing.csv'  # material index, radius, mass, position, v(−dt/2), ω(−dt/2)",
    );
    render_materials(plan, s);
    let fixed: Vec<String> = (0..setup.spheres.len())
        .filter(|&i| setup.spheres[i].fixed)
        .map(|i| i.to_string())
        .collect();
    line(
        s,
        &format!(
            "FIXED = [{}]  # spheres held in place (dynamic = False)",
            fixed.join(", ")
        ),
    );
    line(s, &format!("PLANE_KIND = {}", python_str(plan.plane_kind)));
    line(
        s,
        "PLANES = [  # name, material index, axis, side the spheres live on, position",
    );
    for p in &setup.planes {
        let (axis, sense) = axis_of(&p.normal).expect("checked by plan");
        line(
            s,
            &format!(
                "    ({}, {}, {axis}, {sense}, {}),",
                python_str(&p.name),
                p.material,
                r(p.point[axis])
            ),
        );
    }
    line(s, "]");
    let centre = plan.centre;
    line(
        s,
        &format!(
            "CENTRE = ({}, {}, {})",
            r(centre.x),
            r(centre.y),
            r(centre.z)
        ),
    );
    line(s, &format!("BOX_HALF = {}", r(plan.box_half)));
    line(s, "TRACK = [  # sphere index, fields");
    for t in &setup.track {
        let f: Vec<String> = t
            .fields
            .iter()
            .map(|f: &Field| python_str(f.name()))
            .collect();
        line(
            s,
            &format!(
                "    ({}, [{}]),  # {}",
                t.body,
                f.join(", "),
                python_comment(&t.name)
            ),
        );
    }
    line(s, "]");
    let py_bool = |b: bool| if b { "True" } else { "False" };
    line(s, &format!("HAS_DAMPING = {}", py_bool(plan.has_damping)));
    line(
        s,
        &format!("HAS_TANGENTIAL = {}", py_bool(plan.has_tangential)),
    );
    line(s, "ENERGY_COLUMNS = [");
    for e in &plan.energy {
        line(s, &format!("    {},", python_str(e)));
    }
    line(s, "]");
    // Each cell already a CSV field: a name with a comma, quote or line break stays one cell of
    // the header crossdem reads back.
    line(s, "COLUMNS = [");
    for c in &plan.columns {
        line(s, &format!("    {},", python_str(&csv_field(c))));
    }
    line(s, "]");
    line(s, "");
}

/// Each rule in a comment, then each material's values.
fn render_materials(plan: &Plan, s: &mut String) {
    let r = real;
    let names = &plan.names;
    if let Some(m) = &plan.mindlin {
        hertz::render_materials(m, &plan.setup.rules, &plan.mats, names, s);
        return;
    }
    line(s, "# Per-material values (series halves of the rules):");
    for (a, b, rule, m, wall) in &plan.pairs {
        let c = match rule.damping {
            Damping::None => "no dashpot".to_string(),
            Damping::Ratio { zeta } => format!(
                "c_n = 2ζ√(m*k_n) = {} N·s/m (ζ = {zeta}, m* = {} kg)",
                num(rule.damping.cn(m.unwrap_or(0.0), rule.kn).unwrap_or(0.0)),
                num(m.unwrap_or(0.0))
            ),
            Damping::Absolute { cn } => format!("c_n = {} N·s/m", num(cn)),
        };
        let t = match rule.tangential {
            None => "no tangential spring".to_string(),
            Some(t) => format!(
                "k_s = {} N/m, c_s = {}, μ = {}",
                num(t.ks),
                num(t.cs),
                num(t.mu)
            ),
        };
        line(
            s,
            &format!(
                "#   {}–{} ({}): k_n = {} N/m, {c}, {t}",
                python_comment(&names[*a]),
                python_comment(&names[*b]),
                if *wall {
                    "sphere–plane"
                } else {
                    "sphere–sphere"
                },
                num(rule.kn)
            ),
        );
    }
    line(
        s,
        &format!(
            "MATERIAL_KIND = {}",
            python_str(if plan.rolling { "cohfrict" } else { "viscel" })
        ),
    );
    line(
        s,
        "MATERIALS = [  # in the scene's order: packing.csv and PLANES give the index",
    );
    for (i, m) in plan.mats.iter().enumerate() {
        let values = match &plan.cohfrict {
            None => format!(
                "kn={}, cn={}, ks={}, cs={}, frictionAngle={}",
                r(m.kn),
                r(m.cn),
                r(m.ks),
                r(m.cs),
                r(m.friction_angle)
            ),
            Some(c) => format!(
                "young={}, poisson={}, frictionAngle={}, alphaKr={}, etaRoll={}",
                r(c.young[i]),
                r(c.poisson[i]),
                r(m.friction_angle),
                r(c.alpha_kr[i]),
                r(c.eta_roll[i])
            ),
        };
        line(
            s,
            &format!("    dict({values}),  # {}", python_comment(&names[i])),
        );
    }
    line(s, "]");
}

/// The run itself: the plain body, or the staged one (with the tracked rows `crossdem diff`
/// asks for).
fn render_body(plan: &Plan, s: &mut String) {
    let setup = plan.setup;
    if plan.staged {
        s.push_str(&staged_constants(setup));
        line(s, "");
        if let Some(f) = &plan.stage_friction {
            s.push_str(f);
            line(s, "");
        }
        if setup.track.is_empty() && plan.stage_friction.is_none() {
            s.push_str(BODY_STAGED);
        } else {
            // Only `crossdem diff` tracks spheres of a staged scene, and only a scene with
            // stage contacts changes friction: the definitions go in before the run starts,
            // and a scene with neither keeps the script as it was.
            let (defs, run) = BODY_STAGED
                .split_once(STAGED_RUN)
                .expect("body_staged.py starts its run with begin()");
            s.push_str(defs);
            if plan.stage_friction.is_some() {
                s.push_str(STAGED_FRICTION);
            }
            if !setup.track.is_empty() {
                s.push_str(STAGED_TRACK);
            }
            s.push_str(STAGED_RUN);
            s.push_str(run);
        }
    } else if plan.mindlin.is_some() {
        s.push_str(&hertz::body(BODY));
    } else {
        s.push_str(BODY);
    }
}

/// The launcher every YADE process of the harness goes through (`launch.py`, written into its
/// work directory): it runs the script as `python SCRIPT ARGS` would, then removes the empty
/// `/tmp/yade-XXXXXX` that importing yade makes and never removes (the file says why). A run
/// stopped by a signal or its timeout cannot: the launcher names the directory in the work
/// directory's [`crate::lifecycle::OUTSIDE_FILE`] first, and the harness removes it.
pub const LAUNCHER: &str = include_str!("launch.py");

/// `python launch.py SCRIPT ARGS…` in `dir`, with the launcher written there.
fn launched(
    inst: &Installation,
    env: Vec<(String, String)>,
    dir: &Path,
    script: &str,
    args: Vec<String>,
    timeout: std::time::Duration,
) -> Result<process::Invocation> {
    crate::trace::write_atomic(&dir.join("launch.py"), LAUNCHER.as_bytes())?;
    // The launcher names yade's directory in the work directory, for the harness to remove
    // when a signal or the timeout stops the run before the launcher can.
    let mut env = env;
    env.push((
        "CROSSDEM_YADE_OUTSIDE".to_string(),
        crate::lifecycle::OUTSIDE_FILE.to_string(),
    ));
    Ok(process::Invocation {
        program: inst.python.clone(),
        args: ["launch.py".to_string(), script.to_string()]
            .into_iter()
            .chain(args)
            .collect(),
        env,
        dir: dir.to_path_buf(),
        timeout,
    })
}

/// The environment of a run: the installation's, with `opts.yade_threads` OpenMP threads.
fn run_env(inst: &Installation, opts: &AdapterOptions) -> Vec<(String, String)> {
    let mut env = inst.env();
    if let Some(n) = opts.yade_threads {
        env[0].1 = n.to_string();
    }
    env
}

/// Runs a hand-written plain YADE script of `setup`'s scene (`benches/plain/<case>.py`) the way
/// [`run`] runs a generated one: the same interpreter, module directory, threads, work
/// directory, timeout, launcher and process lifecycle, as `python launch.py plain.py STEPS` with
/// `setup.steps`.
/// The script must end by printing `done: STEPS steps, …`.
pub fn run_plain(setup: &Setup, script: &str, opts: &AdapterOptions) -> Result<super::PlainRun> {
    let inst = locate(opts.precision, opts).map_err(|why| Error::EngineMissing {
        engine: ENGINE.into(),
        why,
    })?;
    let work = WorkDir::new(ENGINE, &format!("plain-{}", setup.name), opts.keep)?;
    crate::trace::write_atomic(&work.path().join("plain.py"), script.as_bytes())?;
    let inv = launched(
        &inst,
        run_env(&inst, opts),
        work.path(),
        "plain.py",
        vec![setup.steps.to_string()],
        super::timeout_for(setup, opts),
    )?;
    let done = match process::run_watched(&inv, super::watch(ENGINE, setup, opts, None)) {
        Ok(done) => done,
        Err(f) => {
            let dir = work.finish();
            return Err(run_error(ENGINE, setup, &f, dir.as_deref()));
        }
    };
    super::plain_result(ENGINE, setup, "plain script", &done, None, work)
}

/// Generates, runs and reads back a scene in YADE.
pub fn run(setup: &Setup, opts: &AdapterOptions) -> Result<ExternalRun> {
    let inst = locate(opts.precision, opts).map_err(|why| Error::EngineMissing {
        engine: ENGINE.into(),
        why,
    })?;
    let generated = generate_for(setup, opts)?;
    let work = WorkDir::new(ENGINE, &setup.name, opts.keep)?;
    generated.write_to(work.path())?;
    let inv = launched(
        &inst,
        run_env(&inst, opts),
        work.path(),
        "script.py",
        vec!["trace.csv".into()],
        super::timeout_for(setup, opts),
    )?;
    // Elapsed time only: the script keeps its rows until the run is over.
    let result = process::run_watched(&inv, super::watch(ENGINE, setup, opts, None));
    let trace_path = work.path().join("trace.csv");
    let version_text = capture::read_head(&work.path().join("version.txt"), 4096);
    let kept = |w: WorkDir| w.finish();
    match result {
        Err(f) => {
            let dir = kept(work);
            Err(run_error(ENGINE, setup, &f, dir.as_deref()))
        }
        Ok(done) => {
            let trace = match Trace::read_csv(&trace_path) {
                Ok(t) => t,
                Err(e) => {
                    let dir = kept(work);
                    return Err(engine_error(
                        ENGINE,
                        setup,
                        format!("unreadable output: {e}"),
                        &done.stderr,
                        dir.as_deref(),
                    ));
                }
            };
            if let Err(defect) = super::check_output(setup, &trace, &generated) {
                let dir = kept(work);
                return Err(engine_error(
                    ENGINE,
                    setup,
                    format!("bad output (YADE exited 0): {defect}"),
                    &done.stderr,
                    dir.as_deref(),
                ));
            }
            let guards = match super::guard_output(setup, &trace, ENGINE) {
                Ok(g) => g,
                Err(why) => {
                    let dir = kept(work);
                    return Err(engine_error(
                        ENGINE,
                        setup,
                        format!("its trace fails a run-time guard (YADE exited 0): {why}"),
                        &done.stderr,
                        dir.as_deref(),
                    ));
                }
            };
            let version = version_text
                .split_whitespace()
                .next()
                .unwrap_or("unknown")
                .to_string();
            let provenance = Provenance::of_run(
                ENGINE,
                version,
                opts.precision.name().into(),
                &generated,
                &inv,
            );
            let contacts = if opts.contacts {
                match read_contacts(&work.path().join(CONTACTS), setup, trace.len()) {
                    Ok(c) => Some(c),
                    Err(e) => {
                        let dir = kept(work);
                        return Err(engine_error(
                            ENGINE,
                            setup,
                            format!("truncated or unreadable contact output: {e}"),
                            &done.stderr,
                            dir.as_deref(),
                        ));
                    }
                }
            } else {
                None
            };
            let particles = if opts.particles {
                let rows: Vec<(u64, f64)> = trace
                    .time()
                    .iter()
                    .map(|&t| ((t / setup.dt).round() as u64, t))
                    .collect();
                match read_particles(&work.path().join(PARTICLES), setup, &rows) {
                    Ok(p) => Some(p),
                    Err(e) => {
                        let dir = kept(work);
                        return Err(engine_error(
                            ENGINE,
                            setup,
                            format!("truncated or unreadable particle output: {e}"),
                            &done.stderr,
                            dir.as_deref(),
                        ));
                    }
                }
            } else {
                None
            };
            Ok(ExternalRun {
                trace,
                columns: generated.columns.clone(),
                wall: done.wall,
                loop_time: None,
                provenance,
                workdir: kept(work),
                guards,
                contacts,
                particles,
            })
        }
    }
}

/// The specimen, servo and stages of a staged scene as Python constants for
/// `body_staged.py`: the same numbers the core's controller uses.
fn staged_constants(setup: &Setup) -> String {
    use crate::scene::WallControl;
    use std::fmt::Write as _;
    let sp = setup
        .specimen
        .as_ref()
        .expect("staged scenes have a specimen");
    let sv = setup.servo.as_ref();
    let mut s = String::new();
    let real = |x: f64| format!("real({})", python_str(&num(x)));
    let _ = writeln!(s, "# ---- the specimen and its stages ----");
    let _ = writeln!(
        s,
        "WALLS = [{}]  # per axis, the (low, high) plane indices",
        sp.walls
            .iter()
            .map(|w| format!("({}, {})", w[0], w[1]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "RESPONSE = [{}]  # per plane, k_n·dt + c_n of its stiffest contact, N·s/m",
        crate::dem::specimen::plane_responses(setup)
            .iter()
            .map(|x| real(*x))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "GAIN = {}\nVMAX = {}",
        real(sv.map_or(0.0, |v| v.gain)),
        real(sv.map_or(0.0, |v| v.max_speed))
    );
    let solid = crate::dem::specimen::solid_volume(setup);
    let _ = writeln!(s, "SOLID = {}  # Σ 4/3·π·r³, m³", real(solid));
    let _ = writeln!(s, "STAGES = [");
    for st in &setup.stages {
        let controls: Vec<String> = st
            .controls
            .iter()
            .enumerate()
            .filter_map(|(p, c)| match c {
                Some(WallControl::Stress(t)) => {
                    Some(format!("{p}: ({}, {})", python_str("stress"), real(*t)))
                }
                Some(WallControl::Velocity(v)) => {
                    Some(format!("{p}: ({}, {})", python_str("velocity"), real(*v)))
                }
                None => None,
            })
            .collect();
        let opt = |x: Option<f64>| x.map_or("None".to_string(), real);
        let _ = writeln!(
            s,
            "    dict(name={}, controls={{{}}}, origin={}, tol={}, speed={}, strain={}, max_steps={}),",
            python_str(&st.name),
            controls.join(", "),
            if st.strain_origin { "True" } else { "False" },
            opt(st.until.stress_tolerance),
            opt(st.until.mean_speed_below),
            opt(st.until.axial_strain),
            crate::dem::specimen::max_steps(setup, st)
        );
    }
    let _ = writeln!(s, "]");
    let tracked = super::tracked_columns(setup);
    let names: Vec<String> = super::staged_columns(setup)
        .iter()
        .map(|c| c.0.clone())
        .filter(|n| n != "t" && !n.ends_with(".fn") && !tracked.contains(n))
        .map(|n| python_str(&n))
        .collect();
    let _ = writeln!(s, "SPECIMEN_COLUMNS = [{}]", names.join(", "));
    s
}

/// The interactions a diff-mode script wrote ([`CONTACT_RECORDER`]), keyed by the bodies'
/// identities and turned to the forces on the second body. Every iteration `0..rows` must be
/// closed by its `end` line, in order, and every number finite: anything else is a cut or
/// corrupt file, and an error.
pub fn read_contacts(path: &Path, setup: &Setup, rows: usize) -> Result<ContactLog, String> {
    use super::{ContactKey, ContactState};
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{} not written: {e}", path.display()))?;
    let mut log = ContactLog::new();
    let mut open = std::collections::BTreeMap::new();
    let mut next = 0u64;
    let bad = |n: usize, what: &str| format!("{}: line {}: {what}", path.display(), n + 1);
    let rolling = maps_to_cohfrict(setup);
    let fields = if rolling { 13 } else { 10 };
    enum End {
        Sphere(usize),
        Plane(usize),
    }
    let body = |n: usize, s: &str| -> Result<End, String> {
        let (kind, k) = s.split_at(s.len().min(1));
        let k: usize = k
            .parse()
            .map_err(|_| bad(n, &format!("`{s}` is not a body")))?;
        match kind {
            "s" if k < setup.spheres.len() => Ok(End::Sphere(k)),
            "p" if k < setup.planes.len() => Ok(End::Plane(k)),
            _ => Err(bad(n, &format!("`{s}` is not a body of the scene"))),
        }
    };
    for (n, line) in text.lines().enumerate() {
        let v: Vec<&str> = line.split(',').collect();
        let step: u64 = v[0]
            .parse()
            .map_err(|_| bad(n, "the iteration is not an integer"))?;
        if step != next {
            return Err(bad(
                n,
                &format!("iteration {step} where {next} was due (a missing or repeated one)"),
            ));
        }
        if v.len() == 2 && v[1] == "end" {
            log.insert(step, std::mem::take(&mut open));
            next += 1;
            continue;
        }
        if v.len() != fields {
            return Err(bad(
                n,
                &format!("{} fields, not {fields} (a cut line)", v.len()),
            ));
        }
        let x = super::finite_cells(&v[3..]).map_err(|w| bad(n, &w))?;
        // YADE applies normalForce + shearForce to id2 and their opposite to id1.
        let (key, sign) = match (body(n, v[1])?, body(n, v[2])?) {
            (End::Sphere(a), End::Sphere(b)) => (
                ContactKey::Pair(a.min(b), a.max(b)),
                if b > a { 1.0 } else { -1.0 },
            ),
            (End::Plane(p), End::Sphere(sp)) => (
                ContactKey::Wall {
                    sphere: sp,
                    plane: p,
                },
                1.0,
            ),
            (End::Sphere(sp), End::Plane(p)) => (
                ContactKey::Wall {
                    sphere: sp,
                    plane: p,
                },
                -1.0,
            ),
            (End::Plane(_), End::Plane(_)) => continue,
        };
        let v3 = |k: usize| [sign * x[k], sign * x[k + 1], sign * x[k + 2]];
        open.insert(
            key,
            ContactState {
                delta: x[0],
                normal: v3(1),
                tangential: v3(4),
                // ViscEl's and CohFrict's state is the shear force itself, judged as the force.
                spring: None,
                // CohesionMoment applies moment_bending to id2 and its opposite to id1.
                rolling: rolling.then(|| v3(7)),
                applied: true,
            },
        );
    }
    if !open.is_empty() || next as usize != rows {
        return Err(format!(
            "{}: {} iterations closed, the trace has {rows} rows{}",
            path.display(),
            next,
            if open.is_empty() {
                ""
            } else {
                " (the last one is not closed: a cut file)"
            }
        ));
    }
    Ok(log)
}

/// The particle file a `run --vtk` script wrote ([`PARTICLE_RECORDER`]) as frames, one per
/// trace row ([`crate::adapters::particle_frames`]): every row closed by its `end` line, every
/// line complete, every number finite. `rows` are the trace's steps and times.
pub fn read_particles(
    path: &Path,
    setup: &Setup,
    rows: &[(u64, f64)],
) -> Result<Vec<super::ParticleFrame>, String> {
    use std::io::BufRead as _;
    // Line by line: a 6,750-sphere specimen's file is about a GB.
    let file =
        std::fs::File::open(path).map_err(|e| format!("{} not written: {e}", path.display()))?;
    let bad = |n: usize, what: &str| format!("{}: line {}: {what}", path.display(), n + 1);
    let mut blocks = std::collections::BTreeMap::new();
    let mut open: Option<(u64, Vec<Vec<f64>>)> = None;
    for (n, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| bad(n, &e.to_string()))?;
        let v: Vec<&str> = line.split(',').collect();
        let step: u64 = v[0]
            .parse()
            .map_err(|_| bad(n, "the iteration is not an integer"))?;
        match &open {
            Some((s, _)) if *s != step => {
                return Err(bad(
                    n,
                    &format!("iteration {step} before iteration {s} was closed (a cut row)"),
                ))
            }
            None if blocks.contains_key(&step) => {
                return Err(bad(n, &format!("iteration {step} written twice")))
            }
            None => open = Some((step, Vec::new())),
            Some(_) => {}
        }
        if v.len() == 2 && v[1] == "end" {
            let (s, e) = open.take().expect("a row is open");
            blocks.insert(s, e);
            continue;
        }
        if v.len() != super::PARTICLE_VALUES + 1 {
            return Err(bad(
                n,
                &format!(
                    "{} fields, not {} (a cut line)",
                    v.len(),
                    super::PARTICLE_VALUES + 1
                ),
            ));
        }
        let x = super::finite_cells(&v[1..]).map_err(|w| bad(n, &w))?;
        open.as_mut().expect("a row is open").1.push(x);
    }
    if let Some((s, _)) = open {
        return Err(format!(
            "{}: iteration {s} is not closed (a cut file)",
            path.display()
        ));
    }
    super::particle_frames(path, blocks, setup.spheres.len(), rows)
}

#[cfg(test)]
mod particle_tests {
    use super::read_particles;

    /// The particle file is read only whole: every row closed, every line complete and finite,
    /// every sphere of the scene once per row, one row per trace row.
    #[test]
    fn a_particle_file_is_whole_and_finite_or_an_error() {
        let setup = crate::cases::load("oblique-stick").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("particles.csv");
        let read = |text: &str| {
            std::fs::write(&p, text).unwrap();
            read_particles(&p, &setup, &[(0, 0.0), (5, 5e-6)])
        };
        let s = |n: u64, k: usize| format!("{n},{k},0.5,0,{k},1,2,3,4,5,6,7");
        let row = |n: u64| format!("{}\n{}\n{n},end\n", s(n, 1), s(n, 0));
        let ok = read(&(row(0) + &row(5))).unwrap();
        assert_eq!(ok.len(), 2);
        assert_eq!(ok[1].step, 5);
        assert_eq!(ok[1].position[1].y, 1.0);
        assert_eq!(ok[0].spin[0].z, 7.0);
        let e = read(&row(0)).unwrap_err();
        assert!(e.contains("no block for step 5"), "{e}");
        let e = read(&(row(0) + &s(5, 0) + "\n")).unwrap_err();
        assert!(e.contains("iteration 5 is not closed"), "{e}");
        let e = read(&(row(0) + "5,0,0.5,0,1\n5,end\n")).unwrap_err();
        assert!(e.contains("5 fields, not 12"), "{e}");
        let e = read(&(row(0) + "5,0,0.5,nan,0,1,2,3,4,5,6,7\n5,end\n")).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        let e = read(&(row(0) + &format!("{}\n5,end\n", s(5, 0)))).unwrap_err();
        assert!(e.contains("1 entries, the scene 2 spheres"), "{e}");
        let e = read(&(row(0) + &row(0) + &row(5))).unwrap_err();
        assert!(e.contains("written twice"), "{e}");
    }
}

#[cfg(test)]
mod contact_tests {
    use super::read_contacts;

    /// The interactions file is read only whole: every iteration closed in order, every line
    /// complete, every number finite, every body one of the scene's.
    #[test]
    fn an_interactions_file_is_whole_and_finite_or_an_error() {
        let setup = crate::cases::load("oblique-stick").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("contacts.csv");
        let read = |text: &str| {
            std::fs::write(&p, text).unwrap();
            read_contacts(&p, &setup, 2)
        };
        let line = "1,s1,s0,1e-5,10,0,0,0,2,0";
        let ok = read(&format!("0,end\n{line}\n1,end\n")).unwrap();
        let c = ok[&1][&crate::adapters::ContactKey::Pair(0, 1)];
        // The force on id2 (sphere 0) turned to the force on sphere 1.
        assert_eq!(c.normal, [-10.0, 0.0, 0.0]);
        assert_eq!(c.tangential, [0.0, -2.0, 0.0]);
        let e = read(&format!("0,end\n{line}\n")).unwrap_err();
        assert!(e.contains("not closed"), "{e}");
        let e = read("0,end\n").unwrap_err();
        assert!(
            e.contains("1 iterations closed, the trace has 2 rows"),
            "{e}"
        );
        let e = read("0,end\n1,s1,s0,1e-5,10\n1,end\n").unwrap_err();
        assert!(e.contains("not 10"), "{e}");
        let e = read("0,end\n1,s1,s0,nan,10,0,0,0,2,0\n1,end\n").unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        let e = read("0,end\n1,s1,s7,1e-5,10,0,0,0,2,0\n1,end\n").unwrap_err();
        assert!(e.contains("not a body of the scene"), "{e}");
        let e = read("1,end\n0,end\n").unwrap_err();
        assert!(e.contains("where 0 was due"), "{e}");
    }
}
