//! The arm's kinematic model, read from its URDF (`urdf/jaco_forque.urdf`), free of DDS.
//!
//! - [`RobotModel`] loads a URDF with `urdf-rs` and knows its link tree.
//! - [`RobotModel::chain`] builds the serial [`Chain`] from a base link to a tip link, by name
//!   (e.g. `j2n6s200_link_base` -> `forkTip`, or -> `camera_color_optical_frame`).
//! - [`Chain::forward_kinematics`] / [`Chain::link_pose`]: the pose (`Isometry3<f64>`) of the tip
//!   or of any link of the chain in the base link's frame, at given joint angles.
//! - [`Chain::jacobian`]: the geometric Jacobian of the tip (for damped-least-squares IK).
//! - [`JointLimits`] with an explicit [`LimitPolicy`] (clamp or refuse) for commands.
//! - [`Chain::inverse_kinematics`]: damped-least-squares IK within the joint limits, with
//!   restarts; [`Chain::cartesian_path`]: joint waypoints along a straight line (and slerp).
//!
//! Joint values are given in the chain's joint order ([`Chain::joint_names`]), one per moving
//! (revolute or continuous) joint, radians; [`Chain::positions_from_named`] reorders a
//! `/joint_states`-style (names, values) pair. Bad input gives a [`ModelError`], never a panic.

mod error;
mod ik;
mod limits;

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};

pub use error::ModelError;
pub use ik::{CartesianPathOptions, IkError, IkOptions, IkSolution};
pub use limits::{JointLimits, LimitPolicy, PositionLimit};

/// A URDF's links and joints, checked to form a tree.
#[derive(Debug, Clone)]
pub struct RobotModel {
    robot: urdf_rs::Robot,
    links: HashSet<String>,
    /// child link -> index of the joint whose child it is.
    parent_joint: HashMap<String, usize>,
}

impl RobotModel {
    /// Reads and checks a URDF file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Urdf {
            source_name: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks a URDF document held in a string.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        Self::parse(text, "<string>")
    }

    fn parse(text: &str, source_name: &str) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Urdf {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        let mut links = HashSet::new();
        for link in &robot.links {
            if !links.insert(link.name.clone()) {
                return Err(ModelError::NotATree(format!(
                    "link {:?} is declared twice",
                    link.name
                )));
            }
        }
        let mut parent_joint = HashMap::new();
        let mut joint_names = HashSet::new();
        for (i, joint) in robot.joints.iter().enumerate() {
            if !joint_names.insert(joint.name.as_str()) {
                return Err(ModelError::NotATree(format!(
                    "joint {:?} is declared twice",
                    joint.name
                )));
            }
            for end in [&joint.parent.link, &joint.child.link] {
                if !links.contains(end) {
                    return Err(ModelError::NotATree(format!(
                        "joint {:?} names link {end:?}, which is not declared",
                        joint.name
                    )));
                }
            }
            if let Some(other) = parent_joint.insert(joint.child.link.clone(), i) {
                return Err(ModelError::NotATree(format!(
                    "link {:?} is the child of two joints, {:?} and {:?}",
                    joint.child.link, robot.joints[other].name, joint.name
                )));
            }
        }
        Ok(Self {
            robot,
            links,
            parent_joint,
        })
    }

    /// The robot's name in the URDF.
    pub fn name(&self) -> &str {
        &self.robot.name
    }

    /// Whether the URDF declares this link.
    pub fn has_link(&self, link: &str) -> bool {
        self.links.contains(link)
    }

    /// All link names, in the URDF's order.
    pub fn link_names(&self) -> Vec<&str> {
        self.robot.links.iter().map(|l| l.name.as_str()).collect()
    }

    /// The parent link of `link` (None for the root).
    pub fn parent_link(&self, link: &str) -> Result<Option<&str>, ModelError> {
        if !self.has_link(link) {
            return Err(ModelError::MissingLink(link.to_string()));
        }
        Ok(self
            .parent_joint
            .get(link)
            .map(|&j| self.robot.joints[j].parent.link.as_str()))
    }

    /// The underlying `urdf-rs` description (visuals, inertials, materials).
    pub fn urdf(&self) -> &urdf_rs::Robot {
        &self.robot
    }

    /// The serial chain from `base` down to `tip`. Every joint on the way must be revolute,
    /// continuous or fixed, and not a mimic joint.
    pub fn chain(&self, base: &str, tip: &str) -> Result<Chain, ModelError> {
        for link in [base, tip] {
            if !self.has_link(link) {
                return Err(ModelError::MissingLink(link.to_string()));
            }
        }
        let mut joint_ids = Vec::new();
        let mut current = tip;
        while current != base {
            let Some(&j) = self.parent_joint.get(current) else {
                return Err(ModelError::NotConnected {
                    base: base.to_string(),
                    tip: tip.to_string(),
                });
            };
            if joint_ids.len() > self.robot.joints.len() {
                return Err(ModelError::NotATree(format!(
                    "a cycle passes through {tip:?}"
                )));
            }
            joint_ids.push(j);
            current = self.robot.joints[j].parent.link.as_str();
        }
        joint_ids.reverse();

        let mut segments = Vec::with_capacity(joint_ids.len());
        let mut limits = Vec::new();
        for j in joint_ids {
            let joint = &self.robot.joints[j];
            let origin = pose_to_isometry(&joint.origin).ok_or_else(|| ModelError::BadJoint {
                joint: joint.name.clone(),
                what: "origin is not finite".to_string(),
            })?;
            let motion = match joint.joint_type {
                urdf_rs::JointType::Fixed => Motion::Fixed,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    if joint.mimic.is_some() {
                        return Err(ModelError::UnsupportedJoint {
                            joint: joint.name.clone(),
                            kind: "mimic".to_string(),
                        });
                    }
                    let axis = unit_axis(&joint.axis.xyz).ok_or_else(|| ModelError::BadJoint {
                        joint: joint.name.clone(),
                        what: format!("axis {:?} is zero or not finite", *joint.axis.xyz),
                    })?;
                    limits.push(joint_limits(joint)?);
                    Motion::Revolute {
                        axis,
                        index: limits.len() - 1,
                    }
                }
                ref other => {
                    return Err(ModelError::UnsupportedJoint {
                        joint: joint.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            segments.push(Segment {
                joint: joint.name.clone(),
                child: joint.child.link.clone(),
                origin,
                motion,
            });
        }
        Ok(Chain {
            base: base.to_string(),
            tip: tip.to_string(),
            segments,
            limits,
        })
    }
}

/// How a segment's joint moves.
#[derive(Debug, Clone)]
enum Motion {
    Fixed,
    /// Rotation about `axis` (in the joint frame) by joint value number `index`.
    Revolute {
        axis: Unit<Vector3<f64>>,
        index: usize,
    },
}

/// One joint of a chain and the link below it.
#[derive(Debug, Clone)]
struct Segment {
    joint: String,
    child: String,
    /// Parent link frame -> joint frame at zero joint value.
    origin: Isometry3<f64>,
    motion: Motion,
}

/// A serial chain of links from a base link to a tip link.
#[derive(Debug, Clone)]
pub struct Chain {
    base: String,
    tip: String,
    segments: Vec<Segment>,
    limits: Vec<JointLimits>,
}

impl Chain {
    /// The base link's name (the frame all poses are expressed in).
    pub fn base(&self) -> &str {
        &self.base
    }

    /// The tip link's name.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// Number of moving joints (= joint values expected).
    pub fn dof(&self) -> usize {
        self.limits.len()
    }

    /// Names of the moving joints, in the order joint values are given.
    pub fn joint_names(&self) -> Vec<&str> {
        self.limits.iter().map(|l| l.joint.as_str()).collect()
    }

    /// Names of the links from the base (first) to the tip (last).
    pub fn link_names(&self) -> Vec<&str> {
        std::iter::once(self.base.as_str())
            .chain(self.segments.iter().map(|s| s.child.as_str()))
            .collect()
    }

    /// Names of all joints of the chain, fixed ones included, from the base down.
    pub fn all_joint_names(&self) -> Vec<&str> {
        self.segments.iter().map(|s| s.joint.as_str()).collect()
    }

    /// The limits of the moving joints, in joint-value order.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// The index of a moving joint in the joint values.
    pub fn joint_index(&self, joint: &str) -> Result<usize, ModelError> {
        self.limits
            .iter()
            .position(|l| l.joint == joint)
            .ok_or_else(|| ModelError::MissingJoint(joint.to_string()))
    }

    /// The limits of one moving joint, by name.
    pub fn joint_limits(&self, joint: &str) -> Result<&JointLimits, ModelError> {
        Ok(&self.limits[self.joint_index(joint)?])
    }

    /// Reorders named values (e.g. a `sensor_msgs/JointState`'s `name` and `position`) into
    /// this chain's joint order. Extra names are ignored; a chain joint missing from `names`
    /// is an error.
    pub fn positions_from_named<S: AsRef<str>>(
        &self,
        names: &[S],
        values: &[f64],
    ) -> Result<Vec<f64>, ModelError> {
        if names.len() != values.len() {
            return Err(ModelError::WrongLength {
                expected: names.len(),
                got: values.len(),
            });
        }
        self.limits
            .iter()
            .map(|l| {
                names
                    .iter()
                    .position(|n| n.as_ref() == l.joint)
                    .map(|i| values[i])
                    .ok_or_else(|| ModelError::MissingJoint(l.joint.clone()))
            })
            .collect()
    }

    /// Checks a position command for every joint against its limits (see
    /// [`JointLimits::check_position`]) and returns the (possibly clamped) command.
    pub fn check_positions(&self, q: &[f64], policy: LimitPolicy) -> Result<Vec<f64>, ModelError> {
        self.check_len(q)?;
        self.limits
            .iter()
            .zip(q)
            .map(|(l, &v)| l.check_position(v, policy))
            .collect()
    }

    /// Checks a velocity command for every joint against its speed limit (see
    /// [`JointLimits::check_velocity`]) and returns the (possibly clamped) command.
    pub fn check_velocities(&self, v: &[f64], policy: LimitPolicy) -> Result<Vec<f64>, ModelError> {
        self.check_len(v)?;
        self.limits
            .iter()
            .zip(v)
            .map(|(l, &x)| l.check_velocity(x, policy))
            .collect()
    }

    /// The tip's pose in the base frame at joint values `q`.
    pub fn forward_kinematics(&self, q: &[f64]) -> Result<Isometry3<f64>, ModelError> {
        self.validate(q)?;
        Ok(self.walk(q, |_, _| {}))
    }

    /// The pose of any link of the chain (base included) in the base frame at `q`.
    pub fn link_pose(&self, link: &str, q: &[f64]) -> Result<Isometry3<f64>, ModelError> {
        self.validate(q)?;
        if link == self.base {
            return Ok(Isometry3::identity());
        }
        let mut found = None;
        self.walk(q, |seg, pose| {
            if found.is_none() && seg.child == link {
                found = Some(*pose);
            }
        });
        found.ok_or_else(|| ModelError::LinkNotInChain {
            link: link.to_string(),
            base: self.base.clone(),
            tip: self.tip.clone(),
        })
    }

    /// The poses of all links of the chain in the base frame at `q`, base first.
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<(String, Isometry3<f64>)>, ModelError> {
        self.validate(q)?;
        let mut poses = vec![(self.base.clone(), Isometry3::identity())];
        self.walk(q, |seg, pose| poses.push((seg.child.clone(), *pose)));
        Ok(poses)
    }

    /// The geometric Jacobian of the tip frame's origin at `q`, in the base frame: a 6 x dof
    /// matrix whose rows 0..3 give the tip's linear velocity and rows 3..6 its angular
    /// velocity per unit joint speed (`[v; w] = J * qdot`).
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>, ModelError> {
        self.validate(q)?;
        Ok(self.pose_and_jacobian(q).1)
    }

    /// The tip pose and its Jacobian at `q` (already validated) from one walk of the chain.
    pub(crate) fn pose_and_jacobian(&self, q: &[f64]) -> (Isometry3<f64>, Matrix6xX<f64>) {
        let mut pose = Isometry3::identity();
        let mut axes = Vec::with_capacity(self.dof());
        for seg in &self.segments {
            let joint_frame = pose * seg.origin;
            pose = match &seg.motion {
                Motion::Fixed => joint_frame,
                Motion::Revolute { axis, index } => {
                    let z = joint_frame.rotation * axis.into_inner();
                    axes.push((*index, z, joint_frame.translation.vector));
                    joint_frame * rotation(axis, q[*index])
                }
            };
        }
        let tip = pose.translation.vector;
        let mut jac = Matrix6xX::zeros(self.dof());
        for (index, z, p) in axes {
            let linear = z.cross(&(tip - p));
            jac.fixed_view_mut::<3, 1>(0, index).copy_from(&linear);
            jac.fixed_view_mut::<3, 1>(3, index).copy_from(&z);
        }
        (pose, jac)
    }

    /// Walks the chain at `q` (already validated), calling `visit` with each segment and the
    /// pose of its child link; returns the tip pose.
    fn walk(&self, q: &[f64], mut visit: impl FnMut(&Segment, &Isometry3<f64>)) -> Isometry3<f64> {
        let mut pose = Isometry3::identity();
        for seg in &self.segments {
            pose *= seg.origin;
            if let Motion::Revolute { axis, index } = &seg.motion {
                pose *= rotation(axis, q[*index]);
            }
            visit(seg, &pose);
        }
        pose
    }

    fn check_len(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.dof() {
            return Err(ModelError::WrongLength {
                expected: self.dof(),
                got: q.len(),
            });
        }
        Ok(())
    }

    fn validate(&self, q: &[f64]) -> Result<(), ModelError> {
        self.check_len(q)?;
        for (l, &v) in self.limits.iter().zip(q) {
            if !v.is_finite() {
                return Err(ModelError::NotFinite {
                    joint: l.joint.clone(),
                    what: "position",
                    value: v,
                });
            }
        }
        Ok(())
    }
}

fn rotation(axis: &Unit<Vector3<f64>>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(axis, angle),
    )
}

/// URDF origin (xyz, rpy = fixed-axis roll about x, then pitch about y, then yaw about z).
fn pose_to_isometry(pose: &urdf_rs::Pose) -> Option<Isometry3<f64>> {
    let [x, y, z] = *pose.xyz;
    let [r, p, w] = *pose.rpy;
    if ![x, y, z, r, p, w].iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, w),
    ))
}

fn unit_axis(xyz: &urdf_rs::Vec3) -> Option<Unit<Vector3<f64>>> {
    let v = Vector3::new(xyz[0], xyz[1], xyz[2]);
    let norm = v.norm();
    (norm.is_finite() && norm > 1e-9).then(|| Unit::new_normalize(v))
}

fn joint_limits(joint: &urdf_rs::Joint) -> Result<JointLimits, ModelError> {
    let limit = &joint.limit;
    let position = match joint.joint_type {
        urdf_rs::JointType::Continuous => PositionLimit::Continuous,
        _ => {
            let (lower, upper) = (limit.lower, limit.upper);
            if lower.is_nan() || upper.is_nan() || lower > upper {
                return Err(ModelError::InvalidLimits {
                    joint: joint.name.clone(),
                    lower,
                    upper,
                });
            }
            PositionLimit::Range {
                min: lower,
                max: upper,
            }
        }
    };
    let positive_or_inf = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v
        } else {
            f64::INFINITY
        }
    };
    Ok(JointLimits {
        joint: joint.name.clone(),
        position,
        max_velocity: positive_or_inf(limit.velocity),
        max_effort: positive_or_inf(limit.effort),
    })
}
