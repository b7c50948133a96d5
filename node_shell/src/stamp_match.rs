//! Exact-stamp matching of detections to frames, as ROS's message_filters ExactTime
//! policy does: the last few RGB-D frames are kept; a detection waits (briefly) for its
//! frame; a detection whose frame was already dropped, or that never gets one, is dropped
//! with a reason.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::drain::drain_with;
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{FoodItemArray, RgbdFrame};

fn stamp_ns(t: &Time) -> i128 {
    i128::from(t.sec) * 1_000_000_000 + i128::from(t.nanosec)
}

/// Why a detection message was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Unmatched {
    /// Its frame is older than every frame kept.
    #[error("detections at {stamp_ns} ns: their frame was already dropped (oldest frame kept: {oldest_ns} ns)")]
    FrameDropped {
        /// The detections' stamp.
        stamp_ns: i128,
        /// The oldest frame kept.
        oldest_ns: i128,
    },
    /// A newer frame arrived and theirs never did.
    #[error("detections at {stamp_ns} ns: no frame with that stamp arrived")]
    NoFrame {
        /// The detections' stamp.
        stamp_ns: i128,
    },
    /// Too many detections waiting for frames.
    #[error("detections at {stamp_ns} ns: too many detections waiting for their frames")]
    QueueFull {
        /// The detections' stamp.
        stamp_ns: i128,
    },
}

/// A frame and the detections with its stamp.
pub type Matched = (Arc<RgbdFrame>, FoodItemArray);

/// Keeps the last `frames` frames and up to `pending` detections waiting for a frame.
#[derive(Debug)]
pub struct StampMatcher {
    frames: VecDeque<Arc<RgbdFrame>>,
    pending: VecDeque<FoodItemArray>,
    max_frames: usize,
    max_pending: usize,
}

impl StampMatcher {
    /// Keeps `frames` frames (at least 1) and `pending` waiting detections (at least 1).
    pub fn new(frames: usize, pending: usize) -> Self {
        Self {
            frames: VecDeque::new(),
            pending: VecDeque::new(),
            max_frames: frames.max(1),
            max_pending: pending.max(1),
        }
    }

    /// Adds a frame; returns the waiting detections it matches and those it shows will
    /// never be matched (older than it, theirs never came). An `Arc` frame is kept
    /// without a copy (two matchers can share one frame).
    pub fn push_frame(
        &mut self,
        frame: impl Into<Arc<RgbdFrame>>,
    ) -> (Vec<Matched>, Vec<Unmatched>) {
        let frame: Arc<RgbdFrame> = frame.into();
        let t = stamp_ns(&frame.header.stamp);
        let mut matched = Vec::new();
        let mut dropped = Vec::new();
        let mut still = VecDeque::new();
        for d in self.pending.drain(..) {
            let td = stamp_ns(&d.header.stamp);
            if td == t {
                matched.push((Arc::clone(&frame), d));
            } else if td < t && !self.frames.iter().any(|f| stamp_ns(&f.header.stamp) == td) {
                dropped.push(Unmatched::NoFrame { stamp_ns: td });
            } else {
                still.push_back(d);
            }
        }
        self.pending = still;
        // A repeated stamp replaces the frame kept for it.
        self.frames.retain(|f| stamp_ns(&f.header.stamp) != t);
        self.frames.push_back(frame);
        while self.frames.len() > self.max_frames {
            self.frames.pop_front();
        }
        (matched, dropped)
    }

    /// Adds detections: the frame with their stamp if it is kept, `Ok(None)` when they
    /// wait for their frame, or why they were dropped.
    pub fn push_detections(&mut self, dets: FoodItemArray) -> Result<Option<Matched>, Unmatched> {
        let td = stamp_ns(&dets.header.stamp);
        if let Some(f) = self.frames.iter().find(|f| stamp_ns(&f.header.stamp) == td) {
            return Ok(Some((Arc::clone(f), dets)));
        }
        let newest = self.frames.back().map(|f| stamp_ns(&f.header.stamp));
        let oldest = self.frames.front().map(|f| stamp_ns(&f.header.stamp));
        match (oldest, newest) {
            (Some(o), _) if td < o => Err(Unmatched::FrameDropped {
                stamp_ns: td,
                oldest_ns: o,
            }),
            (_, Some(n)) if td < n => Err(Unmatched::NoFrame { stamp_ns: td }),
            _ => {
                if self.pending.len() >= self.max_pending {
                    return Err(Unmatched::QueueFull { stamp_ns: td });
                }
                self.pending.push_back(dets);
                Ok(None)
            }
        }
    }

    /// Frames kept.
    pub fn frames_kept(&self) -> usize {
        self.frames.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(sec: i32) -> RgbdFrame {
        let mut f = RgbdFrame::default();
        f.header.stamp = Time { sec, nanosec: 0 };
        f
    }

    fn dets(sec: i32) -> FoodItemArray {
        let mut d = FoodItemArray::default();
        d.header.stamp = Time { sec, nanosec: 0 };
        d
    }

    #[test]
    fn detections_match_kept_frames_by_exact_stamp() {
        let mut m = StampMatcher::new(3, 3);
        for s in 1..=5 {
            m.push_frame(frame(s));
        }
        assert_eq!(m.frames_kept(), 3);
        let (f, _) = m.push_detections(dets(4)).unwrap().unwrap();
        assert_eq!(f.header.stamp.sec, 4);
        assert!(matches!(
            m.push_detections(dets(1)),
            Err(Unmatched::FrameDropped { .. })
        ));
    }

    #[test]
    fn early_detections_wait_for_their_frame() {
        let mut m = StampMatcher::new(3, 2);
        m.push_frame(frame(1));
        assert_eq!(m.push_detections(dets(2)).unwrap(), None);
        assert_eq!(m.push_detections(dets(3)).unwrap(), None);
        assert!(matches!(
            m.push_detections(dets(4)),
            Err(Unmatched::QueueFull { .. })
        ));
        let (matched, dropped) = m.push_frame(frame(3));
        assert_eq!(matched.len(), 1);
        assert_eq!(matched[0].1.header.stamp.sec, 3);
        assert_eq!(
            dropped,
            vec![Unmatched::NoFrame {
                stamp_ns: 2_000_000_000
            }]
        );
    }

    #[test]
    fn a_stamp_between_kept_frames_that_never_came_is_dropped() {
        let mut m = StampMatcher::new(5, 2);
        m.push_frame(frame(1));
        m.push_frame(frame(3));
        assert!(matches!(
            m.push_detections(dets(2)),
            Err(Unmatched::NoFrame { .. })
        ));
    }
}

/// What [`MatchedInputs::wait`] hands back besides matches: inputs it had to drop.
#[derive(Debug)]
pub enum Dropped {
    /// An item list that found no frame.
    Unmatched(Unmatched),
    /// A message that did not decode (topic, error).
    Undecodable(&'static str, String),
}

/// The two subscriptions of a stage that needs pixels (`/feeding/rgbd` and an item list
/// topic), polled together and matched by exact stamp: the loop every such node runs.
pub struct MatchedInputs {
    frames: ros2_client::dds::Subscription<RgbdFrame>,
    items: ros2_client::dds::Subscription<FoodItemArray>,
    poll: rustdds::mio1::Poll,
    events: rustdds::mio1::Events,
    matcher: StampMatcher,
}

impl MatchedInputs {
    /// Subscribes to `frames_topic` and `items_topic` (names resolved by the shell).
    pub fn new(
        shell: &mut crate::NodeShell,
        frames_topic: &str,
        items_topic: &str,
        qos: &crate::qos::QosProfile,
        frames_kept: usize,
        pending: usize,
    ) -> Result<Self, crate::ShellError> {
        use rustdds::mio1::{Events, Interest, Poll, Token};
        let io = |e: std::io::Error| crate::ShellError::Dds(format!("poll: {e}"));
        let mut frames = shell.subscription::<RgbdFrame>(frames_topic, qos)?;
        let mut items = shell.subscription::<FoodItemArray>(items_topic, qos)?;
        let poll = Poll::new().map_err(io)?;
        poll.registry()
            .register(&mut frames, Token(0), Interest::READABLE)
            .map_err(io)?;
        poll.registry()
            .register(&mut items, Token(1), Interest::READABLE)
            .map_err(io)?;
        Ok(Self {
            frames,
            items,
            poll,
            events: Events::with_capacity(16),
            matcher: StampMatcher::new(frames_kept, pending),
        })
    }

    /// Waits up to `timeout` for input; returns the matched (frame, items) pairs and what
    /// was dropped, frames first so items of a frame that came in the same wake-up match.
    pub fn wait(
        &mut self,
        timeout: std::time::Duration,
    ) -> std::io::Result<(Vec<Matched>, Vec<Dropped>)> {
        crate::shutdown::poll_events(&mut self.poll, &mut self.events, timeout)?;
        let (mut matched, mut dropped) = (Vec::new(), Vec::new());
        let matcher = &mut self.matcher;
        drain_with(
            &self.frames,
            1000,
            &mut dropped,
            |dropped, f| {
                let (m, d) = matcher.push_frame(f);
                matched.extend(m);
                dropped.extend(d.into_iter().map(Dropped::Unmatched));
            },
            |dropped, e| dropped.push(Dropped::Undecodable("RgbdFrame", format!("{e:?}"))),
        );
        drain_with(
            &self.items,
            1000,
            &mut dropped,
            |dropped, d| match matcher.push_detections(d) {
                Ok(Some(m)) => matched.push(m),
                Ok(None) => {}
                Err(u) => dropped.push(Dropped::Unmatched(u)),
            },
            |dropped, e| dropped.push(Dropped::Undecodable("FoodItemArray", format!("{e:?}"))),
        );
        Ok((matched, dropped))
    }
}
