//! Moving an item's pose from the camera's optical frame to the robot base frame, through the
//! URDF chain at the joint state the camera frame was taken at.
//!
//! The chain is `j2n6s200_link_base` -> `camera_color_optical_frame` of
//! `urdf/jaco_forque.urdf` ([`DEFAULT_BASE_FRAME`], [`DEFAULT_CAMERA_FRAME`]): the six arm
//! joints, the hand, the ADA eye-in-hand calibration to `camera_link` and the REP-103
//! body -> optical turn. `FoodItem.pose` is in that optical frame (z forward, x right, y
//! down), with x along the skewering axis and z along the table normal.
//!
//! The camera moves with the arm, so the pose must use the joint angles at the image's
//! stamp, not the latest ones: [`JointStateHistory`] keeps recent joint states and
//! interpolates them at a stamp.

use std::collections::VecDeque;

use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::geometry_msgs::{Point, Pose, Quaternion};
use feeding_robot_model::{Chain, ModelError, RobotModel};
use nalgebra::{Isometry3, Quaternion as NQuaternion, Translation3, UnitQuaternion};

/// The robot base link (the frame of `AcquisitionTarget.food_pose`).
pub const DEFAULT_BASE_FRAME: &str = "j2n6s200_link_base";
/// The colour camera's optical frame (the frame of `FoodItem.pose`).
pub const DEFAULT_CAMERA_FRAME: &str = "camera_color_optical_frame";

/// Why a pose cannot be moved between frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The URDF chain is missing or the joint values are unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The pose has a NaN or infinite component.
    #[error("pose is not finite")]
    NotFinite,
    /// The pose's quaternion has (nearly) zero length.
    #[error("pose orientation is not a rotation (quaternion of length {0})")]
    BadQuaternion(f64),
    /// No joint state is known at the stamp asked for.
    #[error(
        "no joint state at {stamp_ns} ns: history covers {first_ns}..{last_ns} ns \
         (tolerance {tolerance_ns} ns)"
    )]
    NoJointState {
        /// The stamp asked for.
        stamp_ns: i64,
        /// Oldest stamp kept (0 when empty).
        first_ns: i64,
        /// Newest stamp kept (0 when empty).
        last_ns: i64,
        /// How far outside the span a stamp may be.
        tolerance_ns: i64,
    },
}

/// `geometry_msgs/Pose` -> isometry (the quaternion is normalised).
pub fn pose_to_isometry(pose: &Pose) -> Result<Isometry3<f64>, FrameError> {
    let p = &pose.position;
    let o = &pose.orientation;
    if ![p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(FrameError::NotFinite);
    }
    let q = NQuaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if norm < 1e-6 {
        return Err(FrameError::BadQuaternion(norm));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// Isometry -> `geometry_msgs/Pose`.
pub fn isometry_to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The camera's place on the arm: the chain from the base to the camera's optical frame.
#[derive(Debug, Clone)]
pub struct CameraToBase {
    chain: Chain,
}

impl CameraToBase {
    /// The chain `base` -> `camera_frame` of `model`.
    pub fn new(model: &RobotModel, base: &str, camera_frame: &str) -> Result<Self, FrameError> {
        Ok(Self {
            chain: model.chain(base, camera_frame)?,
        })
    }

    /// The chain [`DEFAULT_BASE_FRAME`] -> [`DEFAULT_CAMERA_FRAME`].
    pub fn with_default_frames(model: &RobotModel) -> Result<Self, FrameError> {
        Self::new(model, DEFAULT_BASE_FRAME, DEFAULT_CAMERA_FRAME)
    }

    /// The underlying chain (joint names and order for [`Self::camera_pose`]).
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The base frame's name.
    pub fn base_frame(&self) -> &str {
        self.chain.base()
    }

    /// The camera frame's name.
    pub fn camera_frame(&self) -> &str {
        self.chain.tip()
    }

    /// The camera optical frame's pose in the base frame at joint values `q` (chain order).
    pub fn camera_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, FrameError> {
        Ok(self.chain.forward_kinematics(q)?)
    }

    /// A pose given in the camera optical frame, in the base frame at joint values `q`.
    pub fn to_base(&self, pose_in_camera: &Pose, q: &[f64]) -> Result<Isometry3<f64>, FrameError> {
        Ok(self.camera_pose(q)? * pose_to_isometry(pose_in_camera)?)
    }

    /// As [`Self::to_base`], with the joint state given by name (`sensor_msgs/JointState`'s
    /// `name` and `position`; other joints are ignored).
    pub fn to_base_named<S: AsRef<str>>(
        &self,
        pose_in_camera: &Pose,
        names: &[S],
        positions: &[f64],
    ) -> Result<Isometry3<f64>, FrameError> {
        let q = self.chain.positions_from_named(names, positions)?;
        self.to_base(pose_in_camera, &q)
    }
}

/// Recent joint states (in one chain's joint order), to look up the arm's configuration at a
/// camera frame's stamp. Between two samples the joints are interpolated linearly; a stamp
/// up to `tolerance` beyond the newest (or before the oldest) sample takes that sample.
#[derive(Debug, Clone)]
pub struct JointStateHistory {
    samples: VecDeque<(i64, Vec<f64>)>,
    capacity: usize,
    tolerance_ns: i64,
}

impl JointStateHistory {
    /// Keeps up to `capacity` samples (at least 2); `tolerance_s` as above.
    pub fn new(capacity: usize, tolerance_s: f64) -> Self {
        let tolerance_ns = if tolerance_s.is_finite() && tolerance_s > 0.0 {
            (tolerance_s * 1e9) as i64
        } else {
            0
        };
        Self {
            samples: VecDeque::with_capacity(capacity.max(2)),
            capacity: capacity.max(2),
            tolerance_ns,
        }
    }

    /// Adds a sample. Samples older than the newest one are inserted in order; one with the
    /// same stamp as a kept one replaces it. Non-finite values are refused.
    pub fn push(&mut self, stamp: Time, q: Vec<f64>) -> Result<(), FrameError> {
        if !q.iter().all(|v| v.is_finite()) {
            return Err(FrameError::NotFinite);
        }
        let t = stamp.to_nanos();
        let at = self.samples.partition_point(|(s, _)| *s < t);
        if self.samples.get(at).is_some_and(|(s, _)| *s == t) {
            self.samples[at].1 = q;
        } else {
            self.samples.insert(at, (t, q));
        }
        while self.samples.len() > self.capacity {
            self.samples.pop_front();
        }
        Ok(())
    }

    /// Number of samples kept.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is kept.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<(Time, &[f64])> {
        self.samples
            .back()
            .map(|(t, q)| (Time::from_nanos(*t), q.as_slice()))
    }

    /// The joint values at `stamp`.
    pub fn at(&self, stamp: Time) -> Result<Vec<f64>, FrameError> {
        let t = stamp.to_nanos();
        let missing = || FrameError::NoJointState {
            stamp_ns: t,
            first_ns: self.samples.front().map_or(0, |s| s.0),
            last_ns: self.samples.back().map_or(0, |s| s.0),
            tolerance_ns: self.tolerance_ns,
        };
        let (Some(first), Some(last)) = (self.samples.front(), self.samples.back()) else {
            return Err(missing());
        };
        if t <= first.0 {
            return if first.0 - t <= self.tolerance_ns {
                Ok(first.1.clone())
            } else {
                Err(missing())
            };
        }
        if t >= last.0 {
            return if t - last.0 <= self.tolerance_ns {
                Ok(last.1.clone())
            } else {
                Err(missing())
            };
        }
        let i = self.samples.partition_point(|(s, _)| *s <= t);
        let (t0, q0) = &self.samples[i - 1];
        let (t1, q1) = &self.samples[i];
        if q0.len() != q1.len() {
            return Err(FrameError::Model(ModelError::WrongLength {
                expected: q0.len(),
                got: q1.len(),
            }));
        }
        let f = (t - t0) as f64 / (t1 - t0) as f64;
        Ok(q0.iter().zip(q1).map(|(a, b)| a + (b - a) * f).collect())
    }
}
