//! A node's clock, as ROS 2's `use_sim_time` defines it: the system clock, or simulated
//! time from `/clock`. In simulated time a message's time of arrival is its own stamp
//! (no earlier than the previous arrival, no later than half a second past the newest
//! `/clock`), so a simulator that falls behind the wall clock, or delivers a burst, is not
//! mistaken for a silent sensor; and a replay is deterministic.

use std::time::{SystemTime, UNIX_EPOCH};

use feeding_msgs::builtin_interfaces::Time;

/// How far past the newest `/clock` a message stamp may move simulated time, ns.
const MAX_LEAD_NS: u64 = 500_000_000;

/// The node's clock.
#[derive(Debug, Clone)]
pub struct NodeClock {
    simulated: bool,
    /// Newest `/clock`, ns (simulated time only).
    clock_ns: Option<u64>,
    /// Newest time handed out, ns (simulated time only).
    latest_ns: u64,
}

fn to_ns(t: &Time) -> Option<u64> {
    let ns = i128::from(t.sec) * 1_000_000_000 + i128::from(t.nanosec);
    u64::try_from(ns).ok()
}

fn system_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}

impl NodeClock {
    /// The system clock (`use_sim_time: false`) or simulated time (`true`).
    pub fn new(use_sim_time: bool) -> Self {
        Self {
            simulated: use_sim_time,
            clock_ns: None,
            latest_ns: 0,
        }
    }

    /// Whether this is simulated time.
    pub fn is_simulated(&self) -> bool {
        self.simulated
    }

    /// Whether time is known (always with the system clock; after the first `/clock` in
    /// simulated time).
    pub fn is_running(&self) -> bool {
        !self.simulated || self.clock_ns.is_some()
    }

    /// A `/clock` message (ignored with the system clock; time never runs backwards).
    pub fn on_clock(&mut self, t: &Time) {
        if let (true, Some(ns)) = (self.simulated, to_ns(t)) {
            self.clock_ns = Some(self.clock_ns.map_or(ns, |c| c.max(ns)));
            self.latest_ns = self.latest_ns.max(ns);
        }
    }

    /// Now, ns.
    pub fn now_ns(&self) -> u64 {
        if self.simulated {
            self.latest_ns
        } else {
            system_ns()
        }
    }

    /// The arrival time of a message stamped `stamp`: now with the system clock; in
    /// simulated time its stamp, kept between the previous arrival and half a second past
    /// the newest `/clock` (before the first `/clock`: the previous arrival).
    pub fn arrival_ns(&mut self, stamp: &Time) -> u64 {
        if !self.simulated {
            return system_ns();
        }
        let Some(clock) = self.clock_ns else {
            return self.latest_ns;
        };
        let t = to_ns(stamp).unwrap_or(0).clamp(
            self.latest_ns,
            clock.saturating_add(MAX_LEAD_NS).max(self.latest_ns),
        );
        self.latest_ns = t;
        t
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn t(ns: i64) -> Time {
        Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    #[test]
    fn simulated_time_follows_clock_and_stamps_and_never_runs_backwards() {
        let mut c = NodeClock::new(true);
        assert!(!c.is_running());
        assert_eq!(c.arrival_ns(&t(5_000_000_000)), 0, "no /clock yet");
        c.on_clock(&t(2_000_000_000));
        assert_eq!(c.now_ns(), 2_000_000_000);
        // A burst of samples stamped after the last /clock: each arrives at its stamp.
        assert_eq!(c.arrival_ns(&t(2_008_000_000)), 2_008_000_000);
        assert_eq!(c.arrival_ns(&t(2_016_000_000)), 2_016_000_000);
        assert_eq!(c.now_ns(), 2_016_000_000);
        // Out of order, far future, negative: clamped.
        assert_eq!(c.arrival_ns(&t(1_000_000_000)), 2_016_000_000);
        assert_eq!(c.arrival_ns(&t(9_000_000_000)), 2_500_000_000);
        assert_eq!(c.arrival_ns(&t(-5)), 2_500_000_000);
        c.on_clock(&t(1_000_000_000));
        assert_eq!(c.now_ns(), 2_500_000_000);
    }

    #[test]
    fn the_system_clock_ignores_clock_messages() {
        let mut c = NodeClock::new(false);
        c.on_clock(&t(5));
        let now = c.now_ns();
        assert!(now > 1_600_000_000_000_000_000);
        assert!(c.arrival_ns(&t(5)) >= now);
    }
}
