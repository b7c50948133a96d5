//! Joint limits (position range or continuous, speed, effort) and what to do with a command
//! that breaks them: clamp it or refuse it, chosen explicitly by the caller.

use crate::ModelError;

/// What a limit check does with a value outside the limits. NaN and infinite values are
/// always refused, whatever the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitPolicy {
    /// Bring the value back to the nearest limit.
    Clamp,
    /// Refuse the value with [`ModelError::PositionOutOfLimits`] or
    /// [`ModelError::VelocityOutOfLimits`].
    Error,
}

/// A joint's position range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionLimit {
    /// No position limit (URDF `continuous`).
    Continuous,
    /// `min <= q <= max`, radians.
    Range {
        /// Lower limit, rad.
        min: f64,
        /// Upper limit, rad.
        max: f64,
    },
}

/// The limits of one moving joint, as the URDF gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// The joint's name.
    pub joint: String,
    /// Position range, or continuous.
    pub position: PositionLimit,
    /// Largest speed, rad/s (`f64::INFINITY` when the URDF gives none, i.e. 0 or missing).
    pub max_velocity: f64,
    /// Largest effort, N m (`f64::INFINITY` when the URDF gives none).
    pub max_effort: f64,
}

impl JointLimits {
    /// Whether `q` (rad) is inside the position range (always true for a continuous joint;
    /// false for NaN).
    pub fn contains(&self, q: f64) -> bool {
        match self.position {
            PositionLimit::Continuous => q.is_finite(),
            PositionLimit::Range { min, max } => q >= min && q <= max,
        }
    }

    /// Checks a position command: returns it unchanged when inside the range, clamped or
    /// refused otherwise according to `policy`. NaN or infinite: always refused.
    pub fn check_position(&self, q: f64, policy: LimitPolicy) -> Result<f64, ModelError> {
        if !q.is_finite() {
            return Err(ModelError::NotFinite {
                joint: self.joint.clone(),
                what: "position",
                value: q,
            });
        }
        match self.position {
            PositionLimit::Continuous => Ok(q),
            PositionLimit::Range { min, max } if q >= min && q <= max => Ok(q),
            PositionLimit::Range { min, max } => match policy {
                LimitPolicy::Clamp => Ok(q.clamp(min, max)),
                LimitPolicy::Error => Err(ModelError::PositionOutOfLimits {
                    joint: self.joint.clone(),
                    value: q,
                    min,
                    max,
                }),
            },
        }
    }

    /// Checks a velocity command (rad/s) against `±max_velocity`, clamping or refusing it
    /// according to `policy`. NaN or infinite: always refused.
    pub fn check_velocity(&self, v: f64, policy: LimitPolicy) -> Result<f64, ModelError> {
        if !v.is_finite() {
            return Err(ModelError::NotFinite {
                joint: self.joint.clone(),
                what: "velocity",
                value: v,
            });
        }
        let limit = self.max_velocity;
        if v.abs() <= limit {
            return Ok(v);
        }
        match policy {
            LimitPolicy::Clamp => Ok(v.clamp(-limit, limit)),
            LimitPolicy::Error => Err(ModelError::VelocityOutOfLimits {
                joint: self.joint.clone(),
                value: v,
                limit,
            }),
        }
    }
}
