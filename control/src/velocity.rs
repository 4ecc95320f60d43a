//! Joint velocity from encoder positions: a backward difference through a first-order
//! low-pass, because a raw difference of a 10000-count encoder at 1 kHz is quantised to
//! 0.63 rad/s steps.

/// Filtered differentiation of a sampled position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFilter {
    alpha: f64,
    previous_q_rad: f64,
    dq_rad_s: f64,
    dt_s: f64,
}

impl VelocityFilter {
    /// A filter for samples `dt_s` apart with cut-off `cutoff_hz`.
    pub fn new(cutoff_hz: f64, dt_s: f64) -> VelocityFilter {
        VelocityFilter {
            alpha: 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * dt_s).exp(),
            previous_q_rad: 0.0,
            dq_rad_s: 0.0,
            dt_s,
        }
    }

    /// Starts from rest at `q_rad`.
    pub fn reset(&mut self, q_rad: f64) {
        self.previous_q_rad = q_rad;
        self.dq_rad_s = 0.0;
    }

    /// Takes the next position sample, returns the velocity estimate, rad/s.
    pub fn update(&mut self, q_rad: f64) -> f64 {
        let raw = (q_rad - self.previous_q_rad) / self.dt_s;
        self.previous_q_rad = q_rad;
        self.dq_rad_s += self.alpha * (raw - self.dq_rad_s);
        self.dq_rad_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_quantised_ramp_without_its_steps() {
        let counts_per_rad = 10_000.0 / (2.0 * std::f64::consts::PI);
        let mut filter = VelocityFilter::new(20.0, 0.001);
        filter.reset(0.0);
        let mut worst: f64 = 0.0;
        for k in 1..=3000 {
            let q = 0.5 * k as f64 * 0.001; // 0.5 rad/s
            let quantised = (q * counts_per_rad).round() / counts_per_rad;
            let dq = filter.update(quantised);
            if k > 1000 {
                worst = worst.max((dq - 0.5).abs());
            }
        }
        // A raw difference would jump between 0 and 0.63 rad/s.
        assert!(worst < 0.1, "worst error {worst} rad/s");
    }
}
