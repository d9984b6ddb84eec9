//! Student's t for the seed-mean checks of an ensemble: with few seeds the sample spread is
//! itself uncertain, and its quantile keeps the false-alarm rate at the stated one.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms: 1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let a = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |a, (i, c)| a + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised incomplete beta function I_x(a, b) by its continued fraction (Lentz).
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a);
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp() / a;
    let tiny = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    d = 1.0 / if d.abs() < tiny { tiny } else { d };
    let mut f = d;
    for m in 1..300 {
        let m = m as f64;
        for num in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + num * d;
            d = 1.0 / if d.abs() < tiny { tiny } else { d };
            c = 1.0 + num / c;
            if c.abs() < tiny {
                c = tiny;
            }
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f
}

/// P(|T| > t) for Student's t with `nu` degrees of freedom.
fn student_two_sided_tail(t: f64, nu: f64) -> f64 {
    incomplete_beta(nu / (nu + t * t), 0.5 * nu, 0.5)
}

/// The two-sided `sigmas`-equivalent quantile of Student's t with `nu` degrees of freedom: the
/// t that |T| exceeds as rarely as a normal variable exceeds `sigmas` (0.27 % for 3). With few
/// seeds the sample spread is itself uncertain, and this is what keeps the false-alarm rate
/// at the stated one (for 3 vs 3 seeds: 6.6 instead of 3).
pub fn student_quantile(sigmas: f64, nu: f64) -> f64 {
    // The normal tail P(|Z| > sigmas) = erfc(sigmas/√2), as Student's with ν → ∞.
    student_two_sided_quantile(student_two_sided_tail(sigmas, 1e12), nu)
}

/// The t with P(|T| > t) = p for `nu` degrees of freedom (bisection; the tail falls with t).
fn student_two_sided_quantile(p: f64, nu: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1e4);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_two_sided_tail(mid, nu) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Mean and sample standard deviation.
pub(super) fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Student's t quantiles against tables: t(0.975, 10) = 2.228139, t(0.995, 4) = 4.604095,
    /// and the 3σ-equivalent (two-sided 0.27 %) tends to 3 as the degrees of freedom grow.
    #[test]
    fn student_quantiles_match_the_tables() {
        let two_sided = student_two_sided_quantile;
        assert!((two_sided(0.05, 10.0) - 2.228139).abs() < 1e-5);
        assert!((two_sided(0.01, 4.0) - 4.604095).abs() < 1e-5);
        assert!((student_quantile(3.0, 1e6) - 3.0).abs() < 1e-4);
        assert!(student_quantile(3.0, 4.0) > 6.0 && student_quantile(3.0, 4.0) < 7.0);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
    }
}
