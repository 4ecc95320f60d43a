//! The contract between the processes of a rig: `exod`, `exo-supervisor` and `exoctl`.
//!
//! Message types are `repr(C)`, `Copy` and free of pointers so they can cross shared memory
//! as they are. Each carries [`LAYOUT_VERSION`]; a peer built with another layout refuses
//! the sample instead of misreading it.

mod sample;
mod stop;

pub use sample::{JointSample, LoopStats, StateSample};
pub use stop::{StopCause, StopState};

/// Most joints a sample carries. Equal to `exo_rig::MAX_JOINTS` (checked where both meet).
pub const MAX_JOINTS: usize = 8;

/// Version of the in-memory layout of every message type in this crate. Bump it whenever a
/// field is added, removed, reordered or changes meaning.
pub const LAYOUT_VERSION: u32 = 1;
