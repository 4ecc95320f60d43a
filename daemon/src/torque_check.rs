//! The torque check: a torque sensor at a drive's output answers the drive's command within
//! a cycle, so one whose reading does not change by a single count for 20 cycles while the
//! command spans 5 % of the drive's range is frozen. (A live reading repeats itself for a
//! cycle now and then, at the moment a law's command may jump: one cycle proves nothing.
//! The span, not the path, of the command counts: a command's jitter, which a coarse sensor
//! may not resolve, adds up to any path.) The zero-force laws close their loop on it:
//! frozen, it would read the person's push as constant and the law would drive the arm
//! away. Checked while the rig is enabled, under every law.

use exo_control::JointState;
use exo_ipc::{SensorFault, StopCause};
use exo_rig::{Actuator, MAX_JOINTS, Rig};

/// The command's span without a change of the torque reading that counts as a frozen
/// sensor, as a share of the drive's `torque_max_nm`.
const FROZEN_COMMAND_SHARE: f64 = 0.05;

/// Cycles the reading must stand still before it counts as frozen.
const FROZEN_CYCLES: u32 = 20;

/// Per-joint state of the torque check.
#[derive(Debug, Clone)]
pub struct TorqueCheck {
    /// The command span that trips, N m; infinite where the joint has no torque drive with
    /// a torque sensor.
    limit_nm: [f64; MAX_JOINTS],
    /// The previous checked cycle's torque readings, N m.
    previous: Option<[f64; MAX_JOINTS]>,
    /// Lowest and highest command since the torque reading last changed, N m.
    span_nm: [(f64, f64); MAX_JOINTS],
    /// Cycles since the torque reading last changed.
    still_cycles: [u32; MAX_JOINTS],
}

impl TorqueCheck {
    /// The check of `rig`'s torque-drive joints with a torque sensor.
    pub fn new(rig: &Rig) -> TorqueCheck {
        let mut limit_nm = [f64::INFINITY; MAX_JOINTS];
        for (limit, joint) in limit_nm.iter_mut().zip(&rig.joints) {
            if let (Actuator::TorqueDrive(drive), Some(_)) = (&joint.actuator, &joint.torque_sensor)
            {
                *limit = FROZEN_COMMAND_SHARE * drive.torque_max_nm;
            }
        }
        TorqueCheck {
            limit_nm,
            previous: None,
            span_nm: [(0.0, 0.0); MAX_JOINTS],
            still_cycles: [0; MAX_JOINTS],
        }
    }

    /// This cycle is not checked (the rig is not enabled): the next starts afresh.
    pub fn pause(&mut self) {
        self.previous = None;
        self.still_cycles = [0; MAX_JOINTS];
    }

    /// The first joint whose torque reading (in `joints`) stood still while `commands_nm`
    /// (the drives' commands) spanned its limit, as a stop cause.
    pub fn check(&mut self, joints: &[JointState], commands_nm: &[f64]) -> Option<StopCause> {
        let n = joints.len().min(commands_nm.len()).min(MAX_JOINTS);
        let mut found = None;
        let mut readings = [0.0; MAX_JOINTS];
        for (reading, joint) in readings.iter_mut().zip(&joints[..n]) {
            *reading = joint.torque_nm;
        }
        for j in 0..n {
            let command = commands_nm[j];
            let still = self.previous.is_some_and(|before| readings[j] == before[j]);
            if still {
                let (lo, hi) = &mut self.span_nm[j];
                (*lo, *hi) = (lo.min(command), hi.max(command));
                self.still_cycles[j] = self.still_cycles[j].saturating_add(1);
            } else {
                self.span_nm[j] = (command, command);
                self.still_cycles[j] = 0;
            }
            let (lo, hi) = self.span_nm[j];
            let frozen = self.still_cycles[j] >= FROZEN_CYCLES && hi - lo > self.limit_nm[j];
            if found.is_none() && frozen {
                found = Some(StopCause::SensorInvalid {
                    joint: j as u8,
                    sensor: SensorFault::TorqueFrozen,
                });
            }
        }
        self.previous = Some(readings);
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `check` of joints reading `readings_nm`.
    fn step(
        check: &mut TorqueCheck,
        readings_nm: &[f64; 2],
        commands_nm: &[f64; 2],
    ) -> Option<StopCause> {
        let joints = readings_nm.map(|torque_nm| JointState {
            torque_nm,
            ..JointState::default()
        });
        check.check(&joints, commands_nm)
    }

    fn check_of(limit_nm: f64) -> TorqueCheck {
        let mut limits = [f64::INFINITY; MAX_JOINTS];
        limits[1] = limit_nm;
        TorqueCheck {
            limit_nm: limits,
            previous: None,
            span_nm: [(0.0, 0.0); MAX_JOINTS],
            still_cycles: [0; MAX_JOINTS],
        }
    }

    #[test]
    fn a_reading_that_stands_still_while_the_command_spans_5_percent_is_frozen() {
        // Joint 1's drive, 2 N m of travel; joint 0 has no torque sensor (never trips).
        // One cycle of a repeated reading while the command jumps 3 N m is no proof.
        let mut check = check_of(2.0);
        step(&mut check, &[0.0, 1.0], &[0.0, 0.0]);
        assert_eq!(step(&mut check, &[0.0, 1.0], &[0.0, 3.0]), None);
        // Twenty cycles of the same reading while the command climbs 0.1 N m a cycle: it
        // trips once both hold, at the 21st cycle (2.1 N m).
        let mut check = check_of(2.0);
        let mut tripped = None;
        for k in 0..40 {
            let command = 0.1 * k as f64;
            if step(&mut check, &[0.0, 1.0], &[command, command]).is_some() {
                tripped = Some(k);
                break;
            }
        }
        assert_eq!(tripped, Some(21));
        // A command that jitters by 0.2 N m does not span 2 N m, however long its path.
        let mut check = check_of(2.0);
        for k in 0..1000 {
            let jitter = if k % 2 == 0 { 0.1 } else { -0.1 };
            assert_eq!(step(&mut check, &[0.0, 1.0], &[0.0, 1.0 + jitter]), None);
        }
        // A reading that changes resets the span, and so does a pause.
        let mut check = check_of(2.0);
        for k in 0..100 {
            let command = 0.5 * k as f64;
            assert_eq!(step(&mut check, &[0.0, command], &[0.0, command]), None);
        }
        for _ in 0..30 {
            step(&mut check, &[0.0, 7.0], &[0.0, 0.0]);
        }
        step(&mut check, &[0.0, 7.0], &[0.0, 1.9]);
        check.pause();
        assert_eq!(step(&mut check, &[0.0, 7.0], &[0.0, 3.0]), None);
        assert_eq!(step(&mut check, &[0.0, 7.0], &[0.0, 4.5]), None);
    }
}
