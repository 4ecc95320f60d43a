//! EtherCAT with ethercrab (docs/ethercat.md): the segment of the rig file brought to OP and
//! exchanged once per cycle without allocating.

mod bus;
mod frame_io;
mod phase_lock;
mod process_image;
mod raw_socket;
mod stats;

pub use bus::{EtherCatBus, StartError};
pub use phase_lock::PhaseLock;
pub use process_image::{CounterExtender, ProcessImageMap, SafetyInputs};
pub use raw_socket::{ETHERCAT_ETHERTYPE, RawSocket};
pub use stats::{BusStats, DcStats};
