//! Preallocated duration histograms (the cycle's timing, a bus's round trips): recording is
//! one array increment, so the RT thread can keep full distributions without allocating.

/// Bin width, ns.
const BIN_NS: u64 = 1_000;
/// Bins of 1 us up to 50 ms; everything later lands in the last bin.
const BINS: usize = 50_000;

/// Distribution of durations with 1 us resolution up to 50 ms, exact maximum.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u64]>,
    count: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram::new()
    }
}

impl Histogram {
    /// An empty histogram (allocates its bins here, once).
    pub fn new() -> Histogram {
        Histogram {
            bins: vec![0; BINS].into_boxed_slice(),
            count: 0,
            max_ns: 0,
        }
    }

    /// Adds one duration.
    pub fn record(&mut self, ns: u64) {
        let bin = ((ns / BIN_NS) as usize).min(BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of durations recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest duration recorded, ns.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The `p`-quantile (0 < p <= 1), as the upper edge of its bin (ns, capped at the
    /// maximum); 0 when empty.
    pub fn quantile_ns(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (bin, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                // The last bin also holds everything beyond it: only the maximum bounds it.
                if bin == BINS - 1 {
                    return self.max_ns;
                }
                return ((bin as u64 + 1) * BIN_NS).min(self.max_ns);
            }
        }
        self.max_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = Histogram::new();
        for us in 1..=100u64 {
            h.record(us * 1_000 - 500); // 0.5, 1.5, ... 99.5 us
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_ns(0.5), 50_000);
        assert_eq!(h.quantile_ns(0.99), 99_000);
        assert_eq!(h.quantile_ns(1.0), 99_500);
        assert_eq!(h.max_ns(), 99_500);
    }

    #[test]
    fn long_stalls_are_kept_in_the_maximum() {
        let mut h = Histogram::new();
        h.record(10_000);
        h.record(120_000_000); // a 120 ms VM pause
        assert_eq!(h.max_ns(), 120_000_000);
        assert_eq!(h.quantile_ns(1.0), 120_000_000);
        assert_eq!(Histogram::new().quantile_ns(0.5), 0);
    }
}
