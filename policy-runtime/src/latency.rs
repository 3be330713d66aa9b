//! Latency histograms: the real-time loop's (recording allocates nothing) and the round-trip
//! benchmark's, both [`hdrhistogram`] with fixed bounds.
//!
//! Values are nanoseconds from 1 ns to 60 s at 3 significant digits, so a percentile is within
//! 0.1 % of the true value; the minimum, maximum and mean are exact. A value above 60 s is
//! counted as 60 s (a loop that stalls that long has failed anyway).

use std::time::Duration;

use hdrhistogram::Histogram;

/// Largest value kept apart (ns): 60 s.
const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant decimal digits of every value.
const SIGNIFICANT_DIGITS: u8 = 3;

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
        }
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
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// The `q` quantile (0..=1) in µs, by nearest rank; `q = 1` is the exact maximum, 0 when
    /// empty.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.h.is_empty() {
            return 0.0;
        }
        let ns = if q >= 1.0 {
            self.max_ns
        } else {
            self.h.value_at_quantile(q).clamp(self.min_ns, self.max_ns)
        };
        ns as f64 / 1000.0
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
    fn out_of_range_values_are_clamped_not_lost() {
        let mut h = LatencyHistogram::new();
        h.record(Duration::ZERO);
        h.record(Duration::from_secs(3600));
        assert_eq!(h.count(), 2);
        assert_eq!(h.quantile_us(1.0), 60_000_000.0);
        assert_eq!(LatencyHistogram::new().quantile_us(0.5), 0.0);
    }
}
