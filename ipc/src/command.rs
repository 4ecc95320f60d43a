//! Commands to `exod` (request-response on `exo/<rig>/command`) and its replies.
//!
//! The daemon validates every command; a refusal always carries its reason.

use iceoryx2::prelude::ZeroCopySend;

use crate::{LAYOUT_VERSION, StopCause, Text};

/// What a request asks for.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
pub enum CommandKind {
    /// Switch control law, bumpless; `text` = law name.
    Mode = 0,
    /// Let the active law drive the actuators.
    Enable = 1,
    /// Zero effort, law idle.
    Disable = 2,
    /// Latch a stop; `stop_cause` says who asks and why.
    Stop = 3,
    /// Leave a latched stop if its cause is gone.
    Reset = 4,
    /// Follow a trajectory; `text` = spec (`sine:joint=elbow,...` or `csv:file=PATH`).
    Trajectory = 5,
    /// Read a parameter; `text` = `law.joint.name`; the reply's `value` holds it.
    ParamGet = 6,
    /// Write a parameter; `text` = `law.joint.name`, `value` = new value (SI).
    ParamSet = 7,
    /// List the control laws; the reply's `text` holds them, one per line, each followed by
    /// `active` or `not on this rig` where that applies.
    ListModes = 8,
    /// List the parameters of every law with values, units and ranges, one per line. Paged:
    /// `value` = the byte to start at; the reply's `value` is where the next page starts, or
    /// -1 after the last.
    ListParams = 9,
    /// Describe the rig, paged as `ListParams`; the text is JSON:
    /// `{"rig":..,"period_us":..,"laws":[..],"joints":[{"name":..,"actuator":"pam_valve"|
    /// "torque_drive"|"pam_pair","min_deg":..,"max_deg":..,"cuff_sensor":..,"load_cells":..}],
    /// "supervisor_required":..}`.
    Describe = 10,
    /// Simulator only: apply an external torque; `text` =
    /// `joint=NAME,torque_nm=X,duration_ms=T[,ramp_ms=R]` (built up linearly over R).
    Inject = 11,
}

/// A command for `exod`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("exo.CommandRequest.v9")]
pub struct CommandRequest {
    /// [`LAYOUT_VERSION`] of the sender.
    pub layout_version: u32,
    /// What is asked.
    pub kind: CommandKind,
    /// For [`CommandKind::Stop`]: who asks and why (`Command` for an operator).
    pub stop_cause: StopCause,
    /// Numeric argument (parameter value, SI).
    pub value: f64,
    /// Text argument (law name, parameter name, trajectory spec).
    pub text: Text,
}

impl CommandRequest {
    /// A request of `kind` with no arguments.
    pub fn new(kind: CommandKind) -> CommandRequest {
        CommandRequest {
            layout_version: LAYOUT_VERSION,
            kind,
            stop_cause: StopCause::Command,
            value: 0.0,
            text: Text::EMPTY,
        }
    }

    /// A request of `kind` with a text argument; `None` when the text is too long.
    pub fn with_text(kind: CommandKind, text: &str) -> Option<CommandRequest> {
        Some(CommandRequest {
            text: Text::new(text)?,
            ..CommandRequest::new(kind)
        })
    }
}

/// The daemon's answer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("exo.CommandReply.v9")]
pub struct CommandReply {
    /// [`LAYOUT_VERSION`] of the daemon.
    pub layout_version: u32,
    /// Whether the command was carried out.
    pub accepted: bool,
    /// Numeric result (a parameter's value).
    pub value: f64,
    /// Refusal reason, or a result (list of modes, parameter table).
    pub text: Text,
}

impl CommandReply {
    /// Accepted, with an optional result text.
    pub fn accepted(text: &str) -> CommandReply {
        CommandReply {
            layout_version: LAYOUT_VERSION,
            accepted: true,
            value: 0.0,
            text: Text::truncated(text),
        }
    }

    /// Refused, with the reason.
    pub fn refused(reason: &str) -> CommandReply {
        CommandReply {
            accepted: false,
            ..CommandReply::accepted(reason)
        }
    }
}
