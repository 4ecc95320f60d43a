//! The rig description: what a rig file (`config/rigs/*.toml`) says, in SI units.
//!
//! Rig files speak the units people use at the rig (degrees, millimetres, MPa, ms); every
//! value is converted to SI (rad, m, Pa, s) once, at load, and validated there. A file is
//! never half-accepted: [`Rig::load`] either returns a fully valid [`Rig`] or every problem
//! it found ([`RigErrors`]), each naming the file, the line, the key path and the reason.
//!
//! Any value can be overridden with `key.path=value` strings (the daemon's `--set`), which
//! go through exactly the same checks as the file.
//!
//! A declared model can also stand alone, in a model file (`config/models/*.toml`) that holds
//! only a `[model]`: [`load_model_file`] reads it, or the `[model]` of a rig file, with the
//! same checks and messages.

mod duration;
mod errors;
mod ethercat;
mod parse;
mod types;

pub use duration::parse_duration_ns;
pub use errors::{ConfigIssue, Origin, RigErrors};
pub use ethercat::*;
pub use parse::{load_model_file, parse_model_str};
pub use types::*;
