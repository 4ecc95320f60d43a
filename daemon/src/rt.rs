//! Real-time set-up of the process and of the control thread: memory locking, SCHED_FIFO,
//! CPU pinning, stack prefaulting. Each step reports what it achieved; a machine that does
//! not allow real-time still runs the loop, and says so.

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit};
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

/// Locks the process's memory. Call from the RT thread once everything is allocated.
///
/// With an unlimited `RLIMIT_MEMLOCK` or `CAP_IPC_LOCK`, current and future pages are locked.
/// Otherwise only the pages mapped now are: `MCL_FUTURE` under a finite limit makes every
/// later allocation past the limit fail, which would abort the daemon instead of merely
/// costing it determinism.
pub fn lock_memory(settings: &RtSettings, status: &mut RtStatus) {
    if !settings.lock_memory {
        status.memory_locked = true;
        return;
    }
    let limit = getrlimit(Resource::RLIMIT_MEMLOCK).map(|(soft, _)| soft);
    let unlimited = limit.is_ok_and(|soft| soft == RLIM_INFINITY);
    let mut flags = MlockAllFlags::MCL_CURRENT;
    if unlimited || has_cap_ipc_lock() {
        flags |= MlockAllFlags::MCL_FUTURE;
    } else {
        status.problems.push(format!(
            "RLIMIT_MEMLOCK is {} KiB without CAP_IPC_LOCK: only memory mapped at start-up is locked",
            limit.map_or(0, |soft| soft / 1024)
        ));
    }
    match mlockall(flags) {
        Ok(()) => status.memory_locked = true,
        Err(errno) => status.problems.push(format!("mlockall: {errno}")),
    }
}

/// Whether the effective capability set holds CAP_IPC_LOCK (bit 14), which lifts the limit.
fn has_cap_ipc_lock() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            let hex = status
                .lines()
                .find_map(|l| l.strip_prefix("CapEff:"))?
                .trim()
                .to_string();
            u64::from_str_radix(&hex, 16).ok()
        })
        .is_some_and(|caps| caps & (1 << CAP_IPC_LOCK) != 0)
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

/// Asks the kernel to keep CPUs out of deep idle states while the returned file stays open
/// (`/dev/cpu_dma_latency` = 0 us, the PM QoS interface; cyclictest does the same). Waking
/// from a deep idle state costs tens of microseconds at every deadline.
pub fn hold_cpu_latency_at_zero(status: &mut RtStatus) -> Option<std::fs::File> {
    use std::io::Write;
    let opened = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .and_then(|mut file| file.write_all(&0i32.to_ne_bytes()).map(|()| file));
    match opened {
        Ok(file) => Some(file),
        Err(e) => {
            status.problems.push(format!("/dev/cpu_dma_latency: {e}"));
            None
        }
    }
}

/// Priority of the IPC side below the control thread's: it must neither preempt the loop nor
/// be starved by ordinary processes (the supervisor judges staleness from what it publishes,
/// and a stop must end in a prompt exit).
const IPC_PRIORITY_BELOW_RT: u8 = 20;

/// Makes the calling thread the IPC side: SCHED_FIFO at the rig's priority minus
/// [`IPC_PRIORITY_BELOW_RT`] (at least 1). It sleeps between short rounds of work, so it
/// takes little CPU. Best effort: without the privilege it stays SCHED_OTHER, and the
/// returned text says why.
pub fn make_current_thread_ipc(settings: &RtSettings) -> Result<(), String> {
    let priority = settings
        .priority
        .saturating_sub(IPC_PRIORITY_BELOW_RT)
        .max(1);
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| e.to_string())?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("IPC thread SCHED_FIFO priority {priority}: {e:?}"))
}

/// Keeps the calling (non-real-time) thread off the control thread's CPU, so that it never
/// holds that CPU in a non-preemptible kernel section when the control thread wakes.
/// Best effort: on a one-CPU machine, or without a pinned control thread, nothing changes.
pub fn keep_current_thread_off_rt_cpu(settings: &RtSettings) {
    let Some(rt_cpu) = settings.cpu else { return };
    let Ok(available) = std::thread::available_parallelism() else {
        return;
    };
    let mut set = CpuSet::new();
    let mut any = false;
    for cpu in (0..available.get()).filter(|&cpu| cpu != rt_cpu) {
        any |= set.set(cpu).is_ok();
    }
    if any {
        let _ = sched_setaffinity(Pid::from_raw(0), &set);
    }
}

/// Touches the stack the loop will use so that no page fault happens in the loop.
fn prefault_stack() {
    const PREFAULT_BYTES: usize = 256 * 1024;
    let mut stack = [0u8; PREFAULT_BYTES];
    // black_box keeps the writes from being optimised away.
    std::hint::black_box(&mut stack).fill(1);
}
