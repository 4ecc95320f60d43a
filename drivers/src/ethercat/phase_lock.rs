//! Keeps exod's cycle at a fixed phase of the distributed clocks' SYNC0 period: each cycle the
//! next deadline moves by a fraction of how far the frame passed the reference clock from
//! mid-period. SubDevices latch their I/O on SYNC0; a frame at mid-period is half a period
//! clear of the latch on either side, whatever the drift between the PC's clock and the DC
//! clock.

/// Fraction of the phase error taken out per cycle: about 10 cycles to settle, and a drift
/// of 50 ppm at 1 ms leaves 0.5 us of error.
const GAIN: f64 = 0.1;

/// Largest move of one deadline, as a fraction of the period: a wild measurement (a VM
/// pause) cannot jerk the schedule.
const MAX_STEP: f64 = 0.01;

/// A proportional phase lock on the cycle's start offset within the SYNC0 period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseLock {
    period_ns: u64,
    correction_ns: i64,
}

impl PhaseLock {
    /// A lock to SYNC0 every `period_ns` (> 0).
    pub fn new(period_ns: u64) -> PhaseLock {
        PhaseLock {
            period_ns: period_ns.max(1),
            correction_ns: 0,
        }
    }

    /// The frame passed the reference clock `offset_ns` after a SYNC0 pulse: the move of the
    /// next deadline that brings it towards mid-period.
    pub fn update(&mut self, offset_ns: u64) -> i64 {
        let period = self.period_ns as f64;
        // In [-period/2, period/2): positive when the frame came late in the period.
        let error = (offset_ns % self.period_ns) as f64 - period / 2.0;
        let step = (-GAIN * error).clamp(-MAX_STEP * period, MAX_STEP * period);
        self.correction_ns = step.round() as i64;
        self.correction_ns
    }

    /// The move of the next deadline decided by the last [`PhaseLock::update`], ns.
    pub fn correction_ns(&self) -> i64 {
        self.correction_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cycle whose deadlines move by the lock's corrections, against a DC clock that runs
    /// `drift_ppm` fast: the offsets the reference clock would see, over `cycles` cycles.
    fn simulate(start_offset_ns: u64, drift_ppm: f64, cycles: usize) -> Vec<f64> {
        let period = 1_000_000.0;
        let mut lock = PhaseLock::new(1_000_000);
        let mut phase = start_offset_ns as f64;
        let mut offsets = Vec::new();
        for _ in 0..cycles {
            let offset = phase.rem_euclid(period);
            offsets.push(offset);
            let correction = lock.update(offset as u64) as f64;
            // The next frame is one period of the PC's clock later, plus the correction; on
            // the DC clock that is a period and the drift.
            phase = offset + period * (1.0 + drift_ppm * 1e-6) + correction;
        }
        offsets
    }

    #[test]
    fn the_frame_settles_at_mid_period_from_either_side() {
        for start in [50_000, 950_000, 499_000] {
            let offsets = simulate(start, 0.0, 400);
            let last = offsets[offsets.len() - 1];
            // Within the deadline's whole nanoseconds of the step (0.1 x 5 ns rounds to 0).
            assert!((last - 500_000.0).abs() < 10.0, "from {start}: {last}");
        }
    }

    #[test]
    fn a_drifting_clock_leaves_a_small_constant_error() {
        // 40 ppm fast: 40 ns a cycle; the proportional lock holds it at 40 / 0.1 = 400 ns.
        let offsets = simulate(120_000, 40.0, 2000);
        let last = offsets[offsets.len() - 1];
        assert!((last - 500_400.0).abs() < 10.0, "{last}");
    }

    #[test]
    fn one_step_moves_a_deadline_by_at_most_a_hundredth_of_the_period() {
        let mut lock = PhaseLock::new(1_000_000);
        assert_eq!(lock.update(0), 10_000);
        assert_eq!(lock.update(999_999), -10_000);
        assert_eq!(lock.update(510_000), -1_000);
        assert_eq!(lock.correction_ns(), -1_000);
    }
}
