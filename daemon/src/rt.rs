//! Real-time set-up of the process and of the control thread: memory locking, SCHED_FIFO,
//! CPU pinning, stack prefaulting. Each step reports what it achieved; a machine that does
//! not allow real-time still runs the loop, and says so.

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

use exo_rig::RtSettings;

/// What the real-time set-up achieved.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtStatus {
    /// `mlockall` succeeded (or was not asked for).
    pub memory_locked: bool,
    /// The control thread runs SCHED_FIFO at the configured priority.
    pub fifo: bool,
    /// The control thread is pinned to the configured CPU (or no pinning was asked for).
    pub pinned: bool,
    /// Why a step failed, for the one warning the daemon prints.
    pub problems: Vec<String>,
}

impl RtStatus {
    /// Real-time as configured: FIFO scheduling and, where asked for, locked memory.
    pub fn is_rt(&self) -> bool {
        self.memory_locked && self.fifo
    }
}

/// Locks current and future memory of the process (call before spawning the RT thread).
pub fn lock_memory(settings: &RtSettings, status: &mut RtStatus) {
    if !settings.lock_memory {
        status.memory_locked = true;
        return;
    }
    match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        Ok(()) => status.memory_locked = true,
        Err(errno) => status.problems.push(format!("mlockall: {errno}")),
    }
}

/// Makes the calling thread the control thread: pinning, SCHED_FIFO, prefaulted stack.
pub fn make_current_thread_realtime(settings: &RtSettings, status: &mut RtStatus) {
    status.pinned = true;
    if let Some(cpu) = settings.cpu {
        let mut set = CpuSet::new();
        let pinned = set
            .set(cpu)
            .and_then(|()| sched_setaffinity(Pid::from_raw(0), &set));
        if let Err(errno) = pinned {
            status.pinned = false;
            status
                .problems
                .push(format!("pinning to CPU {cpu}: {errno}"));
        }
    }
    let priority = ThreadPriorityValue::try_from(settings.priority)
        .map(ThreadPriority::Crossplatform)
        .map_err(|e| e.to_string());
    let fifo = priority.and_then(|priority| {
        set_thread_priority_and_policy(
            thread_native_id(),
            priority,
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        )
        .map_err(|e| format!("{e:?}"))
    });
    match fifo {
        Ok(()) => status.fifo = true,
        Err(e) => status
            .problems
            .push(format!("SCHED_FIFO priority {}: {e}", settings.priority)),
    }
    prefault_stack();
}

/// Touches the stack the loop will use so that no page fault happens in the loop.
fn prefault_stack() {
    const PREFAULT_BYTES: usize = 256 * 1024;
    let mut stack = [0u8; PREFAULT_BYTES];
    // black_box keeps the writes from being optimised away.
    std::hint::black_box(&mut stack).fill(1);
}
