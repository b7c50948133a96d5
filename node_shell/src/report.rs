//! The periodic stats line every node logs (what it did, what it dropped), timed once:
//! [`Every`] says when the next one is due, from an instant the caller passes in (tests
//! give their own).

use std::time::{Duration, Instant};

/// How often a node logs its stats line.
pub const STATS_PERIOD: Duration = Duration::from_secs(10);

/// A report due every `period`, the first one `period` after the start.
#[derive(Debug, Clone, Copy)]
pub struct Every {
    period: Duration,
    last: Instant,
}

impl Every {
    /// Due first at `start + period`.
    pub fn new(period: Duration, start: Instant) -> Self {
        Self {
            period,
            last: start,
        }
    }

    /// The stats line of a node started now.
    pub fn stats() -> Self {
        Self::new(STATS_PERIOD, Instant::now())
    }

    /// Whether a report is due at `now`; when it is, the next is due a period later.
    pub fn due(&mut self, now: Instant) -> bool {
        if now.saturating_duration_since(self.last) >= self.period {
            self.last = now;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn due_once_a_period_from_the_last_report() {
        let t0 = Instant::now();
        let s = Duration::from_secs(1);
        let mut r = Every::new(10 * s, t0);
        assert!(!r.due(t0 + 9 * s));
        assert!(r.due(t0 + 10 * s));
        assert!(!r.due(t0 + 19 * s));
        // A late report (a busy node) counts the next period from when it was made.
        assert!(r.due(t0 + 25 * s));
        assert!(!r.due(t0 + 34 * s));
        assert!(r.due(t0 + 35 * s));
        // An instant before the last report is never due.
        assert!(!r.due(t0));
    }
}
