//! What the real-time thread shares with the rest of the daemon: bounded, preallocated,
//! lock-free queues and a few atomics. Nothing here blocks or allocates on the RT side.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crossbeam_queue::ArrayQueue;
use exo_control::{ReferenceTable, Trajectory};
use exo_drivers::Injection;
use exo_ipc::{StateSample, StopCause};
use exo_rig::LawKind;

/// Requests waiting for the RT thread at most.
const REQUESTS: usize = 64;
/// Samples the ring to the IPC side holds: 4 s at 1 kHz.
const SAMPLES: usize = 4096;

/// An order for the control loop, applied at step 4 of the cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Switch to law `LawKind::ALL[index]`, bumpless.
    Mode(usize),
    /// Let the active law drive the actuators.
    Enable,
    /// Zero effort, law idle.
    Disable,
    /// Latch a stop with this cause.
    Stop(StopCause),
    /// Release a latched stop if its cause is gone.
    Reset,
    /// Follow `trajectory` on joint `joint` from the next cycle on.
    Trajectory {
        /// Joint index.
        joint: usize,
        /// The trajectory; its time counts from when it is applied.
        trajectory: Trajectory,
    },
    /// Follow a table of references on the joints it drives. The table the loop held
    /// before comes back on [`RtLink::retired_tables`] to be freed outside the loop.
    Table(Box<ReferenceTable>),
    /// Read a law parameter.
    ParamGet {
        /// Law index in `LawKind::ALL`.
        law: usize,
        /// Joint index.
        joint: usize,
        /// Parameter index in the law's `params()`.
        param: usize,
    },
    /// Write a law parameter (range already checked).
    ParamSet {
        /// Law index in `LawKind::ALL`.
        law: usize,
        /// Joint index.
        joint: usize,
        /// Parameter index in the law's `params()`.
        param: usize,
        /// New value, SI.
        value: f64,
    },
    /// Simulator only: external torque on a joint.
    Inject {
        /// Joint index.
        joint: usize,
        /// The torque and its timing.
        injection: Injection,
    },
}

/// Why the loop refused a command. `Copy`: it is made in the RT thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A stop is latched (its cause).
    StopLatched(StopCause),
    /// The supervisor is required and no fresh heartbeat is there (age in ns, `u64::MAX`
    /// when none ever came).
    SupervisorSilent {
        /// Age of the newest heartbeat, ns.
        age_ns: u64,
    },
    /// The supervisor has latched a violation of its own.
    SupervisorLatched,
    /// The cause of the latched stop is still present.
    CausePresent(StopCause),
    /// Injection on a real bus.
    NotSimulated,
    /// The law cannot run on this rig: it needs the rig file's `[model]`, which it lacks.
    LawUnavailable(LawKind),
}

/// What became of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Carried out.
    Done,
    /// Carried out; the value asked for.
    Value(f64),
    /// Refused.
    Refused(Refusal),
}

/// A command with the token its reply will carry.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Chosen by the sender; echoed in the [`Reply`].
    pub token: u64,
    /// The command.
    pub command: Command,
}

/// The loop's answer to a [`Request`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reply {
    /// The request's token.
    pub token: u64,
    /// What happened.
    pub outcome: Outcome,
    /// The cycle that applied it: its state sample is the first to show the result.
    pub sequence: u64,
}

/// What exod knows of the supervisor, written by the IPC side, read by the RT thread.
#[derive(Debug, Default)]
pub struct SupervisorLink {
    /// Send time of the newest heartbeat (CLOCK_MONOTONIC, ns); 0 = none yet.
    pub heartbeat_ns: AtomicU64,
    /// The supervisor holds a latched violation.
    pub latched: AtomicBool,
    /// The newest sample it checked violates one of its checks.
    pub violation_present: AtomicBool,
}

/// Everything shared between the RT thread and the IPC side.
#[derive(Debug)]
pub struct RtLink {
    /// Commands into the loop.
    pub requests: ArrayQueue<Request>,
    /// Replies out of the loop.
    pub replies: ArrayQueue<Reply>,
    /// One state sample per cycle out of the loop.
    pub samples: ArrayQueue<StateSample>,
    /// Tables the loop no longer uses, to be dropped outside it.
    pub retired_tables: ArrayQueue<Box<ReferenceTable>>,
    /// The supervisor's state.
    pub supervisor: SupervisorLink,
}

impl Default for RtLink {
    fn default() -> Self {
        RtLink::new()
    }
}

impl RtLink {
    /// All queues, allocated here once.
    pub fn new() -> RtLink {
        RtLink {
            requests: ArrayQueue::new(REQUESTS),
            replies: ArrayQueue::new(REQUESTS),
            samples: ArrayQueue::new(SAMPLES),
            retired_tables: ArrayQueue::new(4),
            supervisor: SupervisorLink::default(),
        }
    }

    /// Queues `command` with a token whose reply nobody waits for (start-up commands).
    ///
    /// # Errors
    /// The command back when the queue is full.
    pub fn push(&self, token: u64, command: Command) -> Result<(), Command> {
        self.requests
            .push(Request { token, command })
            .map_err(|request| request.command)
    }

    /// Records a heartbeat (IPC side).
    pub fn note_heartbeat(&self, sent_ns: u64, latched: bool, violation_present: bool) {
        self.supervisor
            .heartbeat_ns
            .fetch_max(sent_ns, Ordering::Relaxed);
        self.supervisor.latched.store(latched, Ordering::Relaxed);
        self.supervisor
            .violation_present
            .store(violation_present, Ordering::Relaxed);
    }
}
