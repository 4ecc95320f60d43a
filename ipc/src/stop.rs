//! Why the rig stopped, as a small `Copy` value the real-time thread can record.

/// Whether the rig is moving under its control law or stopped.
///
/// ```text
///   Disabled --enable--> Enabled --stop/fault--> Stopping --done--> Stopped (latched)
///       ^                   |                                          |
///       +----disable--------+                 reset (cause gone) ------+--> Disabled
/// ```
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
#[repr(C, u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
    /// A sensor reading was not finite or outside its physical range.
    SensorInvalid {
        /// Joint index.
        joint: u8,
    },
    /// Too many consecutive cycles finished after their deadline.
    Overrun,
    /// The bus delivered no fresh process image for too many cycles.
    BusStale,
    /// The bus reported an error.
    BusFault,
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
            StopCause::Overrun => "overrun",
            StopCause::BusStale => "bus_stale",
            StopCause::BusFault => "bus_fault",
        }
    }

    /// The joint the cause refers to, if any.
    pub fn joint(self) -> Option<usize> {
        match self {
            StopCause::JointLimit { joint }
            | StopCause::VelocityLimit { joint }
            | StopCause::SensorInvalid { joint } => Some(joint as usize),
            _ => None,
        }
    }
}
