//! `tanh` from one `exp`, for the hot loops that evaluate it many times a step: the
//! residual diagnosis's Coulomb and Stribeck columns, and the ANN-UKF's hidden layer
//! (000_e3691d2c67c97e6f.txt eq. 1), 300 times per axis and cycle.

/// `tanh x`, which is +-1 in f64 beyond |x| = 19.1. Inside, `(1 - e^-2|x|) / (1 + e^-2|x|)`
/// with its sign: one `exp`, about half the cost of the library's `tanh`, and within 3e-16
/// of it (absolute; relative to 1, the function's scale).
pub fn saturating_tanh(x: f64) -> f64 {
    if x.abs() > 20.0 {
        x.signum()
    } else {
        let t = (-2.0 * x.abs()).exp();
        ((1.0 - t) / (1.0 + t)).copysign(x)
    }
}

#[cfg(test)]
mod tests {
    use super::saturating_tanh;

    #[test]
    fn the_saturating_tanh_is_the_library_tanh_to_rounding() {
        let mut worst: f64 = 0.0;
        for i in -30_000..=30_000 {
            let x = f64::from(i) * 1e-3;
            worst = worst.max((saturating_tanh(x) - x.tanh()).abs());
        }
        for x in [1e-300, 1e-12, -1e-8, 0.0] {
            worst = worst.max((saturating_tanh(x) - x.tanh()).abs());
        }
        assert!(worst <= 3e-16, "{worst:e}");
        assert_eq!(saturating_tanh(0.0), 0.0);
        assert_eq!(saturating_tanh(25.0), 1.0);
        assert_eq!(saturating_tanh(-25.0), -1.0);
        assert!(saturating_tanh(f64::NAN).is_nan());
    }
}
