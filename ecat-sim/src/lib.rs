//! An emulated EtherCAT segment: a line of SubDevices, each an independent emulation of an
//! EtherCAT SubDevice Controller (ESC) with its SII EEPROM and AL state machine, answering
//! EtherCAT frames in place, with the simulated plant of the rig's `[sim]` behind the
//! terminals. It lets a real MainDevice (ethercrab) run its start-up and cyclic exchange
//! without hardware: in-process through [`Segment::answer`], or over a network interface
//! (a veth pair) with the `exo-ecat-sim` binary on `exo_drivers::ethercat::RawSocket`.
//!
//! What is emulated and what is not: `ecat-sim/README.md`.

pub mod dc;
pub mod esc;
pub mod faults;
pub mod frame;
pub mod segment;
pub mod sii;
pub mod terminals;

pub use faults::{Fault, FaultError, FaultReason, IdentityField};
pub use frame::FrameError;
pub use segment::{Answer, Segment, SegmentError, Stats, SubDevice};
