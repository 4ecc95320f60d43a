//! Zero-phase low-pass filtering and differentiation of recorded signals, for
//! identification: velocities and accelerations from sampled positions, and the torques
//! through the same filter so that both sides of `tau = Y(q, dq, ddq) phi` see the same
//! (zero) delay (`001_39357a64c1087311.txt` sec. 2.2.4 low-pass filters the motion data).
//!
//! The filter is a second-order Butterworth low-pass (bilinear transform with the cut-off
//! prewarped) run forwards and then backwards: the phase cancels, the magnitude is
//! `1 / (1 + (f / f_c)^4)`, half (-6 dB) at the cut-off. A causal filter would delay `q`,
//! and the recorded velocity of the loop's own estimator lags for that reason. The ends are
//! padded with the signal reflected about its end value, so that a run starting from rest
//! starts without a filter transient. Derivatives are central differences of the filtered
//! signal. Offline: these allocate.

/// Coefficients of the second-order Butterworth section, `a0 = 1`.
#[derive(Debug, Clone, Copy)]
struct Section {
    b: [f64; 3],
    a: [f64; 2],
}

impl Section {
    fn butterworth(cutoff_hz: f64, sample_hz: f64) -> Section {
        let k = (core::f64::consts::PI * cutoff_hz / sample_hz).tan();
        let root2 = core::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + root2 * k + k * k);
        let b0 = k * k * norm;
        Section {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - root2 * k + k * k) * norm],
        }
    }

    /// Filters `x` in place, starting from the steady state of its first value.
    fn run(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        for v in x.iter_mut() {
            let x0 = *v;
            let y0 =
                self.b[0] * x0 + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            (x2, x1, y2, y1) = (x1, x0, y1, y0);
            *v = y0;
        }
    }
}

/// `x` sampled at `sample_hz` through the zero-phase Butterworth low-pass of cut-off
/// `cutoff_hz`; `None` unless `0 < cutoff_hz < sample_hz / 2`.
pub fn low_pass(x: &[f64], cutoff_hz: f64, sample_hz: f64) -> Option<Vec<f64>> {
    if !(cutoff_hz > 0.0 && cutoff_hz < 0.5 * sample_hz) {
        return None;
    }
    let n = x.len();
    if n < 2 {
        return Some(x.to_vec());
    }
    let section = Section::butterworth(cutoff_hz, sample_hz);
    // Two periods of the cut-off on each side, at most the signal's length.
    let pad = ((2.0 * sample_hz / cutoff_hz).ceil() as usize).min(n - 1);
    let mut padded = Vec::with_capacity(n + 2 * pad);
    padded.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
    padded.extend_from_slice(x);
    padded.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
    section.run(&mut padded);
    padded.reverse();
    section.run(&mut padded);
    padded.reverse();
    Some(padded[pad..pad + n].to_vec())
}

/// `dx/dt` of `x` sampled every `dt_s`: central differences, one-sided at the ends.
pub fn derivative(x: &[f64], dt_s: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|k| match (k, n) {
            (_, 0 | 1) => 0.0,
            (0, _) => (x[1] - x[0]) / dt_s,
            (k, n) if k == n - 1 => (x[k] - x[k - 1]) / dt_s,
            (k, _) => (x[k + 1] - x[k - 1]) / (2.0 * dt_s),
        })
        .collect()
}

/// `d^2x/dt^2` of `x` sampled every `dt_s`: central second differences, the neighbour's at
/// the ends.
pub fn second_derivative(x: &[f64], dt_s: f64) -> Vec<f64> {
    let n = x.len();
    if n < 3 {
        return vec![0.0; n];
    }
    let inner = |k: usize| (x[k + 1] - 2.0 * x[k] + x[k - 1]) / (dt_s * dt_s);
    (0..n).map(|k| inner(k.clamp(1, n - 2))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::split_mix::SplitMix64;

    #[test]
    fn a_slow_sine_passes_without_delay_and_differentiates() {
        let (fs, fc, f) = (1000.0, 10.0, 1.0);
        let w = core::f64::consts::TAU * f;
        let t: Vec<f64> = (0..5000).map(|k| k as f64 / fs).collect();
        let x: Vec<f64> = t.iter().map(|t| (w * t).sin()).collect();
        let y = low_pass(&x, fc, fs).unwrap();
        // Gain 1 / (1 + (1/10)^4) = 0.9999; no phase: the difference is ~1e-4.
        let worst = (500..4500).map(|k| (y[k] - x[k]).abs()).fold(0.0, f64::max);
        assert!(worst < 3e-4, "{worst}");
        let dt = 1.0 / fs;
        let dy = derivative(&y, dt);
        let ddy = second_derivative(&y, dt);
        for k in (500..4500).step_by(97) {
            // cos and -sin times w and w^2 (6.283 and 39.48); central differences are
            // O((w dt)^2) = 4e-5 relative.
            assert!((dy[k] - w * (w * t[k]).cos()).abs() < 3e-3, "dq at {k}");
            assert!(
                (ddy[k] + w * w * (w * t[k]).sin()).abs() < 2e-2,
                "ddq at {k}"
            );
        }
    }

    #[test]
    fn half_amplitude_at_the_cut_off_and_white_noise_shrinks() {
        let (fs, fc) = (1000.0, 10.0);
        let w = core::f64::consts::TAU * fc;
        let x: Vec<f64> = (0..20_000).map(|k| (w * k as f64 / fs).cos()).collect();
        let y = low_pass(&x, fc, fs).unwrap();
        let peak = y[5000..15_000].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!((peak - 0.5).abs() < 0.005, "{peak}");

        // Noise power through |H|^4 = 1 / (1 + (f/fc)^4)^2: its bandwidth is
        // fc * 3 pi / (8 sqrt 2) = 0.8330 fc, so sigma shrinks by sqrt(8.330 / 500) = 0.1291.
        let mut rng = SplitMix64::new(5);
        let noise: Vec<f64> = (0..200_000).map(|_| rng.gaussian()).collect();
        let y = low_pass(&noise, fc, fs).unwrap();
        let inner = &y[1000..199_000];
        let sigma = (inner.iter().map(|v| v * v).sum::<f64>() / inner.len() as f64).sqrt();
        assert!((sigma - 0.1291).abs() < 0.006, "{sigma}");

        assert!(low_pass(&x, 600.0, fs).is_none());
        assert!(low_pass(&x, 0.0, fs).is_none());
    }

    #[test]
    fn a_run_from_rest_has_no_start_transient() {
        // At rest at 0.3 for 1 s, then a ramp: the filtered start stays at 0.3 (a filter
        // started from zero would climb to it for ~100 ms). The non-causal filter sees the
        // ramp coming only in its last ~0.4 s (2e-6 at 0.4 s before it, 2e-9 at 0.7 s).
        let x: Vec<f64> = (0..3000)
            .map(|k| {
                0.3 + if k > 1000 {
                    (k - 1000) as f64 * 1e-3
                } else {
                    0.0
                }
            })
            .collect();
        let y = low_pass(&x, 5.0, 1000.0).unwrap();
        let start = y[..300].iter().fold(0.0_f64, |m, v| m.max((v - 0.3).abs()));
        assert!(start < 1e-8, "{start:e}");
        assert_eq!(derivative(&[1.0], 0.1), [0.0]);
        assert_eq!(second_derivative(&[1.0, 2.0], 0.1), [0.0, 0.0]);
    }
}
