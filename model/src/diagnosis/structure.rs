//! Is a held-out residual noise, and if not, what does it depend on?
//!
//! - Whiteness: Ljung-Box on the residual taken every `step` samples, `step` long enough
//!   that noise filtered at the cutoff decorrelates (`rate / cutoff`) and short enough that
//!   structure at the signal's bandwidth `B` still correlates (`rate / (10 B)`, the larger
//!   of the two). `B` is Rice's mean frequency of the position, `rms(dq) / (2 pi rms(q -
//!   mean q))`: the frequency of a sine, a weighted mean for anything else.
//! - Dependence: each candidate variable gets a flexible model of the residual (bin means
//!   over position, velocity, acceleration, and over the direction of motion; the three strongest
//!   periodic components in time), fitted on one half of the held-out residual and scored
//!   on the other (both ways round). A variable counts when it explains at least
//!   [`EXPLAINED`] of the variance it is scored on. The physical variables go first,
//!   greedily, each on what the previous ones left; time goes last, so that a residual that
//!   is a function of the position is not blamed on time because the position is periodic.

use std::f64::consts::TAU;

use crate::residual::{autocorrelation, ljung_box};

use super::fit::rms;

/// The share of a residual's variance a variable must explain to be named.
pub const EXPLAINED: f64 = 0.05;

/// What the residual was found to depend on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variable {
    /// The joint's position.
    Position,
    /// The joint's velocity.
    Velocity,
    /// The joint's acceleration.
    Acceleration,
    /// The direction of motion, and of the last motion at rest.
    Direction,
    /// Time: a periodic component or a drift.
    Time,
}

impl Variable {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Variable::Position => "position",
            Variable::Velocity => "velocity",
            Variable::Acceleration => "acceleration",
            Variable::Direction => "direction",
            Variable::Time => "time",
        }
    }
}

/// The tests of one residual.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualTests {
    /// Ljung-Box `p` of the thinned residual (1 when too short to test).
    pub ljung_box_p: f64,
    /// Lags of the Ljung-Box test.
    pub lags: usize,
    /// The thinning step, samples, and the samples tested.
    pub step: usize,
    /// See `step`.
    pub tested: usize,
    /// Autocorrelation of the thinned residual at lags `1..=lags`.
    pub autocorrelation: Vec<f64>,
    /// What the residual depends on, strongest first, with the share each explains.
    pub depends_on: Vec<(Variable, f64)>,
    /// Largest cross-correlation of the thinned residual with the position, velocity and
    /// acceleration at lags `-lags..=lags`: (channel, value, lag in samples of `step`).
    pub cross_correlation: Vec<(&'static str, f64, isize)>,
}

/// The held-out rows' signals a residual is tested against.
pub(crate) struct HeldOut<'a> {
    pub residual: &'a [f64],
    pub t_s: &'a [f64],
    pub q: &'a [f64],
    pub dq: &'a [f64],
    pub ddq: &'a [f64],
    pub moving_speed: f64,
    /// The zero-phase filter's cutoff, when the record was filtered.
    pub cutoff_hz: Option<f64>,
}

/// The thinning step for `rate_hz`, the filter's cutoff and the signal's bandwidth, at most
/// a 50th of the `samples`.
pub(crate) fn thinning_step(
    rate_hz: f64,
    cutoff_hz: Option<f64>,
    bandwidth_hz: f64,
    samples: usize,
) -> usize {
    let from_cutoff = cutoff_hz.map_or(1.0, |fc| (rate_hz / fc).ceil().max(1.0));
    let from_signal = if bandwidth_hz > 0.0 {
        (rate_hz / (10.0 * bandwidth_hz)).floor()
    } else {
        f64::INFINITY
    };
    let step = from_cutoff.max(from_signal).max(1.0);
    (step.min((samples / 50).max(1) as f64)) as usize
}

/// Rice's mean frequency of `q`, Hz (0 for a constant position).
pub(crate) fn bandwidth_hz(q: &[f64], dq: &[f64]) -> f64 {
    let mean = q.iter().sum::<f64>() / q.len().max(1) as f64;
    let spread = rms(&q.iter().map(|v| v - mean).collect::<Vec<_>>());
    if spread > 0.0 {
        rms(dq) / (TAU * spread)
    } else {
        0.0
    }
}

/// Tests `held` with the thinning `step`.
pub(crate) fn test_residual(held: &HeldOut, step: usize) -> ResidualTests {
    let thin = |x: &[f64]| -> Vec<f64> { x.iter().step_by(step).copied().collect() };
    let r = thin(held.residual);
    let lags = 20.min(r.len() / 5).max(1);
    let ljung = ljung_box(&r, lags, 0);
    let acf = autocorrelation(&r, lags);
    let cross = [
        ("position", held.q),
        ("velocity", held.dq),
        ("acceleration", held.ddq),
    ]
    .into_iter()
    .map(|(name, x)| {
        let (value, lag) = strongest_cross_correlation(&r, &thin(x), lags as isize);
        (name, value, lag)
    })
    .collect();
    ResidualTests {
        ljung_box_p: ljung.map_or(1.0, |l| l.p_value),
        lags,
        step,
        tested: r.len(),
        autocorrelation: acf.get(1..).map(<[f64]>::to_vec).unwrap_or_default(),
        depends_on: dependence(held),
        cross_correlation: cross,
    }
}

fn strongest_cross_correlation(r: &[f64], x: &[f64], max_lag: isize) -> (f64, isize) {
    let n = r.len().min(x.len());
    let centred = |v: &[f64]| {
        let m = v[..n].iter().sum::<f64>() / n as f64;
        v[..n].iter().map(|a| a - m).collect::<Vec<_>>()
    };
    let (a, b) = (centred(r), centred(x));
    let norm = (a.iter().map(|v| v * v).sum::<f64>() * b.iter().map(|v| v * v).sum::<f64>()).sqrt();
    if norm == 0.0 {
        return (0.0, 0);
    }
    let mut best: (f64, isize) = (0.0, 0);
    for lag in -max_lag..=max_lag {
        let s: f64 = (0..n as isize)
            .filter_map(|i| {
                let j = i + lag;
                (j >= 0 && (j as usize) < n).then(|| a[i as usize] * b[j as usize])
            })
            .sum::<f64>()
            / norm;
        if s.abs() > best.0.abs() {
            best = (s, lag);
        }
    }
    best
}

/// A fitted description of a residual by one variable.
trait Explainer {
    /// Fits on `rows` of the residual `r`; returns the prediction at every row.
    fn fit_predict(&self, r: &[f64], fit: &[usize], all: usize) -> Vec<f64>;
}

/// Means over bins of equal count of a variable.
struct Bins<'a> {
    x: &'a [f64],
    count: usize,
}

impl Explainer for Bins<'_> {
    fn fit_predict(&self, r: &[f64], fit: &[usize], all: usize) -> Vec<f64> {
        let mut values: Vec<f64> = fit.iter().map(|&i| self.x[i]).collect();
        values.sort_by(f64::total_cmp);
        let edges: Vec<f64> = (1..self.count)
            .map(|b| values[b * values.len() / self.count])
            .collect();
        let bin = |v: f64| edges.partition_point(|e| *e <= v);
        let mut sum = vec![0.0; self.count];
        let mut n = vec![0usize; self.count];
        for &i in fit {
            let b = bin(self.x[i]);
            sum[b] += r[i];
            n[b] += 1;
        }
        (0..all)
            .map(|i| {
                let b = bin(self.x[i]);
                if n[b] > 0 { sum[b] / n[b] as f64 } else { 0.0 }
            })
            .collect()
    }
}

/// The three strongest sinusoids in time (and a mean), each frequency found by a
/// periodogram over the fit rows.
struct Periodic<'a> {
    t_s: &'a [f64],
    /// The filter's cutoff (infinite for an unfiltered record), Hz.
    cutoff_hz: f64,
}

impl Explainer for Periodic<'_> {
    fn fit_predict(&self, r: &[f64], fit: &[usize], all: usize) -> Vec<f64> {
        let t = |i: usize| self.t_s[i];
        let span = t(fit[fit.len() - 1]) - t(fit[0]);
        let mean = fit.iter().map(|&i| r[i]).sum::<f64>() / fit.len() as f64;
        let mut left: Vec<f64> = r.iter().map(|v| v - mean).collect();
        let mut prediction = vec![mean; all];
        if span <= 0.0 {
            return prediction;
        }
        let rate = (fit.len() - 1) as f64 / span;
        // Nothing passed the filter above its cutoff.
        let f_max = (0.5 * rate).min(50.0).min(self.cutoff_hz);
        let df = 0.25 / span;
        // The frequencies tried, as `f += df` steps them.
        let mut frequencies = Vec::new();
        let mut f = 1.5 / span;
        while f <= f_max {
            frequencies.push(f);
            f += df;
        }
        for _ in 0..3 {
            let mut best = (0.0, 0.0, 0.0, 0.0);
            // Four frequencies at a time (the last group padded with its last): their
            // phasors turn side by side.
            for group in frequencies.chunks(LANES) {
                let w: [f64; LANES] = std::array::from_fn(|l| TAU * group[l.min(group.len() - 1)]);
                let sums = projections(&w, fit, self.t_s, &left);
                for (l, &(s, c, ss, cc)) in sums.iter().enumerate().take(group.len()) {
                    let power = s * s / ss.max(1e-12) + c * c / cc.max(1e-12);
                    if power > best.0 {
                        best = (power, w[l], s / ss.max(1e-12), c / cc.max(1e-12));
                    }
                }
            }
            let (_, w, a, b) = best;
            if w == 0.0 {
                break;
            }
            for i in 0..all {
                let (si, ci) = (w * t(i)).sin_cos();
                let v = a * si + b * ci;
                prediction[i] += v;
                left[i] -= v;
            }
        }
        prediction
    }
}

/// Frequencies a periodogram projects on at once.
const LANES: usize = 4;

/// For each angular frequency `w`, the sums over the rows `fit` of `left sin(w t)`,
/// `left cos(w t)`, `sin^2` and `cos^2`. The phasor `e^{i w t}` is rotated from row to row
/// (the rows are mostly evenly spaced: the step's rotation is recomputed only when it
/// changes by more than rounding), and set afresh every 256 rows against rounding.
fn projections(
    w: &[f64; LANES],
    fit: &[usize],
    t_s: &[f64],
    left: &[f64],
) -> [(f64, f64, f64, f64); LANES] {
    let t = |i: usize| t_s[i];
    let mut sums = [(0.0, 0.0, 0.0, 0.0); LANES];
    let mut phasor: [(f64, f64); LANES] = std::array::from_fn(|l| (w[l] * t(fit[0])).sin_cos());
    let mut step = f64::NAN;
    let mut rotation = [(0.0, 1.0); LANES];
    for (k, &i) in fit.iter().enumerate() {
        if k > 0 {
            if k % 256 == 0 {
                for l in 0..LANES {
                    phasor[l] = (w[l] * t(i)).sin_cos();
                }
            } else {
                // Steps of a uniform record differ in their last bits (the times' rounding,
                // ~1e-12 of a step at 100 s): those share a rotation, off by at most 4e-7
                // rad over the 256 rows at the highest frequency tried (50 Hz).
                let dt = t(i) - t(fit[k - 1]);
                if (dt - step).abs() > 1e-9 * dt.abs() || step.is_nan() {
                    step = dt;
                    for l in 0..LANES {
                        rotation[l] = (w[l] * dt).sin_cos();
                    }
                }
                for l in 0..LANES {
                    let (si, ci) = phasor[l];
                    let (rs, rc) = rotation[l];
                    phasor[l] = (si * rc + ci * rs, ci * rc - si * rs);
                }
            }
        }
        for l in 0..LANES {
            let (si, ci) = phasor[l];
            let (s, c, ss, cc) = &mut sums[l];
            *s += left[i] * si;
            *c += left[i] * ci;
            *ss += si * si;
            *cc += ci * ci;
        }
    }
    sums
}

/// Direction classes: moving up, moving down, at rest after each.
struct Direction<'a> {
    dq: &'a [f64],
    moving_speed: f64,
}

impl Explainer for Direction<'_> {
    fn fit_predict(&self, r: &[f64], fit: &[usize], all: usize) -> Vec<f64> {
        let mut last = 0.0;
        let class: Vec<usize> = self
            .dq
            .iter()
            .map(|v| {
                if v.abs() > self.moving_speed {
                    last = v.signum();
                    if *v > 0.0 { 0 } else { 1 }
                } else if last > 0.0 {
                    2
                } else {
                    3
                }
            })
            .collect();
        let mut sum = [0.0; 4];
        let mut n = [0usize; 4];
        for &i in fit {
            sum[class[i]] += r[i];
            n[class[i]] += 1;
        }
        (0..all)
            .map(|i| {
                let c = class[i];
                if n[c] > 0 { sum[c] / n[c] as f64 } else { 0.0 }
            })
            .collect()
    }
}

/// Share of the variance of `r` on `rows` that `prediction` removes (about the mean of the
/// rows its model was fitted on, so a constant counts for nothing).
fn explained(r: &[f64], prediction: &[f64], rows: &[usize], fit_mean: f64) -> f64 {
    let total: f64 = rows.iter().map(|&i| (r[i] - fit_mean).powi(2)).sum();
    if total <= 0.0 {
        return 0.0;
    }
    let left: f64 = rows.iter().map(|&i| (r[i] - prediction[i]).powi(2)).sum();
    1.0 - left / total
}

/// Two-fold score of `model` on `r`: fit on each half, score on the other, average.
fn cross_validated(model: &dyn Explainer, r: &[f64]) -> f64 {
    let n = r.len();
    let (first, second): (Vec<usize>, Vec<usize>) = ((0..n / 2).collect(), (n / 2..n).collect());
    let mut score = 0.0;
    for (fit, test) in [(&first, &second), (&second, &first)] {
        let prediction = model.fit_predict(r, fit, n);
        let mean = fit.iter().map(|&i| r[i]).sum::<f64>() / fit.len() as f64;
        score += 0.5 * explained(r, &prediction, test, mean);
    }
    score
}

/// Rows the dependence is scored on, at most this many (every `k`-th held-out row): the
/// periodogram's cost grows with their square.
const DEPENDENCE_ROWS: usize = 6000;

pub(crate) fn dependence(held: &HeldOut) -> Vec<(Variable, f64)> {
    let stride = held.residual.len().div_ceil(DEPENDENCE_ROWS).max(1);
    let thin = |x: &[f64]| -> Vec<f64> { x.iter().step_by(stride).copied().collect() };
    let (residual, t_s, q, dq, ddq) = (
        thin(held.residual),
        thin(held.t_s),
        thin(held.q),
        thin(held.dq),
        thin(held.ddq),
    );
    let n = residual.len();
    if n < 40 {
        return Vec::new();
    }
    let position = Bins { x: &q, count: 12 };
    let velocity = Bins { x: &dq, count: 12 };
    let acceleration = Bins { x: &ddq, count: 12 };
    let direction = Direction {
        dq: &dq,
        moving_speed: held.moving_speed,
    };
    let time = Periodic {
        t_s: &t_s,
        cutoff_hz: held.cutoff_hz.unwrap_or(f64::INFINITY),
    };
    let physical: [(Variable, &dyn Explainer); 4] = [
        (Variable::Position, &position),
        (Variable::Velocity, &velocity),
        (Variable::Acceleration, &acceleration),
        (Variable::Direction, &direction),
    ];
    let total: f64 = residual.iter().map(|v| v * v).sum();
    let mut left = residual;
    let mut found = Vec::new();
    // A share of what is left, as a share of the whole residual.
    let of_whole = |left: &[f64], share: f64| {
        let remaining: f64 = left.iter().map(|v| v * v).sum();
        if total > 0.0 {
            share * remaining / total
        } else {
            0.0
        }
    };
    let mut remaining: Vec<(Variable, &dyn Explainer)> = physical.to_vec();
    loop {
        let best = remaining
            .iter()
            .enumerate()
            .map(|(k, (v, m))| (k, *v, of_whole(&left, cross_validated(*m, &left))))
            .max_by(|a, b| a.2.total_cmp(&b.2));
        match best {
            Some((k, variable, share)) if share >= EXPLAINED => {
                let all: Vec<usize> = (0..n).collect();
                let prediction = remaining[k].1.fit_predict(&left, &all, n);
                for (l, p) in left.iter_mut().zip(&prediction) {
                    *l -= p;
                }
                found.push((variable, share));
                remaining.remove(k);
            }
            _ => break,
        }
    }
    let share = of_whole(&left, cross_validated(&time, &left));
    if share >= EXPLAINED {
        found.push((Variable::Time, share));
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                // Sum of 4 uniforms: near enough normal for a test of whiteness.
                (0..4)
                    .map(|_| {
                        state = state
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                    })
                    .sum::<f64>()
            })
            .collect()
    }

    fn held<'a>(r: &'a [f64], t: &'a [f64], q: &'a [f64], dq: &'a [f64]) -> HeldOut<'a> {
        HeldOut {
            residual: r,
            t_s: t,
            q,
            dq,
            ddq: dq,
            moving_speed: 0.05,
            cutoff_hz: None,
        }
    }

    fn signals(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let q = t.iter().map(|t| (TAU * 0.3 * t).sin()).collect();
        let dq = t
            .iter()
            .map(|t| TAU * 0.3 * (TAU * 0.3 * t).cos())
            .collect();
        (t, q, dq)
    }

    #[test]
    fn white_noise_is_white_and_depends_on_nothing() {
        let (t, q, dq) = signals(3000);
        let r = noise(3000, 7);
        let tests = test_residual(&held(&r, &t, &q, &dq), 1);
        assert!(tests.ljung_box_p > 0.01, "p = {}", tests.ljung_box_p);
        assert!(tests.depends_on.is_empty(), "{:?}", tests.depends_on);
    }

    #[test]
    fn a_function_of_position_is_named_position_not_time() {
        let (t, q, dq) = signals(3000);
        let n = noise(3000, 3);
        let r: Vec<f64> = q
            .iter()
            .zip(&n)
            .map(|(q, e)| 2.0 * q * q * q + 0.2 * e)
            .collect();
        let tests = test_residual(&held(&r, &t, &q, &dq), 3);
        assert!(tests.ljung_box_p < 1e-6);
        assert_eq!(tests.depends_on[0].0, Variable::Position);
        assert!(tests.depends_on.iter().all(|(v, _)| *v != Variable::Time));
    }

    #[test]
    fn a_periodic_disturbance_is_named_time() {
        let (t, q, dq) = signals(3000);
        let n = noise(3000, 5);
        let r: Vec<f64> = t
            .iter()
            .zip(&n)
            .map(|(t, e)| (TAU * 1.7 * t).sin() + 0.3 * e)
            .collect();
        let tests = test_residual(&held(&r, &t, &q, &dq), 1);
        let names: Vec<_> = tests.depends_on.iter().map(|(v, _)| *v).collect();
        assert!(names.contains(&Variable::Time), "{names:?}");
        assert!(!names.contains(&Variable::Position), "{names:?}");
    }

    #[test]
    fn the_thinning_step_follows_the_cutoff_and_the_bandwidth() {
        // 20 Hz cutoff at 1 kHz: 50; a 0.5 Hz signal: 200; the larger wins.
        assert_eq!(thinning_step(1000.0, Some(20.0), 0.5, 100_000), 200);
        assert_eq!(thinning_step(1000.0, Some(20.0), 10.0, 100_000), 50);
        // Never fewer than 50 samples left.
        assert_eq!(thinning_step(1000.0, Some(20.0), 0.001, 5_000), 100);
        let (_, q, dq) = signals(10_000);
        assert!((bandwidth_hz(&q, &dq) - 0.3).abs() < 0.003);
    }
}
