//! Fixed-rate pacing without drift, and allocation-free latency statistics.
//!
//! # Pacing
//!
//! Tick `k` is due at the absolute deadline `start + k · period` (never "previous wake-up +
//! period", which accumulates every wake-up's lateness). [`Pacer::wait`] sleeps with
//! [`std::thread::sleep`] until [`SPIN_BEFORE`] before the deadline (the scheduler's wake-up
//! jitter is typically 50–100 µs), then spins on [`Instant::now`] for the rest. The lateness of
//! a tick is `wake-up − deadline >= 0`. When a tick starts more than one whole period late, the
//! deadlines already missed are skipped (counted, see [`Pacer::skipped`]) so that the loop does
//! not run a burst of back-to-back ticks; the schedule stays on the grid `start + k · period`.
use std::time::{Duration, Instant};

use crate::error::LiveError;

/// Longest duration any time option accepts (`--duration-s`, `--status-every-s`,
/// `--engage-timeout-s`, the emulator's `--duration-s`): 30 days. Far beyond any drive, and far
/// below the point where `Instant + Duration` overflows.
pub const MAX_OPTION_S: f64 = 30.0 * 86_400.0;

/// A number for a message, compact for extremes (`1e300`): one definition, in the kinematics
/// crate.
pub use washout_kinematics::Compact;

/// Validate a time option given in seconds: finite, `> 0` and at most `max_s`; the error names
/// the option, the value and the limit.
pub fn seconds_option(option: &'static str, value: f64, max_s: f64) -> Result<Duration, LiveError> {
    if !(value.is_finite() && value > 0.0 && value <= max_s) {
        return Err(LiveError::setting(
            option,
            Compact(value),
            format!(
                "must be a positive number of seconds, at most {} s",
                Compact(max_s)
            ),
        ));
    }
    Duration::try_from_secs_f64(value)
        .map_err(|e| LiveError::setting(option, Compact(value), e.to_string()))
}

/// `at + d`, or an error naming `what` when the clock cannot represent it.
pub fn deadline_after(at: Instant, d: Duration, what: &'static str) -> Result<Instant, LiveError> {
    at.checked_add(d)
        .ok_or(LiveError::ClockRange { what, after: d })
}

/// How long before a deadline [`Pacer::wait`] stops sleeping and starts to spin.
pub const SPIN_BEFORE: Duration = Duration::from_micros(200);

/// A tick is counted late when its lateness exceeds this fraction of the period
/// (1 ms at 100 Hz).
pub const LATE_FRACTION: f64 = 0.1;

/// Absolute-deadline pacer (see the module documentation).
#[derive(Debug, Clone)]
pub struct Pacer {
    start: Instant,
    period: Duration,
    k: u64,
    skipped: u64,
}

impl Pacer {
    /// A pacer whose tick 0 is due at `start`.
    pub fn new(start: Instant, period: Duration) -> Pacer {
        Pacer {
            start,
            period,
            k: 0,
            skipped: 0,
        }
    }

    /// The period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Deadlines skipped because a tick started more than one period late.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The deadline of the next tick.
    pub fn next_deadline(&self) -> Instant {
        self.start + self.period.mul_f64(self.k as f64)
    }

    /// Wait for the next deadline and return the tick's lateness (wake-up − deadline).
    pub fn wait(&mut self) -> Duration {
        let deadline = self.next_deadline();
        let now = Instant::now();
        if deadline > now {
            let left = deadline - now;
            if left > SPIN_BEFORE {
                std::thread::sleep(left - SPIN_BEFORE);
            }
            while Instant::now() < deadline {
                std::hint::spin_loop();
            }
        }
        let woke = Instant::now();
        let late = woke.saturating_duration_since(deadline);
        // Next deadline: the following grid point, skipping any already passed by a whole period.
        self.k += 1;
        if late > self.period {
            let behind = (late.as_secs_f64() / self.period.as_secs_f64()).floor() as u64;
            self.k += behind;
            self.skipped += behind;
        }
        late
    }
}

/// A histogram of durations in 1 µs bins up to a fixed range, with the exact maximum; allocated
/// once, [`record`](Histogram::record) and [`quantile`](Histogram::quantile) never allocate.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Vec<u32>,
    overflow: u64,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl Histogram {
    /// A histogram with 1 µs bins covering `[0, range)`; longer samples count in an overflow
    /// bin (their quantile reads as the exact maximum).
    pub fn new(range: Duration) -> Histogram {
        let n = (range.as_micros() as usize).max(1);
        // Written, not `vec![0; n]`: zeroed allocations are mapped lazily, so the pages would be
        // touched (faulted in, the resident memory growing) tick by tick as new bins fill.
        #[allow(clippy::slow_vector_initialization)]
        let bins = {
            let mut b = Vec::with_capacity(n);
            b.resize(n, 0);
            b
        };
        Histogram {
            bins,
            overflow: 0,
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Add one sample.
    pub fn record(&mut self, d: Duration) {
        let us = d.as_micros() as usize;
        match self.bins.get_mut(us) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
        self.count += 1;
        let ns = d.as_nanos() as u64;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += ns as u128;
    }

    /// Forget every sample.
    pub fn clear(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = 0);
        self.overflow = 0;
        self.count = 0;
        self.max_ns = 0;
        self.sum_ns = 0;
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest sample, exact.
    pub fn max(&self) -> Duration {
        Duration::from_nanos(self.max_ns)
    }

    /// Mean sample (zero when empty).
    pub fn mean(&self) -> Duration {
        if self.count == 0 {
            Duration::ZERO
        } else {
            Duration::from_nanos((self.sum_ns / self.count as u128) as u64)
        }
    }

    /// The `q`-quantile (`0 <= q <= 1`): the upper edge of the bin holding the sample of rank
    /// `ceil(q · n)`, never above the exact maximum; zero when empty.
    pub fn quantile(&self, q: f64) -> Duration {
        if self.count == 0 {
            return Duration::ZERO;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (us, &c) in self.bins.iter().enumerate() {
            seen += c as u64;
            if seen >= rank {
                return Duration::from_micros(us as u64 + 1).min(self.max());
            }
        }
        self.max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_options_are_checked_not_panicking() {
        let d = seconds_option("--status-every-s", 0.25, MAX_OPTION_S).unwrap();
        assert_eq!(d, Duration::from_millis(250));
        for bad in [
            1e300,
            1e19,
            -1.0,
            0.0,
            f64::NAN,
            f64::INFINITY,
            MAX_OPTION_S * 1.01,
        ] {
            let e = seconds_option("--status-every-s", bad, MAX_OPTION_S)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("--status-every-s "), "{e}");
            assert!(e.contains("at most 2592000 s"), "{e}");
            assert!(e.len() < 120, "compact message: {e}");
        }
        let e = seconds_option("--duration-s", 1e300, MAX_OPTION_S)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1e300"), "{e}");
        // The largest accepted value can be added to the clock.
        let now = Instant::now();
        let big = seconds_option("--duration-s", MAX_OPTION_S, MAX_OPTION_S).unwrap();
        assert!(deadline_after(now, big, "x").is_ok());
        assert!(deadline_after(now, Duration::MAX, "the deadline").is_err());
    }

    #[test]
    fn compact_numbers() {
        assert_eq!(Compact(1e300).to_string(), "1e300");
        assert_eq!(Compact(1e-308).to_string(), "1e-308");
        assert_eq!(Compact(-2.5e12).to_string(), "-2.5e12");
        assert_eq!(Compact(0.33).to_string(), "0.33");
        assert_eq!(Compact(0.0).to_string(), "0");
        assert_eq!(Compact(f64::NAN).to_string(), "NaN");
        assert_eq!(Compact(86400.0).to_string(), "86400");
    }

    #[test]
    fn quantiles_of_uniform_samples() {
        let mut h = Histogram::new(Duration::from_millis(10));
        // 1..=100 µs (plus 0.5 µs so each sample lies inside its bin).
        for us in 1..=100u64 {
            h.record(Duration::from_nanos(us * 1000 + 500));
        }
        assert_eq!(h.count(), 100);
        // Rank 50 is 50.5 µs, in bin [50, 51): upper edge 51 µs.
        assert_eq!(h.quantile(0.5), Duration::from_micros(51));
        assert_eq!(h.quantile(0.99), Duration::from_micros(100));
        assert_eq!(h.max(), Duration::from_nanos(100_500));
        // Mean of (k + 0.5) µs over k = 1..=100 is 51.0 µs.
        assert_eq!(h.mean(), Duration::from_nanos(51_000));
        h.clear();
        assert_eq!(h.quantile(0.5), Duration::ZERO);
    }

    #[test]
    fn overflow_reads_as_the_maximum() {
        let mut h = Histogram::new(Duration::from_micros(100));
        h.record(Duration::from_micros(10));
        h.record(Duration::from_millis(5));
        assert_eq!(h.quantile(1.0), Duration::from_millis(5));
        assert_eq!(h.quantile(0.5), Duration::from_micros(11));
    }

    #[test]
    fn pacer_skips_missed_deadlines_on_the_grid() {
        let period = Duration::from_millis(10);
        let start = Instant::now() - Duration::from_millis(35);
        let mut p = Pacer::new(start, period);
        // Tick 0 was due 35 ms ago: late by >= 35 ms, so at least deadlines 1..=3 are skipped,
        // and the next deadline is the grid point after the wake-up.
        let late = p.wait();
        assert!(late >= Duration::from_millis(35));
        let behind = (late.as_nanos() / period.as_nanos()) as u64;
        assert!(behind >= 3);
        assert_eq!(p.skipped(), behind);
        assert_eq!(p.next_deadline(), start + period * (1 + behind as u32));
        assert!(p.next_deadline() > start + late);
        let before = p.next_deadline();
        p.wait();
        assert!(Instant::now() >= before, "woke before the deadline");
    }
}
