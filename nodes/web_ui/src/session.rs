//! The page's state, free of DDS and sockets: the items on the plate as the page shows
//! them (predicted success and the action SPANet would use), which screen's goal is running,
//! its progress and outcome, and the rules that decide what a tap does.
//!
//! One goal at a time, for the whole robot: a second screen's tap while a goal runs is
//! refused with a message naming why, and so is a tap on an item that is no longer on the
//! plate or after the person said they are done.
//!
//! After a try the person may say whether the bite is on the fork or missed: the verdict
//! becomes an `AcquisitionTrial` decided by the person, a copy of arm control's trial of
//! that try (same stamp) with the person's outcome, which overrides the force check for
//! learning (the action selector, `feeding dataset export`).

use std::collections::BTreeSet;

use feeding_msgs::feeding::{
    AcquireFoodResult, AcquisitionTarget, AcquisitionTrial, FoodItem, FoodItemArray,
};
use serde::{Deserialize, Serialize};

/// A connected screen.
pub type ClientId = u64;

/// The six SPANet actions: code and what the page calls them.
pub const ACTIONS: [(&str, &str); 6] = [
    ("VS0", "vertical skewer"),
    ("VS90", "vertical skewer, fork turned 90°"),
    ("TV0", "tilted vertical skewer"),
    ("TV90", "tilted vertical skewer, fork turned 90°"),
    ("TA0", "tilted angled skewer"),
    ("TA90", "tilted angled skewer, fork turned 90°"),
];

fn action_code(a: u8) -> &'static str {
    ACTIONS.get(usize::from(a)).map_or("?", |(c, _)| c)
}

fn action_name(a: u8) -> &'static str {
    ACTIONS
        .get(usize::from(a))
        .map_or("unknown action", |(_, n)| n)
}

fn environment(e: u8) -> &'static str {
    match e {
        FoodItem::ISOLATED => "isolated",
        FoodItem::WALL => "near the rim",
        FoodItem::STACK => "on other food",
        _ => "unknown",
    }
}

/// One item as the page shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ItemView {
    /// The tracker's id (what a goal names).
    pub id: String,
    /// Food class.
    pub label: String,
    /// Where it lies.
    pub environment: &'static str,
    /// The best action's predicted success (0..1).
    pub success: f32,
    /// That action's code (VS0 ..).
    pub action: &'static str,
    /// And in words.
    pub action_name: &'static str,
    /// Box in image pixels: x, y, width, height.
    pub bbox: [u32; 4],
    /// The person skipped it.
    pub skipped: bool,
}

/// What a screen asks for (`{"type": "acquire", "item_id": "..."}`, ...).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Acquire this item; empty: the robot chooses.
    Acquire {
        /// Item id, or empty.
        #[serde(default)]
        item_id: String,
    },
    /// Stop the running goal.
    Cancel,
    /// Leave this item on the plate.
    Skip {
        /// Item id.
        item_id: String,
    },
    /// The meal is over: no more goals until `new_plate`.
    Done,
    /// Start again (skips forgotten).
    NewPlate,
    /// The person's verdict on the last try: the bite is on the fork (true) or missed.
    Verdict {
        /// On the fork.
        on_fork: bool,
    },
}

/// What the node must do for a command.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Send an AcquireFood goal for this item id (empty: the selector chooses).
    SendGoal(String),
    /// Cancel the running goal.
    CancelGoal,
    /// Publish this trial (the person's verdict) on `/feeding/acquisition/trials`.
    PublishTrial(AcquisitionTrial),
}

/// Where the robot's one goal is.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum GoalView {
    /// No goal.
    Idle,
    /// Sent, not yet accepted.
    Sending {
        /// The item asked for (empty: the robot chooses).
        item_id: String,
        /// The screen that asked.
        client: ClientId,
    },
    /// The arm is at it.
    Running {
        /// The item asked for.
        item_id: String,
        /// The screen that asked.
        client: ClientId,
        /// The controller's phase (`moving_above`, `skewering`, ...).
        phase: String,
        /// Force on the fork (N).
        force_n: f32,
        /// A cancel was sent.
        canceling: bool,
    },
}

/// How the last attempt ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The item it was for.
    pub item_id: String,
    /// `acquired`, `missed`, `canceled`, `failed` or `refused`.
    pub result: &'static str,
    /// In words, for the page.
    pub message: String,
    /// The action used (code), if one was chosen.
    pub action: Option<&'static str>,
    /// Its predicted success, if one was chosen.
    pub expected_success: Option<f32>,
    /// A try the person may judge ("on the fork / missed"): the fork went down and came
    /// back, and arm control's force check decided it.
    pub verdict_open: bool,
    /// Who decided `result` for a judged try: `force check` or `person`.
    pub decided_by: Option<&'static str>,
}

/// The whole state the page renders.
#[derive(Debug, Clone, Default)]
pub struct Session {
    items: Vec<ItemView>,
    goal: Option<GoalView>,
    outcome: Option<Outcome>,
    skipped: BTreeSet<String>,
    done: bool,
    version: u64,
    /// Arm control's trials (force check) of the latest tries, newest last.
    trials: Vec<AcquisitionTrial>,
}

/// Trials kept to be matched with a result (a few: the result and its trial arrive close
/// together, in either order).
const KEPT_TRIALS: usize = 8;

impl Session {
    /// A fresh session (no items yet).
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts changes: the server pushes the view when it moves.
    pub fn version(&self) -> u64 {
        self.version
    }

    fn changed(&mut self) {
        self.version += 1;
    }

    /// The items (scored by SPANet) the page offers.
    pub fn items(&self) -> &[ItemView] {
        &self.items
    }

    /// Whether a goal is sent or running.
    pub fn goal_active(&self) -> bool {
        self.goal.is_some()
    }

    /// New scored items from `/feeding/food_items/scored`.
    pub fn on_items(&mut self, arr: &FoodItemArray) {
        let items: Vec<ItemView> = arr
            .items
            .iter()
            .map(|it| {
                let (best, success) = it
                    .success_rates
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, r)| r.is_finite())
                    .fold((0usize, f32::NAN), |(bi, br), (i, r)| {
                        if br.is_nan() || r > br {
                            (i, r)
                        } else {
                            (bi, br)
                        }
                    });
                let best = u8::try_from(best).unwrap_or(0);
                ItemView {
                    id: it.id.clone(),
                    label: it.label.clone(),
                    environment: environment(it.environment),
                    success: if success.is_nan() { 0.0 } else { success },
                    action: action_code(best),
                    action_name: action_name(best),
                    bbox: [
                        it.bbox.x_offset,
                        it.bbox.y_offset,
                        it.bbox.width,
                        it.bbox.height,
                    ],
                    skipped: self.skipped.contains(&it.id),
                }
            })
            .collect();
        if items != self.items {
            self.items = items;
            self.changed();
        }
    }

    /// A screen's command: what the node must do, or why it is refused (told to that
    /// screen only).
    pub fn command(&mut self, client: ClientId, cmd: Command) -> Result<Option<Action>, String> {
        match cmd {
            Command::Acquire { item_id } => {
                if let Some(g) = &self.goal {
                    let owner = match g {
                        GoalView::Sending { client: c, .. }
                        | GoalView::Running { client: c, .. } => *c,
                        GoalView::Idle => client,
                    };
                    return Err(if owner == client {
                        "a bite is already being picked up: wait for it, or stop it".into()
                    } else {
                        "another screen has just started picking up a bite: wait for it to finish"
                            .into()
                    });
                }
                if self.done {
                    return Err("the meal is marked done: tap New plate to go on".into());
                }
                let item_id = if item_id.is_empty() {
                    self.robot_choice()?
                } else {
                    if !self.items.iter().any(|i| i.id == item_id) {
                        return Err(format!("item {item_id:?} is not on the plate any more"));
                    }
                    item_id
                };
                self.goal = Some(GoalView::Sending {
                    item_id: item_id.clone(),
                    client,
                });
                self.outcome = None;
                self.changed();
                Ok(Some(Action::SendGoal(item_id)))
            }
            Command::Cancel => match &mut self.goal {
                Some(GoalView::Running { canceling, .. }) => {
                    *canceling = true;
                    self.changed();
                    Ok(Some(Action::CancelGoal))
                }
                Some(GoalView::Sending { .. }) => Ok(Some(Action::CancelGoal)),
                _ => Err("no bite is being picked up".into()),
            },
            Command::Skip { item_id } => {
                if !self.items.iter().any(|i| i.id == item_id) {
                    return Err(format!("item {item_id:?} is not on the plate any more"));
                }
                self.skipped.insert(item_id.clone());
                for i in &mut self.items {
                    i.skipped |= i.id == item_id;
                }
                self.changed();
                Ok(None)
            }
            Command::Done => {
                self.done = true;
                self.changed();
                Ok(None)
            }
            Command::Verdict { on_fork } => {
                let Some(o) = self.outcome.as_mut().filter(|o| o.verdict_open) else {
                    return Err("there is no try to judge: the last one was not a skewer".into());
                };
                let Some(trial) = self
                    .trials
                    .iter()
                    .rev()
                    .find(|t| t.item_id == o.item_id)
                    .cloned()
                else {
                    return Err(
                        "arm control's record of this try has not come yet: try again in a moment"
                            .into(),
                    );
                };
                o.result = if on_fork { "acquired" } else { "missed" };
                o.message = if on_fork {
                    "you said the bite is on the fork".to_owned()
                } else {
                    "you said the fork missed".to_owned()
                };
                o.decided_by = Some("person");
                self.changed();
                Ok(Some(Action::PublishTrial(AcquisitionTrial {
                    success: on_fork,
                    decided_by: AcquisitionTrial::DECIDED_BY_PERSON,
                    ..trial
                })))
            }
            Command::NewPlate => {
                self.done = false;
                self.skipped.clear();
                self.outcome = None;
                for i in &mut self.items {
                    i.skipped = false;
                }
                self.changed();
                Ok(None)
            }
        }
    }

    /// "Let the robot choose": the selector's own choice (empty id) unless the person
    /// skipped items, then the best item left by predicted success.
    fn robot_choice(&self) -> Result<String, String> {
        if self.skipped.is_empty() {
            return Ok(String::new());
        }
        self.items
            .iter()
            .filter(|i| !i.skipped)
            .max_by(|a, b| a.success.total_cmp(&b.success))
            .map(|i| i.id.clone())
            .ok_or_else(|| "every item on the plate is skipped".into())
    }

    /// A trial on `/feeding/acquisition/trials`: arm control's (force check) are kept to
    /// be judged; a person's (this page's or another screen's node) is not.
    pub fn on_trial(&mut self, t: &AcquisitionTrial) {
        if t.decided_by != AcquisitionTrial::DECIDED_BY_FORCE_CHECK {
            return;
        }
        self.trials.push(t.clone());
        if self.trials.len() > KEPT_TRIALS {
            self.trials.remove(0);
        }
    }

    /// The server accepted the goal.
    pub fn on_accepted(&mut self) {
        if let Some(GoalView::Sending { item_id, client }) = self.goal.take() {
            self.goal = Some(GoalView::Running {
                item_id,
                client,
                phase: "accepted".into(),
                force_n: 0.0,
                canceling: false,
            });
            self.changed();
        }
    }

    /// Feedback of the running goal.
    pub fn on_feedback(&mut self, new_phase: &str, force: f32) {
        if let Some(GoalView::Running { phase, force_n, .. }) = &mut self.goal {
            if phase != new_phase || (*force_n - force).abs() > 0.05 {
                new_phase.clone_into(phase);
                *force_n = force;
                self.changed();
            }
        }
    }

    fn goal_item(&self) -> String {
        match &self.goal {
            Some(GoalView::Sending { item_id, .. } | GoalView::Running { item_id, .. }) => {
                item_id.clone()
            }
            _ => String::new(),
        }
    }

    /// The goal ended without a result: refused by the server, no server, a DDS error.
    pub fn on_failed(&mut self, result: &'static str, message: String) {
        self.outcome = Some(Outcome {
            item_id: self.goal_item(),
            result,
            message,
            action: None,
            expected_success: None,
            verdict_open: false,
            decided_by: None,
        });
        self.goal = None;
        self.changed();
    }

    /// The goal's result; `canceled`: the action's status said CANCELED.
    pub fn on_result(&mut self, r: &AcquireFoodResult, canceled: bool) {
        let chosen = !r.target.item_id.is_empty();
        let item_id = if chosen {
            r.target.item_id.clone()
        } else {
            self.goal_item()
        };
        let (result, message) = match r.status {
            _ if canceled || r.status == AcquireFoodResult::CANCELED => {
                ("canceled", "stopped: the arm went back".to_owned())
            }
            AcquireFoodResult::SUCCESS if r.food_on_fork => {
                ("acquired", "food is on the fork".to_owned())
            }
            AcquireFoodResult::SUCCESS => ("missed", "the fork came back empty".to_owned()),
            AcquireFoodResult::PLANNING_FAILED => {
                ("failed", "no way to reach that item was found".to_owned())
            }
            AcquireFoodResult::MOTION_FAILED => ("failed", "the arm could not move".to_owned()),
            AcquireFoodResult::PERCEPTION_FAILED => (
                "failed",
                "the item was not found on the plate (it may have moved)".to_owned(),
            ),
            AcquireFoodResult::SAFETY_STOP => (
                "failed",
                "safety stop: the force on the fork was over its limit".to_owned(),
            ),
            other => ("failed", format!("ended with status {other}")),
        };
        // A skewer that was carried out: arm control's force check decided it, and the
        // person may say otherwise.
        let judged = !canceled && r.status == AcquireFoodResult::SUCCESS && chosen;
        self.outcome = Some(Outcome {
            item_id,
            result,
            message,
            action: chosen.then(|| action_code(r.target.action)),
            expected_success: chosen.then_some(r.target.expected_success),
            verdict_open: judged,
            decided_by: judged.then_some("force check"),
        });
        self.goal = None;
        self.changed();
    }

    /// The view as JSON (`{"type": "state", ...}`).
    pub fn view_json(&self) -> String {
        #[derive(Serialize)]
        struct View<'a> {
            r#type: &'static str,
            version: u64,
            items: &'a [ItemView],
            goal: &'a GoalView,
            outcome: &'a Option<Outcome>,
            done: bool,
            actions: &'static [(&'static str, &'static str); 6],
        }
        let idle = GoalView::Idle;
        serde_json::to_string(&View {
            r#type: "state",
            version: self.version,
            items: &self.items,
            goal: self.goal.as_ref().unwrap_or(&idle),
            outcome: &self.outcome,
            done: self.done,
            actions: &ACTIONS,
        })
        .unwrap_or_else(|e| format!("{{\"type\":\"error\",\"message\":\"state: {e}\"}}"))
    }
}

/// A refusal or error told to one screen, as JSON.
pub fn refusal_json(message: &str) -> String {
    serde_json::json!({ "type": "refused", "message": message }).to_string()
}

/// The target a result names, for logs.
pub fn describe_target(t: &AcquisitionTarget) -> String {
    format!(
        "item {:?} with {} (predicted {:.0} %)",
        t.item_id,
        action_code(t.action),
        t.expected_success * 100.0
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use feeding_msgs::sensor_msgs::RegionOfInterest;

    fn items(ids: &[(&str, [f32; 6])]) -> FoodItemArray {
        FoodItemArray {
            items: ids
                .iter()
                .map(|(id, rates)| FoodItem {
                    id: (*id).into(),
                    label: "carrot".into(),
                    environment: FoodItem::WALL,
                    success_rates: rates.to_vec(),
                    bbox: RegionOfInterest {
                        x_offset: 10,
                        y_offset: 20,
                        width: 30,
                        height: 40,
                        ..Default::default()
                    },
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn items_show_the_best_action_and_its_rate() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.1, 0.2, 0.9, 0.3, f32::NAN, 0.0])]));
        let v = &s.items()[0];
        assert_eq!(
            (v.action, v.success, v.environment),
            ("TV0", 0.9, "near the rim")
        );
        assert_eq!(v.bbox, [10, 20, 30, 40]);
        let before = s.version();
        s.on_items(&items(&[("a", [0.1, 0.2, 0.9, 0.3, f32::NAN, 0.0])]));
        assert_eq!(s.version(), before, "the same items are no change");
        s.on_items(&items(&[("b", [f32::NAN; 6])]));
        assert_eq!(s.items()[0].success, 0.0);
    }

    #[test]
    fn one_goal_at_a_time_and_the_second_screen_is_told() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.5; 6]), ("b", [0.6; 6])]));
        assert_eq!(
            s.command(
                1,
                Command::Acquire {
                    item_id: "a".into()
                }
            ),
            Ok(Some(Action::SendGoal("a".into())))
        );
        let e = s
            .command(
                2,
                Command::Acquire {
                    item_id: "b".into(),
                },
            )
            .unwrap_err();
        assert!(e.contains("another screen"), "{e}");
        let e = s
            .command(
                1,
                Command::Acquire {
                    item_id: "b".into(),
                },
            )
            .unwrap_err();
        assert!(e.contains("already"), "{e}");
        s.on_accepted();
        s.on_feedback("skewering", 3.2);
        assert!(s.view_json().contains("\"phase\":\"skewering\""));
        assert_eq!(s.command(2, Command::Cancel), Ok(Some(Action::CancelGoal)));
        let r = AcquireFoodResult {
            status: AcquireFoodResult::CANCELED,
            ..Default::default()
        };
        s.on_result(&r, true);
        assert!(!s.goal_active());
        assert!(s.view_json().contains("\"result\":\"canceled\""));
        assert_eq!(
            s.command(
                2,
                Command::Acquire {
                    item_id: "b".into()
                }
            ),
            Ok(Some(Action::SendGoal("b".into())))
        );
    }

    #[test]
    fn refuses_gone_items_and_goals_after_done() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.5; 6])]));
        let e = s
            .command(
                1,
                Command::Acquire {
                    item_id: "zz".into(),
                },
            )
            .unwrap_err();
        assert!(e.contains("not on the plate"), "{e}");
        assert!(s.command(1, Command::Cancel).is_err());
        s.command(1, Command::Done).unwrap();
        assert!(s
            .command(
                1,
                Command::Acquire {
                    item_id: "a".into()
                }
            )
            .unwrap_err()
            .contains("done"));
        s.command(1, Command::NewPlate).unwrap();
        assert!(s
            .command(
                1,
                Command::Acquire {
                    item_id: "a".into()
                }
            )
            .is_ok());
    }

    #[test]
    fn robot_choice_avoids_skipped_items() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.9; 6]), ("b", [0.6; 6]), ("c", [0.7; 6])]));
        assert_eq!(
            s.command(
                1,
                Command::Acquire {
                    item_id: String::new()
                }
            ),
            Ok(Some(Action::SendGoal(String::new()))),
            "nothing skipped: the selector's policy chooses"
        );
        s.on_failed("failed", "x".into());
        s.command(
            1,
            Command::Skip {
                item_id: "a".into(),
            },
        )
        .unwrap();
        assert!(s.items()[0].skipped);
        assert_eq!(
            s.command(
                1,
                Command::Acquire {
                    item_id: String::new()
                }
            ),
            Ok(Some(Action::SendGoal("c".into())))
        );
    }

    /// Screen 1 asks for item `a`, and the arm brings it back on the fork with `action`.
    fn tried(s: &mut Session, action: u8) {
        s.command(
            1,
            Command::Acquire {
                item_id: "a".into(),
            },
        )
        .unwrap();
        s.on_accepted();
        let mut r = AcquireFoodResult {
            status: AcquireFoodResult::SUCCESS,
            food_on_fork: true,
            ..Default::default()
        };
        r.target.item_id = "a".into();
        r.target.action = action;
        r.target.expected_success = 0.8;
        s.on_result(&r, false);
    }

    #[test]
    fn results_read_as_the_person_would_say_them() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.5; 6])]));
        tried(&mut s, 4);
        let v = s.view_json();
        assert!(
            v.contains("\"result\":\"acquired\"") && v.contains("\"action\":\"TA0\""),
            "{v}"
        );
    }

    #[test]
    fn the_persons_verdict_overrides_the_force_check_of_the_last_try() {
        let mut s = Session::new();
        s.on_items(&items(&[("a", [0.5; 6])]));
        assert!(
            s.command(1, Command::Verdict { on_fork: true })
                .unwrap_err()
                .contains("no try"),
            "nothing tried yet"
        );
        tried(&mut s, 2);
        assert!(s.view_json().contains("\"decided_by\":\"force check\""));
        assert!(
            s.command(1, Command::Verdict { on_fork: false })
                .unwrap_err()
                .contains("has not come yet"),
            "arm control's trial of the try is needed first"
        );
        let force_check = AcquisitionTrial {
            stamp: feeding_msgs::builtin_interfaces::Time {
                sec: 12,
                nanosec: 5,
            },
            food: "carrot".into(),
            environment: FoodItem::WALL,
            action: 2,
            success: true,
            peak_force_n: 9.5,
            item_id: "a".into(),
            decided_by: AcquisitionTrial::DECIDED_BY_FORCE_CHECK,
        };
        // Another try's trial and a person's verdict from elsewhere are not this try's.
        s.on_trial(&AcquisitionTrial {
            item_id: "b".into(),
            ..force_check.clone()
        });
        s.on_trial(&force_check);
        s.on_trial(&AcquisitionTrial {
            decided_by: AcquisitionTrial::DECIDED_BY_PERSON,
            success: true,
            stamp: feeding_msgs::builtin_interfaces::Time {
                sec: 99,
                nanosec: 0,
            },
            ..force_check.clone()
        });
        let Ok(Some(Action::PublishTrial(t))) = s.command(2, Command::Verdict { on_fork: false })
        else {
            panic!("the verdict is published as a trial");
        };
        assert_eq!(
            t,
            AcquisitionTrial {
                success: false,
                decided_by: AcquisitionTrial::DECIDED_BY_PERSON,
                ..force_check
            },
            "the force check's trial, same stamp, with the person's outcome"
        );
        let v = s.view_json();
        assert!(
            v.contains("\"result\":\"missed\"") && v.contains("\"decided_by\":\"person\""),
            "{v}"
        );
        // A failed goal is no try to judge.
        s.on_failed("failed", "x".into());
        assert!(s.command(1, Command::Verdict { on_fork: true }).is_err());
    }

    #[test]
    fn commands_parse_strictly() {
        let c: Command = serde_json::from_str(r#"{"type":"acquire","item_id":"a"}"#).unwrap();
        assert_eq!(
            c,
            Command::Acquire {
                item_id: "a".into()
            }
        );
        let c: Command = serde_json::from_str(r#"{"type":"acquire"}"#).unwrap();
        assert_eq!(
            c,
            Command::Acquire {
                item_id: String::new()
            }
        );
        assert!(serde_json::from_str::<Command>(r#"{"type":"move_arm","x":1}"#).is_err());
        assert!(serde_json::from_str::<Command>(r#"{"type":"skip"}"#).is_err());
        assert!(serde_json::from_str::<Command>("[1,2").is_err());
    }
}
