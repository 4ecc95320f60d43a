//! The supervisor's heartbeat and verdict (publish-subscribe on `exo/<rig>/supervisor`).

use iceoryx2::prelude::ZeroCopySend;

use crate::SupervisorCheck;

/// Published by `exo-supervisor` at a fixed rate.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("exo.Heartbeat.v9")]
pub struct Heartbeat {
    /// [`crate::LAYOUT_VERSION`] of the supervisor.
    pub layout_version: u32,
    /// Heartbeat counter, contiguous from 0.
    pub sequence: u64,
    /// CLOCK_MONOTONIC when sent, ns.
    pub monotonic_ns: u64,
    /// Sequence number of the newest state sample checked.
    pub last_checked_sequence: u64,
    /// The check that latched the supervisor's stop (`None` when not latched).
    pub latched: SupervisorCheck,
    /// Joint of the latched check, `u8::MAX` when none.
    pub latched_joint: u8,
    /// Whether the newest sample still violates a check (a reset must wait until it does not).
    pub violation_present: bool,
}
