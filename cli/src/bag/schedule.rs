//! When each message of a replay is due, on an injectable clock, so tests and stepped
//! replays are deterministic.

use std::time::{Duration, Instant};

/// A monotonic clock that can wait.
pub trait Clock {
    /// Now.
    fn now(&self) -> Instant;
    /// Waits until `t` (or returns at once if it has passed).
    fn sleep_until(&self, t: Instant);
}

/// The machine's monotonic clock.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> Instant {
        Instant::now()
    }

    fn sleep_until(&self, t: Instant) {
        // Sleep most of the way, then spin the last half millisecond for accuracy.
        loop {
            let now = Instant::now();
            if now >= t {
                return;
            }
            let left = t - now;
            if left > Duration::from_micros(1500) {
                std::thread::sleep(left - Duration::from_millis(1));
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// Maps bag time (log_time, ns) to wall time at a rate.
#[derive(Debug, Clone, Copy)]
pub struct Schedule {
    bag_start_ns: u64,
    wall_start: Instant,
    rate: f64,
}

impl Schedule {
    /// Bag time `bag_start_ns` plays at `wall_start`; `rate` 2.0 is twice as fast.
    pub fn new(bag_start_ns: u64, wall_start: Instant, rate: f64) -> Self {
        Self {
            bag_start_ns,
            wall_start,
            rate: if rate.is_finite() && rate > 0.0 {
                rate
            } else {
                1.0
            },
        }
    }

    /// The bag time (ns) that plays at wall time `t`.
    pub fn bag_time(&self, t: Instant) -> u64 {
        let elapsed = t.saturating_duration_since(self.wall_start).as_nanos() as f64 * self.rate;
        self.bag_start_ns
            .saturating_add(elapsed.min(u64::MAX as f64 / 2.0) as u64)
    }

    /// When a message logged at `log_time_ns` is due. Messages before the start (out of
    /// order in the file) are due at once.
    pub fn due(&self, log_time_ns: u64) -> Instant {
        let offset = log_time_ns.saturating_sub(self.bag_start_ns) as f64 / self.rate;
        self.wall_start + Duration::from_nanos(offset.min(u64::MAX as f64 / 2.0) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_scales_offsets() {
        let t0 = Instant::now();
        let s = Schedule::new(1_000, t0, 2.0);
        assert_eq!(s.due(1_000), t0);
        assert_eq!(s.due(1_000_001_000), t0 + Duration::from_millis(500));
        assert_eq!(s.due(10), t0);
        assert_eq!(s.bag_time(t0 + Duration::from_millis(500)), 1_000_001_000);
        let bad = Schedule::new(0, t0, f64::NAN);
        assert_eq!(bad.due(1_000_000), t0 + Duration::from_millis(1));
    }
}
