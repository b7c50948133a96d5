//! Flow control through the perception chain: at most `limit` frames between a stage's
//! output and SPANet's scored items at once (the detector takes frames by it, the
//! environment classifier decides by it which frames to prepare ahead).
//!
//! On a machine without a core per stage, stages working on different frames at the same
//! time slow each other down and every frame waits (on 2 cores: 148 ms from the camera to
//! scored items with every stage always busy, against 40 ms for one frame alone). With a
//! limit, the detector takes a frame only when the chain below it has room; a frame that
//! comes while it has none is dropped, never queued, so no frame waits. A frame counts as
//! done when scored items with its stamp (or a later one) come back, or after `timeout`
//! (a stage restarted, a frame dropped on the way), so the chain never stalls.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// A frame's stamp (`sec`, `nanosec`), ordered.
pub type Stamp = (i32, u32);

/// The frames in flight below the detector.
#[derive(Debug, Clone)]
pub struct InFlight {
    limit: usize,
    timeout: Duration,
    pending: VecDeque<(Stamp, Instant)>,
    timed_out: u64,
}

impl InFlight {
    /// At most `limit` frames (0: no limit), each given up after `timeout`.
    pub fn new(limit: usize, timeout: Duration) -> Self {
        Self {
            limit,
            timeout,
            pending: VecDeque::new(),
            timed_out: 0,
        }
    }

    /// A new limit and timeout (the node's dynamic parameters).
    pub fn set(&mut self, limit: usize, timeout: Duration) {
        self.limit = limit;
        self.timeout = timeout;
    }

    fn expire(&mut self, now: Instant) {
        while let Some(&(_, t)) = self.pending.front() {
            if now.saturating_duration_since(t) < self.timeout {
                break;
            }
            self.pending.pop_front();
            self.timed_out += 1;
        }
    }

    /// Whether a frame may go down the chain now.
    pub fn has_room(&mut self, now: Instant) -> bool {
        self.expire(now);
        self.limit == 0 || self.pending.len() < self.limit
    }

    /// A frame with `stamp` went down the chain at `now`.
    pub fn started(&mut self, stamp: Stamp, now: Instant) {
        if self.limit > 0 {
            self.pending.push_back((stamp, now));
        }
    }

    /// Scored items for `stamp` came back: that frame and every older one are done.
    pub fn scored(&mut self, stamp: Stamp) {
        self.pending.retain(|(s, _)| *s > stamp);
    }

    /// When the oldest frame in flight will be given up (to wake up for it).
    pub fn next_expiry(&self) -> Option<Instant> {
        self.pending.front().map(|(_, t)| *t + self.timeout)
    }

    /// How long a node may wait for input at `now`: `longest`, or less if the oldest frame
    /// in flight is given up sooner (so the node wakes up for it).
    pub fn wait(&self, now: Instant, longest: Duration) -> Duration {
        self.next_expiry()
            .map_or(longest, |t| t.saturating_duration_since(now).min(longest))
    }

    /// Frames given up after the timeout so far.
    pub fn timed_out(&self) -> u64 {
        self.timed_out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_frame_at_a_time_until_it_is_scored() {
        let t0 = Instant::now();
        let mut f = InFlight::new(1, Duration::from_millis(250));
        assert!(f.has_room(t0));
        f.started((10, 0), t0);
        assert!(!f.has_room(t0 + Duration::from_millis(30)));
        f.scored((9, 999));
        assert!(
            !f.has_room(t0 + Duration::from_millis(31)),
            "an older stamp frees nothing"
        );
        f.scored((10, 0));
        assert!(f.has_room(t0 + Duration::from_millis(32)));
    }

    #[test]
    fn a_later_stamp_frees_the_older_frames_and_the_timeout_frees_the_rest() {
        let t0 = Instant::now();
        let mut f = InFlight::new(2, Duration::from_millis(250));
        f.started((1, 0), t0);
        f.started((2, 0), t0);
        assert!(!f.has_room(t0));
        f.scored((3, 0));
        assert!(f.has_room(t0));
        f.started((4, 0), t0);
        f.started((5, 0), t0 + Duration::from_millis(100));
        assert_eq!(f.next_expiry(), Some(t0 + Duration::from_millis(250)));
        assert!(f.has_room(t0 + Duration::from_millis(260)));
        assert_eq!(f.timed_out(), 1);
    }

    #[test]
    fn no_limit_never_holds_a_frame() {
        let t0 = Instant::now();
        let mut f = InFlight::new(0, Duration::from_millis(1));
        for k in 0..100 {
            f.started((k, 0), t0);
            assert!(f.has_room(t0));
        }
        assert_eq!(f.next_expiry(), None);
    }
}
