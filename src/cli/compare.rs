//! The commands that set two runs side by side: `compare` (two stored traces) and `diff`
//! (where two engines' runs of a scene part, and why).

use crate::cli::args::*;
use crossdem::{cases, Error};
use std::process::ExitCode;

pub(crate) fn cmd_compare(args: CompareArgs) -> Result<ExitCode, Error> {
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

pub(crate) fn cmd_diff(args: DiffArgs) -> Result<ExitCode, Error> {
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
