//! Joint trajectories as the ros2_control joint trajectory controller takes them
//! (DESIGN.md §2): header stamp 0 (start now), `time_from_start` strictly increasing and
//! above zero, never an empty points list (an empty trajectory does not stop the arm), every
//! point within the URDF's position and speed limits.
//!
//! - [`timed_path`]: times a path of joint waypoints with a trapezoidal rate profile, so
//!   that the fork tip moves no faster than a Cartesian speed and every joint no faster
//!   than a fraction of its URDF speed limit; velocities by central differences, zero at
//!   the end.
//! - `hold`: the stop command, one point at the given joint values (made only through
//!   [`crate::command::CommandGate::hold`]).
//! - [`check_trajectory`]: everything above, checked on a finished command.

use feeding_msgs::builtin_interfaces::Duration;
use feeding_msgs::std_msgs::Header;
use feeding_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use feeding_robot_model::{Chain, LimitPolicy, ModelError, PositionLimit};

/// How a path is timed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Largest fork tip speed, m/s.
    pub tip_speed_m_s: f64,
    /// Time to reach full rate from rest (and to stop), s.
    pub ramp_s: f64,
    /// Largest joint speed as a fraction of the URDF limit (0..1].
    pub joint_speed_fraction: f64,
}

/// Why a trajectory cannot be built or sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// Fewer than two waypoints, or waypoints of the wrong length.
    #[error("bad path: {0}")]
    BadPath(String),
    /// Timing settings out of range.
    #[error("bad timing: {0}")]
    BadTiming(String),
    /// A point breaks a joint limit (with `LimitPolicy::Error`), or is not finite.
    #[error(transparent)]
    Limits(#[from] ModelError),
    /// A finished command breaks a rule of the controller.
    #[error("invalid command: {0}")]
    Invalid(String),
}

/// The trajectory header: stamp 0 = start now.
fn header() -> Header {
    Header::default()
}

/// Signed difference `b - a` for a joint: wrapped into (-pi, pi] for continuous joints.
pub fn joint_delta(limit: &PositionLimit, a: f64, b: f64) -> f64 {
    match limit {
        PositionLimit::Continuous => {
            let d = (b - a).rem_euclid(std::f64::consts::TAU);
            if d > std::f64::consts::PI {
                d - std::f64::consts::TAU
            } else {
                d
            }
        }
        PositionLimit::Range { .. } => b - a,
    }
}

/// A one-point trajectory holding `q` (clamped into the position limits), reached
/// `hold_s` after receipt, zero velocity: how the arm is stopped.
pub(crate) fn hold(
    chain: &Chain,
    q: &[f64],
    hold_s: f64,
) -> Result<JointTrajectory, TrajectoryError> {
    let q = chain.check_positions(q, LimitPolicy::Clamp)?;
    let names = chain.joint_names().iter().map(|s| s.to_string()).collect();
    Ok(JointTrajectory {
        header: header(),
        joint_names: names,
        points: vec![JointTrajectoryPoint {
            velocities: vec![0.0; q.len()],
            positions: q,
            accelerations: Vec::new(),
            effort: Vec::new(),
            time_from_start: Duration::from_secs_f64(hold_s.max(1e-3)),
        }],
    })
}

/// Times `path` (joint waypoints, the first being where the arm is now) and returns the
/// command (the first waypoint is not sent: the controller starts from the arm's state)
/// with its duration in seconds. Positions and velocities are checked with `policy`.
pub fn timed_path(
    chain: &Chain,
    path: &[Vec<f64>],
    timing: &Timing,
    policy: LimitPolicy,
) -> Result<(JointTrajectory, f64), TrajectoryError> {
    if path.len() < 2 {
        return Err(TrajectoryError::BadPath(format!(
            "{} waypoints (need the start and at least one more)",
            path.len()
        )));
    }
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !ok(timing.tip_speed_m_s)
        || !ok(timing.ramp_s)
        || !ok(timing.joint_speed_fraction)
        || timing.joint_speed_fraction > 1.0
    {
        return Err(TrajectoryError::BadTiming(format!("{timing:?}")));
    }
    let limits = chain.limits();
    let mut tips = Vec::with_capacity(path.len());
    for q in path {
        if q.len() != chain.dof() {
            return Err(TrajectoryError::BadPath(format!(
                "waypoint of {} values for {} joints",
                q.len(),
                chain.dof()
            )));
        }
        tips.push(chain.forward_kinematics(q)?.translation.vector);
    }
    // Each segment's duration at full rate: the tip speed or the slowest joint.
    let full: Vec<f64> = (1..path.len())
        .map(|k| {
            let cart = (tips[k] - tips[k - 1]).norm() / timing.tip_speed_m_s;
            let joint = limits
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    joint_delta(&l.position, path[k - 1][i], path[k][i]).abs()
                        / (l.max_velocity * timing.joint_speed_fraction)
                })
                .fold(0.0, f64::max);
            cart.max(joint)
        })
        .collect();
    let total: f64 = full.iter().sum();
    // Trapezoidal rate r(u) in (0, 1] along the path, u in full-rate seconds.
    let accel = 1.0 / timing.ramp_s;
    let mut t = 0.0;
    let mut u = 0.0;
    let mut times = Vec::with_capacity(full.len());
    for &d in &full {
        let mid = u + d / 2.0;
        let r = (2.0 * accel * mid)
            .sqrt()
            .min((2.0 * accel * (total - mid).max(0.0)).sqrt())
            .clamp(0.1, 1.0);
        t += (d / r).max(1e-3);
        u += d;
        times.push(t);
    }
    let n = path.len();
    let mut points = Vec::with_capacity(n - 1);
    for k in 1..n {
        let positions = chain.check_positions(&path[k], policy)?;
        let velocities: Vec<f64> = if k + 1 < n {
            let t_prev = if k >= 2 { times[k - 2] } else { 0.0 };
            let dt = times[k] - t_prev;
            limits
                .iter()
                .enumerate()
                .map(|(i, l)| joint_delta(&l.position, path[k - 1][i], path[k + 1][i]) / dt)
                .collect()
        } else {
            vec![0.0; chain.dof()]
        };
        let velocities = chain.check_velocities(&velocities, policy)?;
        points.push(JointTrajectoryPoint {
            positions,
            velocities,
            accelerations: Vec::new(),
            effort: Vec::new(),
            time_from_start: Duration::from_secs_f64(times[k - 1]),
        });
    }
    let traj = JointTrajectory {
        header: header(),
        joint_names: chain.joint_names().iter().map(|s| s.to_string()).collect(),
        points,
    };
    check_trajectory(chain, &traj)?;
    Ok((traj, t))
}

/// Checks a command before it is sent: joint names are the chain's, at least one point,
/// `time_from_start` above zero and strictly increasing, every position and velocity finite
/// and within the URDF's limits (velocities may be empty).
pub fn check_trajectory(chain: &Chain, traj: &JointTrajectory) -> Result<(), TrajectoryError> {
    let bad = |m: String| Err(TrajectoryError::Invalid(m));
    let names = chain.joint_names();
    if traj.joint_names.len() != names.len()
        || traj.joint_names.iter().zip(&names).any(|(a, b)| a != b)
    {
        return bad(format!("joint names {:?}", traj.joint_names));
    }
    if traj.header.stamp.to_nanos() != 0 {
        return bad("header stamp is not 0 (start now)".to_string());
    }
    if traj.points.is_empty() {
        return bad("no points (an empty trajectory does not stop the arm)".to_string());
    }
    let mut last = 0.0;
    for (k, p) in traj.points.iter().enumerate() {
        let t = p.time_from_start.as_secs_f64();
        if !t.is_finite() || t <= last {
            return bad(format!("point {k}: time {t} s not after {last} s"));
        }
        last = t;
        if p.positions.len() != names.len() {
            return bad(format!("point {k}: {} positions", p.positions.len()));
        }
        chain.check_positions(&p.positions, LimitPolicy::Error)?;
        if !p.velocities.is_empty() {
            if p.velocities.len() != names.len() {
                return bad(format!("point {k}: {} velocities", p.velocities.len()));
            }
            chain.check_velocities(&p.velocities, LimitPolicy::Error)?;
        }
    }
    Ok(())
}
