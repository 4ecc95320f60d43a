//! The contract between the processes of a rig: `exod`, `exo-supervisor` and `exoctl`.
//!
//! Message types are `repr(C)`, `Copy` and free of pointers so they cross shared memory as
//! they are (iceoryx2 zero-copy). Each carries [`LAYOUT_VERSION`] in its fields and in its
//! iceoryx2 type name (`exo.StateSample.v9`, ...): a peer built with another layout cannot
//! open the service, and is told so ([`IpcError::LayoutMismatch`]).

mod command;
mod heartbeat;
mod sample;
pub mod services;
mod stop;
mod text;

pub use command::{CommandKind, CommandReply, CommandRequest};
pub use heartbeat::Heartbeat;
pub use sample::{JointSample, LoopStats, StateSample};
pub use services::IpcError;
pub use stop::{BusFault, SensorFault, StopCause, StopState, SupervisorCheck};
pub use text::{TEXT_CAPACITY, Text};

/// Most joints a sample carries. Equal to `exo_rig::MAX_JOINTS` (checked where both meet).
pub const MAX_JOINTS: usize = 8;

/// Version of the in-memory layout of every message type in this crate. Bump it, and the
/// `.vN` of every `type_name`, whenever a field is added, removed, reordered or changes
/// meaning. v2: [`StopCause::LawFault`]. v3: [`JointSample::interaction_nm`]. v4:
/// [`JointSample::muscle_force_n`], [`JointSample::nominal_pressure_pa`],
/// [`JointSample::human_torque_nm`] and [`JointSample::compliance_rad_per_nm`]. v5:
/// [`StopCause::BusFault`]'s fault and position, [`StopCause::EStop`],
/// [`LoopStats::bus_errors`] and [`LoopStats::bus_round_trip_ns`]. v6:
/// [`JointSample::outer_loop_kp`]. v7: [`StopCause::FollowingError`], and
/// [`StopCause::SensorInvalid`] for a frozen torque sensor too. v8:
/// [`SupervisorCheck::FollowingError`]. v9: [`StopCause::SensorInvalid`]'s
/// [`SensorFault`].
pub const LAYOUT_VERSION: u32 = 9;
