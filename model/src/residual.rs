//! Tests of a model's residual: is what is left white, or does it still hold structure?
//!
//! - [`autocorrelation`]: the sample autocorrelation `r_k` of a series (Box, Jenkins and
//!   Reinsel, *Time Series Analysis*, eq. 2.1.12: deviations from the mean, normalised by
//!   the lag-0 sum).
//! - [`ljung_box`]: `Q = n (n + 2) sum_{k=1..h} r_k^2 / (n - k)`, chi-square with `h - p`
//!   degrees of freedom under whiteness, `p` the parameters fitted (Ljung and Box,
//!   Biometrika 65(2), 1978).
//! - [`newey_west_variance`]: the long-run variance of a series with Bartlett weights
//!   `1 - k / (L + 1)`, which standard errors of fitted coefficients need when the residual
//!   is autocorrelated (Newey and West, Econometrica 55(3), 1987).
//!
//! Offline: these allocate.

/// Sample autocorrelation at lags `0..=max_lag` (`r_0 = 1`); empty for fewer than two
/// samples or a constant series.
pub fn autocorrelation(x: &[f64], max_lag: usize) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum();
    if c0 <= 0.0 {
        return Vec::new();
    }
    (0..=max_lag.min(n - 1))
        .map(|k| d[k..].iter().zip(&d).map(|(a, b)| a * b).sum::<f64>() / c0)
        .collect()
}

/// The Ljung-Box statistic of a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LjungBox {
    /// `Q`.
    pub q: f64,
    /// Degrees of freedom, `h - fitted`.
    pub dof: usize,
    /// Probability of a `Q` at least this large for a white series.
    pub p_value: f64,
}

/// Ljung-Box over lags `1..=lags`, with `fitted` parameters taken off the degrees of
/// freedom; `None` when the series is too short (`lags >= n`), constant, or leaves no
/// degree of freedom.
pub fn ljung_box(x: &[f64], lags: usize, fitted: usize) -> Option<LjungBox> {
    let n = x.len();
    if lags == 0 || lags >= n || fitted >= lags {
        return None;
    }
    let r = autocorrelation(x, lags);
    if r.len() <= lags {
        return None;
    }
    let nf = n as f64;
    let q = nf
        * (nf + 2.0)
        * (1..=lags)
            .map(|k| r[k] * r[k] / (nf - k as f64))
            .sum::<f64>();
    let dof = lags - fitted;
    Some(LjungBox {
        q,
        dof,
        p_value: chi_square_survival(q, dof as f64),
    })
}

/// Long-run variance of `x` about its mean with Bartlett weights up to lag `bandwidth`
/// (Newey-West); the plain variance (divided by `n`) at bandwidth 0. 0 for an empty series.
pub fn newey_west_variance(x: &[f64], bandwidth: usize) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let gamma = |k: usize| d[k..].iter().zip(&d).map(|(a, b)| a * b).sum::<f64>() / n as f64;
    let mut s = gamma(0);
    for k in 1..=bandwidth.min(n - 1) {
        let w = 1.0 - k as f64 / (bandwidth as f64 + 1.0);
        s += 2.0 * w * gamma(k);
    }
    s
}

/// `P(X >= x)` for `X` chi-square with `dof` degrees of freedom: the regularised upper
/// incomplete gamma function `Q(dof / 2, x / 2)`.
pub fn chi_square_survival(x: f64, dof: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    upper_gamma_regularised(0.5 * dof, 0.5 * x)
}

/// `Q(a, x) = Gamma(a, x) / Gamma(a)`: the series of `P(a, x)` below `x < a + 1`, the
/// continued fraction (modified Lentz) above it.
fn upper_gamma_regularised(a: f64, x: f64) -> f64 {
    let log_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * log_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (h * log_prefactor.exp()).clamp(0.0, 1.0)
    }
}

/// `ln Gamma(a)` for `a > 0` (Lanczos, g = 7, nine coefficients).
fn ln_gamma(a: f64) -> f64 {
    const G: f64 = 7.0;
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
    if a < 0.5 {
        // Reflection: Gamma(a) Gamma(1 - a) = pi / sin(pi a).
        let pi = core::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut sum = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        sum += c / (a + i as f64);
    }
    let t = a + G + 0.5;
    0.5 * (2.0 * core::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + sum.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-white series, uniform on [-1, 1).
    fn white(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = crate::split_mix::SplitMix64::new(seed);
        (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect()
    }

    #[test]
    fn chi_square_tail_at_table_values() {
        // The 5 % points of chi-square: 3.841 (1 dof), 18.307 (10), 124.342 (100).
        for (x, dof) in [(3.841_459, 1.0), (18.307_04, 10.0), (124.342_1, 100.0)] {
            let p = chi_square_survival(x, dof);
            assert!((p - 0.05).abs() < 1e-5, "{dof} dof: {p}");
        }
        // The median of 2 dof is 2 ln 2 (an exponential of mean 2).
        assert!((chi_square_survival(2.0 * 2f64.ln(), 2.0) - 0.5).abs() < 1e-12);
        assert_eq!(chi_square_survival(0.0, 3.0), 1.0);
        // ln Gamma(5) = ln 24, ln Gamma(0.5) = ln sqrt(pi).
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - core::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn autocorrelation_by_hand() {
        // x = 1, 2, 3, 4: deviations -1.5 -0.5 0.5 1.5, c0 = 5,
        // r1 = (-1.5 * -0.5 + -0.5 * 0.5 + 0.5 * 1.5) / 5 = 1.25 / 5 = 0.25.
        let r = autocorrelation(&[1.0, 2.0, 3.0, 4.0], 2);
        assert_eq!(r.len(), 3);
        assert!((r[0] - 1.0).abs() < 1e-15);
        assert!((r[1] - 0.25).abs() < 1e-15);
        // r2 = (-1.5 * 0.5 + -0.5 * 1.5) / 5 = -0.3.
        assert!((r[2] + 0.3).abs() < 1e-15);
        assert!(autocorrelation(&[2.0; 10], 3).is_empty());
    }

    #[test]
    fn ljung_box_passes_white_noise_and_rejects_an_ar1() {
        let e = white(2000, 7);
        let lb = ljung_box(&e, 20, 0).unwrap();
        assert_eq!(lb.dof, 20);
        assert!(lb.p_value > 0.01, "white: {lb:?}");
        // AR(1) with phi = 0.5: r1 about 0.5, Q in the hundreds.
        let mut ar = vec![0.0; e.len()];
        for i in 1..e.len() {
            ar[i] = 0.5 * ar[i - 1] + e[i];
        }
        let lb = ljung_box(&ar, 20, 0).unwrap();
        assert!(lb.q > 400.0 && lb.p_value < 1e-12, "AR(1): {lb:?}");
        assert_eq!(ljung_box(&e[..10], 10, 0), None);
        assert_eq!(ljung_box(&e, 5, 5), None);
    }

    #[test]
    fn newey_west_grows_with_positive_autocorrelation() {
        let e = white(4000, 3);
        // Uniform on [-1, 1): variance 1/3.
        let plain = newey_west_variance(&e, 0);
        assert!((plain - 1.0 / 3.0).abs() < 0.02, "{plain}");
        // Bandwidth on a white series changes little.
        assert!((newey_west_variance(&e, 10) - plain).abs() < 0.05);
        // AR(1) with phi = 0.5 has long-run variance sigma^2 / (1 - phi)^2 = 4/3, its plain
        // variance 4/9: the Bartlett estimate at a wide bandwidth approaches the former.
        let mut ar = vec![0.0; e.len()];
        for i in 1..e.len() {
            ar[i] = 0.5 * ar[i - 1] + e[i];
        }
        let long_run = newey_west_variance(&ar, 40);
        assert!(long_run > 1.1 && long_run < 1.5, "{long_run}");
        assert_eq!(newey_west_variance(&[], 3), 0.0);
    }
}
