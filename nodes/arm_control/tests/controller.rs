//! The AcquireFood controller against a kinematic fake arm and a scripted forque: full VS0
//! and TA0 attempts, a miss, the wrench going silent mid-skewer, a force spike in free
//! space, cancel in every phase, refused starts, and targets outside the workspace. Every
//! command of every test is checked: at least one point, finite, times strictly
//! increasing, positions and speeds within the URDF's limits.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

use feeding_acquisition::actions::{plan_candidates, Action, ActionGeometry};
use feeding_arm_control::{
    check_trajectory, Controller, ControllerConfig, Phase, StartError, StopReason, Target,
    LIFT_TOLERANCE,
};
use feeding_msgs::feeding::{AcquireFoodResult, FoodItem};
use feeding_msgs::trajectory_msgs::JointTrajectory;
use feeding_robot_model::IkOptions;
use support::{chain, food_pose, home_q, FoodScene, Sim, MS};

const T0: u64 = 1_000 * MS;

fn target(action: Action, scene: &FoodScene, stamp_ns: u64) -> Target {
    let c = scene.center;
    let food = food_pose(c.x, c.y, c.z, 30.0);
    Target {
        candidates: plan_candidates(action, &food, &ActionGeometry::default()).unwrap(),
        item_id: "item-1".to_string(),
        food: "apple".to_string(),
        environment: FoodItem::ISOLATED,
        expected_success: 0.8,
        skewer_force_n: None,
        perception_stamp_ns: stamp_ns,
    }
}

fn config() -> ControllerConfig {
    ControllerConfig {
        // Shorter than the paper's 5 s, to keep the tests quick; same logic.
        check_s: 2.0,
        ..ControllerConfig::default()
    }
}

/// A controller, a sim at home with the wrench flowing, and a started goal.
fn started(action: Action, scene: FoodScene) -> (Controller, Sim, Target) {
    let ch = chain().unwrap();
    let q = home_q(&ch).unwrap();
    let mut ctrl = Controller::new(ch.clone(), config());
    let mut sim = Sim::new(ch, q, scene, T0);
    sim.idle(&mut ctrl, 200);
    let t = target(action, &sim.forque.scene, sim.now_ns - 50 * MS);
    ctrl.start(t.clone(), sim.now_ns, &sim.joint_state())
        .unwrap();
    (ctrl, sim, t)
}

/// Every command: valid for ros2_control and the URDF (points, times, limits, finite), and
/// the fork tip no faster than the free-space speed (0.10 m/s) between points.
fn check_all(sim: &Sim) {
    assert!(!sim.sent.is_empty());
    for (k, s) in sim.sent.iter().enumerate() {
        check_trajectory(&sim.chain, &s.traj).unwrap_or_else(|e| panic!("command {k}: {e}"));
        let mut prev = (0.0, s.q_arm.clone());
        for p in &s.traj.points {
            assert!(p
                .positions
                .iter()
                .chain(&p.velocities)
                .all(|v| v.is_finite()));
            let t = p.time_from_start.as_secs_f64();
            let a = sim
                .chain
                .forward_kinematics(&prev.1)
                .unwrap()
                .translation
                .vector;
            let b = sim
                .chain
                .forward_kinematics(&p.positions)
                .unwrap()
                .translation
                .vector;
            let v = (b - a).norm() / (t - prev.0);
            assert!(
                v <= 0.10 * 1.05 || s.traj.points.len() == 1,
                "command {k}: tip at {v} m/s"
            );
            // The speed the arm needs to follow the points, within the URDF's limits.
            for (i, l) in sim.chain.limits().iter().enumerate() {
                let w = (p.positions[i] - prev.1[i]).abs() / (t - prev.0);
                assert!(
                    w <= l.max_velocity + 1e-9,
                    "command {k}: {} at {w} rad/s (limit {})",
                    l.joint,
                    l.max_velocity
                );
            }
            prev = (t, p.positions.clone());
        }
    }
}

/// Whether command `k` is a hold: one point, zero speed, reached within 0.1 s, at the
/// arm's position when it was sent (the measured joint state is up to 10 ms old, so the arm
/// may have moved by a few mrad since).
fn is_hold(sim: &Sim, k: usize) -> bool {
    let s = &sim.sent[k];
    if s.traj.points.len() != 1 {
        return false;
    }
    let p = &s.traj.points[0];
    p.positions
        .iter()
        .zip(&s.q_arm)
        .all(|(a, b)| (a - b).abs() < 0.01)
        && p.velocities.iter().all(|v| *v == 0.0)
        && p.time_from_start.as_secs_f64() <= 0.1
}

fn attempt(action: Action, scene: FoodScene) -> (Sim, feeding_arm_control::Outcome, Target) {
    let (mut ctrl, mut sim, t) = started(action, scene);
    let out = sim
        .run(&mut ctrl, 60_000, |_, _, _| false)
        .expect("the goal ends");
    check_all(&sim);
    (sim, out, t)
}

fn orientation_at_bottom(sim: &Sim, t: &Target, chosen: Action) -> f64 {
    let plan = t
        .candidates
        .iter()
        .find(|p| p.action == chosen)
        .unwrap()
        .clone();
    let r = sim
        .chain
        .forward_kinematics(&sim.lowest.1)
        .unwrap()
        .rotation;
    // The controller may have taken another variant: compare with the closest candidate.
    t.candidates
        .iter()
        .map(|p| r.angle_to(&p.fork_rotation))
        .fold(r.angle_to(&plan.fork_rotation), f64::min)
}

#[test]
fn a_vs0_attempt_skewers_lifts_and_weighs_the_food() {
    let (sim, out, t) = attempt(Action::Vs0, FoodScene::apple(0.47, 0.03));
    assert_eq!(out.status, AcquireFoodResult::SUCCESS, "{out:?}");
    assert!(out.food_on_fork, "{out:?}");
    let w = out.weight_n.unwrap();
    assert!((w - 0.012 * 9.81).abs() < 0.03, "weight {w} N");
    assert!(
        out.peak_force_n >= 10.0 && out.peak_force_n < 13.0,
        "{out:?}"
    );
    let trial = out.trial.clone().unwrap();
    assert!(trial.success && trial.action == Action::Vs0.index() && trial.food == "apple");
    assert_eq!(sim.tare_requests, 1);
    for p in [
        Phase::Taring,
        Phase::MovingAbove,
        Phase::Approaching,
        Phase::Skewering,
        Phase::Lifting,
        Phase::Checking,
        Phase::Returning,
    ] {
        assert!(sim.saw(p), "no {} feedback", p.name());
    }
    // The goal ends back where it started (the camera's view of the plate).
    let home = home_q(&sim.chain).unwrap();
    let back = sim.arm.position(sim.now_ns);
    let off = home
        .iter()
        .zip(&back)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(off < 0.03, "ended {off} rad from the start");
    let err = orientation_at_bottom(&sim, &t, Action::Vs0);
    assert!(
        err < 0.01,
        "fork orientation at the bottom {err} rad off the plan"
    );
    // The approach (the second command) runs at the skewering speed, 0.05 m/s at most.
    let approach = &sim.sent[1].traj;
    assert!(approach.points.len() > 10);
    let mut prev = (0.0, sim.sent[1].q_arm.clone());
    let mut fastest: f64 = 0.0;
    for p in &approach.points {
        let t = p.time_from_start.as_secs_f64();
        let a = sim
            .chain
            .forward_kinematics(&prev.1)
            .unwrap()
            .translation
            .vector;
        let b = sim
            .chain
            .forward_kinematics(&p.positions)
            .unwrap()
            .translation
            .vector;
        fastest = fastest.max((b - a).norm() / (t - prev.0));
        prev = (t, p.positions.clone());
    }
    assert!(fastest <= 0.05 * 1.02, "approach at {fastest} m/s");
    // The apple gave way at 10 N, under the 25 N end of a skewer: the skewer ran to the
    // end of its path (no hold from a wrench sample).
    assert!(!sim
        .sent
        .iter()
        .any(|s| s.from_wrench && s.traj.points.len() == 1));
    // Tip ended higher than the food by at least the lift.
    let top = sim.tip().translation.vector.z;
    assert!(top > sim.lowest.0 + 0.07, "{top} vs {}", sim.lowest.0);
    eprintln!(
        "VS0: {} commands, peak {:.2} N, weight {:.3} N, lowest tip z {:.4} m, \
         orientation error {:.2e} rad, took {:.2} s",
        sim.sent.len(),
        out.peak_force_n,
        w,
        sim.lowest.0,
        err,
        (sim.now_ns - T0) as f64 / 1e9
    );
}

#[test]
fn a_ta0_attempt_succeeds() {
    let mut scene = FoodScene::apple(0.45, -0.02);
    scene.stiffness = 300.0; // a soft banana: the tines slide in before 10 N
    let (sim, out, t) = attempt(Action::Ta0, scene);
    assert_eq!(out.status, AcquireFoodResult::SUCCESS, "{out:?}");
    assert!(out.food_on_fork, "{out:?}");
    let err = orientation_at_bottom(&sim, &t, Action::Ta0);
    assert!(
        err < 0.01,
        "fork orientation at the bottom {err} rad off the plan"
    );
    let r = sim
        .chain
        .forward_kinematics(&sim.lowest.1)
        .unwrap()
        .rotation;
    let tilt = (-(r * nalgebra::Vector3::z()).z).acos();
    assert!((tilt - 1.1).abs() < 0.02, "TA tilt {tilt}");
    eprintln!(
        "TA0: peak {:.2} N, weight {:.3} N, orientation error {:.2e} rad, tilt {tilt:.3} rad",
        out.peak_force_n,
        out.weight_n.unwrap(),
        err
    );
}

#[test]
fn a_miss_completes_without_food_on_the_fork() {
    let mut scene = FoodScene::apple(0.47, 0.03);
    scene.mass_kg = 0.0;
    let (_sim, out, _) = attempt(Action::Vs0, scene);
    assert_eq!(out.status, AcquireFoodResult::SUCCESS);
    assert!(!out.food_on_fork, "{out:?}");
    assert!(out.weight_n.unwrap() < 0.025);
    assert!(!out.trial.unwrap().success);
}

#[test]
fn the_wrench_going_silent_mid_skewer_holds_within_one_period() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    let mut silenced = None;
    let out = sim
        .run(&mut ctrl, 60_000, |c, f, now| {
            if c.phase() == Phase::Skewering && silenced.is_none() {
                silenced = Some(now);
                f.faults.silent_from_ns = Some(now);
            }
            false
        })
        .unwrap();
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(out.reason.contains("no wrench"), "{}", out.reason);
    let last_sample = *sim.wrench_times.last().unwrap();
    let hold = sim.sent.last().unwrap();
    assert_eq!(hold.traj.points.len(), 1);
    let late = hold.at_ns - (last_sample + 100 * MS);
    assert!(late <= 10 * MS, "hold {late} ns after the timeout");
    assert!(is_hold(&sim, sim.sent.len() - 1));
    // No back-away without force sensing: nothing after the hold.
    assert_eq!(hold.at_ns, sim.now_ns);
    eprintln!(
        "silent wrench: last sample at {} ms, hold at {} ms ({} ms after the 100 ms timeout)",
        (last_sample - T0) / MS,
        (hold.at_ns - T0) / MS,
        late as f64 / 1e6
    );
}

#[test]
fn a_force_spike_in_free_space_stops_on_that_sample_and_backs_away() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    let mut spiked = None;
    let out = sim
        .run(&mut ctrl, 60_000, |c, f, now| {
            if c.phase() == Phase::MovingAbove && spiked.is_none() {
                spiked = Some(now + 200 * MS);
                f.faults.spike = Some((now + 200 * MS, now + 260 * MS, 6.0));
            }
            false
        })
        .unwrap();
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(out.reason.contains("force"), "{}", out.reason);
    let from = spiked.unwrap();
    let first_sample = *sim.wrench_times.iter().find(|t| **t >= from).unwrap();
    let k = sim.sent.iter().position(|s| s.at_ns >= from).unwrap();
    assert!(sim.sent[k].from_wrench, "the stop came from on_wrench");
    assert_eq!(
        sim.sent[k].at_ns, first_sample,
        "stop on the spike's first sample"
    );
    assert!(is_hold(&sim, k));
    // Then a back-away upward.
    let after = &sim.sent[k + 1..];
    assert_eq!(after.len(), 1, "one back-away command");
    let z_hold = sim
        .chain
        .forward_kinematics(&sim.sent[k].traj.points[0].positions)
        .unwrap()
        .translation
        .vector
        .z;
    let z_end = sim.tip().translation.vector.z;
    assert!(z_end - z_hold > 0.03, "backed away {} m", z_end - z_hold);
    let lat = sim.stop_ns.iter().max().unwrap();
    eprintln!("spike: on_wrench returned the hold in {lat} ns (max over stops)");
}

#[test]
fn cancel_in_every_phase_holds_and_backs_away() {
    for phase in [
        Phase::Taring,
        Phase::MovingAbove,
        Phase::Approaching,
        Phase::Skewering,
        Phase::Lifting,
        Phase::Checking,
        Phase::Returning,
    ] {
        let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
        let mut at = None;
        let out = sim
            .run(&mut ctrl, 60_000, |c, _, now| {
                if c.phase() == phase && at.is_none() {
                    at = Some(now);
                }
                at.is_some_and(|t| now >= t + 20 * MS)
            })
            .unwrap_or_else(|| panic!("{}: no outcome", phase.name()));
        check_all(&sim);
        assert_eq!(
            out.status,
            AcquireFoodResult::CANCELED,
            "{}: {out:?}",
            phase.name()
        );
        let t = at.unwrap() + 20 * MS;
        let k = sim
            .sent
            .iter()
            .position(|s| s.at_ns >= t)
            .unwrap_or_else(|| panic!("{}: nothing sent after the cancel", phase.name()));
        assert_eq!(
            sim.sent[k].at_ns,
            t,
            "{}: hold on the cancel tick",
            phase.name()
        );
        assert!(is_hold(&sim, k), "{}", phase.name());
        let z_hold = sim
            .chain
            .forward_kinematics(&sim.sent[k].traj.points[0].positions)
            .unwrap()
            .translation
            .vector
            .z;
        let z_end = sim.tip().translation.vector.z;
        assert!(
            z_end - z_hold > 0.03,
            "{}: backed away {} m",
            phase.name(),
            z_end - z_hold
        );
        assert_eq!(
            sim.sent.len(),
            k + 2,
            "{}: hold then back-away",
            phase.name()
        );
        assert!(out.trial.is_none());
    }
}

#[test]
fn a_start_is_refused_without_fresh_joint_states_wrench_or_perception() {
    let ch = chain().unwrap();
    let q = home_q(&ch).unwrap();
    let scene = FoodScene::apple(0.47, 0.03);
    // No wrench at all.
    let mut ctrl = Controller::new(ch.clone(), config());
    let sim = Sim::new(ch.clone(), q.clone(), scene.clone(), T0);
    let t = target(Action::Vs0, &scene, T0);
    let e = ctrl.start(t.clone(), T0, &sim.joint_state()).unwrap_err();
    assert_eq!(e, StartError::Wrench(StopReason::NoWrench));
    assert_eq!(e.status(), AcquireFoodResult::SAFETY_STOP);
    // Wrench 200 ms old.
    let mut sim = Sim::new(ch.clone(), q.clone(), scene.clone(), T0);
    sim.idle(&mut ctrl, 100);
    let later = sim.now_ns + 200 * MS;
    let mut js = sim.joint_state();
    js.stamp_ns = later;
    let e = ctrl.start(t.clone(), later, &js).unwrap_err();
    assert!(
        matches!(e, StartError::Wrench(StopReason::WrenchSilent { .. })),
        "{e}"
    );
    // Joint state 150 ms old.
    sim.idle(&mut ctrl, 100);
    let mut js = sim.joint_state();
    js.stamp_ns -= 150 * MS;
    let t_now = target(Action::Vs0, &scene, sim.now_ns);
    let e = ctrl.start(t_now.clone(), sim.now_ns, &js).unwrap_err();
    assert!(matches!(e, StartError::StaleJointState { .. }), "{e}");
    // Perception 1.5 s old.
    let old = target(Action::Vs0, &scene, sim.now_ns - 1_500 * MS);
    let e = ctrl.start(old, sim.now_ns, &sim.joint_state()).unwrap_err();
    assert!(matches!(e, StartError::StalePerception { .. }), "{e}");
    assert_eq!(e.status(), AcquireFoodResult::PERCEPTION_FAILED);
    // A frozen wrench (the same sample repeated).
    let mut frozen = Controller::new(ch.clone(), config());
    for k in 0..60 {
        frozen.on_wrench(
            sim.now_ns - (60 - k) * 10 * MS,
            [0.1, 0.0, 0.2, 0.0, 0.0, 0.0],
        );
    }
    let e = frozen
        .start(t_now.clone(), sim.now_ns, &sim.joint_state())
        .unwrap_err();
    assert!(
        matches!(e, StartError::Wrench(StopReason::WrenchFrozen { .. })),
        "{e}"
    );
    // Nothing was ever commanded, and with everything fresh it starts.
    assert!(!ctrl.is_active());
    let mut sim2 = Sim::new(ch, q, scene.clone(), sim.now_ns);
    sim2.idle(&mut ctrl, 50);
    ctrl.start(
        target(Action::Vs0, &scene, sim2.now_ns),
        sim2.now_ns,
        &sim2.joint_state(),
    )
    .unwrap();
    assert!(ctrl.is_active());
}

#[test]
fn targets_outside_the_workspace_are_planning_failures_without_a_command() {
    let ch = chain().unwrap();
    let q = home_q(&ch).unwrap();
    for (x, y) in [(0.9, 0.0), (0.45, 0.35), (0.1, 0.0)] {
        let scene = FoodScene::apple(x, y);
        let mut ctrl = Controller::new(ch.clone(), config());
        let mut sim = Sim::new(ch.clone(), q.clone(), scene.clone(), T0);
        sim.idle(&mut ctrl, 200);
        let e = ctrl
            .start(
                target(Action::Vs0, &scene, sim.now_ns),
                sim.now_ns,
                &sim.joint_state(),
            )
            .unwrap_err();
        assert!(
            matches!(&e, StartError::Planning(m) if m.contains("workspace")),
            "{e}"
        );
        assert_eq!(e.status(), AcquireFoodResult::PLANNING_FAILED);
        assert!(sim.run(&mut ctrl, 200, |_, _, _| false).is_none());
        assert!(sim.sent.is_empty());
    }
}

#[test]
fn a_plan_beyond_the_joint_limits_is_a_planning_failure_without_a_command() {
    // The same arm with joint 3 allowed only 0.05 rad either side of its home value: the
    // pose above the food needs more, so no plan exists within the limits.
    let full = chain().unwrap();
    let q = home_q(&full).unwrap();
    let text = std::fs::read_to_string(support::URDF).unwrap();
    let old = r#"<limit lower="0.3316125578789226" upper="5.951572749300664""#;
    assert!(text.contains(old));
    let narrowed = text.replace(
        old,
        &format!(r#"<limit lower="{}" upper="{}""#, q[2] - 0.05, q[2] + 0.05),
    );
    let model = feeding_robot_model::RobotModel::from_urdf_str(&narrowed).unwrap();
    let ch = model.chain("j2n6s200_link_base", "forkTip").unwrap();
    let scene = FoodScene::apple(0.52, 0.05);
    let mut ctrl = Controller::new(ch.clone(), config());
    let mut sim = Sim::new(ch, q, scene.clone(), T0);
    sim.idle(&mut ctrl, 200);
    let e = ctrl
        .start(
            target(Action::Vs0, &scene, sim.now_ns),
            sim.now_ns,
            &sim.joint_state(),
        )
        .unwrap_err();
    assert!(matches!(e, StartError::Planning(_)), "{e}");
    assert!(sim.run(&mut ctrl, 200, |_, _, _| false).is_none());
    assert!(sim.sent.is_empty());
}

#[test]
fn cancel_after_the_sensor_went_silent_holds_without_backing_away() {
    // The sensor never confirms the tare and goes silent; the client cancels 300 ms later:
    // the arm holds and does not move without force sensing.
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    sim.tare_delay_ns = 10_000 * MS;
    let from = sim.now_ns + 20 * MS;
    sim.forque.faults.silent_from_ns = Some(from);
    let out = sim
        .run(&mut ctrl, 5_000, |_, _, now| now >= from + 300 * MS)
        .unwrap();
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::CANCELED, "{out:?}");
    assert_eq!(sim.sent.len(), 1, "the hold only");
    assert!(is_hold(&sim, 0));
    assert_eq!(sim.sent[0].at_ns, from + 300 * MS);
    assert!(out.reason.contains("no back-away"), "{}", out.reason);
}

#[test]
fn a_silent_sensor_after_the_tare_starts_no_motion() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    sim.tare_delay_ns = 500 * MS;
    sim.forque.faults.silent_from_ns = Some(sim.now_ns + 20 * MS);
    let out = sim.run(&mut ctrl, 5_000, |_, _, _| false).unwrap();
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(sim.sent.is_empty(), "no command without a live wrench");
}

#[test]
fn a_frozen_wrench_mid_approach_holds_without_backing_away() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    let mut at = None;
    let out = sim
        .run(&mut ctrl, 60_000, |c, f, now| {
            if c.phase() == Phase::Approaching && at.is_none() {
                at = Some(now);
                f.faults.frozen_from_ns = Some(now);
            }
            false
        })
        .unwrap();
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(out.reason.contains("frozen"), "{}", out.reason);
    let last = sim.sent.len() - 1;
    assert!(is_hold(&sim, last) && sim.sent[last].from_wrench);
    // 50 identical samples at 100 Hz: stopped about 0.5 s after the sensor froze.
    let delay = sim.sent[last].at_ns - at.unwrap();
    assert!(delay <= 520 * MS, "{delay}");
}

/// An apple VS0 attempt with `newtons` added along the sensor's x from `delay_ns` after
/// the controller enters `phase`, for 300 ms; returns its outcome.
fn attempt_with_spike(phase: Phase, delay_ns: u64, newtons: f64) -> feeding_arm_control::Outcome {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    let mut armed = false;
    let out = sim
        .run(&mut ctrl, 60_000, |c, f, now| {
            if c.phase() == phase && !armed {
                armed = true;
                f.faults.spike = Some((now + delay_ns, now + 300 * MS, newtons));
            }
            false
        })
        .unwrap();
    check_all(&sim);
    out
}

#[test]
fn a_collision_high_above_the_food_trips_the_free_space_limit() {
    // 1.5 N then 5 N as soon as the approach starts, 8 cm above the food: not contact with
    // the food (too high), so the 4 N free-space limit applies, not the skewering limit.
    let out = attempt_with_spike(Phase::Approaching, 50 * MS, 5.0);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(out.reason.contains("approaching"), "{}", out.reason);
}

#[test]
fn stale_joint_states_mid_motion_hold_and_end_the_goal() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    sim.joint_silent_from_ns = Some(sim.now_ns + 500 * MS);
    let out = sim.run(&mut ctrl, 60_000, |_, _, _| false).unwrap();
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(out.reason.contains("joint states"), "{}", out.reason);
    let last = sim.sent.last().unwrap();
    assert_eq!(last.traj.points.len(), 1);
    assert!(last.at_ns <= sim.now_ns && last.at_ns - (T0 + 200 * MS + 500 * MS) <= 120 * MS);
}

#[test]
fn a_target_from_the_selector_message_plans_every_variant_of_its_action() {
    use feeding_acquisition::frames::isometry_to_pose;
    use feeding_msgs::builtin_interfaces::Time;
    use feeding_msgs::feeding::AcquisitionTarget;
    use feeding_msgs::std_msgs::Header;
    let food = food_pose(0.47, 0.03, 0.0225, 30.0);
    let msg = AcquisitionTarget {
        header: Header {
            stamp: Time::from_nanos(5_000_000_000),
            frame_id: "j2n6s200_link_base".to_string(),
        },
        item_id: "7".to_string(),
        action: AcquisitionTarget::TA90,
        expected_success: 0.6,
        food_pose: isometry_to_pose(&food),
        skewer_force_n: 15.0,
    };
    let g = ActionGeometry::default();
    let t = Target::from_acquisition_target(&msg, "strawberry", FoodItem::WALL, &g).unwrap();
    assert_eq!(t.candidates.len(), 4);
    let expected = plan_candidates(Action::Ta90, &food, &g).unwrap();
    for (a, b) in t.candidates.iter().zip(&expected) {
        assert_eq!(a.variant, b.variant);
        assert!(
            a.start
                .translation
                .vector
                .metric_distance(&b.start.translation.vector)
                < 1e-9
        );
        assert!(a.fork_rotation.angle_to(&b.fork_rotation) < 1e-9);
    }
    assert_eq!(t.skewer_force_n, Some(15.0));
    assert_eq!(t.perception_stamp_ns, 5_000_000_000);
    assert_eq!((t.item_id.as_str(), t.environment), ("7", FoodItem::WALL));
    let mut bad = msg.clone();
    bad.action = 9;
    assert!(Target::from_acquisition_target(&bad, "x", 0, &g).is_err());
}

#[test]
fn a_command_the_arm_controller_fails_holds_and_ends_the_goal_without_backing_away() {
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    // Step until the approach, as the shell does between ticks.
    let mut steps = 0;
    while ctrl.phase() != Phase::Approaching {
        assert!(sim.run(&mut ctrl, 1, |_, _, _| false).is_none());
        steps += 1;
        assert!(steps < 60_000, "never approached");
    }
    let before = sim.sent.len();
    let hold = ctrl
        .command_failed(
            sim.now_ns,
            "the trajectory was aborted (PATH_TOLERANCE_VIOLATED)",
        )
        .expect("a hold");
    sim.send(hold, false);
    assert!(is_hold(&sim, before));
    // A second failure while stopping sends nothing more.
    assert!(ctrl.command_failed(sim.now_ns, "again").is_none());
    let out = sim
        .run(&mut ctrl, 10_000, |_, _, _| false)
        .expect("the goal ends");
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::MOTION_FAILED, "{out:?}");
    assert!(
        out.reason
            .contains("the arm's controller: the trajectory was aborted"),
        "{}",
        out.reason
    );
    assert_eq!(sim.sent.len(), before + 1, "no back-away after the hold");
    // Idle: nothing to stop.
    assert!(ctrl.command_failed(sim.now_ns, "late").is_none());
}

/// An attempt on `scene` with the target's label set to `label`.
fn attempt_labelled(
    scene: FoodScene,
    label: &str,
) -> (Sim, feeding_arm_control::Outcome, Vec<JointTrajectory>) {
    let ch = chain().unwrap();
    let q = home_q(&ch).unwrap();
    let mut ctrl = Controller::new(ch.clone(), config());
    let mut sim = Sim::new(ch, q, scene, T0);
    sim.idle(&mut ctrl, 200);
    let mut t = target(Action::Vs0, &sim.forque.scene, sim.now_ns - 50 * MS);
    t.food = label.to_string();
    ctrl.start(t, sim.now_ns, &sim.joint_state()).unwrap();
    let out = sim
        .run(&mut ctrl, 60_000, |_, _, _| false)
        .expect("the goal ends");
    check_all(&sim);
    let sent = sim.sent.iter().map(|s| s.traj.clone()).collect();
    (sim, out, sent)
}

/// A piece stiffer than any skewer may push: it would give way only at 60 N.
fn resisting_apple() -> FoodScene {
    FoodScene {
        skewer_force_n: 60.0,
        inside_depth_m: 1.0,
        stiffness: 3000.0,
        ..FoodScene::apple(0.47, 0.03)
    }
}

#[test]
fn a_food_that_resists_ends_the_skewer_at_the_phase_threshold_not_in_a_safety_stop() {
    // A food stiffer than any skewer may push (it would give way at 60 N): the force
    // reaches the 25 N end of the skewer, the arm holds on that very sample, lifts and
    // weighs. A skewer-phase trip is the normal end of a skewer, not a SAFETY_STOP.
    let scene = FoodScene {
        mass_kg: 0.0,
        ..resisting_apple()
    };
    let (sim, out, _) = attempt_labelled(scene, "apple");
    assert_eq!(out.status, AcquireFoodResult::SUCCESS, "{out:?}");
    assert!(!out.food_on_fork, "{out:?}");
    assert!(
        out.peak_force_n >= 25.0 && out.peak_force_n < 40.0,
        "peak {} N",
        out.peak_force_n
    );
    assert!(out.trial.is_some(), "a completed attempt is a trial");
    assert!(sim
        .sent
        .iter()
        .any(|s| s.from_wrench && s.traj.points.len() == 1));
    assert!(sim.saw(Phase::Lifting) && sim.saw(Phase::Checking));
}

#[test]
fn how_hard_the_fork_pushes_does_not_depend_on_the_label() {
    // The same piece under three labels (one the detector gets wrong, one no food has):
    // the same commands, the same peak force, the same outcome.
    let scene = resisting_apple();
    let (_, a, sent_a) = attempt_labelled(scene.clone(), "cantaloupe");
    let (_, b, sent_b) = attempt_labelled(scene.clone(), "kiwi");
    let (_, c, sent_c) = attempt_labelled(scene, "unknown");
    assert_eq!(sent_a, sent_b);
    assert_eq!(sent_a, sent_c);
    assert_eq!(a.peak_force_n, b.peak_force_n);
    assert_eq!((a.status, a.food_on_fork), (c.status, c.food_on_fork));
}

#[test]
fn a_force_over_the_ceiling_while_skewering_is_a_safety_stop() {
    // 45 N appears at once while the fork is in the food: over the 40 N ceiling, a fault.
    let out = attempt_with_spike(Phase::Skewering, 0, 45.0);
    assert_eq!(out.status, AcquireFoodResult::SAFETY_STOP, "{out:?}");
    assert!(
        out.reason.contains("40.0 N limit while skewering"),
        "{}",
        out.reason
    );
}

#[test]
fn a_lift_whose_straight_line_misses_the_strict_tolerance_still_goes_straight_up() {
    let ch = chain().unwrap();
    let home = home_q(&ch).unwrap();
    // The fork 12 cm lower than the viewing pose, as deep in the food as a skewer ends.
    let mut low = ch.forward_kinematics(&home).unwrap();
    low.translation.vector.z -= 0.12;
    let q = ch
        .inverse_kinematics(&low, &home, &IkOptions::default())
        .unwrap()
        .q;
    let cfg = config();
    let lift = cfg.lift_height_m;
    let (strict, _) = Controller::new(ch.clone(), cfg.clone())
        .lift_plan(&q)
        .unwrap();
    // No waypoint converges within the path's own settings (no iterations at all): the
    // looser lift tolerance (with iterations) lifts all the same, on the same line.
    let mut stiff = cfg.clone();
    stiff.path.ik.max_iterations = 0;
    let mut above = low;
    above.translation.vector.z += lift;
    assert!(
        ch.cartesian_path(&q, &above, &stiff.path).is_err(),
        "the strict line must be impossible here"
    );
    let (loose, d) = Controller::new(ch.clone(), stiff).lift_plan(&q).unwrap();
    assert!(d > 0.0);
    for cmd in [&strict, &loose] {
        let mut z_prev = low.translation.vector.z - 1e-4;
        for p in &cmd.trajectory().points {
            let at = ch
                .forward_kinematics(&p.positions)
                .unwrap()
                .translation
                .vector;
            let off = (at.xy() - low.translation.vector.xy()).norm();
            assert!(
                off < LIFT_TOLERANCE.position_m + 1e-4,
                "{off} m off the line up"
            );
            assert!(at.z >= z_prev - 1e-4, "the lift goes down to {}", at.z);
            z_prev = at.z;
        }
        let dz = z_prev - low.translation.vector.z;
        assert!((dz - lift).abs() < 2e-3, "lifted {dz} m of {lift}");
    }
}

#[test]
fn a_skewer_the_arm_cannot_finish_ends_where_it_stopped_and_the_attempt_completes() {
    // The fork stops short of the skewer's end with the force under its threshold (a piece
    // pinned against the rim: "the arm did not arrive while skewering" ended a session on
    // the simulator). As at the force threshold, the skewer has ended there: hold, lift,
    // weigh; not MOTION_FAILED.
    let (mut ctrl, mut sim, _) = started(Action::Vs0, FoodScene::apple(0.47, 0.03));
    sim.block_in_skewer_after_ns = Some(100 * MS);
    let out = sim
        .run(&mut ctrl, 60_000, |_, _, _| false)
        .expect("the goal ends");
    check_all(&sim);
    assert_eq!(out.status, AcquireFoodResult::SUCCESS, "{out:?}");
    assert!(out.trial.is_some(), "a completed attempt is a trial");
    assert!(
        sim.saw(Phase::Lifting) && sim.saw(Phase::Checking),
        "{:?}",
        sim.feedback
    );
    assert!(out.peak_force_n < 25.0, "peak {} N", out.peak_force_n);
}
