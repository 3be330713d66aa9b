//! Latency and period histograms: the real-time loops' (recording allocates nothing) and the
//! round-trip benchmark's, [`hdrhistogram`] with fixed bounds, optionally with every value kept.
//!
//! Values are nanoseconds from 1 ns to 60 s at 3 significant digits, so a percentile is within
//! 0.1 % of the true value; the minimum, maximum and mean are exact. A value above 60 s is
//! counted as 60 s (a loop that stalls that long has failed anyway).
//!
//! 0.1 % of a 10 ms period is a bucket 8.2 µs wide, and hdrhistogram reports a bucket's top: a
//! loop paced exactly at 10 000 µs read "p50 10 010.6 µs". Jitter of tens of µs needs better,
//! so a histogram made [`LatencyHistogram::with_exact`] also keeps every value (in memory
//! allocated up front) and its percentiles are then exact, nearest rank to the nanosecond.

use std::time::Duration;

use hdrhistogram::Histogram;

/// Largest value kept apart (ns): 60 s.
const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant decimal digits of every value.
const SIGNIFICANT_DIGITS: u8 = 3;

/// The percentiles a report gives (µs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

impl Percentiles {
    /// Jitter as the field states it: p99 − p50 (µs).
    pub fn jitter_us(&self) -> f64 {
        self.p99 - self.p50
    }

    /// p99.9 − p50 (µs).
    pub fn jitter_p999_us(&self) -> f64 {
        self.p999 - self.p50
    }
}

/// A fixed-size latency histogram: all memory is allocated by [`LatencyHistogram::new`],
/// [`LatencyHistogram::record`] allocates nothing.
#[derive(Clone)]
pub struct LatencyHistogram {
    h: Histogram<u64>,
    /// Exact sum, for the mean (hdrhistogram keeps values to 3 digits only).
    sum_ns: u128,
    /// Exact extremes (ns).
    min_ns: u64,
    max_ns: u64,
    /// Every value, while they fit in the capacity given to [`LatencyHistogram::with_exact`].
    exact: Vec<u64>,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram (about 40 KiB).
    pub fn new() -> Self {
        Self {
            // The bounds are constants that hdrhistogram accepts: 1 ≤ low, 2·low ≤ high,
            // digits ≤ 5.
            h: Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_DIGITS)
                .unwrap_or_else(|e| unreachable!("constant histogram bounds refused: {e}")),
            sum_ns: 0,
            min_ns: u64::MAX,
            max_ns: 0,
            exact: Vec::new(),
        }
    }

    /// An empty histogram that also keeps the first `capacity` values exactly (8 bytes each,
    /// allocated now): while no more were recorded, percentiles are exact.
    pub fn with_exact(capacity: usize) -> Self {
        Self {
            exact: Vec::with_capacity(capacity),
            ..Self::new()
        }
    }

    /// Whether every value recorded is kept (percentiles exact).
    pub fn is_exact(&self) -> bool {
        self.exact.capacity() > 0 && self.exact.len() as u64 == self.h.len()
    }

    /// The values kept (ns), in recording order.
    pub fn exact_ns(&self) -> &[u64] {
        &self.exact
    }

    /// The recorded buckets, ascending, empty ones left out: (the bucket's top in µs, count).
    /// What a histogram figure draws.
    pub fn buckets_us(&self) -> Vec<(f64, u64)> {
        self.h
            .iter_recorded()
            .map(|v| (v.value_iterated_to() as f64 / 1000.0, v.count_at_value()))
            .collect()
    }

    /// Records one latency. Allocation-free.
    pub fn record(&mut self, d: Duration) {
        self.record_ns(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Records one latency in nanoseconds (above 60 s counts as 60 s).
    pub fn record_ns(&mut self, ns: u64) {
        let ns = ns.min(HIGHEST_NS);
        self.h.saturating_record(ns.max(1));
        self.sum_ns += u128::from(ns);
        self.min_ns = self.min_ns.min(ns);
        self.max_ns = self.max_ns.max(ns);
        if self.exact.len() < self.exact.capacity() {
            self.exact.push(ns);
        }
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// The `q` quantile (0..=1) in µs, by nearest rank; `q = 1` is the exact maximum, 0 when
    /// empty. Exact when every value is kept (sorting a copy: for reports, not the loop).
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.h.is_empty() {
            return 0.0;
        }
        if self.is_exact() && q < 1.0 {
            let mut v = self.exact.clone();
            v.sort_unstable();
            let rank = ((q.max(0.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
            return v[rank - 1] as f64 / 1000.0;
        }
        let ns = if q >= 1.0 {
            self.max_ns
        } else {
            self.h.value_at_quantile(q).clamp(self.min_ns, self.max_ns)
        };
        ns as f64 / 1000.0
    }

    /// p50, p99, p99.9 and the maximum (µs).
    pub fn percentiles_us(&self) -> Percentiles {
        Percentiles {
            p50: self.quantile_us(0.5),
            p99: self.quantile_us(0.99),
            p999: self.quantile_us(0.999),
            max: self.quantile_us(1.0),
        }
    }

    /// The exact minimum in µs (0 when empty).
    pub fn min_us(&self) -> f64 {
        if self.h.is_empty() {
            0.0
        } else {
            self.min_ns as f64 / 1000.0
        }
    }

    /// The exact mean in µs (0 when empty).
    pub fn mean_us(&self) -> f64 {
        if self.h.is_empty() {
            0.0
        } else {
            self.sum_ns as f64 / self.h.len() as f64 / 1000.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_a_tenth_of_a_percent() {
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p50 = h.quantile_us(0.5);
        let p99 = h.quantile_us(0.99);
        assert!((p50 - 500.0).abs() / 500.0 < 0.002, "{p50}");
        assert!((p99 - 990.0).abs() / 990.0 < 0.002, "{p99}");
        assert_eq!(h.quantile_us(1.0), 1000.0);
        assert_eq!(h.min_us(), 1.0);
        assert_eq!(h.mean_us(), 500.5);
        assert_eq!(h.count(), 1000);
    }

    #[test]
    fn exact_percentiles_resolve_a_nanosecond_at_ten_milliseconds() {
        let mut h = LatencyHistogram::with_exact(1000);
        let mut bucketed = LatencyHistogram::new();
        for k in 0..1000u64 {
            // 10 000 µs periods with 1 µs steps of jitter: 10 000.000 … 10 000.999 ms.
            h.record_ns(10_000_000 + k * 1000);
            bucketed.record_ns(10_000_000 + k * 1000);
        }
        assert!(h.is_exact());
        assert_eq!(h.quantile_us(0.5), 10_499.0);
        assert_eq!(h.quantile_us(0.99), 10_989.0);
        assert!(
            (bucketed.quantile_us(0.5) - 10_499.0).abs() > 1.0,
            "the bucketed value is off by more than a µs: {}",
            bucketed.quantile_us(0.5)
        );
        // Past its capacity the histogram falls back to the buckets.
        let mut small = LatencyHistogram::with_exact(2);
        for ns in [1_000, 2_000, 3_000] {
            small.record_ns(ns);
        }
        assert!(!small.is_exact());
        assert_eq!(small.count(), 3);
    }

    #[test]
    fn out_of_range_values_are_clamped_not_lost() {
        let mut h = LatencyHistogram::new();
        h.record(Duration::ZERO);
        h.record(Duration::from_secs(3600));
        assert_eq!(h.count(), 2);
        assert_eq!(h.quantile_us(1.0), 60_000_000.0);
        assert_eq!(LatencyHistogram::new().quantile_us(0.5), 0.0);
    }
}
