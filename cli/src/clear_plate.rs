//! Clearing a plate, free of DDS: which item to ask for next (the selector's own choice, or
//! the best item not yet tried `max_attempts_per_item` times), when the plate is clear, one
//! line per attempt and the summary. `feeding clear-plate` feeds it the newest scored items
//! and each AcquireFood result.
//!
//! Only food is a target: items whose label the person leaves on the plate (`leave`, the
//! paper's lettuce base) are not part of what must be cleared, so "the plate is clear" does
//! not wait for them. That is the person's choice of what to eat, the one thing a label
//! decides here. Nor are items far above the table (the bite on the fork, in view at the
//! viewing pose), or what is left where an item was taken: what lies there now, lower
//! than the item was, is the base it lay on (a lettuce leaf the detector may call
//! anything, under a piece the environment classifier may not have seen as stacked),
//! part of the plate. An item whose plan failed is set aside at once: planning is
//! deterministic, and the next try would come from the same view.
//!
//! Items are known by where they lie (their 3-D centre in the camera frame, taken with the
//! arm at the same viewing pose each time), not by their tracker ids, which need not
//! survive the arm moving the camera away and back.

use feeding_acquisition::selector::{
    height_above_table_m, label_in, DEFAULT_MAX_HEIGHT_ABOVE_TABLE_M,
};
use feeding_msgs::feeding::{AcquireFoodResult, FoodItem, FoodItemArray, Plate};

/// What lies this much further from the camera than an item taken at the same place is
/// the base it was on (m).
pub const BASE_BELOW_M: f64 = 0.005;

/// The six actions, in the order of `success_rates` and `AcquisitionTarget.action`.
pub const ACTIONS: [&str; 6] = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"];

/// One finished AcquireFood goal.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptRecord {
    /// The item's id in the scored items the goal was chosen from.
    pub item_id: String,
    /// Its label (the detector's class).
    pub food: String,
    /// `FoodItem` environment constant.
    pub environment: u8,
    /// `AcquisitionTarget.action`.
    pub action: u8,
    /// SPANet's predicted success of that action.
    pub expected_success: f32,
    /// `AcquireFoodResult.status`.
    pub status: u8,
    /// Food on the fork at the end.
    pub food_on_fork: bool,
    /// The item's centre in the camera frame when it was chosen (m); NaN when unknown.
    pub position: [f64; 3],
    /// The item's box centre in the image (px); NaN when unknown.
    pub pixel: [f64; 2],
    /// Wall time of the goal, s.
    pub duration_s: f64,
    /// When the goal was sent and when its result came, s since the Unix epoch (to join
    /// the attempt with other logs of the same machine, e.g. a simulator's).
    pub wall_span_s: [f64; 2],
    /// Peak force of the attempt, N (`AcquireFoodResult.peak_force_n`).
    pub peak_force_n: f32,
    /// Why it ended (`AcquireFoodResult.reason`; empty for a completed attempt).
    pub reason: String,
}

impl AttemptRecord {
    /// Whether the attempt counts as one try on its item (a refusal for stale perception
    /// does not: no motion was made).
    pub fn is_try(&self) -> bool {
        self.status != AcquireFoodResult::PERCEPTION_FAILED
    }

    /// The action's name.
    pub fn action_name(&self) -> &'static str {
        ACTIONS.get(self.action as usize).copied().unwrap_or("?")
    }

    /// What happened, in words.
    pub fn outcome(&self) -> &'static str {
        match self.status {
            AcquireFoodResult::SUCCESS if self.food_on_fork => "food on fork",
            AcquireFoodResult::SUCCESS => "missed",
            AcquireFoodResult::PLANNING_FAILED => "planning failed",
            AcquireFoodResult::MOTION_FAILED => "motion failed",
            AcquireFoodResult::CANCELED => "canceled",
            AcquireFoodResult::PERCEPTION_FAILED => "perception failed",
            AcquireFoodResult::SAFETY_STOP => "SAFETY STOP",
            AcquireFoodResult::NO_FOOD => "no food",
            _ => "unknown status",
        }
    }

    /// Whether the session must stop: a safety stop or a motion failure needs a person to
    /// look at the robot; a cancel came from someone else.
    pub fn stops_the_session(&self) -> bool {
        matches!(
            self.status,
            AcquireFoodResult::SAFETY_STOP
                | AcquireFoodResult::MOTION_FAILED
                | AcquireFoodResult::CANCELED
        )
    }
}

pub use feeding_debug_image::env_name;

/// What to do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// Send a goal without an item: the action selector chooses (its policy).
    Any,
    /// Send a goal for this item (others were tried too often).
    Item(String),
    /// No item is in view.
    Empty,
    /// Every item in view was tried `max_attempts_per_item` times.
    Exhausted,
}

/// The session so far.
#[derive(Debug, Clone)]
pub struct PlateSession {
    max_attempts_per_item: u32,
    same_item_m: f64,
    leave: Vec<String>,
    attempts: Vec<AttemptRecord>,
}

impl PlateSession {
    /// A session giving each item at most `max_attempts_per_item` tries; two positions
    /// closer than `same_item_m` are the same item; items labelled as one of `leave` stay
    /// on the plate.
    pub fn new(max_attempts_per_item: u32, same_item_m: f64, leave: &[String]) -> Self {
        Self {
            max_attempts_per_item: max_attempts_per_item.max(1),
            same_item_m,
            leave: leave.to_vec(),
            attempts: Vec::new(),
        }
    }

    /// The items of `scored` that are food to acquire: not labelled as one of `leave`, on
    /// the plate, and not the base of an item taken before.
    pub fn to_acquire(&self, scored: &FoodItemArray) -> FoodItemArray {
        let bases: Vec<[f64; 3]> = self
            .attempts
            .iter()
            .filter(|a| a.food_on_fork)
            .map(|a| a.position)
            .collect();
        let is_base = |i: &FoodItem| {
            let p = item_position(i);
            bases
                .iter()
                .any(|b| self.near_in_plane(b, &p) && p[2] > b[2] + BASE_BELOW_M)
        };
        FoodItemArray {
            header: scored.header.clone(),
            items: scored
                .items
                .iter()
                .filter(|i| self.considered(i, &scored.plate) && !is_base(i))
                .cloned()
                .collect(),
            plate: scored.plate,
        }
    }

    /// Whether the action selector would consider `i` at all: a label not left on the
    /// plate, and on the plate (its `leave_labels` and `max_height_above_table_m`).
    fn considered(&self, i: &FoodItem, plate: &Plate) -> bool {
        !label_in(&i.label, &self.leave)
            && height_above_table_m(i, plate).is_none_or(|h| h <= DEFAULT_MAX_HEIGHT_ABOVE_TABLE_M)
    }

    /// Whether two camera-frame positions are the same place seen from above (x, y only:
    /// a base lies lower than the item that was on it).
    fn near_in_plane(&self, a: &[f64; 3], b: &[f64; 3]) -> bool {
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        d.is_finite() && d <= self.same_item_m
    }

    /// Every attempt so far.
    pub fn attempts(&self) -> &[AttemptRecord] {
        &self.attempts
    }

    /// Notes a finished goal.
    pub fn record(&mut self, a: AttemptRecord) {
        self.attempts.push(a);
    }

    fn near(&self, a: &[f64; 3], b: &[f64; 3]) -> bool {
        let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
        d2.is_finite() && d2.sqrt() <= self.same_item_m
    }

    /// Tries at `p` since the last acquisition there (an item pushed onto an emptied spot
    /// starts afresh). A failed plan counts as every try: the item is set aside.
    pub fn tries_at(&self, p: &[f64; 3]) -> u32 {
        let mut n = 0;
        for a in self.attempts.iter().filter(|a| a.is_try()) {
            if self.near(&a.position, p) {
                n = if a.food_on_fork {
                    0
                } else if a.status == AcquireFoodResult::PLANNING_FAILED {
                    self.max_attempts_per_item
                } else {
                    n + 1
                };
            }
        }
        n
    }

    /// What to ask for, given the newest scored items. The selector chooses (`Any`) only
    /// while every item it would consider (labels not left, on the plate) is still a
    /// target here; otherwise the best target is named.
    pub fn next(&self, scored: &FoodItemArray) -> Next {
        let considered = scored
            .items
            .iter()
            .filter(|i| self.considered(i, &scored.plate))
            .count();
        let scored = &self.to_acquire(scored);
        if scored.items.is_empty() {
            return Next::Empty;
        }
        let eligible: Vec<&FoodItem> = scored
            .items
            .iter()
            .filter(|i| self.tries_at(&item_position(i)) < self.max_attempts_per_item)
            .collect();
        if eligible.is_empty() {
            return Next::Exhausted;
        }
        if eligible.len() == considered {
            return Next::Any;
        }
        let best = eligible
            .iter()
            .max_by(|a, b| best_rate(a).total_cmp(&best_rate(b)));
        match best {
            Some(i) => Next::Item(i.id.clone()),
            None => Next::Exhausted,
        }
    }

    /// The summary.
    pub fn summary(&self) -> Summary {
        let tries: Vec<&AttemptRecord> = self.attempts.iter().filter(|a| a.is_try()).collect();
        let acquired = tries.iter().filter(|a| a.food_on_fork).count();
        let predicted: f64 = tries.iter().map(|a| f64::from(a.expected_success)).sum();
        Summary {
            goals: self.attempts.len(),
            tries: tries.len(),
            acquired,
            success_rate: if tries.is_empty() {
                f64::NAN
            } else {
                acquired as f64 / tries.len() as f64
            },
            mean_predicted: if tries.is_empty() {
                f64::NAN
            } else {
                predicted / tries.len() as f64
            },
        }
    }
}

/// The figures of a session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Goals sent.
    pub goals: usize,
    /// Goals that made a motion (not refused for stale perception).
    pub tries: usize,
    /// Tries that brought food up.
    pub acquired: usize,
    /// `acquired / tries`: the success rate per attempt.
    pub success_rate: f64,
    /// Mean predicted success of the chosen actions.
    pub mean_predicted: f64,
}

/// The item's centre in the camera frame (m).
pub fn item_position(i: &FoodItem) -> [f64; 3] {
    let p = &i.pose.position;
    [p.x, p.y, p.z]
}

/// The item's box centre (px).
pub fn item_pixel(i: &FoodItem) -> [f64; 2] {
    let b = &i.bbox;
    [
        f64::from(b.x_offset) + f64::from(b.width) / 2.0,
        f64::from(b.y_offset) + f64::from(b.height) / 2.0,
    ]
}

fn best_rate(i: &FoodItem) -> f32 {
    i.success_rates
        .iter()
        .copied()
        .filter(|r| r.is_finite())
        .fold(f32::NEG_INFINITY, f32::max)
}

/// One line for an attempt: number, item, food, environment, action, predicted success,
/// outcome, time.
pub fn attempt_line(n: usize, a: &AttemptRecord) -> String {
    format!(
        "attempt {n:>2}: item {:<8} {:<12} {:<9} {:<5} predicted {:.2}  -> {} ({:.1} s)",
        a.item_id,
        a.food,
        env_name(a.environment),
        a.action_name(),
        a.expected_success,
        a.outcome(),
        a.duration_s
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn item(id: &str, x: f64, best: f32) -> FoodItem {
        let mut i = FoodItem {
            id: id.into(),
            success_rates: vec![0.1, 0.2, best, 0.0, 0.0, 0.0],
            ..FoodItem::default()
        };
        i.pose.position.x = x;
        i.pose.position.z = 0.3;
        i
    }

    fn tried(id: &str, x: f64, status: u8, on_fork: bool) -> AttemptRecord {
        AttemptRecord {
            item_id: id.into(),
            food: "banana".into(),
            environment: FoodItem::ISOLATED,
            action: 5,
            expected_success: 0.5,
            status,
            food_on_fork: on_fork,
            position: [x, 0.0, 0.3],
            pixel: [1.0, 2.0],
            duration_s: 3.0,
            wall_span_s: [0.0, 3.0],
            peak_force_n: 12.0,
            reason: String::new(),
        }
    }

    fn plate(items: Vec<FoodItem>) -> FoodItemArray {
        FoodItemArray {
            items,
            ..FoodItemArray::default()
        }
    }

    #[test]
    fn the_selector_chooses_until_an_item_was_tried_too_often() {
        let mut s = PlateSession::new(3, 0.02, &[]);
        let p = plate(vec![
            item("a", 0.0, 0.9),
            item("b", 0.1, 0.4),
            item("c", 0.2, 0.6),
        ]);
        assert_eq!(s.next(&p), Next::Any);
        for _ in 0..3 {
            s.record(tried("a", 0.005, AcquireFoodResult::SUCCESS, false));
        }
        // A refusal for stale perception is no try.
        s.record(tried("b", 0.1, AcquireFoodResult::PERCEPTION_FAILED, false));
        assert_eq!(s.tries_at(&[0.0, 0.0, 0.3]), 3);
        assert_eq!(s.tries_at(&[0.1, 0.0, 0.3]), 0);
        // "a" (by place, whatever its id now) is done: the best of the others.
        let p2 = plate(vec![
            item("x", 0.0, 0.9),
            item("b", 0.1, 0.4),
            item("c", 0.2, 0.6),
        ]);
        assert_eq!(s.next(&p2), Next::Item("c".into()));
        assert_eq!(s.next(&plate(vec![item("x", 0.0, 0.9)])), Next::Exhausted);
        assert_eq!(s.next(&plate(vec![])), Next::Empty);
    }

    #[test]
    fn an_acquisition_clears_the_count_of_its_spot() {
        let mut s = PlateSession::new(2, 0.02, &[]);
        s.record(tried("a", 0.0, AcquireFoodResult::SUCCESS, false));
        assert_eq!(s.tries_at(&[0.0, 0.0, 0.3]), 1);
        s.record(tried("a", 0.0, AcquireFoodResult::SUCCESS, false));
        assert_eq!(s.tries_at(&[0.0, 0.0, 0.3]), 2);
        s.record(tried("a", 0.0, AcquireFoodResult::SUCCESS, true));
        assert_eq!(s.tries_at(&[0.0, 0.0, 0.3]), 0);
    }

    #[test]
    fn the_summary_counts_tries_not_refusals() {
        let mut s = PlateSession::new(3, 0.02, &[]);
        s.record(tried("a", 0.0, AcquireFoodResult::SUCCESS, true));
        s.record(tried("b", 0.1, AcquireFoodResult::SUCCESS, false));
        s.record(tried("b", 0.1, AcquireFoodResult::PERCEPTION_FAILED, false));
        s.record(tried("b", 0.1, AcquireFoodResult::SUCCESS, true));
        let m = s.summary();
        assert_eq!((m.goals, m.tries, m.acquired), (4, 3, 2));
        assert!((m.success_rate - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.mean_predicted - 0.5).abs() < 1e-6);
        let line = attempt_line(1, &s.attempts()[0]);
        assert!(line.contains("banana") && line.contains("TA90") && line.contains("food on fork"));
        assert!(tried("a", 0.0, AcquireFoodResult::SAFETY_STOP, false).stops_the_session());
        assert!(!tried("a", 0.0, AcquireFoodResult::PLANNING_FAILED, false).stops_the_session());
    }

    #[test]
    fn an_item_that_cannot_be_planned_is_set_aside_after_one_failure() {
        let mut s = PlateSession::new(3, 0.02, &[]);
        let p = plate(vec![item("a", 0.0, 0.9), item("b", 0.1, 0.4)]);
        s.record(tried("a", 0.0, AcquireFoodResult::PLANNING_FAILED, false));
        assert_eq!(s.tries_at(&[0.0, 0.0, 0.3]), 3);
        assert_eq!(s.next(&p), Next::Item("b".into()));
    }

    #[test]
    fn foods_the_person_leaves_are_not_part_of_the_plate() {
        let s = PlateSession::new(3, 0.02, &["Lettuce".to_string()]);
        let mut bed = item("bed", 0.0, 0.9);
        bed.label = "lettuce".into();
        let mut grape = item("g", 0.1, 0.5);
        grape.label = "grape".into();
        assert_eq!(s.next(&plate(vec![bed.clone()])), Next::Empty);
        assert_eq!(
            s.to_acquire(&plate(vec![bed.clone(), grape.clone()])).items,
            vec![grape.clone()]
        );
        // Only the lettuce is left out: the grape is the selector's to choose.
        assert_eq!(s.next(&plate(vec![bed, grape])), Next::Any);
    }

    #[test]
    fn the_base_of_a_stacked_item_taken_and_the_bite_on_the_fork_are_not_targets() {
        let mut s = PlateSession::new(3, 0.02, &[]);
        // Taken from its leaf, though the environment classifier called it isolated.
        let mut on_bed = tried("g", 0.0, AcquireFoodResult::SUCCESS, true);
        on_bed.position = [0.0, 0.0, 0.393];
        s.record(on_bed);
        // The leaf left where the grape was, 18 mm further from the camera ("kiwi").
        let mut leaf = item("leaf", 0.0, 0.9);
        leaf.pose.position.z = 0.411;
        let mut other = item("o", 0.1, 0.5);
        other.pose.position.z = 0.40;
        assert_eq!(s.next(&plate(vec![leaf.clone()])), Next::Empty);
        // The bite on the fork: 0.16 m from the camera over a table 0.41 m away.
        let mut bite = item("bite", 0.0, 0.9);
        bite.pose.position.z = 0.16;
        let mut p = plate(vec![leaf, bite, other.clone()]);
        p.plate.found = true;
        p.plate.table_plane = [0.0, 0.0, 0.41];
        assert_eq!(s.to_acquire(&p).items, vec![other]);
    }
}
