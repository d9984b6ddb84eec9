//! What a trace must be before anything is compared with it.
//!
//! A verdict of "pass" on NaN or on a trace cut off after a few rows is the worst result this
//! harness can give, so every trace — the core's own, a live engine's, a stored reference — goes
//! through [`check`] first: the columns are the ones its producer declared, in order, with their
//! units; every value is finite; and the time column holds exactly the rows the scene's steps and
//! `output.every` imply (a staged run may stop early, at an output row, once its last stage has
//! ended). A violation is a [`Defect`], which the runner turns into an engine error (exit 2).

use crate::scene::Setup;
use crate::trace::Trace;

/// The rows a trace must have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowPlan {
    pub dt: f64,
    /// A row every this many steps (step 0 and the last step always).
    pub every: u64,
    /// Steps of the whole run (the cap, for a staged run).
    pub steps: u64,
    /// A staged run ends at the first output row after its last stage is done; `Some(n)` is
    /// the number of stages, whose index the `stage` column carries.
    pub stages: Option<usize>,
    /// A stored reference keeps every `stride`-th row of the run and its last one.
    pub stride: u64,
}

impl RowPlan {
    pub fn of(setup: &Setup) -> RowPlan {
        RowPlan {
            dt: setup.dt,
            every: setup.output_every as u64,
            steps: setup.steps,
            stages: (!setup.stages.is_empty()).then_some(setup.stages.len()),
            stride: 1,
        }
    }

    /// Rows of the complete, undecimated run (for a staged run: if it runs to the cap).
    pub fn full_rows(&self) -> u64 {
        self.steps.div_ceil(self.every) + 1
    }

    /// The step of row `k` of the undecimated run.
    fn step_of_row(&self, k: u64) -> u64 {
        k.saturating_mul(self.every).min(self.steps)
    }
}

/// What a trace must look like: its producer's declared columns and the rows of its scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Expected {
    pub columns: Vec<(String, String)>,
    pub rows: RowPlan,
}

/// Why a trace cannot be compared. Each names the column, the row and the time where it can.
#[derive(Debug, Clone, PartialEq)]
pub enum Defect {
    Columns {
        found: Vec<String>,
        declared: Vec<String>,
    },
    NonFinite {
        column: String,
        row: usize,
        t: f64,
        value: f64,
    },
    Truncated {
        rows: usize,
        expected: u64,
        last_t: Option<f64>,
        end_t: f64,
    },
    TooLong {
        rows: usize,
        expected: u64,
    },
    Time {
        row: usize,
        t: f64,
        expected_t: f64,
    },
}

impl std::fmt::Display for Defect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Defect::Columns { found, declared } => {
                let missing: Vec<&str> = declared
                    .iter()
                    .filter(|d| !found.contains(d))
                    .map(String::as_str)
                    .collect();
                let extra: Vec<&str> = found
                    .iter()
                    .filter(|c| !declared.contains(c))
                    .map(String::as_str)
                    .collect();
                write!(f, "columns not as declared:")?;
                if !missing.is_empty() {
                    write!(f, " missing {}", missing.join(", "))?;
                }
                if !extra.is_empty() {
                    write!(f, " unexpected {}", extra.join(", "))?;
                }
                if missing.is_empty() && extra.is_empty() {
                    write!(
                        f,
                        " the order or units differ (found {}; declared {})",
                        found.join(", "),
                        declared.join(", ")
                    )?;
                }
                Ok(())
            }
            Defect::NonFinite {
                column,
                row,
                t,
                value,
            } => write!(
                f,
                "non-finite value in column {column} at t = {} s (row {}): {value}",
                secs(*t),
                row + 2
            ),
            Defect::Truncated {
                rows,
                expected,
                last_t,
                end_t,
            } => write!(
                f,
                "truncated: {rows} of {expected} rows, ending at t = {} s instead of {} s",
                last_t.map_or("(none)".to_string(), secs),
                secs(*end_t)
            ),
            Defect::TooLong { rows, expected } => {
                write!(f, "{rows} rows, more than the {expected} the scene implies")
            }
            Defect::Time { row, t, expected_t } => write!(
                f,
                "row {} is at t = {} s, expected t = {} s (rows every output.every steps from \
                 t = 0)",
                row + 2,
                secs(*t),
                secs(*expected_t)
            ),
        }
    }
}

/// A time for a message, to ten significant digits (0.0021 s, not 0.0021000000000000003 s), so
/// that the rounding of n·dt does not show.
fn secs(t: f64) -> String {
    format!("{t:.9e}")
        .parse::<f64>()
        .map_or_else(|_| t.to_string(), |r| r.to_string())
}

/// Whether two times are the same output step: within a millionth of a step, or a few ulps of
/// t itself for long runs where n·dt carries more rounding than that.
fn same_time(t: f64, expected: f64, dt: f64) -> bool {
    (t - expected).abs() <= (1e-6 * dt).max(8.0 * f64::EPSILON * expected.abs())
}

/// Every value finite, row by row, so that the earliest bad row is the one named: the part of
/// [`check`] that needs no scene, which `crossdem compare` holds two bare CSVs to.
pub fn finite(trace: &Trace) -> Result<(), Defect> {
    let t = trace.time();
    for row in 0..trace.len() {
        for s in &trace.series {
            let v = s.values[row];
            if !v.is_finite() {
                return Err(Defect::NonFinite {
                    column: s.name.clone(),
                    row,
                    t: t.get(row).copied().unwrap_or(f64::NAN),
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Checks a trace against what its producer declared and its scene implies.
pub fn check(trace: &Trace, e: &Expected) -> Result<(), Defect> {
    let found: Vec<String> = trace
        .series
        .iter()
        .map(|s| format!("{} [{}]", s.name, s.unit))
        .collect();
    let declared: Vec<String> = e
        .columns
        .iter()
        .map(|(n, u)| format!("{n} [{u}]"))
        .collect();
    if found != declared {
        return Err(Defect::Columns { found, declared });
    }
    finite(trace)?;
    let t = trace.time();
    let p = &e.rows;
    let stride = p.stride.max(1);
    let full = p.full_rows();
    // Rows a complete (decimated) trace of the full run has: every stride-th and the last.
    let expected = (full - 1).div_ceil(stride) + 1;
    let n = t.len();
    if n as u64 > expected {
        return Err(Defect::TooLong { rows: n, expected });
    }
    let end_t = p.steps as f64 * p.dt;
    let truncated = || Defect::Truncated {
        rows: n,
        expected,
        last_t: t.last().copied(),
        end_t,
    };
    if n < 2 {
        return Err(truncated());
    }
    // Every row but the last sits on the plan; the last is the run's end (the cap, or the
    // output row at which a staged run's last stage ended).
    for (row, &tr) in t.iter().enumerate().take(n - 1) {
        let want = p.step_of_row(row as u64 * stride) as f64 * p.dt;
        if !same_time(tr, want, p.dt) {
            return Err(Defect::Time {
                row,
                t: tr,
                expected_t: want,
            });
        }
    }
    let last = t[n - 1];
    if same_time(last, end_t, p.dt) {
        return if n as u64 == expected {
            Ok(())
        } else {
            Err(truncated())
        };
    }
    // Not at the cap: only a staged run that finished its stages may stop here, at an output row
    // after the previous one.
    let ended = match p.stages {
        Some(k) => trace
            .get("stage")
            .and_then(|s| s.last())
            .is_some_and(|&s| s >= k as f64),
        None => false,
    };
    let on_output_row = {
        let step = (last / p.dt).round();
        same_time(last, step * p.dt, p.dt)
            && (step as u64).is_multiple_of(p.every)
            && last > t[n - 2]
    };
    if ended && on_output_row {
        Ok(())
    } else {
        Err(truncated())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(steps: u64, every: u64) -> RowPlan {
        RowPlan {
            dt: 1e-4,
            every,
            steps,
            stages: None,
            stride: 1,
        }
    }

    fn trace_at(steps: &[u64], dt: f64) -> Trace {
        let mut t = Trace::new(&[("t".into(), "s".into()), ("z".into(), "m".into())]);
        for &s in steps {
            t.push_row(&[s as f64 * dt, 1.0]);
        }
        t
    }

    fn expected(p: RowPlan) -> Expected {
        Expected {
            columns: vec![("t".into(), "s".into()), ("z".into(), "m".into())],
            rows: p,
        }
    }

    #[test]
    fn a_complete_trace_passes_and_its_last_row_may_be_off_the_stride() {
        let t = trace_at(&[0, 3, 6, 9, 10], 1e-4);
        assert_eq!(check(&t, &expected(plan(10, 3))), Ok(()));
    }

    #[test]
    fn nan_and_infinity_are_named_with_column_and_time() {
        let mut t = trace_at(&[0, 1, 2], 1e-4);
        t.series[1].values[1] = f64::NAN;
        let e = check(&t, &expected(plan(2, 1))).unwrap_err();
        assert!(e
            .to_string()
            .contains("non-finite value in column z at t = 0.0001 s"));
        t.series[1].values[1] = f64::INFINITY;
        assert!(matches!(
            check(&t, &expected(plan(2, 1))),
            Err(Defect::NonFinite { row: 1, .. })
        ));
    }

    #[test]
    fn a_cut_off_trace_is_truncated() {
        let steps: Vec<u64> = (0..22).collect();
        let t = trace_at(&steps, 1e-4);
        let e = check(&t, &expected(plan(80_000, 1))).unwrap_err();
        assert_eq!(
            e.to_string(),
            "truncated: 22 of 80001 rows, ending at t = 0.0021 s instead of 8 s"
        );
    }

    #[test]
    fn a_skipped_or_shifted_row_is_named() {
        let t = trace_at(&[0, 1, 3, 4], 1e-4);
        assert!(matches!(
            check(&t, &expected(plan(4, 1))),
            Err(Defect::Time { row: 2, .. })
        ));
    }

    #[test]
    fn columns_must_be_the_declared_ones() {
        let t = trace_at(&[0, 1], 1e-4);
        let mut e = expected(plan(1, 1));
        e.columns.push(("vz".into(), "m/s".into()));
        assert!(check(&t, &e)
            .unwrap_err()
            .to_string()
            .contains("missing vz [m/s]"));
    }

    #[test]
    fn a_staged_run_may_end_early_only_after_its_last_stage() {
        let mut t = Trace::new(&[("t".into(), "s".into()), ("stage".into(), "-".into())]);
        for (s, st) in [(0, 0.0), (5, 0.0), (10, 1.0), (15, 2.0)] {
            t.push_row(&[s as f64 * 1e-4, st]);
        }
        let e = Expected {
            columns: vec![("t".into(), "s".into()), ("stage".into(), "-".into())],
            rows: RowPlan {
                stages: Some(2),
                ..plan(100, 5)
            },
        };
        assert_eq!(check(&t, &e), Ok(()));
        t.series[1].values[3] = 1.0;
        assert!(matches!(check(&t, &e), Err(Defect::Truncated { .. })));
    }

    #[test]
    fn a_decimated_reference_keeps_every_stride_th_row_and_the_last() {
        // 11 rows (steps 0..=10), stride 4: rows 0, 4, 8 and the last, 10.
        let t = trace_at(&[0, 4, 8, 10], 1e-4);
        let p = RowPlan {
            stride: 4,
            ..plan(10, 1)
        };
        assert_eq!(check(&t, &expected(p)), Ok(()));
        let t = trace_at(&[0, 4, 8], 1e-4);
        assert!(check(&t, &expected(p)).is_err());
    }
}
