//! The node's decisions ([`ArmNode`]) against the kinematic fake arm and the scripted
//! forque of `support`, driven as `main.rs` drives it (wrench samples and joint states at
//! 100 Hz, ticks at 100 Hz, the selector's answer handed in): the software tare of a
//! sensor with an offset, one goal at a time, the selector's status code (never its text)
//! choosing the result, the selector timeout, cancel while selecting and while moving, the
//! refusals before a start, the kept results and the unknown goal, the hold at shutdown,
//! a failed command, and the diagnostics of a stop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use feeding_acquisition::frames::isometry_to_pose;
use feeding_arm_control::node::{
    ArmNode, GoalAnswer, LoopTiming, SoftwareTare, TickEffects, KEPT_GOALS,
};
use feeding_arm_control::{Controller, ControllerConfig, Phase};
use feeding_msgs::diagnostic_msgs::DiagnosticStatus;
use feeding_msgs::feeding::{
    AcquireFoodGoal, AcquireFoodResult, AcquisitionTarget, FoodItem, FoodItemArray,
    SelectTargetResponse,
};
use feeding_msgs::std_msgs::Header;
use ros2_client::action_msgs::GoalStatusEnum;
use ros2_client::builtin_interfaces::Time;
use ros2_client::unique_identifier_msgs::UUID;
use support::{chain, food_pose, home_q, FoodScene, Sim, MS};

const T0: u64 = 1_000 * MS;
/// What the sensor reads with nothing on it beyond the tool: an offset the tare removes.
const OFFSET: [f64; 6] = [3.0, -2.0, 5.0, 0.2, -0.1, 0.05];
/// The selector timeout of these tests.
const SELECT_TIMEOUT_NS: u64 = 500 * MS;

/// Goal `n`'s id (the same id for the same `n` all through a test run).
fn uuid(n: u8) -> UUID {
    static IDS: std::sync::OnceLock<Vec<UUID>> = std::sync::OnceLock::new();
    IDS.get_or_init(|| (0..=255).map(|_| UUID::new_random()).collect())[usize::from(n)]
}

fn stamp() -> Time {
    Time::ZERO
}

/// The node, a sim at home with the wrench flowing (with the sensor's offset) and an
/// apple on the scored items as item "7".
struct Rig {
    node: ArmNode<u32>,
    sim: Sim,
    fx: Vec<TickEffects>,
}

impl Rig {
    fn new() -> Self {
        let ch = chain().unwrap();
        let q = home_q(&ch).unwrap();
        let cfg = ControllerConfig {
            check_s: 2.0,
            ..ControllerConfig::default()
        };
        let node = ArmNode::new(Controller::new(ch.clone(), cfg), 20, SELECT_TIMEOUT_NS);
        let sim = Sim::new(ch, q, FoodScene::apple(0.47, 0.03), T0);
        let mut rig = Rig {
            node,
            sim,
            fx: Vec::new(),
        };
        rig.node.on_scored(FoodItemArray {
            items: vec![FoodItem {
                id: "7".into(),
                label: "apple".into(),
                environment: FoodItem::ISOLATED,
                ..FoodItem::default()
            }],
            ..FoodItemArray::default()
        });
        rig.step(300);
        rig
    }

    /// `ms` 1-ms steps: wrench at 5 ms past each 10 ms, joint state and tick on the 10 ms.
    fn step(&mut self, ms: u64) {
        for _ in 0..ms {
            self.sim.now_ns += MS;
            let now = self.sim.now_ns;
            let tip = self.sim.tip();
            if now % (10 * MS) == 5 * MS {
                if let Some(w) = self.sim.forque.sample(now, &tip) {
                    let raw: [f64; 6] = std::array::from_fn(|k| w[k] + OFFSET[k]);
                    if let Some(stop) = self.node.on_wrench(now, raw) {
                        self.sim.send(stop, true);
                    }
                }
            }
            if now.is_multiple_of(10 * MS) {
                self.node.on_joint_state(self.sim.joint_state());
                let mut fx = self.node.tick(now);
                for cmd in std::mem::take(&mut fx.commands) {
                    self.sim.send(cmd, false);
                }
                self.fx.push(fx);
            }
        }
    }

    /// Steps until a goal ends in a tick (at most `max_ms`).
    fn until_finished(&mut self, max_ms: u64) -> (UUID, AcquireFoodResult) {
        for _ in 0..max_ms / 10 {
            self.step(10);
            if let Some(f) = self.fx.last().and_then(|f| f.finished.clone()) {
                return f;
            }
        }
        panic!(
            "no goal ended in {max_ms} ms; phase {:?}",
            self.node.controller().phase()
        );
    }

    /// Accepts goal `n` for item "7" and sends the selector's request as request `n`.
    fn goal(&mut self, n: u8) {
        let answer = self.node.on_goal(
            uuid(n),
            &AcquireFoodGoal {
                item_id: "7".into(),
            },
            stamp(),
        );
        assert_eq!(
            answer,
            GoalAnswer::Accepted(feeding_msgs::feeding::SelectTargetRequest {
                item_id: "7".into()
            })
        );
        self.node.selector_asked(Ok(u32::from(n)), self.sim.now_ns);
        assert_eq!(self.node.awaited_request(), Some(u32::from(n)));
    }

    /// Goal `n` accepted, the selector's OK answer handed in, and the arm `extra_ms` into
    /// its move above the food.
    fn moving(&mut self, n: u8, extra_ms: u64) {
        self.goal(n);
        let answer = self.ok_answer();
        assert!(self
            .node
            .on_selector(Some(answer), self.sim.now_ns, self.sim.now_ns)
            .is_none());
        while self.node.controller().phase() != Phase::MovingAbove {
            self.step(10);
        }
        self.step(extra_ms);
    }

    fn target(&self) -> AcquisitionTarget {
        AcquisitionTarget {
            header: Header {
                stamp: feeding_msgs::builtin_interfaces::Time::from_nanos(
                    self.sim.now_ns as i64 - 50 * MS as i64,
                ),
                frame_id: "j2n6s200_link_base".into(),
            },
            item_id: "7".into(),
            action: AcquisitionTarget::VS0,
            expected_success: 0.8,
            food_pose: isometry_to_pose(&food_pose(0.47, 0.03, 0.0225, 30.0)),
            skewer_force_n: 0.0,
        }
    }

    fn ok_answer(&self) -> SelectTargetResponse {
        SelectTargetResponse {
            success: true,
            status: SelectTargetResponse::OK,
            message: "chose item 7".into(),
            target: self.target(),
        }
    }

    fn status_of(&self, n: u8) -> Option<GoalStatusEnum> {
        self.node
            .statuses()
            .iter()
            .find(|s| s.goal_info.goal_id == uuid(n))
            .map(|s| s.status)
    }
}

#[test]
fn the_software_tare_is_the_mean_of_the_samples_after_the_request_without_non_finite_ones() {
    let mut t = SoftwareTare::new(3);
    // Before any tare: nothing subtracted, and samples before the request do not count.
    assert_eq!(t.push([9.0; 6]), ([9.0; 6], false));
    t.request();
    assert!(t.pending());
    assert!(!t.push([1.0; 6]).1);
    assert!(
        !t.push([f64::NAN; 6]).1,
        "a NaN sample never enters the mean"
    );
    assert!(!t.push([2.0; 6]).1);
    let (tared, done) = t.push([3.0; 6]);
    assert!(done);
    assert_eq!(t.bias(), [2.0; 6]);
    assert_eq!(
        tared, [1.0; 6],
        "the new bias applies to the sample that completed it"
    );
    assert!(!t.pending());
    // A non-finite sample is passed on (the safety monitor stops on it).
    assert!(t.push([f64::INFINITY; 6]).0[0].is_infinite());
    // An abandoned tare keeps the old bias.
    t.request();
    t.push([10.0; 6]);
    t.abandon();
    assert!(!t.push([10.0; 6]).1);
    assert_eq!(t.bias(), [2.0; 6]);
}

#[test]
fn a_goal_through_the_node_tares_an_offset_sensor_acquires_and_keeps_its_result() {
    let mut rig = Rig::new();
    rig.goal(1);
    // A result request while it runs waits for the end.
    rig.node.on_result_request(uuid(1), 100);
    assert!(rig.node.due_results().is_empty());
    let answer = rig.ok_answer();
    assert!(rig
        .node
        .on_selector(Some(answer), rig.sim.now_ns, rig.sim.now_ns)
        .is_none());
    assert_eq!(rig.node.awaited_request(), None);
    assert_eq!(rig.node.current_goal(), Some(uuid(1)));
    assert_eq!(rig.status_of(1), Some(GoalStatusEnum::Executing));
    let (goal, result) = rig.until_finished(60_000);
    assert_eq!(goal, uuid(1));
    // The offset (6 N) is over the free-space limit: only the tare lets the attempt through.
    assert!(
        rig.node.tare().bias()[2] > 4.0,
        "{:?}",
        rig.node.tare().bias()
    );
    assert_eq!(result.status, AcquireFoodResult::SUCCESS, "{result:?}");
    assert!(result.food_on_fork);
    assert_eq!(result.target.item_id, "7");
    assert_eq!(rig.node.stops(), 0);
    // Feedback went to the goal, the trial came out once, the status is final.
    let feedback: Vec<_> = rig.fx.iter().filter_map(|f| f.feedback.as_ref()).collect();
    assert!(feedback.iter().all(|(g, _)| *g == uuid(1)));
    assert!(feedback
        .iter()
        .any(|(_, f)| f.phase == Phase::Skewering.name()));
    assert_eq!(rig.fx.iter().filter(|f| f.trial.is_some()).count(), 1);
    assert_eq!(rig.status_of(1), Some(GoalStatusEnum::Succeeded));
    let due = rig.node.due_results();
    assert_eq!(due.len(), 1);
    assert_eq!(
        (due[0].request, due[0].status),
        (100, GoalStatusEnum::Succeeded)
    );
    assert_eq!(due[0].result, result);
    // Asked again later: the kept result.
    rig.node.on_result_request(uuid(1), 101);
    assert_eq!(rig.node.due_results()[0].status, GoalStatusEnum::Succeeded);
    // Idle: nothing to hold at shutdown.
    assert!(rig.node.shutdown_hold(rig.sim.now_ns).is_none());
}

#[test]
fn a_second_goal_is_rejected_while_one_runs_and_accepted_after() {
    let mut rig = Rig::new();
    rig.goal(1);
    let g = AcquireFoodGoal {
        item_id: String::new(),
    };
    assert_eq!(rig.node.on_goal(uuid(2), &g, stamp()), GoalAnswer::Rejected);
    assert_eq!(rig.status_of(2), None, "a rejected goal gets no status");
    let answer = rig.ok_answer();
    rig.node
        .on_selector(Some(answer), rig.sim.now_ns, rig.sim.now_ns);
    assert_eq!(rig.node.on_goal(uuid(2), &g, stamp()), GoalAnswer::Rejected);
    rig.until_finished(60_000);
    assert!(matches!(
        rig.node.on_goal(uuid(2), &g, stamp()),
        GoalAnswer::Accepted(_)
    ));
}

#[test]
fn the_selectors_status_code_not_its_text_chooses_the_result() {
    let mut rig = Rig::new();
    let cases = [
        (SelectTargetResponse::NO_ITEM, AcquireFoodResult::NO_FOOD),
        (
            SelectTargetResponse::PERCEPTION_STALE,
            AcquireFoodResult::PERCEPTION_FAILED,
        ),
        (
            SelectTargetResponse::ITEM_NOT_FOUND,
            AcquireFoodResult::PERCEPTION_FAILED,
        ),
        (200, AcquireFoodResult::PERCEPTION_FAILED),
    ];
    for (n, (select_status, expected)) in cases.into_iter().enumerate() {
        let n = n as u8 + 1;
        rig.goal(n);
        // The same text whatever the status: the text decides nothing.
        let resp = SelectTargetResponse {
            success: false,
            status: select_status,
            message: "no item can be chosen".into(),
            target: AcquisitionTarget::default(),
        };
        let (goal, result) = rig
            .node
            .on_selector(Some(resp), rig.sim.now_ns, rig.sim.now_ns)
            .expect("the goal ends");
        assert_eq!(
            (goal, result.status),
            (uuid(n), expected),
            "select status {select_status}"
        );
        assert!(result.reason.contains("no item can be chosen"));
        assert_eq!(rig.status_of(n), Some(GoalStatusEnum::Aborted));
        assert_eq!(rig.node.current_goal(), None);
    }
    assert!(rig.sim.sent.is_empty(), "no goal moved the arm");
}

#[test]
fn the_refusals_before_a_start_send_nothing_and_say_why() {
    // The item is not in the newest scored items.
    let mut rig = Rig::new();
    rig.goal(1);
    let mut resp = rig.ok_answer();
    resp.target.item_id = "8".into();
    let (_, r) = rig
        .node
        .on_selector(Some(resp), rig.sim.now_ns, rig.sim.now_ns)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::PERCEPTION_FAILED);
    assert!(
        r.reason.contains("\"8\" is not in the newest scored items"),
        "{}",
        r.reason
    );
    // An action code the node does not know.
    rig.goal(2);
    let mut resp = rig.ok_answer();
    resp.target.action = 9;
    let (_, r) = rig
        .node
        .on_selector(Some(resp), rig.sim.now_ns, rig.sim.now_ns)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::PLANNING_FAILED, "{r:?}");
    // Perception older than the controller accepts.
    rig.goal(3);
    let mut resp = rig.ok_answer();
    resp.target.header.stamp = feeding_msgs::builtin_interfaces::Time::from_nanos(1);
    let (_, r) = rig
        .node
        .on_selector(Some(resp), rig.sim.now_ns, rig.sim.now_ns)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::PERCEPTION_FAILED, "{r:?}");
    // The selector could not be asked at all.
    let a = rig
        .node
        .on_goal(uuid(4), &AcquireFoodGoal::default(), stamp());
    assert!(matches!(a, GoalAnswer::Accepted(_)));
    rig.node
        .selector_asked(Err("no matched service".into()), rig.sim.now_ns);
    assert_eq!(rig.node.current_goal(), None);
    rig.node.on_result_request(uuid(4), 7);
    let due = rig.node.due_results();
    assert_eq!(due[0].result.status, AcquireFoodResult::PERCEPTION_FAILED);
    assert!(due[0].result.reason.contains("no matched service"));
    assert!(rig.sim.sent.is_empty(), "no refusal moved the arm");
    // No joint state yet: a node that never heard from the arm.
    let ch = chain().unwrap();
    let mut fresh: ArmNode<u32> = ArmNode::new(
        Controller::new(ch, ControllerConfig::default()),
        5,
        SELECT_TIMEOUT_NS,
    );
    fresh.on_scored(FoodItemArray {
        items: vec![FoodItem {
            id: "7".into(),
            ..FoodItem::default()
        }],
        ..FoodItemArray::default()
    });
    fresh.on_goal(uuid(9), &AcquireFoodGoal::default(), stamp());
    fresh.selector_asked(Ok(1), 0);
    let (_, r) = fresh
        .on_selector(Some(rig.ok_answer()), rig.sim.now_ns, 0)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::MOTION_FAILED);
    assert_eq!(r.reason, "no joint state received");
}

#[test]
fn no_answer_within_the_selector_timeout_ends_the_goal() {
    let mut rig = Rig::new();
    rig.goal(1);
    let asked = rig.sim.now_ns;
    assert!(
        rig.node
            .on_selector(None, asked, asked + SELECT_TIMEOUT_NS)
            .is_none(),
        "not yet"
    );
    let (_, r) = rig
        .node
        .on_selector(None, asked, asked + SELECT_TIMEOUT_NS + 1)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::PERCEPTION_FAILED);
    assert!(
        r.reason.contains("no answer from the action selector"),
        "{}",
        r.reason
    );
    // A late answer changes nothing.
    let answer = rig.ok_answer();
    assert!(rig.node.on_selector(Some(answer), asked, asked).is_none());
    assert_eq!(rig.node.current_goal(), None);
    // A shorter timeout set while running applies to the next goal.
    rig.node.set_selector_timeout_ns(10);
    rig.goal(2);
    assert!(rig
        .node
        .on_selector(None, asked, rig.sim.now_ns + 11)
        .is_some());
}

#[test]
fn cancel_while_selecting_while_moving_and_with_no_goal() {
    let mut rig = Rig::new();
    // No goal: nothing to cancel.
    assert!(rig.node.on_cancel(stamp()).is_none());
    // While selecting: the cancel wins over the answer that comes after it.
    rig.goal(1);
    let info = rig.node.on_cancel(stamp()).expect("the current goal");
    assert_eq!(info.goal_id, uuid(1));
    assert_eq!(rig.status_of(1), Some(GoalStatusEnum::Canceling));
    let answer = rig.ok_answer();
    let (_, r) = rig
        .node
        .on_selector(Some(answer), rig.sim.now_ns, rig.sim.now_ns)
        .unwrap();
    assert_eq!(r.status, AcquireFoodResult::CANCELED);
    assert_eq!(rig.status_of(1), Some(GoalStatusEnum::Canceled));
    assert!(rig.sim.sent.is_empty());
    // While moving: the controller holds and backs away; the goal ends CANCELED.
    rig.moving(2, 200);
    // Mid-move: a hold at shutdown would go out.
    assert!(rig.node.shutdown_hold(rig.sim.now_ns).is_some());
    assert_eq!(
        rig.node.on_cancel(stamp()).map(|i| i.goal_id),
        Some(uuid(2))
    );
    let (goal, r) = rig.until_finished(30_000);
    assert_eq!(
        (goal, r.status),
        (uuid(2), AcquireFoodResult::CANCELED),
        "{r:?}"
    );
    assert_eq!(rig.status_of(2), Some(GoalStatusEnum::Canceled));
    // The next goal is not cancelled by the old request.
    rig.goal(3);
    let answer = rig.ok_answer();
    assert!(rig
        .node
        .on_selector(Some(answer), rig.sim.now_ns, rig.sim.now_ns)
        .is_none());
    assert_eq!(rig.node.current_goal(), Some(uuid(3)));
}

#[test]
fn a_result_request_for_a_goal_the_node_does_not_have_is_answered_unknown_at_once() {
    let mut rig = Rig::new();
    rig.node.on_result_request(uuid(42), 5);
    let due = rig.node.due_results();
    assert_eq!(due.len(), 1);
    assert_eq!(
        (due[0].request, due[0].status),
        (5, GoalStatusEnum::Unknown)
    );
    assert!(rig.node.due_results().is_empty(), "answered once, not kept");
    // Only the last KEPT_GOALS results and statuses are kept.
    for n in 0..(KEPT_GOALS as u8 + 2) {
        rig.goal(n + 1);
        let resp = SelectTargetResponse {
            success: false,
            status: SelectTargetResponse::NO_ITEM,
            ..SelectTargetResponse::default()
        };
        rig.node.on_selector(Some(resp), 0, rig.sim.now_ns);
    }
    assert_eq!(rig.node.statuses().len(), KEPT_GOALS);
    rig.node.on_result_request(uuid(1), 1);
    rig.node.on_result_request(uuid(KEPT_GOALS as u8 + 2), 2);
    let due = rig.node.due_results();
    assert_eq!(
        due[0].status,
        GoalStatusEnum::Unknown,
        "the oldest is no longer kept"
    );
    assert_eq!(due[1].status, GoalStatusEnum::Aborted);
    assert_eq!(due[1].result.status, AcquireFoodResult::NO_FOOD);
}

#[test]
fn a_failed_command_holds_once_and_a_failed_hold_sends_nothing() {
    let mut rig = Rig::new();
    rig.moving(1, 100);
    // The refused command was a hold: the shell cancelled every goal, nothing more to send.
    assert!(rig
        .node
        .command_failed(rig.sim.now_ns, "refused", true)
        .is_none());
    let (_, r) = rig.until_finished(10_000);
    assert_eq!(r.status, AcquireFoodResult::MOTION_FAILED, "{r:?}");
    // Idle: nothing to hold.
    assert!(rig
        .node
        .command_failed(rig.sim.now_ns, "late", false)
        .is_none());
    // A refused motion mid-move: a hold.
    rig.moving(2, 100);
    let hold = rig
        .node
        .command_failed(rig.sim.now_ns, "aborted", false)
        .expect("a hold");
    assert!(hold.is_hold());
}

#[test]
fn a_force_spike_is_a_stop_the_diagnostics_report_as_an_error() {
    let mut rig = Rig::new();
    let ok = rig.node.diagnostics(LoopTiming::default().take(1.0));
    assert_eq!(
        (ok.level, ok.message.as_str()),
        (DiagnosticStatus::OK, "ok")
    );
    rig.moving(1, 0);
    let now = rig.sim.now_ns;
    rig.sim.forque.faults.spike = Some((now + 20 * MS, now + 40 * MS, 30.0));
    while rig.node.stops() == 0 {
        rig.step(1);
        assert!(rig.sim.now_ns < now + 100 * MS, "no stop on the spike");
    }
    assert!(
        rig.sim.sent.last().is_some_and(|s| s.from_wrench && s.hold),
        "the stop went out from the wrench sample"
    );
    let mut timing = LoopTiming::default();
    for k in 0..11 {
        timing.tick(k * 10 * MS);
    }
    // While stopped: ERROR, with the stop's reason.
    let d = rig.node.diagnostics(timing.take(0.1));
    assert_eq!(d.level, DiagnosticStatus::ERROR, "{d:?}");
    assert_ne!(d.message, "ok");
    let (_, r) = rig.until_finished(30_000);
    assert_ne!(r.status, AcquireFoodResult::SUCCESS);
    assert_eq!(rig.node.stops(), 1);
    let value = |k: &str| {
        d.values
            .iter()
            .find(|v| v.key == k)
            .map(|v| v.value.clone())
    };
    assert_eq!(value("stops").as_deref(), Some("1"));
    assert_eq!(value("loop_rate_hz").as_deref(), Some("100.0"));
    assert_eq!(value("loop_period_p50_ms").as_deref(), Some("10.000"));
}
