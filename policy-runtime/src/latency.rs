//! A fixed-size latency histogram for the real-time loop: recording allocates nothing.
//!
//! Log-linear buckets over nanoseconds: values below 64 ns get a bucket each; above, each power
//! of two is split into 32 sub-buckets, so a percentile is reported within 1/32 (3 %) of the
//! true value. The maximum is kept exactly.

use std::time::Duration;

const SUB_BITS: u32 = 5;
const SUB: usize = 1 << SUB_BITS;
const LINEAR: u64 = 64;
const BUCKETS: usize = LINEAR as usize + 64 * SUB;

/// Counts of latencies.
#[derive(Clone)]
pub struct LatencyHistogram {
    counts: Box<[u64; BUCKETS]>,
    total: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

fn bucket_of(ns: u64) -> usize {
    if ns < LINEAR {
        return ns as usize;
    }
    let e = 63 - ns.leading_zeros(); // ≥ 6
    let sub = ((ns >> (e - SUB_BITS)) as usize) & (SUB - 1);
    LINEAR as usize + (e as usize - 6) * SUB + sub
}

fn upper_bound_of(bucket: usize) -> u64 {
    if bucket < LINEAR as usize {
        return bucket as u64;
    }
    let b = bucket - LINEAR as usize;
    let e = (b / SUB) as u32 + 6;
    let sub = (b % SUB) as u64;
    ((SUB as u64 + sub + 1) << (e - SUB_BITS)).saturating_sub(1)
}

impl LatencyHistogram {
    /// An empty histogram (allocates its buckets once).
    pub fn new() -> Self {
        Self {
            counts: Box::new([0; BUCKETS]),
            total: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Records one latency.
    pub fn record(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.counts[bucket_of(ns).min(BUCKETS - 1)] += 1;
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    /// Number of values recorded.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// The `q`-quantile (0..=1) in microseconds, as the upper bound of its bucket (the exact
    /// maximum for q = 1); 0 when empty.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        if q >= 1.0 {
            return self.max_ns as f64 / 1000.0;
        }
        let rank = ((q * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return upper_bound_of(b).min(self.max_ns) as f64 / 1000.0;
            }
        }
        self.max_ns as f64 / 1000.0
    }

    /// Mean in microseconds.
    pub fn mean_us(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.total as f64 / 1000.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_three_percent() {
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p50 = h.quantile_us(0.5);
        let p99 = h.quantile_us(0.99);
        assert!((p50 - 500.0).abs() / 500.0 < 0.035, "{p50}");
        assert!((p99 - 990.0).abs() / 990.0 < 0.035, "{p99}");
        assert_eq!(h.quantile_us(1.0), 1000.0);
        assert_eq!(h.count(), 1000);
    }

    #[test]
    fn buckets_are_monotonic() {
        let mut last = 0;
        for ns in [0u64, 1, 63, 64, 65, 100, 1000, 123_456, 10_000_000_000] {
            let b = bucket_of(ns);
            assert!(b >= last);
            assert!(upper_bound_of(b) >= ns, "{ns}");
            last = b;
        }
    }
}
