//! Cycle statistics of a fieldbus: round trips and what went wrong, kept without allocating.

/// Width of one round-trip bucket, ns.
const BUCKET_NS: u64 = 1_000;
/// Buckets: 1 us each up to 20 ms; longer round trips go into the last.
const BUCKETS: usize = 20_000;

/// Counts of a bus's cycles and a histogram of their round trips.
#[derive(Clone)]
pub struct BusStats {
    /// Cycles exchanged (frames sent).
    pub cycles: u64,
    /// Cycles whose frame did not come back in time.
    pub frames_lost: u64,
    /// Cycles whose working counter was not the expected one.
    pub wkc_errors: u64,
    /// Cycles in which a SubDevice reported a state other than OP.
    pub not_op_cycles: u64,
    round_trip_sum_ns: u64,
    round_trip_max_ns: u64,
    round_trip_last_ns: u64,
    round_trips: u64,
    histogram: Box<[u32; BUCKETS]>,
}

impl std::fmt::Debug for BusStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusStats")
            .field("cycles", &self.cycles)
            .field("frames_lost", &self.frames_lost)
            .field("wkc_errors", &self.wkc_errors)
            .field("not_op_cycles", &self.not_op_cycles)
            .field("round_trip_p50_ns", &self.round_trip_quantile_ns(0.5))
            .field("round_trip_max_ns", &self.round_trip_max_ns)
            .finish()
    }
}

impl Default for BusStats {
    fn default() -> BusStats {
        BusStats {
            cycles: 0,
            frames_lost: 0,
            wkc_errors: 0,
            not_op_cycles: 0,
            round_trip_sum_ns: 0,
            round_trip_max_ns: 0,
            round_trip_last_ns: 0,
            round_trips: 0,
            histogram: Box::new([0; BUCKETS]),
        }
    }
}

impl BusStats {
    /// Records one completed round trip of `ns`.
    pub fn record_round_trip(&mut self, ns: u64) {
        let bucket = ((ns / BUCKET_NS) as usize).min(BUCKETS - 1);
        self.histogram[bucket] = self.histogram[bucket].saturating_add(1);
        self.round_trips += 1;
        self.round_trip_sum_ns = self.round_trip_sum_ns.saturating_add(ns);
        self.round_trip_max_ns = self.round_trip_max_ns.max(ns);
        self.round_trip_last_ns = ns;
    }

    /// The latest completed round trip, ns (0 before the first).
    pub fn last_round_trip_ns(&self) -> u64 {
        self.round_trip_last_ns
    }

    /// Completed round trips recorded.
    pub fn round_trips(&self) -> u64 {
        self.round_trips
    }

    /// Mean round trip, ns (0 before the first).
    pub fn round_trip_mean_ns(&self) -> u64 {
        self.round_trip_sum_ns
            .checked_div(self.round_trips)
            .unwrap_or(0)
    }

    /// Longest round trip, ns.
    pub fn round_trip_max_ns(&self) -> u64 {
        self.round_trip_max_ns
    }

    /// The `q` quantile (0 to 1) of the round trips, to the bucket's upper edge, ns; 0 before
    /// the first.
    pub fn round_trip_quantile_ns(&self, q: f64) -> u64 {
        if self.round_trips == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.round_trips as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (bucket, count) in self.histogram.iter().enumerate() {
            seen += u64::from(*count);
            if seen >= rank && bucket < BUCKETS - 1 {
                return ((bucket as u64 + 1) * BUCKET_NS).min(self.round_trip_max_ns);
            }
        }
        self.round_trip_max_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_buckets() {
        let mut stats = BusStats::default();
        assert_eq!(stats.round_trip_quantile_ns(0.5), 0);
        for us in 1..=100u64 {
            stats.record_round_trip(us * 1000 - 500);
        }
        assert_eq!(stats.round_trips(), 100);
        assert_eq!(stats.round_trip_quantile_ns(0.5), 50_000);
        assert_eq!(stats.round_trip_quantile_ns(0.99), 99_000);
        assert_eq!(stats.round_trip_max_ns(), 99_500);
        assert_eq!(stats.round_trip_quantile_ns(1.0), 99_500);
        assert_eq!(stats.round_trip_mean_ns(), 50_000);
        stats.record_round_trip(1_000_000_000);
        assert_eq!(stats.round_trip_quantile_ns(1.0), 1_000_000_000);
    }
}
