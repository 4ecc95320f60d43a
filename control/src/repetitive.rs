//! Repetitive learning: a feed-forward that a tracking law learns, period by period, from
//! its own error on a reference that repeats itself (a gait).
//!
//! A load the declared model does not know (an elastic band, a patient's limb, the braid's
//! friction) comes back every period of a periodic reference at the same place, and the
//! feedback alone answers it a loop delay late. The learner keeps one value per place of
//! the period and, each cycle, adds the error it sees to the value it applied `lead`
//! earlier, so that next period the feed-forward arrives before the error does:
//!
//! ```text
//! u_L[i]          (applied now, at place i, then times 1 - forget)
//! u_L[i - lead]  += gain * e(now)          (spread over +-w places, a triangle)
//! ```
//!
//! `gain` is per period: an error held over a whole period moves the feed-forward by
//! `gain` times it. The triangle is a zero-phase low-pass on what is learnt, so the memory
//! does not chase the error's noise or the frequencies where the loop's phase is beyond
//! the lead's reach; the forgetting bounds whatever still accumulates. The lead is the
//! loop's lag at the period's harmonics: too short a lead and the memory builds up slowly
//! out of phase (measured on the gait rig, NOTES.md "Impedance control of 002").
//!
//! The memory is indexed by the reference's own place in its period
//! ([`Repetition::at_s`]). A reference that stops repeating, changes its period or jumps
//! in its period (a new trajectory) clears the joint's memory; what it was applying then
//! decays over [`crate::pd::BUMPLESS_DECAY_S`] while the feedback takes it up, so the
//! command does not step. A reset clears every joint at once (the law's own bumpless
//! start accounts for the command). The memory is allocated once, for periods up to
//! [`MAX_PERIOD_S`].
//!
//! A lead far from the loop's lag makes the learning diverge slowly: on the gait rig, the
//! hip's error fell to 0.8 deg RMS and then grew over minutes into a joint-limit stop. So
//! the learner watches each period's RMS error; when it has risen three periods in a row
//! to more than twice the lowest it reached plus a floor (a converged loop's noise must not
//! count), the memory is forgotten (faded out as above) and learnt again at half the gain,
//! which the forgetting then holds stable.

use exo_rig::MAX_JOINTS;

use crate::law::Repetition;

/// The longest period learnt, s: a slow gait cycle is 1-3 s. A longer period is not learnt.
pub const MAX_PERIOD_S: f64 = 10.0;

/// Half-width of the triangle that spreads each update, s.
const SMOOTHING_S: f64 = 0.025;

/// The share of what is learnt at a place that is forgotten each time it is used.
const FORGET_PER_PERIOD: f64 = 0.01;

/// Whole periods in a row of rising error, past twice the lowest, that show a diverging
/// learning (a lead far from the loop's lag): one disturbed period is not enough.
const DIVERGING_PERIODS: usize = 3;

/// One joint's place in its memory.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Track {
    /// Places in the period being learnt (0: none).
    len: usize,
    /// The place of the previous step.
    last: Option<usize>,
    /// What a cleared memory was applying, decaying, in effort units.
    fade: f64,
    /// What the previous step returned, in effort units.
    applied: f64,
    /// The share of the gain in use: halved each time the learning is found diverging.
    gain_scale: f64,
    /// The error's sum of squares and steps in the period under way.
    period_sq: f64,
    period_steps: usize,
    /// The RMS error of the last whole period, and the lowest since the memory was cleared.
    last_rms: Option<f64>,
    best_rms: f64,
    /// Whole periods in a row whose RMS error rose.
    rising: usize,
}

impl Track {
    /// A track learning `len` places from nothing with `gain_scale` of the gain.
    fn new(len: usize, gain_scale: f64, fade: f64) -> Track {
        Track {
            len,
            last: None,
            fade,
            applied: fade,
            gain_scale,
            period_sq: 0.0,
            period_steps: 0,
            last_rms: None,
            best_rms: f64::INFINITY,
            rising: 0,
        }
    }

    /// Closes a whole period's error; whether the learning diverges: its RMS error rose
    /// [`DIVERGING_PERIODS`] periods in a row to more than twice the lowest it reached plus
    /// `floor`.
    fn close_period(&mut self, floor: f64) -> bool {
        if self.period_steps == 0 {
            return false;
        }
        let rms = (self.period_sq / self.period_steps as f64).sqrt();
        self.period_sq = 0.0;
        self.period_steps = 0;
        self.rising = match self.last_rms {
            Some(last) if rms > last => self.rising + 1,
            _ => 0,
        };
        self.last_rms = Some(rms);
        self.best_rms = self.best_rms.min(rms);
        self.rising >= DIVERGING_PERIODS && rms > 2.0 * self.best_rms + floor
    }
}

/// Per-joint repetitive learning (module doc).
#[derive(Debug, Clone)]
pub struct RepetitiveLearning {
    dt_s: f64,
    /// Places per joint the memory has room for.
    capacity: usize,
    /// Joint `j`'s places are `memory[j * capacity ..][.. len]`.
    memory: Vec<f64>,
    tracks: [Track; MAX_JOINTS],
    /// Half-width of the triangle, places.
    width: usize,
    /// What is left of a fade after one step.
    fade_per_step: f64,
    /// An RMS error a period may show above twice the lowest without being taken for
    /// divergence, in error units.
    error_floor: f64,
}

impl RepetitiveLearning {
    /// A learner for `joint_count` joints stepped every `dt_s`, which takes a period's RMS
    /// error for divergence only above twice the lowest plus `error_floor` (in the error's
    /// units: the noise of a converged loop must not look like divergence); allocates its
    /// memory.
    pub fn new(joint_count: usize, dt_s: f64, error_floor: f64) -> RepetitiveLearning {
        let dt_s = dt_s.max(1e-6);
        let capacity = (MAX_PERIOD_S / dt_s).ceil() as usize;
        RepetitiveLearning {
            dt_s,
            capacity,
            memory: vec![0.0; capacity * joint_count.min(MAX_JOINTS)],
            tracks: [Track::new(0, 1.0, 0.0); MAX_JOINTS],
            width: (SMOOTHING_S / dt_s).round() as usize,
            fade_per_step: (-dt_s / crate::pd::BUMPLESS_DECAY_S).exp(),
            error_floor,
        }
    }

    /// Forgets everything learnt, at once (a reset).
    pub fn clear(&mut self) {
        self.memory.fill(0.0);
        self.tracks = [Track::new(0, 1.0, 0.0); MAX_JOINTS];
    }

    /// The share of its gain joint `j` learns with: 1, halved each time its learning was
    /// found diverging since the last reset or change of reference.
    pub fn gain_scale(&self, j: usize) -> f64 {
        self.tracks[j].gain_scale
    }

    /// What joint `j`'s previous step returned, in effort units.
    pub fn applied(&self, j: usize) -> f64 {
        self.tracks[j].applied
    }

    /// One step of joint `j`: learns from `error` (gain `gain_per_period` in effort units
    /// per unit of error per period, `lead_s` ahead) and returns the feed-forward to apply
    /// now, kept within `+-limit`. Without a repetition, with a gain of 0 or a period too
    /// long, it learns nothing and returns only what a cleared memory still fades out.
    pub fn step(
        &mut self,
        j: usize,
        repetition: Option<Repetition>,
        error: f64,
        gain_per_period: f64,
        lead_s: f64,
        limit: f64,
    ) -> f64 {
        if j * self.capacity >= self.memory.len() {
            return 0.0;
        }
        let len = repetition
            .filter(|_| gain_per_period > 0.0 && error.is_finite())
            .map_or(0, |r| (r.period_s / self.dt_s).round() as usize);
        let len = if len > 2 * self.width + 1 && len <= self.capacity {
            len
        } else {
            0
        };
        let place = match (repetition, len) {
            (Some(r), len) if len > 0 => Some((r.at_s / self.dt_s).round() as usize % len),
            _ => None,
        };
        let track = self.tracks[j];
        let continues = track.len == len
            && match (track.last, place) {
                (Some(last), Some(i)) => (i + len - last) % len <= 2,
                (None, _) => true,
                (_, None) => false,
            };
        if !continues {
            self.forget(j, len, 1.0);
        }
        let fade = self.tracks[j].fade;
        self.tracks[j].fade = fade * self.fade_per_step;
        let last = std::mem::replace(&mut self.tracks[j].last, place);
        let Some(i) = place else {
            self.tracks[j].applied = fade;
            return fade;
        };
        let track = &mut self.tracks[j];
        if last.is_some_and(|last| i < last) && track.close_period(self.error_floor) {
            // Diverging: start over from nothing, learning at half the gain.
            let scale = 0.5 * track.gain_scale;
            self.forget(j, len, scale);
            self.tracks[j].last = Some(i);
            return self.tracks[j].fade;
        }
        track.period_sq += error * error;
        track.period_steps += 1;
        let memory = &mut self.memory[j * self.capacity..][..len];
        let width = self.width;
        // The triangle's first place, i - lead - width, taken into [0, len).
        let back = ((lead_s / self.dt_s).round().max(0.0) as usize + width) % len;
        let mut slot = (i + len - back) % len;
        let gain = gain_per_period * self.tracks[j].gain_scale;
        let step = gain * error / ((width + 1) * (width + 1)) as f64;
        for k in 0..=2 * width {
            let weight = (width + 1 - k.abs_diff(width)) as f64;
            memory[slot] = (memory[slot] + step * weight).clamp(-limit, limit);
            slot = if slot + 1 == len { 0 } else { slot + 1 };
        }
        let applied = memory[i] + fade;
        memory[i] *= 1.0 - FORGET_PER_PERIOD;
        self.tracks[j].applied = applied;
        applied
    }

    /// Clears joint `j`'s memory, to learn `len` places again with `gain_scale` of the gain;
    /// what it applied last fades out.
    fn forget(&mut self, j: usize, len: usize, gain_scale: f64) {
        let track = &mut self.tracks[j];
        if track.len > 0 {
            self.memory[j * self.capacity..][..track.len].fill(0.0);
        }
        *track = Track::new(len, gain_scale, track.applied);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    fn at(k: usize, period_s: f64) -> Option<Repetition> {
        Repetition::at(k as f64 * DT, 1.0 / period_s)
    }

    #[test]
    fn an_error_is_learnt_lead_earlier_and_applied_the_next_period() {
        // 1 s period = 200 places, triangle half-width 5 places (weights 6/36 .. 1/36).
        let mut learner = RepetitiveLearning::new(1, DT, 0.1);
        let mut first_period = Vec::new();
        for k in 0..200 {
            let error = if k == 100 { 1.0 } else { 0.0 };
            first_period.push(learner.step(0, at(k, 1.0), error, 36.0, 0.05, 1e9));
        }
        assert!(
            first_period.iter().all(|u| *u == 0.0),
            "nothing before it is learnt"
        );
        let mut second_period = Vec::new();
        for k in 200..400 {
            second_period.push(learner.step(0, at(k, 1.0), 0.0, 36.0, 0.05, 1e9));
        }
        // The error at place 100 went to places 90 +- 5 (lead 0.05 s = 10 places) as the
        // triangle 1, 2, .., 6, .., 1, and nowhere else.
        let triangle = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0];
        for (place, u) in second_period.iter().enumerate() {
            let expected = place
                .checked_sub(85)
                .and_then(|k| triangle.get(k))
                .unwrap_or(&0.0);
            assert!((u - expected).abs() < 1e-12, "place {place}: {u}");
        }
        // Each use forgets 1 %: the third period reads 0.99 of it.
        let mut third_period = Vec::new();
        for k in 400..600 {
            third_period.push(learner.step(0, at(k, 1.0), 0.0, 36.0, 0.05, 1e9));
        }
        assert!((third_period[90] - 6.0 * 0.99).abs() < 1e-12);
        assert!((third_period[85] - 0.99).abs() < 1e-12);
    }

    #[test]
    fn a_new_period_clears_the_memory_and_fades_what_was_applied() {
        let mut learner = RepetitiveLearning::new(2, DT, 0.1);
        for k in 0..1000 {
            learner.step(1, at(k, 1.0), 0.1, 10.0, 0.0, 1e9);
        }
        let before = learner.applied(1);
        assert!(before > 1.0, "{before}");
        // The reference now repeats every 2 s: the memory is cleared, the last value fades.
        let now = learner.step(1, at(0, 2.0), 0.0, 10.0, 0.0, 1e9);
        assert!((now - before).abs() < 1e-9, "{before} -> {now}");
        let decay = (-DT / crate::pd::BUMPLESS_DECAY_S).exp();
        let next = learner.step(1, at(1, 2.0), 0.0, 10.0, 0.0, 1e9);
        assert!((next - before * decay).abs() < 1e-9, "{next}");
        // Joint 0 was never touched.
        assert_eq!(learner.applied(0), 0.0);
    }

    #[test]
    fn a_jump_in_the_period_or_no_repetition_forgets() {
        let mut learner = RepetitiveLearning::new(1, DT, 0.1);
        for k in 0..450 {
            learner.step(0, at(k, 1.0), 0.2, 10.0, 0.0, 1e9);
        }
        assert!(learner.applied(0) > 0.0);
        // A new trajectory of the same period starts at its place 0, at place 50 of this.
        learner.step(0, at(0, 1.0), 0.0, 10.0, 0.0, 1e9);
        let after_jump = learner.memory[..200].iter().all(|v| *v == 0.0);
        assert!(after_jump, "memory cleared on the jump");
        // A hold: nothing is learnt, the fade runs out.
        for _ in 0..2000 {
            learner.step(0, None, 1.0, 10.0, 0.0, 1e9);
        }
        assert!(learner.applied(0).abs() < 1e-6);
        assert!(learner.memory.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn a_diverging_learning_starts_over_at_half_the_gain() {
        let mut learner = RepetitiveLearning::new(1, DT, 0.1);
        // Whole periods of a constant error: RMS 1, 0.5 (the lowest), then rising three
        // periods in a row to 1.2 > 2 x 0.5 + 0.1. The first period starts at place 0.
        let errors = [1.0, 0.5, 0.6, 0.8, 1.2];
        for (period, error) in errors.iter().enumerate() {
            for k in 0..200 {
                learner.step(0, at(200 * period + k, 1.0), *error, 1.0, 0.0, 1e9);
            }
            assert_eq!(learner.gain_scale(0), 1.0, "period {period}");
        }
        let before = learner.applied(0);
        assert!(before > 1.0, "{before}");
        // The first step of the next period closes the fifth: diverging.
        let now = learner.step(0, at(1000, 1.0), 0.0, 1.0, 0.0, 1e9);
        assert_eq!(learner.gain_scale(0), 0.5);
        assert!(
            (now - before).abs() < 1e-9,
            "no step in the command: {before} -> {now}"
        );
        assert!(learner.memory[..200].iter().all(|v| *v == 0.0));
        // Rising errors that stay under twice the lowest plus the floor, or one bad period,
        // do not.
        let mut calm = RepetitiveLearning::new(1, DT, 0.1);
        for (period, error) in [1.0, 0.5, 0.6, 0.8, 1.05, 0.5, 2.0, 0.5].iter().enumerate() {
            for k in 0..200 {
                calm.step(0, at(200 * period + k, 1.0), *error, 1.0, 0.0, 1e9);
            }
        }
        calm.step(0, at(1600, 1.0), 0.0, 1.0, 0.0, 1e9);
        assert_eq!(calm.gain_scale(0), 1.0);
    }

    #[test]
    fn the_memory_stays_within_its_limit() {
        let mut learner = RepetitiveLearning::new(1, DT, 0.1);
        for k in 0..4000 {
            let u = learner.step(0, at(k, 1.0), 1.0, 100.0, 0.0, 3.0);
            assert!(u <= 3.0 + 1e-12, "{u}");
        }
        assert!((learner.applied(0) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn a_period_longer_than_the_memory_is_not_learnt() {
        let mut learner = RepetitiveLearning::new(1, DT, 0.1);
        for k in 0..100 {
            let u = learner.step(0, at(k, MAX_PERIOD_S * 1.5), 1.0, 10.0, 0.0, 1e9);
            assert_eq!(u, 0.0);
        }
    }
}
