//! Inverse kinematics and Cartesian paths on `urdf/jaco_forque.urdf`'s base -> `forkTip`
//! chain: FK/IK round trips over random reachable poses from other seeds, unreachable targets,
//! joint limits, and a straight 10 cm move that stays on its line.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_robot_model::{
    CartesianPathOptions, Chain, IkError, IkOptions, ModelError, PositionLimit, RobotModel,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../urdf/jaco_forque.urdf");
const BASE: &str = "j2n6s200_link_base";
/// The bridge's first home seed (nodes/mujoco_bridge/mujoco_bridge/__main__.py): fork down
/// above the plate.
const HOME_SEED: [f64; 6] = [0.0, 3.0, 1.5, -2.0, 1.4, 0.0];

fn fork_chain() -> Chain {
    RobotModel::from_file(URDF)
        .unwrap()
        .chain(BASE, "forkTip")
        .unwrap()
}

/// xorshift64* in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_q(chain: &Chain, rng: &mut Rng) -> Vec<f64> {
    chain
        .limits()
        .iter()
        .map(|l| match l.position {
            PositionLimit::Continuous => (2.0 * rng.next() - 1.0) * PI,
            PositionLimit::Range { min, max } => min + rng.next() * (max - min),
        })
        .collect()
}

fn assert_within_limits(chain: &Chain, q: &[f64]) {
    for (l, &v) in chain.limits().iter().zip(q) {
        assert!(l.contains(v), "{} = {v} outside {:?}", l.joint, l.position);
    }
}

#[test]
fn fk_ik_round_trip_over_random_poses() {
    let chain = fork_chain();
    let opts = IkOptions::default();
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let n = 300;
    let (mut pos, mut rot) = (Vec::new(), Vec::new());
    let (mut iterations, mut attempts) = (Vec::new(), Vec::new());
    for i in 0..n {
        let q_true = random_q(&chain, &mut rng);
        let target = chain.forward_kinematics(&q_true).unwrap();
        let seed = random_q(&chain, &mut rng);
        let sol = chain
            .inverse_kinematics(&target, &seed, &opts)
            .unwrap_or_else(|e| panic!("pose {i} (q {q_true:?}) from seed {seed:?}: {e}"));
        assert_within_limits(&chain, &sol.q);
        let reached = chain.forward_kinematics(&sol.q).unwrap();
        let dp = (reached.translation.vector - target.translation.vector).norm();
        let dr = reached.rotation.angle_to(&target.rotation);
        assert!(dp < 1e-3 && dr < 0.01, "pose {i}: {dp} m, {dr} rad");
        assert!((dp - sol.position_error).abs() < 1e-9);
        assert!((dr - sol.orientation_error).abs() < 1e-6);
        // Continuous joints come back within pi of the seed.
        for ((l, v), s) in chain.limits().iter().zip(&sol.q).zip(&seed) {
            if l.position == PositionLimit::Continuous {
                assert!((v - s).abs() <= PI + 1e-9, "{}: {v} vs seed {s}", l.joint);
            }
        }
        pos.push(dp);
        rot.push(dr);
        iterations.push(sol.iterations);
        attempts.push(sol.attempts);
    }
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let first_try = attempts.iter().filter(|&&a| a == 1).count();
    eprintln!(
        "IK round trip over {n} random poses (random seeds): position error max {:.3e} m mean \
         {:.3e} m; orientation error max {:.3e} rad mean {:.3e} rad; iterations mean {:.1} max {}; \
         solved from the seed itself {first_try}/{n}, attempts max {}",
        max(&pos),
        mean(&pos),
        max(&rot),
        mean(&rot),
        iterations.iter().sum::<usize>() as f64 / n as f64,
        iterations.iter().max().unwrap(),
        attempts.iter().max().unwrap(),
    );
    assert!(max(&pos) <= opts.position_tolerance && max(&rot) <= opts.orientation_tolerance);
}

#[test]
fn nearby_target_from_the_current_pose_converges_without_restarts() {
    let chain = fork_chain();
    let q = HOME_SEED;
    let here = chain.forward_kinematics(&q).unwrap();
    let target = Isometry3::from_parts(
        Translation3::from(here.translation.vector + Vector3::new(0.02, -0.03, -0.05)),
        UnitQuaternion::from_euler_angles(0.1, -0.05, 0.2) * here.rotation,
    );
    let sol = chain
        .inverse_kinematics(
            &target,
            &q,
            &IkOptions {
                restarts: 0,
                ..IkOptions::default()
            },
        )
        .unwrap();
    assert_eq!(sol.attempts, 1);
    // The nearby solution, not another branch.
    for (a, b) in sol.q.iter().zip(&q) {
        assert!((a - b).abs() < 0.6, "{:?} vs {q:?}", sol.q);
    }
}

#[test]
fn unreachable_target_is_an_error_with_the_best_residual() {
    let chain = fork_chain();
    // 2 m away: the arm reaches about 1 m.
    let target = Isometry3::translation(2.0, 0.0, 0.3);
    let err = chain
        .inverse_kinematics(&target, &HOME_SEED, &IkOptions::default())
        .unwrap_err();
    match &err {
        IkError::Unreachable {
            position_error,
            attempts,
            best_q,
            ..
        } => {
            // The best an arm of ~1 m can do is still ~1 m short.
            assert!(*position_error > 0.8 && *position_error < 1.5, "{err}");
            assert_eq!(*attempts, 1 + IkOptions::default().restarts);
            assert_within_limits(&chain, best_q);
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("unreachable") && text.contains(" m and "),
        "{text}"
    );
    eprintln!("{text}");
    // A reachable position with an orientation the wrist cannot take there is also refused:
    // the fork tip at the base's own origin, pointing up into the base.
    let inside = Isometry3::translation(0.0, 0.0, 0.05);
    assert!(matches!(
        chain.inverse_kinematics(&inside, &HOME_SEED, &IkOptions::default()),
        Err(IkError::Unreachable { .. })
    ));
}

#[test]
fn bad_input_is_an_error() {
    let chain = fork_chain();
    let target = chain.forward_kinematics(&HOME_SEED).unwrap();
    assert!(matches!(
        chain.inverse_kinematics(&target, &HOME_SEED[..5], &IkOptions::default()),
        Err(IkError::Model(ModelError::WrongLength { .. }))
    ));
    let mut nan = HOME_SEED;
    nan[1] = f64::NAN;
    assert!(matches!(
        chain.inverse_kinematics(&target, &nan, &IkOptions::default()),
        Err(IkError::Model(ModelError::NotFinite { .. }))
    ));
    let bad = Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert_eq!(
        chain.inverse_kinematics(&bad, &HOME_SEED, &IkOptions::default()),
        Err(IkError::InvalidTarget)
    );
    let opts = IkOptions {
        position_tolerance: 0.0,
        ..IkOptions::default()
    };
    assert!(matches!(
        chain.inverse_kinematics(&target, &HOME_SEED, &opts),
        Err(IkError::InvalidOptions(_))
    ));
}

#[test]
fn joint_limits_are_respected() {
    let chain = fork_chain();
    let opts = IkOptions::default();
    let mut rng = Rng(77);
    // Seeds far outside the limits of joints 2 and 3 are clamped, and every answer stays in.
    for _ in 0..40 {
        let target = chain
            .forward_kinematics(&random_q(&chain, &mut rng))
            .unwrap();
        let mut seed = random_q(&chain, &mut rng);
        seed[1] = if rng.next() < 0.5 { -1.0 } else { 7.0 };
        seed[2] = if rng.next() < 0.5 { 0.0 } else { 6.2 };
        let sol = chain.inverse_kinematics(&target, &seed, &opts).unwrap();
        assert_within_limits(&chain, &sol.q);
    }
    // A target whose nearest solution lies beyond joint 3's range: solved from a seed at the
    // limit, the answer must still be inside (another branch), or refused.
    let j3 = chain.joint_limits("j2n6s200_joint_3").unwrap().position;
    let PositionLimit::Range { min, .. } = j3 else {
        panic!("joint 3 should be limited")
    };
    let mut q_out = HOME_SEED;
    q_out[2] = min - 0.15;
    let target = chain.forward_kinematics(&q_out).unwrap();
    let mut seed = HOME_SEED;
    seed[2] = min;
    match chain.inverse_kinematics(&target, &seed, &opts) {
        Ok(sol) => {
            assert_within_limits(&chain, &sol.q);
            let reached = chain.forward_kinematics(&sol.q).unwrap();
            assert!((reached.translation.vector - target.translation.vector).norm() < 1e-3);
        }
        Err(IkError::Unreachable { best_q, .. }) => assert_within_limits(&chain, &best_q),
        Err(e) => panic!("{e}"),
    }
}

/// Distance of `p` from the segment a-b.
fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[test]
fn cartesian_path_of_a_straight_move_stays_on_the_line() {
    let chain = fork_chain();
    let start_q = HOME_SEED.to_vec();
    let start = chain.forward_kinematics(&start_q).unwrap();
    let opts = CartesianPathOptions::default();
    for direction in [
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, -1.0).normalize(),
    ] {
        let end = Isometry3::from_parts(
            Translation3::from(start.translation.vector + direction * 0.10),
            start.rotation,
        );
        let path = chain.cartesian_path(&start_q, &end, &opts).unwrap();
        assert_eq!(path[0], start_q);
        assert_eq!(path.len(), 21, "10 cm in 5 mm steps");
        let (a, b) = (
            Point3::from(start.translation.vector),
            Point3::from(end.translation.vector),
        );
        let mut worst: f64 = 0.0;
        let mut worst_rot: f64 = 0.0;
        let mut worst_jump: f64 = 0.0;
        for (k, q) in path.iter().enumerate() {
            assert_within_limits(&chain, q);
            let pose = chain.forward_kinematics(q).unwrap();
            worst = worst.max(distance_to_segment(&pose.translation.vector.into(), &a, &b));
            worst_rot = worst_rot.max(pose.rotation.angle_to(&start.rotation));
            if k > 0 {
                // Between waypoints the controller interpolates joints: check the midpoint.
                let mid: Vec<f64> = q
                    .iter()
                    .zip(&path[k - 1])
                    .map(|(x, y)| 0.5 * (x + y))
                    .collect();
                let mp = chain.forward_kinematics(&mid).unwrap();
                worst = worst.max(distance_to_segment(&mp.translation.vector.into(), &a, &b));
                for (x, y) in q.iter().zip(&path[k - 1]) {
                    worst_jump = worst_jump.max((x - y).abs());
                }
            }
        }
        let last = chain.forward_kinematics(path.last().unwrap()).unwrap();
        assert!((last.translation.vector - end.translation.vector).norm() < 1e-4);
        eprintln!(
            "10 cm along {:?}: {} waypoints, off the line by at most {:.3} mm (midpoints \
             included), orientation drift {:.2e} rad, largest joint step {:.4} rad",
            direction.as_slice(),
            path.len(),
            worst * 1e3,
            worst_rot,
            worst_jump
        );
        assert!(worst < 1e-3, "{worst} m off the line");
        assert!(worst_rot < 0.01);
    }
}

#[test]
fn cartesian_path_refuses_jumps_and_unreachable_ends() {
    let chain = fork_chain();
    let start_q = HOME_SEED.to_vec();
    let start = chain.forward_kinematics(&start_q).unwrap();
    // A joint limit per waypoint far below what a 5 mm step needs.
    let tight = CartesianPathOptions {
        max_joint_step: 1e-4,
        ..CartesianPathOptions::default()
    };
    let end = Isometry3::from_parts(
        Translation3::from(start.translation.vector + Vector3::new(0.0, 0.0, -0.1)),
        start.rotation,
    );
    assert!(matches!(
        chain.cartesian_path(&start_q, &end, &tight),
        Err(IkError::PathJump { step: 1, .. })
    ));
    // Out of reach: the path fails at the first waypoint beyond the arm's reach.
    let far = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.3), start.rotation);
    let err = chain
        .cartesian_path(&start_q, &far, &CartesianPathOptions::default())
        .unwrap_err();
    assert!(
        matches!(err, IkError::PathUnreachable { step, .. } if step > 1)
            || matches!(err, IkError::PathJump { .. }),
        "{err}"
    );
    // The start must be inside the limits.
    let mut outside = start_q.clone();
    outside[1] = 0.1;
    assert!(matches!(
        chain.cartesian_path(&outside, &end, &CartesianPathOptions::default()),
        Err(IkError::Model(ModelError::PositionOutOfLimits { .. }))
    ));
}
