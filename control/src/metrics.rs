//! Tracking-error metrics in one place, for the loop's statistics, tests, benches,
//! `exod --summary-json` and reports: RMSE, MAE, largest absolute error, R^2, and the
//! integral indices IAE, ITAE, ISE.
//!
//! [`TrackingMetrics`] is a streaming accumulator: fixed size, `Copy`, no allocation, O(1) per
//! sample, so the real-time loop can keep one per joint. [`TrackingMetrics::from_series`] is
//! the batch form over slices for tests and reports.
//!
//! # Units
//!
//! The accumulator is unit-agnostic. It is fed values in one unit `u` (in this workspace SI:
//! angles in rad, torques in N m) and times in seconds, and reports
//!
//! | metric | unit |
//! |---|---|
//! | [`rmse`](TrackingMetrics::rmse), [`mae`](TrackingMetrics::mae), [`max_abs`](TrackingMetrics::max_abs) | `u` |
//! | [`r_squared`](TrackingMetrics::r_squared) | 1 |
//! | [`iae`](TrackingMetrics::iae) | `u s` |
//! | [`itae`](TrackingMetrics::itae) | `u s^2` |
//! | [`ise`](TrackingMetrics::ise) | `u^2 s` |
//!
//! Converting to a report unit is linear for everything but ISE, which scales with the square
//! of the factor (rad -> deg: `ise * (180/pi)^2`).
//!
//! # Definitions
//!
//! The error of sample `k` is `e_k = reference_k - measured_k` (the sign the laws use).
//! Over `N` samples:
//!
//! * RMSE `= sqrt(sum e_k^2 / N)` (000_e3691d2c67c97e6f.txt eq. (10), 001_39357a64c1087311.txt
//!   eq. (12));
//! * MAE `= sum |e_k| / N` (001_39357a64c1087311.txt eq. (13));
//! * max `= max |e_k|`;
//! * R^2 `= 1 - SS_res / SS_tot` with `SS_res = sum (reference_k - measured_k)^2` and
//!   `SS_tot = sum (reference_k - mean(reference))^2`: the reference is the observed series
//!   `y`, the measured one the prediction `y_hat`, so R^2 is the share of the reference's
//!   variation the measured motion reproduces. 1 is perfect tracking, 0 is no better than
//!   holding the reference's mean, and it is negative when worse than that; it is undefined
//!   (`None`) when the reference is constant. 001_39357a64c1087311.txt eq. (22) writes R^2 as
//!   `sum (y_hat - mean y)^2 / sum (y - mean y)^2` (explained over total); the two agree only
//!   for a least-squares fit with intercept. For a tracking loop they do not: a constant offset
//!   of the measured motion raises eq. (22) above 1, whereas `1 - SS_res/SS_tot` penalises it.
//!   This module uses `1 - SS_res / SS_tot` throughout.
//!
//! The integral indices are those of 004_1d319cf167602594.txt sec. 4, integrals over time from
//! the start of the evaluation `t = 0`:
//! IAE `= int |e(t)| dt`, ITAE `= int t |e(t)| dt`, ISE `= int e(t)^2 dt`. Sample `k` stands for
//! the interval `[t_k, t_k + dt_k)` (rectangle rule, left end point):
//! IAE `= sum |e_k| dt_k`, ITAE `= sum t_k |e_k| dt_k`, ISE `= sum e_k^2 dt_k`.
//! The caller passes `t_k` (time since the start of the evaluation) and `dt_k`;
//! [`from_series`](TrackingMetrics::from_series) uses `t_k = k dt`, so its first sample is at
//! `t = 0` and weighs nothing in ITAE.
//!
//! # Numerics
//!
//! The residual `e_k` is formed per sample, so a large common offset of reference and
//! measured cancels exactly in that subtraction and never in a sum. `SS_tot` is accumulated
//! with Welford's update of the reference's running mean and sum of squared deviations, so a
//! large offset of the reference (an angle of 100 rad, a force of 10 kN) does not cancel
//! catastrophically as `sum y^2 - N mean^2` would. The other sums are of non-negative terms.
//! Non-finite inputs are not filtered: a NaN sample makes the sums (and hence RMSE, MAE, R^2
//! and the integrals) NaN; [`max_abs`](TrackingMetrics::max_abs) ignores NaN.

/// Streaming accumulator of tracking-error metrics; see the [module documentation](self) for
/// the definitions and units. Allocation-free and `Copy`; [`Default`] is the empty
/// accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingMetrics {
    samples: u64,
    /// `sum e_k^2`, u^2 (`SS_res`).
    sum_sq: f64,
    /// `sum |e_k|`, u.
    sum_abs: f64,
    /// `max |e_k|`, u.
    max_abs: f64,
    /// `sum |e_k| dt_k`, u s.
    iae: f64,
    /// `sum t_k |e_k| dt_k`, u s^2.
    itae: f64,
    /// `sum e_k^2 dt_k`, u^2 s.
    ise: f64,
    /// Running mean of the reference, u (Welford).
    reference_mean: f64,
    /// Running `sum (reference_k - mean)^2`, u^2 (Welford; `SS_tot`).
    reference_ss: f64,
}

impl TrackingMetrics {
    /// The empty accumulator.
    pub const fn new() -> TrackingMetrics {
        TrackingMetrics {
            samples: 0,
            sum_sq: 0.0,
            sum_abs: 0.0,
            max_abs: 0.0,
            iae: 0.0,
            itae: 0.0,
            ise: 0.0,
            reference_mean: 0.0,
            reference_ss: 0.0,
        }
    }

    /// Adds one sample: `reference` and `measured` at time `t_s` (s since the start of the
    /// evaluation, the `t` of ITAE), standing for an interval of `dt_s` seconds. Returns the
    /// sample's error `reference - measured`.
    pub fn push(&mut self, t_s: f64, reference: f64, measured: f64, dt_s: f64) -> f64 {
        let error = reference - measured;
        let abs = error.abs();
        let sq = error * error;
        self.samples += 1;
        self.sum_sq += sq;
        self.sum_abs += abs;
        self.max_abs = self.max_abs.max(abs);
        self.iae += abs * dt_s;
        self.itae += t_s * abs * dt_s;
        self.ise += sq * dt_s;
        let delta = reference - self.reference_mean;
        self.reference_mean += delta / self.samples as f64;
        self.reference_ss += delta * (reference - self.reference_mean);
        error
    }

    /// The metrics of a uniformly sampled run: sample `k` at `t_k = k dt_s` (the first at
    /// `t = 0`), each standing for `dt_s` seconds.
    ///
    /// # Panics
    /// If `reference` and `measured` differ in length.
    pub fn from_series(reference: &[f64], measured: &[f64], dt_s: f64) -> TrackingMetrics {
        assert_eq!(
            reference.len(),
            measured.len(),
            "reference and measured series differ in length"
        );
        let mut metrics = TrackingMetrics::new();
        for (k, (&r, &m)) in reference.iter().zip(measured).enumerate() {
            metrics.push(k as f64 * dt_s, r, m, dt_s);
        }
        metrics
    }

    /// Samples added.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Whether no sample has been added.
    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }

    /// Root-mean-square error, u; 0 with no samples.
    pub fn rmse(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            (self.sum_sq / self.samples as f64).sqrt()
        }
    }

    /// Mean absolute error, u; 0 with no samples.
    pub fn mae(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            self.sum_abs / self.samples as f64
        }
    }

    /// Largest absolute error, u; 0 with no samples.
    pub fn max_abs(&self) -> f64 {
        self.max_abs
    }

    /// Coefficient of determination of the measured series against the reference,
    /// `1 - SS_res / SS_tot` (see the [module documentation](self)); `None` with no samples
    /// or a constant reference (`SS_tot = 0`).
    pub fn r_squared(&self) -> Option<f64> {
        (self.samples > 0 && self.reference_ss > 0.0).then(|| 1.0 - self.sum_sq / self.reference_ss)
    }

    /// Integral of the absolute error, u s (004_1d319cf167602594.txt sec. 4).
    pub fn iae(&self) -> f64 {
        self.iae
    }

    /// Integral of time times the absolute error, u s^2 (004_1d319cf167602594.txt sec. 4).
    pub fn itae(&self) -> f64 {
        self.itae
    }

    /// Integral of the squared error, u^2 s (004_1d319cf167602594.txt sec. 4).
    pub fn ise(&self) -> f64 {
        self.ise
    }

    /// Residual sum of squares `sum (reference - measured)^2`, u^2.
    pub fn ss_res(&self) -> f64 {
        self.sum_sq
    }

    /// Total sum of squares of the reference about its mean, u^2.
    pub fn ss_tot(&self) -> f64 {
        self.reference_ss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn the_empty_accumulator_reports_zeros_and_no_r_squared() {
        let m = TrackingMetrics::new();
        assert_eq!(m, TrackingMetrics::default());
        assert!(m.is_empty());
        assert_eq!(m.samples(), 0);
        assert_eq!(
            [m.rmse(), m.mae(), m.max_abs(), m.iae(), m.itae(), m.ise()],
            [0.0; 6]
        );
        assert_eq!(m.r_squared(), None);
    }

    /// e = [1, -2, 3] at dt = 0.5 s, t_k = k dt = [0, 0.5, 1.0] s.
    #[test]
    fn hand_computed_errors() {
        let m = TrackingMetrics::from_series(&[1.0, -2.0, 3.0], &[0.0; 3], 0.5);
        assert_eq!(m.samples(), 3);
        assert!(close(m.rmse(), (14.0_f64 / 3.0).sqrt()));
        assert!(close(m.mae(), 2.0));
        assert_eq!(m.max_abs(), 3.0);
        // (1 + 2 + 3) * 0.5
        assert!(close(m.iae(), 3.0));
        // (1 + 4 + 9) * 0.5
        assert!(close(m.ise(), 7.0));
        // (0 * 1 + 0.5 * 2 + 1.0 * 3) * 0.5
        assert!(close(m.itae(), 2.0));
        // mean 2/3; SS_tot = (1/9 + 64/9 + 49/9) = 114/9; SS_res = 14.
        assert!(close(m.ss_tot(), 114.0 / 9.0));
        assert!(close(m.r_squared().unwrap(), 1.0 - 14.0 * 9.0 / 114.0));
    }

    #[test]
    fn the_sign_of_the_error_is_reference_minus_measured() {
        let mut m = TrackingMetrics::new();
        assert_eq!(m.push(0.0, 1.0, 3.0, 0.001), -2.0);
        assert_eq!(m.max_abs(), 2.0);
    }

    #[test]
    fn r_squared_of_a_known_series() {
        // SS_tot = 4 + 1 + 0 + 1 + 4 = 10, SS_res = 0.25 + 0 + 0.25 + 0 + 0 = 0.5.
        let reference = [1.0, 2.0, 3.0, 4.0, 5.0];
        let measured = [1.5, 2.0, 2.5, 4.0, 5.0];
        let m = TrackingMetrics::from_series(&reference, &measured, 0.001);
        assert!(close(m.r_squared().unwrap(), 0.95));
        assert_eq!(
            TrackingMetrics::from_series(&reference, &reference, 0.001).r_squared(),
            Some(1.0)
        );
    }

    #[test]
    fn an_offset_lowers_r_squared_below_one() {
        // measured = reference + 1: SS_res = 3, SS_tot = 2 (001_39357a64c1087311.txt eq. (22)
        // would give 5/2 here).
        let m = TrackingMetrics::from_series(&[1.0, 2.0, 3.0], &[2.0, 3.0, 4.0], 0.001);
        assert!(close(m.r_squared().unwrap(), -0.5));
    }

    #[test]
    fn a_constant_reference_has_no_r_squared() {
        let m = TrackingMetrics::from_series(&[0.3; 4], &[0.1, 0.2, 0.3, 0.4], 0.001);
        assert_eq!(m.ss_tot(), 0.0);
        assert_eq!(m.r_squared(), None);
        assert!(close(m.mae(), 0.1));
    }
}
