//! Why the rig stopped, as a small `Copy` value the real-time thread can record.

use iceoryx2::prelude::ZeroCopySend;

/// Whether the rig is moving under its control law or stopped.
///
/// ```text
///   Disabled --enable--> Enabled --stop/fault--> Stopping --done--> Stopped (latched)
///       ^                   |                                          |
///       +----disable--------+                 reset (cause gone) ------+--> Disabled
/// ```
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub enum StopState {
    /// Not enabled: actuators get zero effort.
    #[default]
    Disabled = 0,
    /// The control law drives the actuators.
    Enabled = 1,
    /// The stop behaviour is being applied (e.g. a pressure ramp is running).
    Stopping = 2,
    /// The stop behaviour is complete; latched until an explicit reset.
    Stopped = 3,
}

/// What caused the latest stop. Joint indices refer to the rig file's joint order.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub enum StopCause {
    /// No stop has happened.
    #[default]
    None,
    /// SIGTERM or SIGINT asked the daemon to stop.
    Signal,
    /// An operator's `stop` command.
    Command,
    /// A run of planned length (`exod --for`) came to its end.
    RunComplete,
    /// The in-loop interlock saw a joint outside its position limits.
    JointLimit {
        /// Joint index.
        joint: u8,
    },
    /// The in-loop interlock saw a joint faster than its velocity limit.
    VelocityLimit {
        /// Joint index.
        joint: u8,
    },
    /// A sensor reading was not finite or outside its physical range, or stood still where
    /// it had to move (a drive's torque sensor under a changing command), or disagreed with
    /// another sensor of the joint.
    SensorInvalid {
        /// Joint index.
        joint: u8,
        /// What was wrong with which sensor.
        sensor: SensorFault,
    },
    /// A tracking law's reference and its joint were further apart than the joint's
    /// `max_following_error_deg`: the angle sensor or the drive is not what the law thinks.
    FollowingError {
        /// Joint index.
        joint: u8,
    },
    /// Too many consecutive cycles finished after their deadline.
    Overrun,
    /// The bus delivered no fresh process image for too many cycles.
    BusStale,
    /// The bus reported errors for the configured number of cycles in a row.
    BusFault {
        /// What the last of them was.
        fault: BusFault,
        /// Position in the segment of the device at fault, or `u8::MAX` when not one device's.
        position: u8,
    },
    /// The hardware E-stop chain opened.
    EStop,
    /// The supervisor found a violation and commanded the stop.
    Supervisor {
        /// Which of its checks failed.
        check: SupervisorCheck,
        /// Joint index, or `u8::MAX` when the check is not about one joint.
        joint: u8,
    },
    /// The supervisor is required and its heartbeat stopped.
    SupervisorTimeout,
    /// The active control law faulted (a non-finite input, state or result): its output was
    /// not sent, and the stop behaviour took over in the same cycle.
    LawFault {
        /// The law, as its index in `exo_rig::LawKind::ALL`.
        law: u8,
        /// The first joint whose channel faulted, or `u8::MAX` when the law cannot tell.
        joint: u8,
    },
}

/// What was wrong in a [`StopCause::SensorInvalid`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub enum SensorFault {
    /// A reading of the joint (angle, velocity) was not a number or infinite.
    #[default]
    NotFinite = 0,
    /// The encoder moved further in one cycle than the joint can.
    EncoderJump = 1,
    /// The encoder and the drive's own position moved apart by more than
    /// `max_position_disagreement_deg`.
    EncoderVsDrive = 2,
    /// The pressure feedback was outside its electrical range.
    PressureOutOfRange = 3,
    /// The torque sensor's converter was saturated.
    TorqueSaturated = 4,
    /// The cuff force sensor's converter was saturated.
    CuffSaturated = 5,
    /// A muscle's load cell converter was saturated.
    LoadCellSaturated = 6,
    /// The torque sensor stood still while the drive's command moved.
    TorqueFrozen = 7,
}

impl SensorFault {
    /// A short stable name for logs, JSON and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            SensorFault::NotFinite => "not_finite",
            SensorFault::EncoderJump => "encoder_jump",
            SensorFault::EncoderVsDrive => "encoder_vs_drive",
            SensorFault::PressureOutOfRange => "pressure_out_of_range",
            SensorFault::TorqueSaturated => "torque_saturated",
            SensorFault::CuffSaturated => "cuff_saturated",
            SensorFault::LoadCellSaturated => "load_cell_saturated",
            SensorFault::TorqueFrozen => "torque_frozen",
        }
    }

    /// What it means and what to check, for a person at the rig.
    pub fn explanation(self) -> &'static str {
        match self {
            SensorFault::NotFinite => "the angle or its speed was not a number; check the encoder",
            SensorFault::EncoderJump => {
                "the encoder jumped further in one cycle than the joint can move; check its \
                 cable and shielding"
            }
            SensorFault::EncoderVsDrive => {
                "the joint encoder and the drive's own position moved apart: one of them froze \
                 or slipped; check the encoder and its coupling, then restart exod (it takes \
                 their offset at start)"
            }
            SensorFault::PressureOutOfRange => {
                "the valve's pressure feedback left its electrical range; check its wiring"
            }
            SensorFault::TorqueSaturated => {
                "the joint torque sensor's converter was saturated; check the sensor and its \
                 amplifier"
            }
            SensorFault::CuffSaturated => {
                "the cuff force sensor's converter was saturated: pushed harder than it can \
                 tell, or broken"
            }
            SensorFault::LoadCellSaturated => {
                "a muscle's load cell was saturated: pulled harder than it can tell, or broken"
            }
            SensorFault::TorqueFrozen => {
                "the joint torque sensor stood still while the drive's command moved; check the \
                 sensor and its amplifier"
            }
        }
    }
}

/// What a bus reported when it latched a [`StopCause::BusFault`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub enum BusFault {
    /// The image could not be sent.
    #[default]
    SendFailed = 0,
    /// Frames did not come back in time.
    FrameLost = 1,
    /// The working counter was not the expected one: a device did not take part.
    WorkingCounter = 2,
    /// A device left its operational state (EtherCAT: not in OP).
    NotOperational = 3,
    /// The network link is down.
    LinkDown = 4,
}

impl BusFault {
    /// A short stable name for logs, JSON and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            BusFault::SendFailed => "send_failed",
            BusFault::FrameLost => "frame_lost",
            BusFault::WorkingCounter => "working_counter",
            BusFault::NotOperational => "not_operational",
            BusFault::LinkDown => "link_down",
        }
    }
}

/// The checks the supervisor makes on every state sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub enum SupervisorCheck {
    /// No violation.
    #[default]
    None = 0,
    /// A joint outside the supervisor's own position limits.
    JointLimit = 1,
    /// A joint faster than the supervisor's own velocity limit.
    VelocityLimit = 2,
    /// A non-finite value in the sample.
    NotFinite = 3,
    /// Samples missing between two sequence numbers.
    SequenceGap = 4,
    /// No sample for longer than the staleness limit.
    Stale = 5,
    /// A joint that did not follow its reference under a law that tracks references:
    /// further from it than the supervisor's `max_following_error_deg`, or its angle
    /// reading unchanged while the reference travelled a third of that.
    FollowingError = 6,
}

impl SupervisorCheck {
    /// A short stable name for logs, JSON and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            SupervisorCheck::None => "none",
            SupervisorCheck::JointLimit => "joint_limit",
            SupervisorCheck::VelocityLimit => "velocity_limit",
            SupervisorCheck::NotFinite => "not_finite",
            SupervisorCheck::SequenceGap => "sequence_gap",
            SupervisorCheck::Stale => "stale",
            SupervisorCheck::FollowingError => "following_error",
        }
    }
}

impl StopCause {
    /// A short stable name for logs, JSON and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            StopCause::None => "none",
            StopCause::Signal => "signal",
            StopCause::Command => "command",
            StopCause::RunComplete => "run_complete",
            StopCause::JointLimit { .. } => "joint_limit",
            StopCause::VelocityLimit { .. } => "velocity_limit",
            StopCause::SensorInvalid { .. } => "sensor_invalid",
            StopCause::FollowingError { .. } => "following_error",
            StopCause::Overrun => "overrun",
            StopCause::BusStale => "bus_stale",
            StopCause::BusFault { .. } => "bus_fault",
            StopCause::EStop => "estop",
            StopCause::Supervisor { .. } => "supervisor",
            StopCause::SupervisorTimeout => "supervisor_timeout",
            StopCause::LawFault { .. } => "law_fault",
        }
    }

    /// Which process caught the problem: `exod` (its in-loop interlock or an operator's
    /// command) or `exo-supervisor`.
    pub fn detected_by(self) -> &'static str {
        match self {
            StopCause::Supervisor { .. } => "exo-supervisor",
            _ => "exod",
        }
    }

    /// The supervisor check behind a supervisor stop.
    pub fn supervisor_check(self) -> Option<SupervisorCheck> {
        match self {
            StopCause::Supervisor { check, .. } => Some(check),
            _ => None,
        }
    }

    /// The joint the cause refers to, if any.
    pub fn joint(self) -> Option<usize> {
        match self {
            StopCause::JointLimit { joint }
            | StopCause::VelocityLimit { joint }
            | StopCause::SensorInvalid { joint, .. }
            | StopCause::FollowingError { joint } => Some(joint as usize),
            StopCause::Supervisor { joint, .. } | StopCause::LawFault { joint, .. }
                if joint != u8::MAX =>
            {
                Some(joint as usize)
            }
            _ => None,
        }
    }

    /// What the bus reported, and the position of the device at fault, for a bus fault.
    pub fn bus_fault(self) -> Option<(BusFault, Option<u16>)> {
        match self {
            StopCause::BusFault { fault, position } => {
                Some((fault, (position != u8::MAX).then_some(u16::from(position))))
            }
            _ => None,
        }
    }

    /// What was wrong with which sensor, for a sensor fault.
    pub fn sensor_fault(self) -> Option<SensorFault> {
        match self {
            StopCause::SensorInvalid { sensor, .. } => Some(sensor),
            _ => None,
        }
    }

    /// The control law behind a law fault, as its index in `exo_rig::LawKind::ALL`.
    pub fn law(self) -> Option<usize> {
        match self {
            StopCause::LawFault { law, .. } => Some(law as usize),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sensor_fault_names_its_joint_and_what_was_wrong() {
        let cause = StopCause::SensorInvalid {
            joint: 3,
            sensor: SensorFault::EncoderVsDrive,
        };
        assert_eq!(cause.name(), "sensor_invalid");
        assert_eq!(cause.joint(), Some(3));
        assert_eq!(cause.sensor_fault(), Some(SensorFault::EncoderVsDrive));
        assert_eq!(StopCause::Overrun.sensor_fault(), None);
        let all = [
            SensorFault::NotFinite,
            SensorFault::EncoderJump,
            SensorFault::EncoderVsDrive,
            SensorFault::PressureOutOfRange,
            SensorFault::TorqueSaturated,
            SensorFault::CuffSaturated,
            SensorFault::LoadCellSaturated,
            SensorFault::TorqueFrozen,
        ];
        let mut names: Vec<&str> = all.iter().map(|f| f.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len(), "every name is its own");
        assert!(
            all.iter()
                .all(|f| f.explanation().contains("check") || f.explanation().contains("broken"))
        );
    }

    #[test]
    fn a_law_fault_names_its_law_and_joint() {
        let cause = StopCause::LawFault { law: 1, joint: 2 };
        assert_eq!(cause.name(), "law_fault");
        assert_eq!(cause.detected_by(), "exod");
        assert_eq!((cause.law(), cause.joint()), (Some(1), Some(2)));
        assert_eq!(cause.supervisor_check(), None);
        let unknown = StopCause::LawFault {
            law: 0,
            joint: u8::MAX,
        };
        assert_eq!((unknown.law(), unknown.joint()), (Some(0), None));
        assert_eq!(StopCause::SupervisorTimeout.law(), None);
    }
}
