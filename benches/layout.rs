//! What the contact store's layout would buy the pair law (issue 15): the lever the one-core
//! goal is left with, measured before anyone rebuilds the store for it.
//!
//! The core keeps each contact as one record (two `u32` body indices, `PairParams`, `History`
//! with its optional slots: 264 B here; the core's adds the accurate scheme's box), and its law
//! reads and writes one record at a time. This bench runs the law of `lattice`'s contacts
//! (linear spring, tangential spring and Coulomb slider, no dashpot, no rolling, the history
//! projected onto the new tangent plane) over the same contacts in six ways:
//!
//! * `records`: `law::evaluate` on records shaped as the core's, as `World`'s pair stage runs
//!   it (geometry, kinematics, law, the block's energy and worst-value sums, the force record);
//! * `records-lanes`: the same operations four contacts at a time, every quantity a `[f64; 4]`,
//!   reading and writing the same records;
//! * `store-lanes`: the four-lane law on a store that keeps each field in an array of its own
//!   (structure of arrays), so that only the spheres' state is gathered by index;
//! * `…-avx2`: each of the three compiled for AVX2 (run-time detected; no fused multiply–add).
//!
//! Each lane does the scalar law's operations in its order, and the sums run in contact order,
//! so all six give the same bits: before it times anything the bench compares everything one
//! pass of each leaves with the core law's, bit for bit, and panics otherwise (`--test`, in CI,
//! runs only that and one pass each). The law here is a copy of the core's for this one shape,
//! kept to measure the layout; it is not the core's code path.
//!
//! Contacts: `lattice` as written run for 1,500 steps (packed: 6,525 sphere pairs touch), the
//! touching pairs found afresh from the positions and ordered by (a, b) as the core orders
//! them, truncated to a multiple of four. Timed: one pass over all pairs, the spheres fixed;
//! first the six in turn, in short bursts (what docs/benchmarks.md quotes, "What the contact
//! store's layout would buy"), then criterion's group, throughput in contact evaluations.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use crossdem::contact::{PairLaw, PairParams};
use crossdem::dem::law::{self, Geometry, History, Kinematics, StepContext};
use crossdem::dem::World;
use crossdem::scene::HistoryUpdate;
use nalgebra::Vector3;

type V3 = Vector3<f64>;
const SETTLE_STEPS: usize = 1500;
const W: usize = 4;
type L = [f64; W];
type V = [L; 3];

struct Spheres {
    pos: Vec<V3>,
    vel: Vec<V3>,
    omega: Vec<V3>,
    radius: Vec<f64>,
}

/// What the core's pair stage keeps of a block: energy in contact order, worst values with the
/// first contact that reached them.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sums {
    el_normal: f64,
    el_tangential: f64,
    diss_slip: f64,
    over: f64,
    over_at: usize,
    turn: f64,
    turn_at: usize,
}

impl Default for Sums {
    fn default() -> Sums {
        Sums {
            el_normal: 0.0,
            el_tangential: 0.0,
            diss_slip: 0.0,
            over: f64::NEG_INFINITY,
            over_at: 0,
            turn: f64::INFINITY,
            turn_at: 0,
        }
    }
}

impl Sums {
    #[inline(always)]
    fn note(&mut self, i: usize, overlap: f64, turn: f64, el_n: f64, el_t: f64, diss: f64) {
        if overlap > self.over {
            (self.over, self.over_at) = (overlap, i);
        }
        if turn < self.turn {
            (self.turn, self.turn_at) = (turn, i);
        }
        self.el_normal += el_n;
        self.el_tangential += el_t;
        self.diss_slip += diss;
    }
}

#[derive(Clone, Copy, Default, PartialEq)]
struct Push {
    force_b: V3,
    torque_a: V3,
    torque_b: V3,
}

#[derive(Clone)]
struct Record {
    a: u32,
    b: u32,
    params: PairParams,
    history: History,
}

#[inline(always)]
fn records(sp: &Spheres, cs: &mut [Record], out: &mut [Push], ctx: &StepContext) -> Sums {
    let mut sum = Sums::default();
    for (i, (c, p)) in cs.iter_mut().zip(out.iter_mut()).enumerate() {
        let (a, b) = (c.a as usize, c.b as usize);
        let d = sp.pos[b] - sp.pos[a];
        let dist = d.norm();
        let delta = sp.radius[a] + sp.radius[b] - dist;
        let n = if dist > 0.0 { d / dist } else { V3::z() };
        let g = Geometry {
            n,
            delta,
            arm_a: sp.radius[a] - 0.5 * delta,
            arm_b: sp.radius[b] - 0.5 * delta,
        };
        let vb = sp.vel[b] + sp.omega[b].cross(&(-g.arm_b * g.n));
        let va = sp.vel[a] + sp.omega[a].cross(&(g.arm_a * g.n));
        let k = Kinematics {
            v_rel: vb - va,
            w_a: sp.omega[a],
            w_b: sp.omega[b],
            w_roll: sp.omega[a] - sp.omega[b],
            v_damp: vb - va,
        };
        let turn = c.history.n_prev.dot(&g.n);
        let r = law::evaluate(&g, &k, &c.params, &mut c.history, ctx);
        let overlap = g.delta / sp.radius[a].min(sp.radius[b]);
        let e = &r.energy;
        sum.note(
            i,
            overlap,
            turn,
            e.el_normal,
            e.el_tangential,
            e.diss_tangential_slip,
        );
        *p = Push {
            force_b: r.force_b,
            torque_a: r.torque_a,
            torque_b: r.torque_b,
        };
    }
    sum
}

/// `[f(0), …, f(W−1)]` for lanes of `f64`, written as a loop so that LLVM's SLP vectoriser
/// packs it (through `std::array::from_fn` it did not: the lanes law then ran slower than
/// the scalar one).
macro_rules! lanes {
    (|$l:ident| $e:expr) => {{
        let mut r = [0.0f64; W];
        for $l in 0..W {
            r[$l] = $e;
        }
        r
    }};
}
/// The same for lanes of any other type.
macro_rules! each {
    (|$l:ident| $e:expr) => {
        std::array::from_fn::<_, W, _>(|$l| $e)
    };
}
#[inline(always)]
fn add(a: L, b: L) -> L {
    lanes!(|l| a[l] + b[l])
}
#[inline(always)]
fn sub(a: L, b: L) -> L {
    lanes!(|l| a[l] - b[l])
}
#[inline(always)]
fn mul(a: L, b: L) -> L {
    lanes!(|l| a[l] * b[l])
}
#[inline(always)]
fn div(a: L, b: L) -> L {
    lanes!(|l| a[l] / b[l])
}
#[inline(always)]
fn neg(a: L) -> L {
    lanes!(|l| -a[l])
}
#[inline(always)]
fn splat(x: f64) -> L {
    [x; W]
}
#[inline(always)]
fn v(f: impl Fn(usize) -> L) -> V {
    [f(0), f(1), f(2)]
}
#[inline(always)]
fn vadd(a: V, b: V) -> V {
    v(|k| add(a[k], b[k]))
}
#[inline(always)]
fn vsub(a: V, b: V) -> V {
    v(|k| sub(a[k], b[k]))
}
/// Vector times scalar (`n * s`, as nalgebra's `V3 * f64`).
#[inline(always)]
fn vmul(a: V, s: L) -> V {
    v(|k| mul(a[k], s))
}
/// Scalar times vector (`s * n`).
#[inline(always)]
fn smul(s: L, a: V) -> V {
    v(|k| mul(s, a[k]))
}
#[inline(always)]
fn dot(a: V, b: V) -> L {
    add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
}
#[inline(always)]
fn cross(a: V, b: V) -> V {
    [
        sub(mul(a[1], b[2]), mul(a[2], b[1])),
        sub(mul(a[2], b[0]), mul(a[0], b[2])),
        sub(mul(a[0], b[1]), mul(a[1], b[0])),
    ]
}
#[inline(always)]
fn select(m: [bool; W], a: V, b: V) -> V {
    v(|k| lanes!(|l| if m[l] { a[k][l] } else { b[k][l] }))
}

/// Four contacts' spheres, in lanes: positions, velocities, spins and radii of a and b.
struct Bodies {
    pa: V,
    pb: V,
    va: V,
    vb: V,
    wa: V,
    wb: V,
    ra: L,
    rb: L,
}

/// Four contacts' inputs, in lanes.
struct In {
    bodies: Bodies,
    kn: L,
    ks: L,
    mu: L,
    n_prev: V,
    arm_a_prev: L,
    arm_b_prev: L,
    s: V,
    f_prev: V,
    e_prev: L,
}

/// Four contacts' results, in lanes.
struct Out {
    force_b: V,
    torque_a: V,
    torque_b: V,
    n: V,
    arm_a: L,
    arm_b: L,
    s: V,
    ft: V,
    e: L,
    overlap: L,
    turn: L,
    el_normal: L,
    diss: L,
}

#[inline(always)]
fn gather_spheres(sp: &Spheres, ia: [usize; W], ib: [usize; W]) -> Bodies {
    Bodies {
        pa: v(|k| lanes!(|l| sp.pos[ia[l]][k])),
        pb: v(|k| lanes!(|l| sp.pos[ib[l]][k])),
        va: v(|k| lanes!(|l| sp.vel[ia[l]][k])),
        vb: v(|k| lanes!(|l| sp.vel[ib[l]][k])),
        wa: v(|k| lanes!(|l| sp.omega[ia[l]][k])),
        wb: v(|k| lanes!(|l| sp.omega[ib[l]][k])),
        ra: lanes!(|l| sp.radius[ia[l]]),
        rb: lanes!(|l| sp.radius[ib[l]]),
    }
}

/// The linear law with the tangential spring–slider, undamped, history projected: each line is
/// the scalar law's (src/dem/law.rs, src/dem/state.rs) in its order of operations.
#[inline(always)]
fn law_lanes(x: In, dt: f64, work_dt: f64) -> Out {
    let Bodies {
        pa,
        pb,
        va,
        vb,
        wa,
        wb,
        ra,
        rb,
    } = x.bodies;
    let (half, dt, wdt) = (splat(0.5), splat(dt), splat(work_dt));
    let d = vsub(pb, pa);
    let dist = lanes!(|l| dot(d, d)[l].sqrt());
    let delta = sub(add(ra, rb), dist);
    let apart: [bool; W] = each!(|l| dist[l] > 0.0);
    let z = [splat(0.0), splat(0.0), splat(1.0)];
    let n = select(apart, v(|k| div(d[k], dist)), z);
    let arm_a = sub(ra, mul(half, delta));
    let arm_b = sub(rb, mul(half, delta));
    let lever_b = smul(neg(arm_b), n);
    let lever_a = smul(arm_a, n);
    let v_rel = vsub(vadd(vb, cross(wb, lever_b)), vadd(va, cross(wa, lever_a)));
    let turn = dot(x.n_prev, n);
    let f_el = mul(x.kn, delta);
    let el_normal = mul(mul(mul(half, x.kn), delta), delta);
    let prev_a = smul(x.arm_a_prev, x.n_prev);
    let prev_b = smul(neg(x.arm_b_prev), x.n_prev);
    let v_prev = vsub(
        vadd(v_rel, cross(wb, vsub(prev_b, lever_b))),
        cross(wa, vsub(prev_a, lever_a)),
    );
    let fn_ = f_el;
    let s = vsub(x.s, vmul(n, dot(x.s, n)));
    let vt = vsub(v_rel, vmul(n, dot(v_rel, n)));
    let s = vadd(s, vmul(vt, dt));
    // `-ks * s + dash` with a zero dashpot: adding +0 keeps every bit but a −0's sign, which
    // it turns into +0, as the scalar law does (the symmetric lattice has exact zeros).
    let ft = vadd(smul(neg(x.ks), s), [splat(0.0); 3]);
    let cap = mul(x.mu, fn_);
    let norm = lanes!(|l| dot(ft, ft)[l].sqrt());
    let slides: [bool; W] = each!(|l| norm[l] > cap[l]);
    // The scalar law guards `cap / norm` with `norm > 0`; here the cap μ·k_n·δ is positive for
    // every touching pair (δ > 0, no dashpot), so a force above it is never zero, and the
    // lanes that do not slide discard this product.
    let on_cone = vmul(ft, div(cap, norm));
    let ft = select(slides, on_cone, ft);
    let s = select(slides, v(|k| div(neg(ft[k]), x.ks)), s);
    let e = mul(mul(half, x.ks), dot(s, s));
    let diss = sub(
        sub(
            mul(mul(neg(half), dot(vadd(x.f_prev, ft), vt)), wdt),
            mul(mul(half, dot(x.f_prev, vsub(v_prev, vt))), wdt),
        ),
        sub(e, x.e_prev),
    );
    Out {
        force_b: vadd(vmul(n, fn_), ft),
        torque_a: cross(lever_a, v(|k| neg(ft[k]))),
        torque_b: cross(lever_b, ft),
        n,
        arm_a,
        arm_b,
        s,
        ft,
        e,
        overlap: lanes!(|l| delta[l] / ra[l].min(rb[l])),
        turn,
        el_normal,
        diss,
    }
}

#[inline(always)]
fn note_lanes(sum: &mut Sums, i: usize, o: &Out) {
    // The worst values by lanes first: a block rarely holds a new worst, and only then is it
    // walked in contact order for the first contact that reaches it.
    let (mut over, mut turn) = (o.overlap[0], o.turn[0]);
    for l in 1..W {
        over = over.max(o.overlap[l]);
        turn = turn.min(o.turn[l]);
    }
    if over > sum.over || turn < sum.turn {
        for l in 0..W {
            if o.overlap[l] > sum.over {
                (sum.over, sum.over_at) = (o.overlap[l], i + l);
            }
            if o.turn[l] < sum.turn {
                (sum.turn, sum.turn_at) = (o.turn[l], i + l);
            }
        }
    }
    for l in 0..W {
        // total − by the (absent) dashpot, as the scalar law books it
        sum.el_normal += o.el_normal[l];
        sum.el_tangential += o.e[l];
        sum.diss_slip += o.diss[l] - 0.0;
    }
}

#[inline(always)]
fn at(x: &V, l: usize) -> V3 {
    V3::new(x[0][l], x[1][l], x[2][l])
}

#[inline(always)]
fn records_lanes(sp: &Spheres, cs: &mut [Record], out: &mut [Push], ctx: &StepContext) -> Sums {
    let mut sum = Sums::default();
    for (j, (c, p)) in cs
        .chunks_exact_mut(W)
        .zip(out.chunks_exact_mut(W))
        .enumerate()
    {
        let (ia, ib) = (each!(|l| c[l].a as usize), each!(|l| c[l].b as usize));
        let t = each!(|l| c[l].params.tangential.expect("tangential slot"));
        let th = each!(|l| c[l].history.tangential.expect("tangential history"));
        let x = In {
            bodies: gather_spheres(sp, ia, ib),
            kn: lanes!(|l| c[l].params.kn),
            ks: lanes!(|l| t[l].ks),
            mu: lanes!(|l| t[l].mu),
            n_prev: v(|k| lanes!(|l| c[l].history.n_prev[k])),
            arm_a_prev: lanes!(|l| c[l].history.arm_a_prev),
            arm_b_prev: lanes!(|l| c[l].history.arm_b_prev),
            s: v(|k| lanes!(|l| th[l].s[k])),
            f_prev: v(|k| lanes!(|l| th[l].f_prev[k])),
            e_prev: lanes!(|l| th[l].e_prev),
        };
        let o = law_lanes(x, ctx.dt, ctx.work_dt);
        for l in 0..W {
            let h = &mut c[l].history;
            h.n_prev = at(&o.n, l);
            h.arm_a_prev = o.arm_a[l];
            h.arm_b_prev = o.arm_b[l];
            let th = h.tangential.as_mut().expect("tangential history");
            th.s = at(&o.s, l);
            th.f_prev = at(&o.ft, l);
            th.dash_prev = V3::zeros();
            th.e_prev = o.e[l];
            p[l] = Push {
                force_b: at(&o.force_b, l),
                torque_a: at(&o.torque_a, l),
                torque_b: at(&o.torque_b, l),
            };
        }
        note_lanes(&mut sum, j * W, &o);
    }
    sum
}

/// The same contacts with each field in an array of its own.
#[derive(Clone, Default)]
struct Store {
    a: Vec<u32>,
    b: Vec<u32>,
    kn: Vec<f64>,
    ks: Vec<f64>,
    mu: Vec<f64>,
    n_prev: [Vec<f64>; 3],
    arm_a_prev: Vec<f64>,
    arm_b_prev: Vec<f64>,
    s: [Vec<f64>; 3],
    f_prev: [Vec<f64>; 3],
    e_prev: Vec<f64>,
    /// Force on b, torque on a, torque on b: nine arrays.
    push: [Vec<f64>; 9],
}

#[inline(always)]
fn load(x: &[f64], i: usize) -> L {
    let mut y = [0.0; W];
    y.copy_from_slice(&x[i..i + W]);
    y
}
#[inline(always)]
fn store(x: &mut [f64], i: usize, y: L) {
    x[i..i + W].copy_from_slice(&y);
}

#[inline(always)]
fn store_lanes(sp: &Spheres, c: &mut Store, ctx: &StepContext) -> Sums {
    let mut sum = Sums::default();
    for i in (0..c.a.len()).step_by(W) {
        let (ia, ib) = (
            each!(|l| c.a[i + l] as usize),
            each!(|l| c.b[i + l] as usize),
        );
        let x = In {
            bodies: gather_spheres(sp, ia, ib),
            kn: load(&c.kn, i),
            ks: load(&c.ks, i),
            mu: load(&c.mu, i),
            n_prev: v(|k| load(&c.n_prev[k], i)),
            arm_a_prev: load(&c.arm_a_prev, i),
            arm_b_prev: load(&c.arm_b_prev, i),
            s: v(|k| load(&c.s[k], i)),
            f_prev: v(|k| load(&c.f_prev[k], i)),
            e_prev: load(&c.e_prev, i),
        };
        let o = law_lanes(x, ctx.dt, ctx.work_dt);
        for k in 0..3 {
            store(&mut c.n_prev[k], i, o.n[k]);
            store(&mut c.s[k], i, o.s[k]);
            store(&mut c.f_prev[k], i, o.ft[k]);
            store(&mut c.push[k], i, o.force_b[k]);
            store(&mut c.push[3 + k], i, o.torque_a[k]);
            store(&mut c.push[6 + k], i, o.torque_b[k]);
        }
        store(&mut c.arm_a_prev, i, o.arm_a);
        store(&mut c.arm_b_prev, i, o.arm_b);
        store(&mut c.e_prev, i, o.e);
        note_lanes(&mut sum, i, &o);
    }
    sum
}

/// The same, compiled for AVX2 (four lanes in one register; still no fused multiply–add).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn store_lanes_avx2(sp: &Spheres, c: &mut Store, ctx: &StepContext) -> Sums {
    store_lanes(sp, c, ctx)
}

/// The core's law and the four-lane one on records, compiled for AVX2 alike.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn records_avx2(
    sp: &Spheres,
    cs: &mut [Record],
    out: &mut [Push],
    ctx: &StepContext,
) -> Sums {
    records(sp, cs, out, ctx)
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn records_lanes_avx2(
    sp: &Spheres,
    cs: &mut [Record],
    out: &mut [Push],
    ctx: &StepContext,
) -> Sums {
    records_lanes(sp, cs, out, ctx)
}

fn to_store(cs: &[Record]) -> Store {
    let mut s = Store::default();
    for c in cs {
        let (h, t) = (&c.history, c.params.tangential.expect("tangential slot"));
        let th = h.tangential.as_ref().expect("tangential history");
        s.a.push(c.a);
        s.b.push(c.b);
        s.kn.push(c.params.kn);
        s.ks.push(t.ks);
        s.mu.push(t.mu);
        for k in 0..3 {
            s.n_prev[k].push(h.n_prev[k]);
            s.s[k].push(th.s[k]);
            s.f_prev[k].push(th.f_prev[k]);
        }
        s.arm_a_prev.push(h.arm_a_prev);
        s.arm_b_prev.push(h.arm_b_prev);
        s.e_prev.push(th.e_prev);
    }
    for p in &mut s.push {
        *p = vec![0.0; cs.len()];
    }
    s
}

/// The packed lattice's spheres and touching pairs, each pair's record as the core starts it
/// and then loaded by three passes of the core's law (so that springs and histories are not
/// at their start values).
fn packed() -> (Spheres, Vec<Record>, StepContext) {
    let setup = crossdem::cases::load("lattice").expect("the lattice benchmark case");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut w = pool.install(|| World::new(&setup)).expect("world");
    for _ in 0..SETTLE_STEPS {
        pool.install(|| w.step()).expect("settling step");
    }
    let sp = Spheres {
        pos: w.positions(),
        vel: w.velocities(),
        omega: w.spins(),
        radius: w.radii(),
    };
    let rule = &setup.rules[setup.rule_index[0][0].expect("grain–grain rule")];
    let r = sp.radius[0];
    let params = rule.mix(0.5 * w.sphere(0).mass, 0.5 * r);
    let shape = params.law == PairLaw::Linear
        && params.cn.is_none()
        && params.rolling.is_none()
        && params.tangential.is_some_and(|t| t.cs == 0.0)
        && setup.conventions.tangential_history == HistoryUpdate::Project
        && sp.radius.iter().all(|&x| x == r);
    assert!(
        shape,
        "layout bench: lattice's rule is no longer the shape it measures"
    );
    // Touching pairs from a grid of cells one diameter wide.
    let cell = |p: &V3| (p / (2.0 * r)).map(|x| x.floor() as i64);
    let mut grid = std::collections::HashMap::<_, Vec<usize>>::new();
    for (i, p) in sp.pos.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    let mut pairs = vec![];
    for (i, p) in sp.pos.iter().enumerate() {
        let c = cell(p);
        for d in (0..27).map(|k| nalgebra::Vector3::new(k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1)) {
            for &j in grid.get(&(c + d)).into_iter().flatten() {
                if j > i && (sp.pos[j] - p).norm() < sp.radius[i] + sp.radius[j] {
                    pairs.push((i as u32, j as u32));
                }
            }
        }
    }
    pairs.sort_unstable();
    assert_eq!(pairs.len(), w.pair_contact_count(), "touching pairs");
    pairs.truncate(pairs.len() / W * W);
    let ctx = StepContext {
        dt: setup.dt,
        work_dt: setup.dt,
        update_history: true,
        history: setup.conventions.tangential_history,
        rolling_history: setup.conventions.rolling_history,
        mindlin: setup.conventions.mindlin_spring,
    };
    let mut cs: Vec<Record> = pairs
        .iter()
        .map(|&(a, b)| {
            let n = (sp.pos[b as usize] - sp.pos[a as usize]).normalize();
            Record {
                a,
                b,
                params,
                history: History::new(&params, n),
            }
        })
        .collect();
    let mut out = vec![Push::default(); cs.len()];
    for _ in 0..3 {
        records(&sp, &mut cs, &mut out, &ctx);
    }
    (sp, cs, ctx)
}

/// Everything a pass leaves, as bits (−0 and +0 differ): per contact its force and torques,
/// then its history's normal, spring, previous force and energy; then the sums.
type Bits = Vec<u64>;

fn sums_bits(s: &Sums) -> Bits {
    let mut b = [s.el_normal, s.el_tangential, s.diss_slip, s.over, s.turn]
        .map(f64::to_bits)
        .to_vec();
    b.extend([s.over_at as u64, s.turn_at as u64]);
    b
}

fn records_bits(cs: &[Record], out: &[Push], s: &Sums) -> Bits {
    let mut b = vec![];
    for (c, p) in cs.iter().zip(out) {
        let th = c.history.tangential.as_ref().expect("tangential history");
        let (h, f) = (&c.history, [p.force_b, p.torque_a, p.torque_b]);
        let v = f.iter().chain([&h.n_prev, &th.s, &th.f_prev]);
        b.extend(v.flat_map(|x| x.iter().map(|y| y.to_bits())));
        b.push(th.e_prev.to_bits());
    }
    b.extend(sums_bits(s));
    b
}

fn store_bits(st: &Store, s: &Sums) -> Bits {
    let mut b = vec![];
    for i in 0..st.a.len() {
        let arrays = st
            .push
            .iter()
            .chain(&st.n_prev)
            .chain(&st.s)
            .chain(&st.f_prev);
        b.extend(arrays.map(|x| x[i].to_bits()));
        b.push(st.e_prev[i].to_bits());
    }
    b.extend(sums_bits(s));
    b
}

/// One pass of every variant from the same state, each variant's bits against the core law's.
fn check_bits(sp: &Spheres, cs: &[Record], ctx: &StepContext) -> usize {
    let on_records = |f: &dyn Fn(&mut [Record], &mut [Push]) -> Sums| {
        let (mut r, mut o) = (cs.to_vec(), vec![Push::default(); cs.len()]);
        let s = f(&mut r, &mut o);
        records_bits(&r, &o, &s)
    };
    let on_store = |f: &dyn Fn(&mut Store) -> Sums| {
        let mut st = to_store(cs);
        let s = f(&mut st);
        store_bits(&st, &s)
    };
    let core = on_records(&|r, o| records(sp, r, o, ctx));
    let mut variants = vec![
        (
            "records-lanes",
            on_records(&|r, o| records_lanes(sp, r, o, ctx)),
        ),
        ("store-lanes", on_store(&|st| store_lanes(sp, st, ctx))),
    ];
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY (all three): the CPU has AVX2, just checked.
        variants.extend([
            (
                "records-avx2",
                on_records(&|r, o| unsafe { records_avx2(sp, r, o, ctx) }),
            ),
            (
                "records-lanes-avx2",
                on_records(&|r, o| unsafe { records_lanes_avx2(sp, r, o, ctx) }),
            ),
            (
                "store-lanes-avx2",
                on_store(&|st| unsafe { store_lanes_avx2(sp, st, ctx) }),
            ),
        ]);
    }
    for (name, bits) in &variants {
        let first = core.iter().zip(bits).position(|(a, b)| a != b);
        assert!(
            first.is_none() && core.len() == bits.len(),
            "layout bench: {name} is not the core law's bits (first difference at word {first:?}): \
             the copy of the law here no longer matches src/dem/law.rs"
        );
    }
    variants.len()
}

/// Rounds of [`interleaved`] and passes per variant in each round.
const ROUNDS: usize = 31;
const PASSES: usize = 40;

/// The variants timed in turn, a short burst each, round after round: on a shared virtual
/// machine criterion's variant-after-variant medians drift by 1.5× between runs, while bursts
/// in turn see the same machine. Prints each variant's median and fastest burst per contact and
/// its ratio to the core's law: fastest to fastest (the uncontended cost: steal time only ever
/// adds), and the median of the rounds' ratios.
fn interleaved(sp: &Spheres, cs: &[Record], ctx: &StepContext) {
    type Pass<'a> = Box<dyn FnMut() -> Sums + 'a>;
    // Each pass owns its copy of the contacts.
    let on_records = |f: fn(&Spheres, &mut [Record], &mut [Push], &StepContext) -> Sums| -> Pass {
        let (mut r, mut o) = (cs.to_vec(), vec![Push::default(); cs.len()]);
        Box::new(move || f(sp, &mut r, &mut o, ctx))
    };
    let on_store = |f: fn(&Spheres, &mut Store, &StepContext) -> Sums| -> Pass {
        let mut st = to_store(cs);
        Box::new(move || f(sp, &mut st, ctx))
    };
    let mut variants: Vec<(&str, Pass)> = vec![
        ("records", on_records(records)),
        ("records-lanes", on_records(records_lanes)),
        ("store-lanes", on_store(store_lanes)),
    ];
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY (all three): the CPU has AVX2, just checked.
        variants.extend([
            (
                "records-avx2",
                on_records(|s, r, o, c| unsafe { records_avx2(s, r, o, c) }),
            ),
            (
                "records-lanes-avx2",
                on_records(|s, r, o, c| unsafe { records_lanes_avx2(s, r, o, c) }),
            ),
            (
                "store-lanes-avx2",
                on_store(|s, st, c| unsafe { store_lanes_avx2(s, st, c) }),
            ),
        ]);
    }
    let mut ns = vec![vec![]; variants.len()];
    for _ in 0..ROUNDS {
        for (k, (_, pass)) in variants.iter_mut().enumerate() {
            let t = std::time::Instant::now();
            for _ in 0..PASSES {
                criterion::black_box(pass());
            }
            ns[k].push(t.elapsed().as_secs_f64() * 1e9 / (PASSES * cs.len()) as f64);
        }
    }
    let median = |mut x: Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    eprintln!("layout, interleaved ({ROUNDS} rounds of {PASSES} passes each), ns per contact:");
    eprintln!("  variant               median  fastest   core / this: fastest, median of rounds");
    let fastest = |x: &[f64]| x.iter().copied().fold(f64::INFINITY, f64::min);
    for (k, (name, _)) in variants.iter().enumerate() {
        let ratio = median(ns[0].iter().zip(&ns[k]).map(|(a, b)| a / b).collect());
        let (m, f) = (median(ns[k].clone()), fastest(&ns[k]));
        let best = fastest(&ns[0]) / f;
        eprintln!("  {name:<20}  {m:>6.1}  {f:>7.1}   {best:>5.2}, {ratio:.2}");
    }
}

fn bench_layout(c: &mut Criterion) {
    let (sp, cs, ctx) = packed();
    let checked = check_bits(&sp, &cs, &ctx);
    eprintln!(
        "layout: {} sphere pairs of the packed lattice; {checked} variants give the core law's \
         bits; record {} B",
        cs.len(),
        std::mem::size_of::<Record>()
    );
    // `--test` (CI) only checks the bits and runs each variant once.
    if !std::env::args().any(|a| a == "--test") {
        interleaved(&sp, &cs, &ctx);
    }
    let mut group = c.benchmark_group("law-layout");
    group.throughput(Throughput::Elements(cs.len() as u64));
    let (mut r1, mut o1) = (cs.clone(), vec![Push::default(); cs.len()]);
    group.bench_function("records", |b| {
        b.iter(|| records(&sp, &mut r1, &mut o1, &ctx))
    });
    let (mut r2, mut o2) = (cs.clone(), vec![Push::default(); cs.len()]);
    group.bench_function("records-lanes", |b| {
        b.iter(|| records_lanes(&sp, &mut r2, &mut o2, &ctx))
    });
    let mut st = to_store(&cs);
    group.bench_function("store-lanes", |b| {
        b.iter(|| store_lanes(&sp, &mut st, &ctx))
    });
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        let (mut r1, mut o1) = (cs.clone(), vec![Push::default(); cs.len()]);
        // SAFETY (all three): the CPU has AVX2, just checked.
        group.bench_function("records-avx2", |b| {
            b.iter(|| unsafe { records_avx2(&sp, &mut r1, &mut o1, &ctx) })
        });
        let (mut r2, mut o2) = (cs.clone(), vec![Push::default(); cs.len()]);
        group.bench_function("records-lanes-avx2", |b| {
            b.iter(|| unsafe { records_lanes_avx2(&sp, &mut r2, &mut o2, &ctx) })
        });
        let mut st = to_store(&cs);
        group.bench_function("store-lanes-avx2", |b| {
            b.iter(|| unsafe { store_lanes_avx2(&sp, &mut st, &ctx) })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_layout);
criterion_main!(benches);
