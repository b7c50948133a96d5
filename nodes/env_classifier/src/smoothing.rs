//! Per-item smoothing of the environment label: a majority vote over the last N labels
//! of each item id (the detector's tracker keeps ids stable across frames). UNKNOWN is
//! never voted: an item with no known label in a frame comes out UNKNOWN for that frame
//! and its history is kept. Ids not seen for a while are forgotten.

use std::collections::{HashMap, VecDeque};

use feeding_msgs::feeding::FoodItem;

/// Majority vote over the recent labels of every item id.
#[derive(Debug, Clone)]
pub struct Smoother {
    window: usize,
    forget_after: u64,
    frame: u64,
    history: HashMap<String, (u64, VecDeque<u8>)>,
}

impl Smoother {
    /// Votes over the last `window` labels (1: no smoothing); an id not seen for
    /// `forget_after` frames loses its history.
    pub fn new(window: usize, forget_after: u64) -> Self {
        Self {
            window: window.max(1),
            forget_after: forget_after.max(1),
            frame: 0,
            history: HashMap::new(),
        }
    }

    /// Starts a new frame (ages the histories).
    pub fn next_frame(&mut self) {
        self.frame += 1;
        let (now, forget) = (self.frame, self.forget_after);
        self.history
            .retain(|_, (seen, _)| now.saturating_sub(*seen) <= forget);
    }

    /// Records `label` for `id` in this frame and returns the smoothed label: the most
    /// frequent label of the window, ties going to the most recent. UNKNOWN passes through
    /// unrecorded.
    pub fn push(&mut self, id: &str, label: u8) -> u8 {
        if label == FoodItem::UNKNOWN {
            return label;
        }
        let now = self.frame;
        let entry = self
            .history
            .entry(id.to_owned())
            .or_insert_with(|| (now, VecDeque::new()));
        entry.0 = now;
        entry.1.push_back(label);
        while entry.1.len() > self.window {
            entry.1.pop_front();
        }
        let votes = &entry.1;
        let mut best = label;
        let mut best_count = 0usize;
        // Walk from the newest so that ties go to the most recent label.
        for &l in votes.iter().rev() {
            let count = votes.iter().filter(|x| **x == l).count();
            if count > best_count {
                best = l;
                best_count = count;
            }
        }
        best
    }

    /// Number of ids with a history.
    pub fn tracked(&self) -> usize {
        self.history.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const I: u8 = FoodItem::ISOLATED;
    const W: u8 = FoodItem::WALL;
    const S: u8 = FoodItem::STACK;

    fn run(s: &mut Smoother, id: &str, labels: &[u8]) -> Vec<u8> {
        labels
            .iter()
            .map(|l| {
                s.next_frame();
                s.push(id, *l)
            })
            .collect()
    }

    #[test]
    fn a_single_flicker_is_voted_down() {
        let mut s = Smoother::new(5, 30);
        let out = run(&mut s, "a", &[I, I, I, W, I, I]);
        assert_eq!(out, vec![I, I, I, I, I, I]);
    }

    #[test]
    fn a_lasting_change_wins_after_a_majority() {
        let mut s = Smoother::new(5, 30);
        let out = run(&mut s, "a", &[I, I, I, S, S, S, S]);
        assert_eq!(out, vec![I, I, I, I, I, S, S]);
    }

    #[test]
    fn ties_go_to_the_newest_and_ids_are_separate() {
        let mut s = Smoother::new(4, 30);
        assert_eq!(run(&mut s, "a", &[I, W]), vec![I, W]);
        assert_eq!(run(&mut s, "b", &[S]), vec![S]);
    }

    #[test]
    fn unknown_passes_through_and_window_one_is_no_smoothing() {
        let mut s = Smoother::new(5, 30);
        assert_eq!(
            run(&mut s, "a", &[I, I, FoodItem::UNKNOWN, I]),
            vec![I, I, 0, I]
        );
        let mut s1 = Smoother::new(1, 30);
        assert_eq!(run(&mut s1, "a", &[I, W, S]), vec![I, W, S]);
    }

    #[test]
    fn unseen_ids_are_forgotten() {
        let mut s = Smoother::new(5, 2);
        run(&mut s, "a", &[W, W, W]);
        for _ in 0..3 {
            s.next_frame();
        }
        assert_eq!(s.tracked(), 0);
        s.next_frame();
        assert_eq!(s.push("a", I), I);
    }
}
