//! Cycle statistics of a fieldbus: round trips, what went wrong and, with distributed clocks,
//! the DC system time of the cycles, all kept without allocating.

use std::time::Instant;

use crate::Histogram;

/// Counts of a bus's cycles and a histogram of their round trips.
#[derive(Clone, Default)]
pub struct BusStats {
    /// Cycles exchanged (frames sent).
    pub cycles: u64,
    /// Cycles whose frame did not come back in time.
    pub frames_lost: u64,
    /// Cycles whose working counter was not the expected one.
    pub wkc_errors: u64,
    /// Cycles in which a SubDevice reported a state other than OP.
    pub not_op_cycles: u64,
    /// The distributed clocks' side of the cycles, when they are on.
    pub dc: Option<DcStats>,
    round_trips: Histogram,
    last_round_trip_ns: u64,
}

impl std::fmt::Debug for BusStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusStats")
            .field("cycles", &self.cycles)
            .field("frames_lost", &self.frames_lost)
            .field("wkc_errors", &self.wkc_errors)
            .field("not_op_cycles", &self.not_op_cycles)
            .field("round_trip_p50_ns", &self.round_trips.quantile_ns(0.5))
            .field("round_trip_max_ns", &self.round_trips.max_ns())
            .field("dc", &self.dc)
            .finish()
    }
}

impl BusStats {
    /// Statistics of a bus with distributed clocks, SYNC0 every `sync0_period_ns`.
    pub fn with_dc(sync0_period_ns: u64) -> BusStats {
        BusStats {
            dc: Some(DcStats::new(sync0_period_ns)),
            ..BusStats::default()
        }
    }

    /// Records one completed round trip of `ns`.
    pub fn record_round_trip(&mut self, ns: u64) {
        self.round_trips.record(ns);
        self.last_round_trip_ns = ns;
    }

    /// The latest completed round trip, ns (0 before the first).
    pub fn last_round_trip_ns(&self) -> u64 {
        self.last_round_trip_ns
    }

    /// The completed round trips, ns.
    pub fn round_trips(&self) -> &Histogram {
        &self.round_trips
    }
}

/// The DC system time each cycle's frame read from the reference clock (ETG.1000.4 6.8: the
/// FRMW of 0x0910 in the cycle's frame), and where in the SYNC0 period it fell.
#[derive(Clone)]
pub struct DcStats {
    /// The SYNC0 period, ns.
    pub sync0_period_ns: u64,
    /// The DC system time of the last cycle, ns (0 before the first).
    pub system_time_ns: u64,
    /// Cycles whose DC system time did not advance past the previous cycle's: the reference
    /// clock did not answer the FRMW (ethercrab does not return its working counter).
    pub time_errors: u64,
    /// The first cycle's DC time and exod's send instant.
    first: Option<(u64, Instant)>,
    /// The last cycle's send instant.
    last_sent: Option<Instant>,
    /// Where each cycle's frame passed the reference clock, after the last SYNC0 pulse.
    offsets: Histogram,
}

impl std::fmt::Debug for DcStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DcStats")
            .field("sync0_period_ns", &self.sync0_period_ns)
            .field("system_time_ns", &self.system_time_ns)
            .field("time_errors", &self.time_errors)
            .field("offset_p50_ns", &self.offsets.quantile_ns(0.5))
            .finish_non_exhaustive()
    }
}

impl DcStats {
    /// Statistics for SYNC0 every `sync0_period_ns`.
    pub fn new(sync0_period_ns: u64) -> DcStats {
        DcStats {
            sync0_period_ns,
            system_time_ns: 0,
            time_errors: 0,
            first: None,
            last_sent: None,
            offsets: Histogram::new(),
        }
    }

    /// Records a cycle whose frame, sent at `sent`, read the DC system time `system_time_ns`,
    /// `cycle_start_offset_ns` after the last SYNC0 pulse. `false` when the time did not
    /// advance (counted in [`DcStats::time_errors`], not recorded).
    pub fn record(
        &mut self,
        sent: Instant,
        system_time_ns: u64,
        cycle_start_offset_ns: u64,
    ) -> bool {
        if system_time_ns <= self.system_time_ns {
            self.time_errors += 1;
            return false;
        }
        self.system_time_ns = system_time_ns;
        self.first.get_or_insert((system_time_ns, sent));
        self.last_sent = Some(sent);
        self.offsets.record(cycle_start_offset_ns);
        true
    }

    /// Where each recorded cycle's frame passed the reference clock after the last SYNC0
    /// pulse, ns.
    pub fn offsets(&self) -> &Histogram {
        &self.offsets
    }

    /// How much faster the DC system time ran than exod's `CLOCK_MONOTONIC` between the first
    /// and the last cycle, ppm (`None` before two cycles). The send instants jitter by the
    /// time to the reference clock, so this is good to `2 x jitter / run length`.
    pub fn drift_ppm(&self) -> Option<f64> {
        let (first_time, first_sent) = self.first?;
        let host_ns = self.last_sent?.duration_since(first_sent).as_nanos() as f64;
        if host_ns <= 0.0 {
            return None;
        }
        let dc_ns = (self.system_time_ns - first_time) as f64;
        Some((dc_ns - host_ns) / host_ns * 1e6)
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    #[test]
    fn round_trips_are_kept_with_the_latest() {
        let mut stats = BusStats::default();
        assert_eq!(stats.last_round_trip_ns(), 0);
        for us in 1..=100u64 {
            stats.record_round_trip(us * 1000 - 500);
        }
        assert_eq!(stats.round_trips().count(), 100);
        assert_eq!(stats.round_trips().quantile_ns(0.5), 50_000);
        assert_eq!(stats.last_round_trip_ns(), 99_500);
    }

    #[test]
    fn dc_time_must_advance_and_gives_offsets_and_drift() {
        let mut dc = DcStats::new(1_000_000);
        let start = Instant::now();
        assert_eq!(dc.drift_ppm(), None);
        for cycle in 0..10u64 {
            let sent = start + Duration::from_millis(cycle);
            // The DC clock runs 100 ppm fast.
            let time = 5_000_000_000 + cycle * 1_000_100;
            assert!(dc.record(sent, time, 200_000 + cycle * 100));
        }
        assert!(!dc.record(start + Duration::from_millis(10), 5_000_000_000, 0));
        assert_eq!(dc.time_errors, 1);
        assert_eq!(dc.offsets().count(), 10);
        assert_eq!(dc.system_time_ns, 5_000_000_000 + 9 * 1_000_100);
        assert_eq!(
            dc.offsets().quantile_ns(0.5),
            200_900,
            "the bucket, capped at the largest"
        );
        let drift = dc.drift_ppm().unwrap();
        assert!((drift - 100.0).abs() < 1e-6, "{drift}");
    }
}
