//! The node's frame queue, free of DDS: the last few RGB-D frames, each decoded and its
//! plate found ([`crate::PreparedFrame`]) at most once, and the detections waiting for
//! their frame, matched by exact stamp as ROS's message_filters ExactTime policy does.
//!
//! The frame-level half of the classifier needs no detections, so the node runs it on the
//! newest frame while the detector works on that same frame ([`FrameQueue::prepare_newest`]
//! when nothing else is waiting); when the detections come, only the per-item half is
//! left. A frame that detections arrive for before it was prepared is prepared then.

use std::collections::VecDeque;

use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{FoodItemArray, RgbdFrame};
use feeding_node_shell::stamp_match::Unmatched;

use crate::{FrameError, PreparedFrame};

fn stamp_ns(t: &Time) -> i128 {
    i128::from(t.sec) * 1_000_000_000 + i128::from(t.nanosec)
}

/// A kept frame: as received, or decoded with its plate (or why it cannot be decoded).
#[derive(Debug)]
enum Slot {
    Raw(Box<RgbdFrame>),
    Prepared(Result<Box<PreparedFrame>, FrameError>),
}

/// Frames kept by stamp and detections waiting for theirs.
#[derive(Debug)]
pub struct FrameQueue {
    frames: VecDeque<(i128, Slot)>,
    pending: VecDeque<FoodItemArray>,
    max_frames: usize,
    max_pending: usize,
}

/// Detections with their frame, prepared (or why the frame cannot be read).
pub type Ready<'a> = (Result<&'a PreparedFrame, &'a FrameError>, FoodItemArray);

impl FrameQueue {
    /// Keeps `frames` frames (at least 1) and `pending` waiting detections (at least 1).
    pub fn new(frames: usize, pending: usize) -> Self {
        Self {
            frames: VecDeque::new(),
            pending: VecDeque::new(),
            max_frames: frames.max(1),
            max_pending: pending.max(1),
        }
    }

    /// Adds a frame (a repeated stamp replaces the frame kept for it); returns the waiting
    /// detections it shows will never be matched (older than it, their frame never came).
    pub fn push_frame(&mut self, frame: RgbdFrame) -> Vec<Unmatched> {
        let t = stamp_ns(&frame.header.stamp);
        let kept = |q: &VecDeque<(i128, Slot)>, td: i128| q.iter().any(|(s, _)| *s == td);
        let mut dropped = Vec::new();
        let mut still = VecDeque::new();
        for d in self.pending.drain(..) {
            let td = stamp_ns(&d.header.stamp);
            if td < t && !kept(&self.frames, td) {
                dropped.push(Unmatched::NoFrame { stamp_ns: td });
            } else {
                still.push_back(d);
            }
        }
        self.pending = still;
        self.frames.retain(|(s, _)| *s != t);
        self.frames.push_back((t, Slot::Raw(Box::new(frame))));
        while self.frames.len() > self.max_frames {
            self.frames.pop_front();
        }
        dropped
    }

    /// Adds detections: they wait for their frame (`Ok`) or are dropped with the reason.
    pub fn push_detections(&mut self, dets: FoodItemArray) -> Result<(), Unmatched> {
        let td = stamp_ns(&dets.header.stamp);
        if !self.frames.iter().any(|(s, _)| *s == td) {
            let oldest = self.frames.front().map(|(s, _)| *s);
            let newest = self.frames.back().map(|(s, _)| *s);
            match (oldest, newest) {
                (Some(o), _) if td < o => {
                    return Err(Unmatched::FrameDropped {
                        stamp_ns: td,
                        oldest_ns: o,
                    })
                }
                (_, Some(n)) if td < n => return Err(Unmatched::NoFrame { stamp_ns: td }),
                _ => {}
            }
        }
        if self.pending.len() >= self.max_pending {
            return Err(Unmatched::QueueFull { stamp_ns: td });
        }
        self.pending.push_back(dets);
        Ok(())
    }

    /// Decodes and prepares the newest frame if it is not yet: the work to do while
    /// waiting for its detections. Returns whether there was any.
    pub fn prepare_newest(
        &mut self,
        prepare: impl FnOnce(&RgbdFrame) -> Result<PreparedFrame, FrameError>,
    ) -> bool {
        match self.frames.back_mut() {
            Some((_, slot @ Slot::Raw(_))) => {
                if let Slot::Raw(f) = slot {
                    *slot = Slot::Prepared(prepare(f).map(Box::new));
                }
                true
            }
            _ => false,
        }
    }

    /// The newest detections whose frame is kept, with that frame prepared (now, if it was
    /// not yet), and how many older matched detections were passed over for them (stale:
    /// a newer frame is ready). Detections still waiting for their frame stay.
    pub fn take_newest(
        &mut self,
        prepare: impl FnOnce(&RgbdFrame) -> Result<PreparedFrame, FrameError>,
    ) -> Option<(Ready<'_>, usize)> {
        let kept = |q: &VecDeque<(i128, Slot)>, td: i128| q.iter().position(|(s, _)| *s == td);
        let newest = self
            .pending
            .iter()
            .enumerate()
            .filter_map(|(k, d)| kept(&self.frames, stamp_ns(&d.header.stamp)).map(|i| (k, i)))
            .max_by_key(|(_, i)| *i)?;
        let (k, i) = newest;
        let dets = self.pending.remove(k)?;
        // Matched detections older than these are stale; those of newer frames (not yet
        // matched) keep waiting.
        let t = stamp_ns(&dets.header.stamp);
        let before = self.pending.len();
        let frames = &self.frames;
        self.pending.retain(|d| {
            let td = stamp_ns(&d.header.stamp);
            td > t || kept(frames, td).is_none()
        });
        let stale = before - self.pending.len();
        let slot = &mut self.frames.get_mut(i)?.1;
        if let Slot::Raw(f) = slot {
            *slot = Slot::Prepared(prepare(f).map(Box::new));
        }
        match slot {
            Slot::Prepared(p) => Some(((p.as_deref(), dets), stale)),
            Slot::Raw(_) => None,
        }
    }

    /// Frames kept.
    pub fn frames_kept(&self) -> usize {
        self.frames.len()
    }

    /// Detections waiting.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::{prepare_frame, Config};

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

    /// A "prepare" that records which frame it ran on (the frames here are empty, so the
    /// real one returns an error, which is kept like a result).
    fn counting(
        log: &mut Vec<i32>,
    ) -> impl FnOnce(&RgbdFrame) -> Result<PreparedFrame, FrameError> + '_ {
        move |f| {
            log.push(f.header.stamp.sec);
            prepare_frame(&Config::default(), f)
        }
    }

    #[test]
    fn the_newest_frame_is_prepared_once_and_reused() {
        let mut q = FrameQueue::new(3, 3);
        let mut log = Vec::new();
        assert!(q.push_frame(frame(1)).is_empty());
        assert!(q.push_frame(frame(2)).is_empty());
        assert!(q.prepare_newest(counting(&mut log)));
        assert!(!q.prepare_newest(counting(&mut log)), "already prepared");
        q.push_detections(dets(2)).unwrap();
        let ((prepared, d), stale) = q.take_newest(counting(&mut log)).unwrap();
        assert_eq!(d.header.stamp.sec, 2);
        assert_eq!(stale, 0);
        assert!(prepared.is_err(), "an empty frame cannot be decoded");
        assert_eq!(log, vec![2], "frame 2 prepared once, frame 1 never");
        assert_eq!(q.pending(), 0);
    }

    #[test]
    fn older_matched_detections_are_stale_and_early_ones_wait() {
        let mut q = FrameQueue::new(4, 4);
        let mut log = Vec::new();
        for s in 1..=3 {
            q.push_frame(frame(s));
        }
        q.push_detections(dets(1)).unwrap();
        q.push_detections(dets(2)).unwrap();
        // Detections of a frame that has not come yet.
        q.push_detections(dets(4)).unwrap();
        let ((_, d), stale) = q.take_newest(counting(&mut log)).unwrap();
        assert_eq!((d.header.stamp.sec, stale), (2, 1));
        assert_eq!(log, vec![2], "the stale frame 1 is never prepared");
        assert_eq!(q.pending(), 1);
        assert!(q.take_newest(counting(&mut log)).is_none());
        assert!(q.push_frame(frame(4)).is_empty());
        let ((_, d), _) = q.take_newest(counting(&mut log)).unwrap();
        assert_eq!(d.header.stamp.sec, 4);
    }

    #[test]
    fn unmatchable_detections_are_dropped_with_a_reason() {
        let mut q = FrameQueue::new(2, 1);
        for s in [1, 3, 5] {
            q.push_frame(frame(s));
        }
        assert_eq!(q.frames_kept(), 2);
        assert!(matches!(
            q.push_detections(dets(1)),
            Err(Unmatched::FrameDropped { .. })
        ));
        assert!(matches!(
            q.push_detections(dets(4)),
            Err(Unmatched::NoFrame { .. })
        ));
        q.push_detections(dets(7)).unwrap();
        assert!(matches!(
            q.push_detections(dets(8)),
            Err(Unmatched::QueueFull { .. })
        ));
        // Frame 9 shows frame 7 never came.
        assert_eq!(
            q.push_frame(frame(9)),
            vec![Unmatched::NoFrame {
                stamp_ns: 7_000_000_000
            }]
        );
        assert_eq!(q.pending(), 0);
    }
}
