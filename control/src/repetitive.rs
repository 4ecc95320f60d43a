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

use exo_rig::MAX_JOINTS;

use crate::law::Repetition;

/// The longest period learnt, s: a slow gait cycle is 1-3 s. A longer period is not learnt.
pub const MAX_PERIOD_S: f64 = 10.0;

/// Half-width of the triangle that spreads each update, s.
const SMOOTHING_S: f64 = 0.025;

/// The share of what is learnt at a place that is forgotten each time it is used.
const FORGET_PER_PERIOD: f64 = 0.01;

/// One joint's place in its memory.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Track {
    /// Places in the period being learnt (0: none).
    len: usize,
    /// The place of the previous step.
    last: Option<usize>,
    /// What a cleared memory was applying, decaying, in effort units.
    fade: f64,
    /// What the previous step returned, in effort units.
    applied: f64,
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
}

impl RepetitiveLearning {
    /// A learner for `joint_count` joints stepped every `dt_s`; allocates its memory.
    pub fn new(joint_count: usize, dt_s: f64) -> RepetitiveLearning {
        let dt_s = dt_s.max(1e-6);
        let capacity = (MAX_PERIOD_S / dt_s).ceil() as usize;
        RepetitiveLearning {
            dt_s,
            capacity,
            memory: vec![0.0; capacity * joint_count.min(MAX_JOINTS)],
            tracks: [Track::default(); MAX_JOINTS],
            width: (SMOOTHING_S / dt_s).round() as usize,
            fade_per_step: (-dt_s / crate::pd::BUMPLESS_DECAY_S).exp(),
        }
    }

    /// Forgets everything learnt, at once (a reset).
    pub fn clear(&mut self) {
        self.memory.fill(0.0);
        self.tracks = [Track::default(); MAX_JOINTS];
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
            self.forget(j);
            self.tracks[j].len = len;
        }
        let fade = self.tracks[j].fade;
        self.tracks[j].fade = fade * self.fade_per_step;
        self.tracks[j].last = place;
        let Some(i) = place else {
            self.tracks[j].applied = fade;
            return fade;
        };
        let memory = &mut self.memory[j * self.capacity..][..len];
        let width = self.width;
        // The triangle's first place, i - lead - width, taken into [0, len).
        let back = ((lead_s / self.dt_s).round().max(0.0) as usize + width) % len;
        let mut slot = (i + len - back) % len;
        let step = gain_per_period * error / ((width + 1) * (width + 1)) as f64;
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

    /// Clears joint `j`'s memory; what it applied last fades out.
    fn forget(&mut self, j: usize) {
        let track = &mut self.tracks[j];
        let applied = track.applied;
        if track.len > 0 {
            self.memory[j * self.capacity..][..track.len].fill(0.0);
        }
        *track = Track {
            fade: applied,
            applied,
            ..Track::default()
        };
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
        let mut learner = RepetitiveLearning::new(1, DT);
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
        let mut learner = RepetitiveLearning::new(2, DT);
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
        let mut learner = RepetitiveLearning::new(1, DT);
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
    fn the_memory_stays_within_its_limit() {
        let mut learner = RepetitiveLearning::new(1, DT);
        for k in 0..4000 {
            let u = learner.step(0, at(k, 1.0), 1.0, 100.0, 0.0, 3.0);
            assert!(u <= 3.0 + 1e-12, "{u}");
        }
        assert!((learner.applied(0) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn a_period_longer_than_the_memory_is_not_learnt() {
        let mut learner = RepetitiveLearning::new(1, DT);
        for k in 0..100 {
            let u = learner.step(0, at(k, MAX_PERIOD_S * 1.5), 1.0, 10.0, 0.0, 1e9);
            assert_eq!(u, 0.0);
        }
    }
}
