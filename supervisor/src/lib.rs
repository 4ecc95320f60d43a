//! `exo-supervisor`: the independent safety process of a rig.
//!
//! It runs beside `exod`, in its own process, with its own copy of the limits (the rig
//! file's `[supervisor]` section, loaded by itself). It reads every state sample exod
//! publishes on `exo/<rig>/state`, checks it ([`checker`]), and on the first violation
//! latches, asks exod for a protective stop over `exo/<rig>/command`
//! (`StopCause::Supervisor { check, joint }`) and runs the `on_fault` hook. It publishes a
//! [`exo_ipc::Heartbeat`] on `exo/<rig>/supervisor` every `heartbeat_period_ms`, carrying the
//! latch, so that exod (with `required = true`) can refuse to run without it and refuse a
//! reset while a violation is present.
//!
//! | module | job |
//! |---|---|
//! | [`checker`] | the checks, pure: sample in, findings out |
//! | [`following`] | the following check, the one that needs the samples before |
//! | [`supervision`] | the decisions: latch, stop requests, hooks, heartbeat contents |
//! | [`hooks`] | running the rig's hook commands, with timeouts, off the loop |
//! | [`run`](mod@run) | the loop: iceoryx2 ports, clock, heartbeat schedule |

pub mod checker;
pub mod following;
pub mod hooks;
pub mod run;
pub mod supervision;

pub use checker::{Checker, Finding, Staleness, Verdict};
pub use following::NotFollowing;
pub use hooks::{HookContext, HookEvent, HookOutcome, HookRunner, run_hook};
pub use run::{Exit, RunOptions, SupervisorError, monotonic_ns, run};
pub use supervision::{Action, Supervision};

// A sample carries as many joints as a rig may declare: the supervisor checks them all.
const _: () = assert!(exo_rig::MAX_JOINTS == exo_ipc::MAX_JOINTS);
