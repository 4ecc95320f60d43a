//! The loop's clock, injected so that the same loop runs on CLOCK_MONOTONIC in the daemon
//! and on a manual clock in tests and offline replay.

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// A monotonic clock the control loop can sleep on. Times are ns since an arbitrary origin.
pub trait Clock {
    /// Now, ns.
    fn now_ns(&self) -> u64;
    /// Sleeps until `deadline_ns` (returns at once if it has passed).
    fn sleep_until_ns(&mut self, deadline_ns: u64);
}

/// CLOCK_MONOTONIC with absolute-deadline `clock_nanosleep`: no drift, and a late wake-up
/// does not shift later deadlines.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // CLOCK_MONOTONIC cannot fail on Linux with a valid clock id.
        let now = clock_gettime(ClockId::CLOCK_MONOTONIC).unwrap_or(TimeSpec::new(0, 0));
        now.tv_sec() as u64 * 1_000_000_000 + now.tv_nsec() as u64
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let deadline = TimeSpec::new(
            (deadline_ns / 1_000_000_000) as i64,
            (deadline_ns % 1_000_000_000) as i64,
        );
        // EINTR (a signal arrived) just means: sleep again until the same absolute deadline.
        while clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &deadline,
        )
        .is_err()
        {
            if self.now_ns() >= deadline_ns {
                break;
            }
        }
    }
}

/// A clock that moves only when slept on: each sleep lands `wake_latency_ns` after its
/// deadline, and each [`Clock::now_ns`] call after a sleep advances by `read_cost_ns`, so
/// the loop sees a plausible compute time. For tests and offline replay.
#[derive(Debug, Clone)]
pub struct ManualClock {
    now_ns: std::cell::Cell<u64>,
    /// Lateness of every wake-up, ns.
    pub wake_latency_ns: u64,
    /// How far each read of the clock advances it, ns.
    pub read_cost_ns: u64,
}

impl ManualClock {
    /// A clock at `start_ns`.
    pub fn new(start_ns: u64) -> ManualClock {
        ManualClock {
            now_ns: std::cell::Cell::new(start_ns),
            wake_latency_ns: 0,
            read_cost_ns: 0,
        }
    }

    /// Jumps forward by `ns` (a stall of the machine).
    pub fn advance(&mut self, ns: u64) {
        self.now_ns.set(self.now_ns.get() + ns);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        let now = self.now_ns.get();
        self.now_ns.set(now + self.read_cost_ns);
        now
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let now = self.now_ns.get();
        if deadline_ns > now {
            self.now_ns.set(deadline_ns + self.wake_latency_ns);
        }
    }
}
