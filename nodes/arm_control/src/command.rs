//! The one gate between arm_control's planning and the arm: every trajectory the node
//! sends is a [`Command`], and a `Command` can only be made by a [`CommandGate`], from the
//! URDF's limits and the workspace box. The command sink takes nothing else, so "checked"
//! is a fact of the type, not a convention.
//!
//! What the gate does, per kind of command:
//! - a move ([`CommandGate::check`]): the trajectory as it is, or an error, never altered.
//!   Joint names are the chain's, the header stamp 0 (start now), at least one point,
//!   `time_from_start` above zero and strictly increasing, every position and velocity
//!   finite and within the URDF limits (the error policy: a limit is never clamped here);
//!   with [`Reach::InWorkspace`] also every point's fork tip inside the workspace box.
//! - a hold ([`CommandGate::hold`]): one point at the given joint values, **clamped** into
//!   the position limits (a stop must be possible from just past a limit, where the arm may
//!   have coasted), zero velocity; non-finite values are an error (there is no hold to make
//!   from them: the caller keeps the last command, and the safety monitor stops the goal).

use feeding_msgs::trajectory_msgs::JointTrajectory;
use feeding_robot_model::{Chain, ModelError};

use crate::controller::WorkspaceBounds;
use crate::trajectory::{check_trajectory, hold, TrajectoryError};

/// Why the gate refused a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GateError {
    /// The trajectory breaks a rule of the controller or a URDF limit.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A point's fork tip is outside the workspace box.
    #[error("point {point}: the fork tip ({x:.3}, {y:.3}, {z:.3}) m is outside the workspace {bounds:?}")]
    Workspace {
        /// Index of the first point outside.
        point: usize,
        /// Tip position in the base frame, m.
        x: f64,
        /// Tip position in the base frame, m.
        y: f64,
        /// Tip position in the base frame, m.
        z: f64,
        /// The box.
        bounds: WorkspaceBounds,
    },
    /// Forward kinematics failed on a point.
    #[error("point {point}: {source}")]
    Kinematics {
        /// Index of the point.
        point: usize,
        /// The model's error.
        source: ModelError,
    },
}

/// Where a move's fork tip may go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reach {
    /// Every point inside the workspace box (the Cartesian moves near the food: approach,
    /// skewer, lift, back away).
    InWorkspace,
    /// Anywhere the joint limits allow (joint-space moves between poses the arm was at or
    /// the plan checked: above the food, back to where the goal started).
    Anywhere,
}

/// A trajectory that passed the gate; the only thing [`crate::command_sink`] sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// A checked move.
    Move(Checked),
    /// A stop: one point, zero velocity.
    Hold(Checked),
}

/// A trajectory the gate made or checked (its field is private: no other module can
/// make one). Outside this module, this does not compile:
///
/// ```compile_fail
/// use feeding_arm_control::command::{Checked, Command};
/// let unchecked = feeding_msgs::trajectory_msgs::JointTrajectory::default();
/// let _ = Command::Move(Checked(unchecked));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Checked(JointTrajectory);

impl Command {
    /// The trajectory to send.
    pub fn trajectory(&self) -> &JointTrajectory {
        match self {
            Self::Move(c) | Self::Hold(c) => &c.0,
        }
    }

    /// The trajectory, for the wire.
    pub fn into_trajectory(self) -> JointTrajectory {
        match self {
            Self::Move(c) | Self::Hold(c) => c.0,
        }
    }

    /// Whether this is a stop.
    pub fn is_hold(&self) -> bool {
        matches!(self, Self::Hold(_))
    }
}

/// Checks commands against the URDF's limits and the workspace box.
#[derive(Debug, Clone)]
pub struct CommandGate {
    chain: Chain,
    workspace: WorkspaceBounds,
}

impl CommandGate {
    /// The gate of `chain` (the URDF's joints and limits) and `workspace` (base frame).
    pub fn new(chain: Chain, workspace: WorkspaceBounds) -> Self {
        Self { chain, workspace }
    }

    /// A move, checked as it is (see the module doc); `reach` says whether its tip must
    /// stay in the workspace box.
    pub fn check(&self, traj: JointTrajectory, reach: Reach) -> Result<Command, GateError> {
        check_trajectory(&self.chain, &traj)?;
        if reach == Reach::InWorkspace {
            for (k, p) in traj.points.iter().enumerate() {
                let tip = self
                    .chain
                    .forward_kinematics(&p.positions)
                    .map_err(|source| GateError::Kinematics { point: k, source })?
                    .translation
                    .vector;
                if !self.workspace.contains(&tip) {
                    return Err(GateError::Workspace {
                        point: k,
                        x: tip.x,
                        y: tip.y,
                        z: tip.z,
                        bounds: self.workspace,
                    });
                }
            }
        }
        Ok(Command::Move(Checked(traj)))
    }

    /// The stop at `q`: one point, clamped into the position limits, reached `hold_s` after
    /// receipt (at least 1 ms), zero velocity. Error when `q` is not finite or of the
    /// wrong length.
    pub fn hold(&self, q: &[f64], hold_s: f64) -> Result<Command, GateError> {
        let traj = hold(&self.chain, q, hold_s)?;
        check_trajectory(&self.chain, &traj)?;
        Ok(Command::Hold(Checked(traj)))
    }

    /// The chain the gate checks against.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feeding_msgs::builtin_interfaces::Duration;
    use feeding_msgs::trajectory_msgs::JointTrajectoryPoint;

    fn gate() -> CommandGate {
        let urdf = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../urdf/jaco_forque.urdf"
        ))
        .expect("the repository's URDF");
        let chain = feeding_robot_model::RobotModel::from_urdf_str(&urdf)
            .and_then(|m| m.chain("j2n6s200_link_base", "forkTip"))
            .expect("chain");
        CommandGate::new(chain, WorkspaceBounds::default())
    }

    fn one_point(g: &CommandGate, q: Vec<f64>, v: Vec<f64>) -> JointTrajectory {
        JointTrajectory {
            joint_names: g
                .chain()
                .joint_names()
                .iter()
                .map(|s| s.to_string())
                .collect(),
            points: vec![JointTrajectoryPoint {
                positions: q,
                velocities: v,
                time_from_start: Duration::from_secs_f64(0.5),
                ..JointTrajectoryPoint::default()
            }],
            ..JointTrajectory::default()
        }
    }

    /// A pose of the arm with the fork over the plate (inside the workspace box).
    fn over_plate(g: &CommandGate) -> Vec<f64> {
        let target = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(0.45, 0.0, 0.25),
            nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        let seed = [0.0, 3.0, 1.5, -2.0, 1.4, 0.0];
        g.chain()
            .inverse_kinematics(&target, &seed, &Default::default())
            .expect("IK over the plate")
            .q
    }

    #[test]
    fn a_move_within_the_limits_and_the_box_passes_unchanged() {
        let g = gate();
        let q = over_plate(&g);
        let t = one_point(&g, q.clone(), vec![0.0; 6]);
        let c = g.check(t.clone(), Reach::InWorkspace).unwrap();
        assert!(!c.is_hold());
        assert_eq!(c.trajectory(), &t);
    }

    #[test]
    fn an_out_of_limit_or_non_finite_move_is_refused() {
        let g = gate();
        let q = over_plate(&g);
        // Joint 2 of the JACO is limited (about 0.82..5.46 rad): 7 rad is past it.
        let mut past = q.clone();
        past[1] = 7.0;
        assert!(matches!(
            g.check(one_point(&g, past, vec![]), Reach::Anywhere),
            Err(GateError::Trajectory(_))
        ));
        let mut nan = q.clone();
        nan[3] = f64::NAN;
        assert!(g
            .check(one_point(&g, nan, vec![]), Reach::Anywhere)
            .is_err());
        let mut fast = vec![0.0; 6];
        fast[0] = 100.0;
        assert!(g
            .check(one_point(&g, q.clone(), fast), Reach::Anywhere)
            .is_err());
        let mut inf_v = vec![0.0; 6];
        inf_v[5] = f64::INFINITY;
        assert!(g.check(one_point(&g, q, inf_v), Reach::Anywhere).is_err());
    }

    #[test]
    fn a_move_leaving_the_workspace_is_refused_only_where_the_box_applies() {
        let g = gate();
        // Over the plate, the base turned half a turn: the fork is behind the robot.
        let mut q = over_plate(&g);
        q[0] += std::f64::consts::PI;
        let t = one_point(&g, q, vec![]);
        assert!(matches!(
            g.check(t.clone(), Reach::InWorkspace),
            Err(GateError::Workspace { point: 0, .. })
        ));
        assert!(g.check(t, Reach::Anywhere).is_ok());
    }

    /// The sink's only way in is a [`Command`], and the only trajectory literals of the
    /// node are in trajectory.rs, whose results the gate checks: a new path that built a
    /// trajectory and sent it around the gate would have to add one elsewhere.
    #[test]
    fn no_path_builds_a_trajectory_for_the_sink_without_the_gate() {
        let src = concat!(env!("CARGO_MANIFEST_DIR"), "/src");
        let sink = std::fs::read_to_string(format!("{src}/command_sink.rs")).unwrap();
        assert!(
            sink.contains("pub fn send(&mut self, cmd: Command,"),
            "CommandSink::send must take a gated Command"
        );
        for entry in std::fs::read_dir(src).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name == "trajectory.rs" || name == "command.rs" || !name.ends_with(".rs") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            for (k, line) in text.lines().enumerate() {
                assert!(
                    !line.contains("JointTrajectory {") && !line.contains("trajectory::hold("),
                    "{name}:{}: a trajectory built outside the gate: {line}",
                    k + 1
                );
            }
        }
    }

    #[test]
    fn a_hold_is_clamped_into_the_limits_but_never_made_of_non_finite_values() {
        let g = gate();
        let mut q = over_plate(&g);
        q[1] = 7.0;
        let h = g.hold(&q, 0.05).unwrap();
        assert!(h.is_hold());
        let p = &h.trajectory().points;
        assert_eq!(p.len(), 1);
        assert!(p[0].positions[1] < 7.0, "{:?}", p[0].positions);
        assert!(p[0].velocities.iter().all(|v| *v == 0.0));
        q[1] = f64::NAN;
        assert!(g.hold(&q, 0.05).is_err());
        assert!(g.hold(&q[..3], 0.05).is_err());
    }
}
