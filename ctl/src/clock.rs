//! CLOCK_MONOTONIC, the clock exod stamps its samples and the supervisor its heartbeats with.

use nix::time::{ClockId, clock_gettime};

/// Now on CLOCK_MONOTONIC, ns.
///
/// # Panics
/// If the kernel has no CLOCK_MONOTONIC, which Linux always has.
pub fn monotonic_ns() -> u64 {
    let now = clock_gettime(ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC is always available");
    now.tv_sec() as u64 * 1_000_000_000 + now.tv_nsec() as u64
}

/// How long ago `then_ns` was, ms; negative if it lies in the future.
pub fn age_ms(now_ns: u64, then_ns: u64) -> f64 {
    (now_ns as i128 - then_ns as i128) as f64 / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_moves_forward_and_ages_are_signed() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
        assert_eq!(age_ms(3_500_000, 1_000_000), 2.5);
        assert_eq!(age_ms(1_000_000, 3_500_000), -2.5);
    }
}
