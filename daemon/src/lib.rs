//! `exod`, the real-time control daemon of an exoskeleton rig, as a library: the binary in
//! `main.rs` only wires these pieces to the command line, threads and systemd.

pub mod clock;
pub mod cycle;
pub mod following;
pub mod interlock;
pub mod ipc_server;
pub mod link;
pub mod offline;
pub mod plan;
pub mod rt;
pub mod signals;
pub mod summary;
pub mod torque_check;

pub use clock::{Clock, ManualClock, MonotonicClock};
pub use cycle::{Cycle, RunLength};
pub use link::{Command, RtLink};
pub use offline::{Offline, OfflineError};
