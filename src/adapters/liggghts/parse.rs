//! Reading a LIGGGHTS run back: the thermo log (`thermo_log`, %.17g) and the local dump of
//! sphere–sphere overlaps, assembled into a trace with the core's column names and units.

use super::deck::{Plan, Quantity};
use crate::scene::Setup;
use crate::trace::Trace;
use std::collections::HashMap;
use std::io::BufRead;
use std::path::Path;

/// The numeric rows of a thermo log, each with `ncols` values (the step first).
///
/// The file holds a header line starting with `Step`, then one line per output step. A line
/// with the wrong number of fields or a non-number is reported with its line number: a run
/// that was killed mid-write leaves exactly that.
///
/// A `chunked` deck (staged specimens) runs many `run` commands, each of which prints the
/// header and its first step again; of rows with the same step the last one is kept (it holds
/// the stage set between the chunks).
pub fn read_thermo(path: &Path, ncols: usize, chunked: bool) -> Result<Vec<Vec<f64>>, String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("{} not written: {e}", path.display()))?;
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (n, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))?;
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if !header_seen {
            if t.starts_with("Step") {
                let k = t.split_whitespace().count();
                if k != ncols {
                    return Err(format!(
                        "{}: the header has {k} columns, the deck asked for {ncols}",
                        path.display()
                    ));
                }
                header_seen = true;
            }
            continue;
        }
        if t.starts_with("Step") && chunked {
            continue;
        }
        if t.starts_with("Step") {
            return Err(format!(
                "{}: line {}: a second thermo header (the deck has one run)",
                path.display(),
                n + 1
            ));
        }
        let vals: Result<Vec<f64>, _> = t.split_whitespace().map(str::parse::<f64>).collect();
        match vals {
            Ok(v) if v.len() == ncols => {
                if chunked && rows.last().is_some_and(|r: &Vec<f64>| r[0] == v[0]) {
                    rows.pop();
                }
                rows.push(v)
            }
            Ok(v) => {
                return Err(format!(
                    "truncated output: {}: line {} has {} fields, expected {ncols} (a partly \
                     written row)",
                    path.display(),
                    n + 1,
                    v.len()
                ))
            }
            Err(_) => {
                return Err(format!(
                    "{}: line {} is not a row of numbers: `{}`",
                    path.display(),
                    n + 1,
                    t
                ))
            }
        }
    }
    if !header_seen {
        return Err(format!(
            "{}: no thermo header line (`Step …`)",
            path.display()
        ));
    }
    Ok(rows)
}

/// Per dumped step: the number of sphere–sphere contacts with δ > 0 and Σ ½·k_n·δ² over them.
pub fn read_pairs(path: &Path, plan: &Plan) -> Result<HashMap<u64, (usize, f64)>, String> {
    let f =
        std::fs::File::open(path).map_err(|e| format!("{} not written: {e}", path.display()))?;
    let mut lines = std::io::BufReader::new(f).lines().enumerate();
    let mut out = HashMap::new();
    let natoms = plan.sphere_type.len();
    let bad = |n: usize, what: &str| format!("{}: line {}: {what}", path.display(), n + 1);
    let mut next = |what: &str| -> Result<(usize, String), String> {
        match lines.next() {
            Some((n, Ok(l))) => Ok((n, l)),
            Some((n, Err(e))) => Err(bad(n, &e.to_string())),
            None => Err(format!(
                "{}: ends inside a block, before {what}",
                path.display()
            )),
        }
    };
    while let Ok((n, l)) = next("") {
        if l.trim().is_empty() {
            continue;
        }
        if l.trim() != "ITEM: TIMESTEP" {
            return Err(bad(
                n,
                &format!("expected `ITEM: TIMESTEP`, found `{}`", l.trim()),
            ));
        }
        let (n, l) = next("the step number")?;
        let step: u64 = l
            .trim()
            .parse()
            .map_err(|_| bad(n, "step is not an integer"))?;
        let (n, l) = next("NUMBER OF ENTRIES")?;
        if !l.starts_with("ITEM: NUMBER OF ENTRIES") {
            return Err(bad(n, "expected `ITEM: NUMBER OF ENTRIES`"));
        }
        let (n, l) = next("the entry count")?;
        let count: usize = l
            .trim()
            .parse()
            .map_err(|_| bad(n, "entry count is not an integer"))?;
        // BOX BOUNDS and its three lines, then the ENTRIES header.
        let (n, l) = next("BOX BOUNDS")?;
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(bad(n, "expected `ITEM: BOX BOUNDS`"));
        }
        for _ in 0..3 {
            next("the box bounds")?;
        }
        let (n, l) = next("ENTRIES")?;
        if !l.starts_with("ITEM: ENTRIES") {
            return Err(bad(n, "expected `ITEM: ENTRIES`"));
        }
        let mut pairs: Vec<(usize, usize, f64)> = Vec::with_capacity(count);
        for _ in 0..count {
            let (n, l) = next("all entries")?;
            let v: Vec<&str> = l.split_whitespace().collect();
            if v.len() != 3 {
                return Err(bad(
                    n,
                    "an entry does not have 3 fields (a partly written dump)",
                ));
            }
            let id = |s: &str| -> Result<usize, String> {
                let x: f64 = s.parse().map_err(|_| bad(n, "atom ID is not a number"))?;
                let i = x as usize;
                if x != i as f64 || i < 1 || i > natoms {
                    return Err(bad(n, &format!("atom ID {s} is not one of 1..{natoms}")));
                }
                Ok(i)
            };
            let (a, b) = (id(v[0])?, id(v[1])?);
            let d: f64 = v[2].parse().map_err(|_| bad(n, "δ is not a number"))?;
            pairs.push((a.min(b), a.max(b), d));
        }
        // Each pair once (ranks could both report one across their boundary), in the core's
        // order of summation: sorted by (a, b).
        pairs.sort_by_key(|x| (x.0, x.1));
        pairs.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
        let mut c = 0;
        let mut e = 0.0;
        for (a, b, d) in pairs {
            if d > 0.0 {
                let kn = plan.kn[plan.sphere_type[a - 1] - 1][plan.sphere_type[b - 1] - 1];
                c += 1;
                e += 0.5 * kn * d * d;
            }
        }
        out.insert(step, (c, e));
    }
    Ok(out)
}

/// The trace in the plan's columns (the core's names and units) from the thermo rows and the
/// pair dump.
pub fn assemble(
    setup: &Setup,
    plan: &Plan,
    rows: &[Vec<f64>],
    pairs: Option<&HashMap<u64, (usize, f64)>>,
) -> Result<Trace, String> {
    let col = |name: &str| plan.columns.iter().position(|c| c.0 == name);
    let plane_col: Vec<Option<usize>> = setup
        .planes
        .iter()
        .map(|p| col(&format!("{}.fn", p.name)))
        .collect();
    let (c_t, c_contacts) = (col("t"), col("contacts"));
    let (c_kin, c_rot, c_pot, c_el, c_total) = (
        col("e_kin_trans"),
        col("e_kin_rot"),
        col("e_pot"),
        col("e_el_normal"),
        col("e_total"),
    );
    let mut trace = Trace::new(&plan.columns);
    let mut row = vec![0.0; plan.columns.len()];
    for r in rows {
        row.iter_mut().for_each(|v| *v = 0.0);
        let step = r[0] as u64;
        let (mut contacts, mut el) = match pairs {
            Some(p) => {
                let (c, e) = p.get(&step).ok_or_else(|| {
                    format!("the pair dump has no block for step {step}, the thermo log has")
                })?;
                (*c as f64, *e)
            }
            None => (0.0, 0.0),
        };
        let (mut kin, mut rot, mut pot) = (0.0, 0.0, 0.0);
        for ((_, q), v) in plan.thermo.iter().zip(r) {
            match q {
                Quantity::Step => {}
                Quantity::Field(c) | Quantity::Direct(c) => row[*c] = *v,
                Quantity::WallForce(p) => {
                    let w = &plan.walls[*p];
                    if let Some(c) = plane_col[*p] {
                        // The stored force is on the sphere, along +axis; the core's f_n is
                        // along the plane's normal.
                        row[c] = w.sense * v;
                    }
                }
                Quantity::WallContacts(_) => contacts += v,
                Quantity::WallElastic(_) => el += v,
                Quantity::KinTrans => kin = *v,
                Quantity::KinRot => rot = *v,
                Quantity::Pot => pot = *v,
            }
        }
        if let Some(c) = c_t {
            row[c] = step as f64 * setup.dt;
        }
        // A staged deck writes every column whole (Direct).
        if plan.staged {
            trace.push_row(&row);
            continue;
        }
        if let Some(c) = c_contacts {
            row[c] = contacts;
        }
        for (c, v) in [(c_kin, kin), (c_rot, rot), (c_pot, pot), (c_el, el)] {
            if let Some(c) = c {
                row[c] = v;
            }
        }
        if let Some(c) = c_total {
            row[c] = kin + rot + pot + el;
        }
        trace.push_row(&row);
    }
    Ok(trace)
}
