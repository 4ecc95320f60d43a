//! The lead-in: a new reference starts where the arm is.
//!
//! A trajectory given to a resting arm starts wherever its formula starts: `sine` with a
//! 40 deg offset asks a joint at 0 deg to be at 40 deg in the next millisecond, and a law
//! with any gain answers with a jerk. The lead-in adds to the new reference the gap it
//! opened, `d = from - target(0)`, and lets that gap close along a minimum-jerk profile,
//!
//! `q_ref(t) = target(t) + d (1 - s(t / T))`,  `s(x) = 10 x^3 - 15 x^4 + 6 x^5`,
//!
//! so the reference starts at `from` with the target's own speed and meets the target at
//! `T` with its speed and acceleration. `s'` peaks at 1.875 in the middle, so
//! `T = 1.875 |d| / v` keeps the gap's own speed at or below `v`.

use crate::law::JointReference;

/// Gap below which there is nothing to lead in, rad (0.001 deg, under an encoder count of
/// the rigs here).
const NEGLIGIBLE_GAP_RAD: f64 = 1.7e-5;

/// Peak of the minimum-jerk profile's slope, `s'(1/2)`.
const PEAK_SLOPE: f64 = 1.875;

/// A closing gap between where a reference started and where its formula is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeadIn {
    /// The gap at the start, `from - target(0)`, rad.
    gap_rad: f64,
    /// Time since the start, s.
    elapsed_s: f64,
    /// Time the gap takes to close, s; 0 when there is none.
    duration_s: f64,
}

impl LeadIn {
    /// A lead-in from `from_rad` into `target`, its first value, closing at up to
    /// `speed_rad_s` (> 0).
    pub fn start(from_rad: f64, target: &JointReference, speed_rad_s: f64) -> LeadIn {
        let gap_rad = from_rad - target.q_rad;
        if gap_rad.abs() < NEGLIGIBLE_GAP_RAD || !gap_rad.is_finite() {
            return LeadIn::default();
        }
        LeadIn {
            gap_rad,
            elapsed_s: 0.0,
            duration_s: LeadIn::duration_s(gap_rad, speed_rad_s),
        }
    }

    /// How long a gap of `gap_rad` takes to close at up to `speed_rad_s`, s.
    pub fn duration_s(gap_rad: f64, speed_rad_s: f64) -> f64 {
        PEAK_SLOPE * gap_rad.abs() / speed_rad_s
    }

    /// Whether the gap is still closing.
    pub fn active(&self) -> bool {
        self.elapsed_s < self.duration_s
    }

    /// The gap still open, rad.
    pub fn remaining_rad(&self) -> f64 {
        if self.active() {
            self.gap_rad * (1.0 - smooth_step(self.elapsed_s / self.duration_s))
        } else {
            0.0
        }
    }

    /// Adds the open gap to `target` (position and velocity), then advances by `dt_s`.
    pub fn apply(&mut self, target: &mut JointReference, dt_s: f64) {
        if !self.active() {
            return;
        }
        let x = self.elapsed_s / self.duration_s;
        target.q_rad += self.gap_rad * (1.0 - smooth_step(x));
        target.dq_rad_s -= self.gap_rad * smooth_step_slope(x) / self.duration_s;
        self.elapsed_s += dt_s;
    }
}

/// `s(x) = 10 x^3 - 15 x^4 + 6 x^5`: 0 to 1 over [0, 1], flat at both ends.
fn smooth_step(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// `s'(x) = 30 x^2 (1 - x)^2`.
fn smooth_step_slope(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    30.0 * x * x * (1.0 - x) * (1.0 - x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(q_rad: f64, dq_rad_s: f64) -> JointReference {
        JointReference {
            q_rad,
            dq_rad_s,
            repetition: None,
        }
    }

    #[test]
    fn a_40_degree_gap_closes_in_3_75_s_at_20_degrees_per_second() {
        let (from, target) = (0.0_f64, 40.0_f64.to_radians());
        let speed = 20.0_f64.to_radians();
        let mut lead_in = LeadIn::start(from, &at(target, 0.0), speed);
        let dt = 0.001;
        let mut first = None;
        let mut peak_speed: f64 = 0.0;
        let mut cycles = 0;
        while lead_in.active() {
            let mut reference = at(target, 0.0);
            lead_in.apply(&mut reference, dt);
            first.get_or_insert(reference.q_rad);
            peak_speed = peak_speed.max(reference.dq_rad_s.abs());
            cycles += 1;
        }
        assert_eq!(first, Some(0.0), "the reference starts where the arm is");
        // T = 1.875 * 40 / 20 = 3.75 s (the last cycle may fall either side of it).
        assert!((3750..=3751).contains(&cycles), "{cycles}");
        assert!(
            (peak_speed.to_degrees() - 20.0).abs() < 1e-3,
            "{peak_speed}"
        );
        let mut after = at(target, 0.0);
        lead_in.apply(&mut after, dt);
        assert_eq!(after.q_rad, target, "then the target as it is");
    }

    #[test]
    fn halfway_the_gap_is_half_open_and_closing_fastest() {
        // A moving target: the gap rides on its motion.
        let mut lead_in = LeadIn::start(0.1, &at(0.3, 0.0), 0.2);
        // T = 1.875 * 0.2 / 0.2 = 1.875 s; step to its middle.
        let dt = 1.875 / 2.0;
        lead_in.apply(&mut at(0.3, 0.0), dt);
        assert!((lead_in.remaining_rad() + 0.1).abs() < 1e-12);
        let mut reference = at(0.5, 0.05);
        lead_in.apply(&mut reference, dt);
        assert!((reference.q_rad - 0.4).abs() < 1e-12);
        // The gap closes at 1.875 * 0.2 / 1.875 = 0.2 rad/s, on top of the target's 0.05.
        assert!((reference.dq_rad_s - 0.25).abs() < 1e-12);
        assert!(!lead_in.active());
    }

    #[test]
    fn no_gap_no_lead_in() {
        let lead_in = LeadIn::start(0.3, &at(0.3, 1.0), 0.2);
        assert!(!lead_in.active());
        assert_eq!(lead_in.remaining_rad(), 0.0);
        let not_finite = LeadIn::start(f64::NAN, &at(0.3, 1.0), 0.2);
        assert!(!not_finite.active());
    }
}
