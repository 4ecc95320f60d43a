//! From recorded channels to the signals the effects are built on: uniform sampling,
//! velocities and accelerations by zero-phase filtered differentiation, the filter's edges
//! dropped, the fit and held-out parts.

use std::ops::Range;
use std::sync::Arc;

use crate::zero_phase::{derivative, edge_samples, low_pass};

use super::DiagnosisError;

/// Fewest samples a filtered record keeps between its edges.
const MIN_FILTERED_SAMPLES: usize = 40;
/// Fewest samples fitted and held out: a few postures are enough for a weight model.
const MIN_FIT_SAMPLES: usize = 8;
/// See [`MIN_FIT_SAMPLES`].
const MIN_HOLDOUT_SAMPLES: usize = 4;

/// One recorded run, SI units: every channel has one value per entry of `t_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Name for messages (the file).
    pub name: String,
    /// Time, s.
    pub t_s: Vec<f64>,
    /// The channel to explain.
    pub target: Vec<f64>,
    /// Positions, one series per joint of the chain (one series without a chain), rad or m.
    pub q: Vec<Vec<f64>>,
    /// Velocities, when recorded; else differentiated from `q`.
    pub dq: Option<Vec<Vec<f64>>>,
    /// Accelerations, when recorded; else differentiated from `dq`.
    pub ddq: Option<Vec<Vec<f64>>>,
}

/// The rows every effect is computed on: the fit record's kept samples, then the held-out
/// ones (the last part of the same record, or the validation record). The series are
/// shared: a copy with one joint's motion corrected (for a play) copies only that joint's.
#[derive(Debug, Clone)]
pub(crate) struct Signals {
    pub t_s: Arc<Vec<f64>>,
    pub target: Arc<Vec<f64>>,
    pub q: Vec<Arc<Vec<f64>>>,
    pub dq: Vec<Arc<Vec<f64>>>,
    pub ddq: Vec<Arc<Vec<f64>>>,
    /// The positions before the filter (uniform in time), for a play's correction.
    pub raw_q: Vec<Arc<Vec<f64>>>,
    /// Rows `..holdout_from` are the fit part.
    pub holdout_from: usize,
    /// Contiguous runs of rows from one record: a delay never reaches across two.
    pub segments: Vec<Range<usize>>,
    /// Sampling rate after resampling, Hz.
    pub rate_hz: f64,
    /// The zero-phase low-pass every signal went through, when any was differentiated.
    pub cutoff_hz: Option<f64>,
    /// Samples at each end of each record still marked by the filter's edges: inputs to a
    /// delayed model, never fitted or scored.
    pub edge_dropped: usize,
    /// Rows fitted and scored: every `stride`-th. After the zero-phase filter nothing
    /// varies faster than the cutoff, and rows `rate / (4 cutoff)` apart (twice the Nyquist
    /// rate of the filtered signals) carry all there is; 1 for an unfiltered record.
    pub stride: usize,
    /// What a model that explains everything but the target's white noise leaves: that
    /// noise's deviation, through the filter (the fit record's).
    pub noise_floor: f64,
}

/// How the records are prepared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preparation {
    /// Cutoff of the zero-phase filter; `None`: 20 Hz, or a quarter of the sampling rate
    /// when that is lower.
    pub cutoff_hz: Option<f64>,
    /// Fraction of a single record held out (its end), when no validation record is given.
    pub holdout_fraction: f64,
}

impl Signals {
    /// Prepares `fit` (and `validate`) for `joints` joints.
    pub(crate) fn prepare(
        fit: &Record,
        validate: Option<&Record>,
        preparation: &Preparation,
    ) -> Result<Signals, DiagnosisError> {
        let mut parts = vec![Prepared::of(fit, preparation)?];
        if let Some(v) = validate {
            let p = Prepared::of(v, preparation)?;
            if p.q.len() != parts[0].q.len() {
                return Err(DiagnosisError::Data(format!(
                    "{}: {} position channels, {} has {}",
                    v.name,
                    p.q.len(),
                    fit.name,
                    parts[0].q.len()
                )));
            }
            parts.push(p);
        }
        let holdout_from = match validate {
            Some(_) => parts[0].t_s.len(),
            None => {
                let p = &parts[0];
                let kept = &p.t_s[p.edge..p.t_s.len() - p.edge];
                let split = kept[0]
                    + (1.0 - preparation.holdout_fraction) * (kept[kept.len() - 1] - kept[0]);
                p.t_s.partition_point(|v| *v < split)
            }
        };
        let joints = parts[0].q.len();
        let (mut t_s, mut target) = (Vec::new(), Vec::new());
        let (mut q, mut raw_q) = (vec![Vec::new(); joints], vec![Vec::new(); joints]);
        let (mut dq, mut ddq) = (vec![Vec::new(); joints], vec![Vec::new(); joints]);
        let mut segments = Vec::new();
        let rate_hz = parts[0].rate_hz;
        let cutoff_hz = parts[0].cutoff_hz;
        let edge_dropped = parts[0].edge;
        let noise_floor = parts[0].noise_floor;
        for p in parts {
            let start = t_s.len();
            t_s.extend(p.t_s);
            target.extend(p.target);
            for j in 0..joints {
                q[j].extend_from_slice(&p.q[j]);
                raw_q[j].extend_from_slice(&p.raw_q[j]);
                dq[j].extend_from_slice(&p.dq[j]);
                ddq[j].extend_from_slice(&p.ddq[j]);
            }
            segments.push(start..t_s.len());
        }
        let shared =
            |x: Vec<Vec<f64>>| -> Vec<Arc<Vec<f64>>> { x.into_iter().map(Arc::new).collect() };
        let signals = Signals {
            t_s: Arc::new(t_s),
            target: Arc::new(target),
            q: shared(q),
            raw_q: shared(raw_q),
            dq: shared(dq),
            ddq: shared(ddq),
            holdout_from,
            segments,
            rate_hz,
            cutoff_hz,
            edge_dropped,
            noise_floor,
            stride: cutoff_hz.map_or(1, |fc| ((rate_hz / (4.0 * fc)).floor() as usize).max(1)),
        };
        let fit = (0..holdout_from).filter(|&r| signals.is_kept(r)).count();
        let holdout = (holdout_from..signals.len())
            .filter(|&r| signals.is_kept(r))
            .count();
        if fit < MIN_FIT_SAMPLES || holdout < MIN_HOLDOUT_SAMPLES {
            return Err(DiagnosisError::Data(format!(
                "too few samples to fit and to check: {fit} fit, {holdout} held out \
                 (at least {MIN_FIT_SAMPLES} and {MIN_HOLDOUT_SAMPLES})"
            )));
        }
        Ok(signals)
    }

    /// Number of rows.
    pub(crate) fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether `row` lies clear of its record's filter edges.
    pub(crate) fn is_kept(&self, row: usize) -> bool {
        self.segments.iter().any(|s| {
            s.contains(&row)
                && row >= s.start + self.edge_dropped
                && row + self.edge_dropped < s.end
        })
    }

    /// The white-noise level of joint `joint`'s position before the filter, record by
    /// record ([`white_noise_level`]).
    pub(crate) fn raw_position_noise(&self, joint: usize) -> Vec<f64> {
        self.segments
            .iter()
            .map(|r| white_noise_level(&self.raw_q[joint][r.clone()]))
            .collect()
    }

    /// These signals with joint `joint`'s position corrected for a play of `play` between
    /// the joint and its position sensor, and its velocity and acceleration differentiated
    /// again from the corrected position (see [`through_play`]). `noise` is the position's
    /// [`raw_position_noise`](Self::raw_position_noise).
    pub(crate) fn with_play(&self, joint: usize, play: f64, noise: &[f64]) -> Signals {
        let mut corrected = self.clone();
        // The segments follow one another over every row: the corrected series are built
        // segment by segment, not copied and overwritten.
        let (mut new_q, mut new_dq, mut new_ddq) = (
            Vec::with_capacity(self.len()),
            Vec::with_capacity(self.len()),
            Vec::with_capacity(self.len()),
        );
        for (segment, noise) in self.segments.iter().zip(noise) {
            let r = segment.clone();
            let t = &self.t_s[r.clone()];
            let raw = &self.raw_q[joint][r.clone()];
            // Leaving an extreme by eight times the position's noise (or 5 % of the play)
            // is a motion, not noise.
            let hysteresis = (8.0 * noise).max(0.05 * play);
            let q = through_play(raw, t, play, hysteresis);
            let q = match self.cutoff_hz {
                Some(fc) => low_pass(&q, fc, self.rate_hz),
                None => q,
            };
            let dq = derivative(&q, t);
            let ddq = derivative(&dq, t);
            new_q.extend_from_slice(&q);
            new_dq.extend_from_slice(&dq);
            new_ddq.extend_from_slice(&ddq);
        }
        debug_assert_eq!(new_q.len(), self.len());
        corrected.q[joint] = Arc::new(new_q);
        corrected.dq[joint] = Arc::new(new_dq);
        corrected.ddq[joint] = Arc::new(new_ddq);
        corrected
    }

    /// The first row of the segment holding `row`.
    pub(crate) fn segment_start(&self, row: usize) -> usize {
        self.segments
            .iter()
            .find(|s| s.contains(&row))
            .map_or(0, |s| s.start)
    }
}

/// One record, uniform, differentiated and trimmed.
struct Prepared {
    t_s: Vec<f64>,
    target: Vec<f64>,
    q: Vec<Vec<f64>>,
    raw_q: Vec<Vec<f64>>,
    dq: Vec<Vec<f64>>,
    ddq: Vec<Vec<f64>>,
    rate_hz: f64,
    cutoff_hz: Option<f64>,
    edge: usize,
    noise_floor: f64,
}

impl Prepared {
    fn of(record: &Record, preparation: &Preparation) -> Result<Prepared, DiagnosisError> {
        check_lengths(record)?;
        let (t_s, rate_hz) = uniform_times(record)?;
        let resample = |x: &[f64]| interpolate(&record.t_s, x, &t_s);
        let mut target = resample(&record.target);
        let mut q: Vec<Vec<f64>> = record.q.iter().map(|x| resample(x)).collect();
        let dq_given: Option<Vec<Vec<f64>>> = record
            .dq
            .as_ref()
            .map(|d| d.iter().map(|x| resample(x)).collect());
        let ddq_given: Option<Vec<Vec<f64>>> = record
            .ddq
            .as_ref()
            .map(|d| d.iter().map(|x| resample(x)).collect());
        let differentiates = dq_given.is_none() || ddq_given.is_none();
        let n = t_s.len();
        // A record too short for the default filter's edges (a table of static postures,
        // one row each) is differentiated as it is; a cutoff the spec asks for is kept.
        let default_fits = |fc: f64| n > 2 * edge_samples(fc, rate_hz) + MIN_FILTERED_SAMPLES;
        let cutoff_hz = match (preparation.cutoff_hz, differentiates) {
            (Some(fc), _) => Some(fc),
            (None, true) => Some(20.0_f64.min(0.25 * rate_hz)).filter(|fc| default_fits(*fc)),
            (None, false) => None,
        };
        if let Some(fc) = cutoff_hz
            && !(fc > 0.0 && fc < 0.5 * rate_hz)
        {
            return Err(DiagnosisError::Spec(format!(
                "cutoff_hz = {fc}: must lie between 0 and half the sampling rate ({} Hz)",
                0.5 * rate_hz
            )));
        }
        // Every signal through the same filter, so the regressors and the target keep the
        // same gain and (zero) phase at every frequency.
        let filter = |x: &[f64]| match cutoff_hz {
            Some(fc) => low_pass(x, fc, rate_hz),
            None => x.to_vec(),
        };
        let noise_floor =
            white_noise_level(&target) * cutoff_hz.map_or(1.0, |fc| filter_gain(fc, rate_hz));
        target = filter(&target);
        let raw_q = q.clone();
        q = q.iter().map(|x| filter(x)).collect();
        let dq = match dq_given {
            Some(d) => d.iter().map(|x| filter(x)).collect(),
            None => q.iter().map(|x| derivative(x, &t_s)).collect::<Vec<_>>(),
        };
        let ddq: Vec<Vec<f64>> = match ddq_given {
            Some(d) => d.iter().map(|x| filter(x)).collect(),
            None => dq.iter().map(|x| derivative(x, &t_s)).collect(),
        };
        let edge = cutoff_hz.map_or(0, |fc| edge_samples(fc, rate_hz));
        if cutoff_hz.is_some() && n <= 2 * edge + MIN_FILTERED_SAMPLES {
            return Err(DiagnosisError::Data(format!(
                "{}: {n} samples; the filter's edges take {edge} at each end",
                record.name
            )));
        }
        Ok(Prepared {
            t_s,
            target,
            q,
            raw_q,
            dq,
            ddq,
            rate_hz,
            cutoff_hz,
            edge,
            noise_floor,
        })
    }
}

/// The joint's position from a position sensor behind a play of `play`: the sensor lags the
/// joint by half the play towards the last motion (`q = q_m + s play / 2`), and stands still
/// while the joint crosses the play after a reversal. Runs on the raw position: the
/// direction `s` switches when the sensor has left its last extreme by `hysteresis`. The
/// crossing is taken at constant acceleration, ending where the sensor leaves the extreme at
/// the speed it then shows: it lasts `T = 2 play / v` (at most the standstill), along
/// `q_m + s_old play (1/2 - ((t - t_a) / T)^2)`.
pub(crate) fn through_play(q: &[f64], t: &[f64], play: f64, hysteresis: f64) -> Vec<f64> {
    let n = q.len();
    let mut out = q.to_vec();
    if n < 2 {
        return out;
    }
    let mut direction = 0.0;
    // The extreme in the current direction (or both before the first motion): value, row.
    let (mut low, mut high) = ((q[0], 0), (q[0], 0));
    for i in 0..n {
        let reversal = match direction {
            d if d > 0.0 => {
                if q[i] > high.0 {
                    high = (q[i], i);
                }
                (high.0 - q[i] > hysteresis).then_some(high)
            }
            d if d < 0.0 => {
                if q[i] < low.0 {
                    low = (q[i], i);
                }
                (q[i] - low.0 > hysteresis).then_some(low)
            }
            _ => {
                if q[i] > high.0 {
                    high = (q[i], i);
                }
                if q[i] < low.0 {
                    low = (q[i], i);
                }
                if q[i] - low.0 > hysteresis {
                    direction = 1.0;
                    high = (q[i], i);
                } else if high.0 - q[i] > hysteresis {
                    direction = -1.0;
                    low = (q[i], i);
                }
                None
            }
        };
        if let Some((extreme, at)) = reversal {
            // The sensor stood at the extreme (within half the hysteresis: its noise) over
            // the rows `from..=until` around the one that reached it; it then left at the
            // speed `v`.
            let near = |k: usize| (q[k] - extreme).abs() <= 0.5 * hysteresis;
            let until = (at..=i).rev().find(|&k| near(k)).unwrap_or(at);
            let from = (0..=at).rev().take_while(|&k| near(k)).last().unwrap_or(at);
            let speed = ((q[i] - q[until]) / (t[i] - t[until]).max(1e-12)).abs();
            let crossing = (2.0 * play / speed.max(1e-12))
                .min(t[until] - t[from])
                .max(1e-12);
            let start = t[until] - crossing;
            for k in from..=until {
                let x = ((t[k] - start) / crossing).clamp(0.0, 1.0);
                out[k] = q[k] + direction * play * (0.5 - x * x);
            }
            direction = -direction;
            for k in until + 1..=i {
                out[k] = q[k] + direction * 0.5 * play;
            }
            low = (q[i], i);
            high = (q[i], i);
            continue;
        }
        out[i] = q[i] + direction * 0.5 * play;
    }
    out
}

/// The standard deviation of the white noise on `x`, from its second differences, which
/// remove a signal smooth at the sample scale: `var(d2 x) = 6 sigma^2` for white noise. A
/// median of absolute values (times 1.4826, the normal's ratio to the deviation) keeps the
/// estimate from the few large second differences at steps and spikes.
pub(crate) fn white_noise_level(x: &[f64]) -> f64 {
    let mut d2: Vec<f64> = x
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    if d2.is_empty() {
        return 0.0;
    }
    let mid = d2.len() / 2;
    let (_, median, _) = d2.select_nth_unstable_by(mid, f64::total_cmp);
    1.4826 * *median / 6f64.sqrt()
}

/// The factor by which the zero-phase filter scales the deviation of white noise: the root
/// of the sum of squares of its impulse response.
fn filter_gain(cutoff_hz: f64, rate_hz: f64) -> f64 {
    let n = 8 * edge_samples(cutoff_hz, rate_hz) + 1;
    let mut impulse = vec![0.0; n];
    impulse[n / 2] = 1.0;
    low_pass(&impulse, cutoff_hz, rate_hz)
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

fn check_lengths(record: &Record) -> Result<(), DiagnosisError> {
    let n = record.t_s.len();
    let bad = |what: &str, len: usize| {
        DiagnosisError::Data(format!(
            "{}: {what} has {len} samples, t has {n}",
            record.name
        ))
    };
    if record.target.len() != n {
        return Err(bad("the target", record.target.len()));
    }
    if record.q.is_empty() {
        return Err(DiagnosisError::Data(format!(
            "{}: no position channel",
            record.name
        )));
    }
    let optional = [record.dq.as_ref(), record.ddq.as_ref()];
    for series in record
        .q
        .iter()
        .chain(optional.into_iter().flatten().flatten())
    {
        if series.len() != n {
            return Err(bad(
                "a position, velocity or acceleration channel",
                series.len(),
            ));
        }
    }
    let all = std::iter::once(&record.t_s)
        .chain(std::iter::once(&record.target))
        .chain(&record.q)
        .chain(optional.into_iter().flatten().flatten());
    for series in all {
        if let Some(i) = series.iter().position(|v| !v.is_finite()) {
            return Err(DiagnosisError::Data(format!(
                "{}: a value that is not a number at sample {i}",
                record.name
            )));
        }
    }
    Ok(())
}

/// The record's times if they are uniform (every step within 1 % of the median), else a
/// uniform grid at the median step over the same span; and the rate, Hz.
fn uniform_times(record: &Record) -> Result<(Vec<f64>, f64), DiagnosisError> {
    let t = &record.t_s;
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.iter().any(|s| *s < 0.0) {
        return Err(DiagnosisError::Data(format!(
            "{}: time goes backwards",
            record.name
        )));
    }
    steps.retain(|s| *s > 0.0);
    if steps.is_empty() {
        return Err(DiagnosisError::Data(format!(
            "{}: time does not advance",
            record.name
        )));
    }
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    let uniform = t
        .windows(2)
        .all(|w| ((w[1] - w[0]) - median).abs() <= 0.01 * median);
    if uniform {
        return Ok((t.clone(), 1.0 / median));
    }
    let n = ((t[t.len() - 1] - t[0]) / median + 1e-6).floor() as usize + 1;
    Ok((
        (0..n).map(|i| t[0] + i as f64 * median).collect(),
        1.0 / median,
    ))
}

/// `x(t)` linearly interpolated at `at` (both sorted); `x` itself when the times agree.
fn interpolate(t: &[f64], x: &[f64], at: &[f64]) -> Vec<f64> {
    if t == at {
        return x.to_vec();
    }
    let mut k = 0;
    at.iter()
        .map(|&time| {
            while k + 2 < t.len() && t[k + 1] <= time {
                k += 1;
            }
            let (t0, t1) = (t[k], t[k + 1]);
            if t1 > t0 {
                let w = ((time - t0) / (t1 - t0)).clamp(0.0, 1.0);
                x[k] + w * (x[k + 1] - x[k])
            } else {
                x[k + 1]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(n: usize, dt: f64) -> Record {
        let t_s: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let q: Vec<f64> = t_s.iter().map(|t| (t * 2.0).sin()).collect();
        Record {
            name: "r".into(),
            target: q.clone(),
            t_s,
            q: vec![q],
            dq: None,
            ddq: None,
        }
    }

    #[test]
    fn velocity_and_acceleration_of_a_sine_and_the_split() {
        let prep = Preparation {
            cutoff_hz: None,
            holdout_fraction: 0.3,
        };
        let s = Signals::prepare(&record(10_000, 0.001), None, &prep).unwrap();
        assert_eq!(s.cutoff_hz, Some(20.0));
        assert_eq!(s.edge_dropped, 200);
        assert_eq!(s.len(), 10_000);
        assert!(!s.is_kept(199) && s.is_kept(200) && s.is_kept(9_799) && !s.is_kept(9_800));
        for i in (200..9_800).step_by(97) {
            let t = s.t_s[i];
            assert!((s.dq[0][i] - 2.0 * (2.0 * t).cos()).abs() < 1e-4);
            let e = (s.ddq[0][i] + 4.0 * (2.0 * t).sin()).abs();
            assert!(e < 1e-3, "ddq error {e} at {t} s");
        }
        // 70 % of the span 0.1 .. 9.899 s.
        let split = s.t_s[s.holdout_from];
        assert!((split - (0.2 + 0.7 * 9.599)).abs() < 0.0011, "{split}");
    }

    #[test]
    fn the_noise_level_of_a_noisy_sine_and_its_floor_after_the_filter() {
        let mut state = 1u64;
        let mut normal = || {
            let mut u = || {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            (-2.0 * u().ln()).sqrt() * (std::f64::consts::TAU * u()).cos()
        };
        let x: Vec<f64> = (0..20_000)
            .map(|i| (i as f64 * 0.002).sin() + 0.05 * normal())
            .collect();
        let sigma = white_noise_level(&x);
        assert!((sigma - 0.05).abs() < 0.002, "{sigma}");
        // An 8th-order magnitude at 20 Hz of 1 kHz passes about 2 fc / fs of white noise's
        // variance: a deviation of about 0.2.
        let g = filter_gain(20.0, 1000.0);
        assert!((g - 0.2).abs() < 0.02, "{g}");
    }

    #[test]
    fn a_sensor_behind_a_play_is_undone() {
        // The joint swings as a sine; the sensor follows it through a play of 0.05 rad.
        let t: Vec<f64> = (0..4000).map(|i| i as f64 * 0.001).collect();
        let truth: Vec<f64> = t
            .iter()
            .map(|t| 0.5 * (std::f64::consts::TAU * 0.5 * t).sin())
            .collect();
        let play = 0.05;
        let mut sensor = Vec::new();
        let mut at = truth[0];
        for q in &truth {
            at = at.clamp(q - 0.5 * play, q + 0.5 * play);
            sensor.push(at);
        }
        let corrected = through_play(&sensor, &t, play, 0.002);
        let worst = |a: &[f64]| {
            a.iter()
                .zip(&truth)
                .skip(600)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        // The sensor is up to half the play off; the correction within a tenth of that.
        assert!(worst(&sensor) > 0.024, "{}", worst(&sensor));
        assert!(worst(&corrected) < 0.0025, "{}", worst(&corrected));
    }

    #[test]
    fn uneven_times_are_resampled_and_bad_records_refused() {
        let mut r = record(3_000, 0.001);
        r.t_s[1500] += 0.0004;
        let (t, rate) = uniform_times(&r).unwrap();
        assert!((rate - 1000.0).abs() < 1e-6);
        assert_eq!(t.len(), 3_000);
        let mut short = record(3_000, 0.001);
        short.target.pop();
        let err = Signals::prepare(
            &short,
            None,
            &Preparation {
                cutoff_hz: None,
                holdout_fraction: 0.3,
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("the target has 2999 samples"), "{err}");
        let mut nan = record(3_000, 0.001);
        nan.q[0][7] = f64::NAN;
        let err = Signals::prepare(
            &nan,
            None,
            &Preparation {
                cutoff_hz: Some(600.0),
                holdout_fraction: 0.3,
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("sample 7"), "{err}");
    }
}
