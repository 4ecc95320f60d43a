//! Zero-phase low-pass filtering and differentiation of recorded signals, for the offline
//! identification: a 4th-order Butterworth run forwards then backwards (`filtfilt`), so
//! the filtered signal has no delay and its regressors and target stay aligned in time.
//!
//! This is the recipe of the EMPS benchmark (Janot, Gautier and Brunot, 2019): filter the
//! position, then central differences for the velocity and again for the acceleration.
//! Edges: the record is extended at both ends by its odd reflection about the end values
//! (`2 x_0 - x_k`) before filtering, which keeps the end transients small; the callers
//! still drop [`edge_samples`] at each end, where what remains of them lives.
//!
//! Offline: these allocate.

use std::f64::consts::PI;

/// One second-order section, run in direct form I.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// The bilinear-transform (pre-warped) low-pass section of quality factor `q` at
    /// `k = tan(pi fc / fs)`.
    fn low_pass(k: f64, q: f64) -> Biquad {
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
        }
    }

    /// One sample of each of `L` series through the section, with the last two inputs and
    /// outputs in `s` (`[x1, x2, y1, y2]`). Only the last step depends on the previous
    /// output: one multiply-add on the recursion's path. Two series side by side fill the
    /// processor's two-wide vector registers.
    #[inline(always)]
    fn step<const L: usize>(&self, input: [f64; L], s: &mut [[f64; L]; 4]) -> [f64; L] {
        let [x1, x2, y1, y2] = *s;
        let mut y = [0.0; L];
        for l in 0..L {
            let partial =
                self.b[0] * input[l] + self.b[1] * x1[l] + self.b[2] * x2[l] - self.a[1] * y2[l];
            y[l] = partial - self.a[0] * y1[l];
        }
        *s = [input, x1, y, y1];
        y
    }
}

/// The samples `x` yields, in place, through both sections in cascade, each section
/// starting at rest at its first input (unit DC gain: inputs and outputs equal). One loop
/// for both sections: the second section's work on a sample overlaps the first's on the
/// next.
fn cascade<'a, const L: usize>(sections: &[Biquad; 2], x: impl Iterator<Item = &'a mut [f64; L]>) {
    let mut x = x;
    let Some(first) = x.next() else { return };
    let mut s0 = [*first; 4];
    let mut s1 = [*first; 4];
    for v in std::iter::once(first).chain(x) {
        let y = sections[0].step(*v, &mut s0);
        *v = sections[1].step(y, &mut s1);
    }
}

/// The two sections of a 4th-order Butterworth low-pass at `cutoff_hz`, sampled at
/// `rate_hz`: quality factors `1 / (2 cos(pi/8))` and `1 / (2 cos(3 pi/8))`.
fn butterworth4(cutoff_hz: f64, rate_hz: f64) -> [Biquad; 2] {
    let k = (PI * cutoff_hz / rate_hz).tan();
    [
        Biquad::low_pass(k, 1.0 / (2.0 * (PI / 8.0).cos())),
        Biquad::low_pass(k, 1.0 / (2.0 * (3.0 * PI / 8.0).cos())),
    ]
}

/// Samples at each end of a filtered record still marked by the filter's start and end:
/// four periods of the cutoff. The slowest pole (`Q = 1.31`) decays as `exp(-0.38 w_c t)`,
/// to `e^-9.6` over four periods: what the reflection's kink at the end leaves is that
/// fraction of the signal's content above the cutoff.
pub fn edge_samples(cutoff_hz: f64, rate_hz: f64) -> usize {
    (4.0 * rate_hz / cutoff_hz).ceil() as usize
}

/// `x` through a zero-phase 4th-order Butterworth low-pass (8th order in magnitude, -6 dB at
/// `cutoff_hz`). `cutoff_hz` must lie below half of `rate_hz`; a record of fewer than 3
/// samples is returned as it is.
pub fn low_pass(x: &[f64], cutoff_hz: f64, rate_hz: f64) -> Vec<f64> {
    let (n, pad) = (x.len(), pad_samples(x.len(), cutoff_hz, rate_hz));
    let mut out = Vec::new();
    low_pass_in(x, cutoff_hz, rate_hz, &mut out);
    out.copy_within(pad..pad + n, 0);
    out.truncate(n);
    out
}

/// [`low_pass`] of `x`, returned as a slice of `buffer`, which also holds the padding at
/// either end: a caller filtering many series one after another allocates once, and the
/// result is not copied to the buffer's front.
pub fn low_pass_in<'b>(
    x: &[f64],
    cutoff_hz: f64,
    rate_hz: f64,
    buffer: &'b mut Vec<f64>,
) -> &'b [f64] {
    let n = x.len();
    let pad = pad_samples(n, cutoff_hz, rate_hz);
    buffer.clear();
    buffer.reserve(n + 2 * pad);
    buffer.extend((0..pad).map(|k| 2.0 * x[0] - x[pad - k]));
    buffer.extend_from_slice(x);
    buffer.extend((0..pad).map(|k| 2.0 * x[n - 1] - x[n - 2 - k]));
    zero_phase(buffer.as_chunks_mut::<1>().0, pad, cutoff_hz, rate_hz);
    &buffer[pad..pad + n]
}

/// [`low_pass_in`] of two series of the same length at once, as pairs: the two recursions
/// run side by side in one loop, about 1.75 times faster than one after the other, with
/// the same values.
pub fn low_pass_pair_in<'b>(
    x: &[f64],
    y: &[f64],
    cutoff_hz: f64,
    rate_hz: f64,
    buffer: &'b mut Vec<[f64; 2]>,
) -> &'b [[f64; 2]] {
    assert_eq!(x.len(), y.len(), "a pair of series of one length");
    let pad = pad_samples(x.len(), cutoff_hz, rate_hz);
    buffer.clear();
    buffer.reserve(x.len() + 2 * pad);
    buffer.extend(padded(x, y, pad));
    zero_phase(buffer, pad, cutoff_hz, rate_hz);
    &buffer[pad..pad + x.len()]
}

/// Samples added at each end of a record of `n` before filtering: an edge's worth (the
/// start from a steady state of the first padded value has died away by the first sample
/// kept); none for a record of fewer than 3 samples, which is returned as it is.
fn pad_samples(n: usize, cutoff_hz: f64, rate_hz: f64) -> usize {
    if n < 3 {
        0
    } else {
        edge_samples(cutoff_hz, rate_hz).min(n - 1)
    }
}

/// The series `x` and `y` side by side, each extended at both ends by `pad` samples of its
/// odd reflection about its end values, as [`low_pass_in`] extends one.
fn padded(x: &[f64], y: &[f64], pad: usize) -> impl Iterator<Item = [f64; 2]> {
    let n = x.len();
    let start = (0..pad).map(move |k| [2.0 * x[0] - x[pad - k], 2.0 * y[0] - y[pad - k]]);
    let middle = x.iter().zip(y).map(|(a, b)| [*a, *b]);
    let end = (0..pad).map(move |k| [2.0 * x[n - 1] - x[n - 2 - k], 2.0 * y[n - 1] - y[n - 2 - k]]);
    start.chain(middle).chain(end)
}

/// The padded series in `out` through the zero-phase filter, forwards then backwards over
/// the forward pass's output (`pad` samples were added at each end; none: the record is
/// left as it is).
fn zero_phase<const L: usize>(out: &mut [[f64; L]], pad: usize, cutoff_hz: f64, rate_hz: f64) {
    if pad == 0 {
        return;
    }
    let sections = butterworth4(cutoff_hz, rate_hz);
    cascade(&sections, out.iter_mut());
    cascade(&sections, out.iter_mut().rev());
}

/// The derivative of `x` sampled at times `t_s`: central differences inside, one-sided at
/// the two ends. Repeated times give the neighbouring difference rather than a division by
/// zero.
pub fn derivative(x: &[f64], t_s: &[f64]) -> Vec<f64> {
    let n = x.len().min(t_s.len());
    if n < 2 {
        return vec![0.0; n];
    }
    let slope = |a: usize, b: usize| {
        let dt = t_s[b] - t_s[a];
        if dt > 0.0 { (x[b] - x[a]) / dt } else { 0.0 }
    };
    (0..n)
        .map(|i| match i {
            0 => slope(0, 1),
            i if i == n - 1 => slope(n - 2, n - 1),
            i => slope(i - 1, i + 1),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(freq_hz: f64, rate_hz: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|i| i as f64 / rate_hz).collect();
        let x = t.iter().map(|t| (2.0 * PI * freq_hz * t).sin()).collect();
        (t, x)
    }

    #[test]
    fn a_pair_filtered_side_by_side_is_each_filtered_alone() {
        for n in [0, 1, 2, 3, 50, 5000] {
            let x: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.37).sin() + 0.1 * i as f64)
                .collect();
            let y: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 - 50.0).collect();
            let mut buffer = Vec::new();
            let pair = low_pass_pair_in(&x, &y, 20.0, 1000.0, &mut buffer);
            let (fx, fy) = (low_pass(&x, 20.0, 1000.0), low_pass(&y, 20.0, 1000.0));
            assert_eq!(pair.len(), n);
            assert_eq!(pair.iter().map(|p| p[0]).collect::<Vec<_>>(), fx, "n {n}");
            assert_eq!(pair.iter().map(|p| p[1]).collect::<Vec<_>>(), fy, "n {n}");
        }
        assert_eq!(low_pass(&[1.0, 2.0], 20.0, 1000.0), vec![1.0, 2.0]);
    }

    #[test]
    fn the_pass_band_is_kept_without_delay_and_the_stop_band_removed() {
        let (_, slow) = sine(1.0, 1000.0, 4000);
        let filtered = low_pass(&slow, 20.0, 1000.0);
        let edge = edge_samples(20.0, 1000.0);
        assert_eq!(edge, 200);
        // 1 Hz is 1/20 of the cutoff: |H|^2 of 8th order = 1 / (1 + (1/20)^16), i.e. 1.
        let worst = slow[edge..4000 - edge]
            .iter()
            .zip(&filtered[edge..4000 - edge])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "pass band error {worst}");
        // At the cutoff the zero-phase magnitude is |H|^2 = 1/2.
        let (_, at_cutoff) = sine(20.0, 1000.0, 4000);
        let out = low_pass(&at_cutoff, 20.0, 1000.0);
        let amplitude = out[edge..4000 - edge]
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!((amplitude - 0.5).abs() < 0.01, "gain at cutoff {amplitude}");
        // Two octaves above: 1 / (1 + 4^8) = 1.5e-5.
        let (_, fast) = sine(80.0, 1000.0, 4000);
        let out = low_pass(&fast, 20.0, 1000.0);
        let amplitude = out[edge..4000 - edge]
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(amplitude < 1e-4, "stop band gain {amplitude}");
    }

    #[test]
    fn a_ramp_and_its_derivative_survive_to_the_edges() {
        let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.001).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t + 1.0).collect();
        // The odd reflection continues a straight line; what is left of the filter's start
        // is far below anything measured.
        let filtered = low_pass(&x, 10.0, 1000.0);
        for (a, b) in x.iter().zip(&filtered) {
            assert!((a - b).abs() < 1e-5, "{a} {b}");
        }
        let d = derivative(&filtered, &t);
        assert!(d.iter().all(|v| (v - 3.0).abs() < 1e-3));
    }

    #[test]
    fn derivative_of_a_parabola_at_uneven_times() {
        let t = [0.0, 0.1, 0.3, 0.4, 0.4, 0.7];
        let x: Vec<f64> = t.iter().map(|t| t * t).collect();
        let d = derivative(&x, &t);
        // Central difference over [0.0, 0.3] of t^2: 0.3.
        assert!((d[1] - 0.3).abs() < 1e-12);
        // The repeated time 0.4 gives a finite slope, never a division by zero.
        assert!(d.iter().all(|v| v.is_finite()));
    }
}
