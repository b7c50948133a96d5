//! Inverse kinematics on the chain's own forward kinematics and Jacobian (nalgebra only), and
//! Cartesian paths built from it.
//!
//! [`Chain::inverse_kinematics`] is damped least squares with Levenberg-Marquardt damping:
//! each iteration takes `dq = Jᵀ (J Jᵀ + λ I)⁻¹ e` on the weighted 6-D pose error `e`
//! (position in metres, orientation as a rotation vector times
//! [`IkOptions::orientation_weight`]), keeps the step when it lowers the error (and lowers
//! `λ`), refuses it and raises `λ` otherwise. Joint limits are respected at every iteration:
//! the new values are clamped into their ranges, and a joint resting on a bound whose step
//! points outward is dropped from that step (its Jacobian column is zeroed and the step
//! recomputed), so the others take up the motion. Continuous joints are unbounded; in the
//! answer they are brought to within pi of the caller's seed (the same pose, no needless
//! turns). Each attempt stops at the tolerances or the iteration cap or when the damping
//! grows past any use (a local minimum, often at a limit); the next attempt restarts from a
//! pseudo-random seed (deterministic, from [`IkOptions::rng_seed`]). The caller's seed is
//! always tried first, so a target near the current pose gets the nearby solution.
//!
//! A 6-joint arm on a 6-D target has no null space, so there is no secondary "pull to
//! mid-range" objective: a solution is exact or it is not one.
//!
//! [`Chain::cartesian_path`] interpolates the tip pose on a straight line (and slerp for the
//! orientation) in steps no longer than given, solves each waypoint from the previous one
//! without restarts, and refuses a path on which any joint moves more than a limit between
//! two waypoints (a branch flip or a singularity on the way).

use nalgebra::{Isometry3, Matrix6, Matrix6xX, Vector3, Vector6};

use crate::{Chain, ModelError, PositionLimit};

/// Settings of [`Chain::inverse_kinematics`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Largest tip position error of a solution, m.
    pub position_tolerance: f64,
    /// Largest tip orientation error of a solution (angle of the rotation between them), rad.
    pub orientation_tolerance: f64,
    /// Iteration cap of one attempt.
    pub max_iterations: usize,
    /// Attempts from pseudo-random seeds after the caller's seed fails (0: the seed only).
    pub restarts: usize,
    /// Starting damping `λ` (m²) of `J Jᵀ + λ I`.
    pub initial_damping: f64,
    /// Largest change of any joint in one iteration, rad (longer steps are scaled down).
    pub max_joint_step: f64,
    /// Metres per radian: how the orientation error weighs against the position error in
    /// the least-squares step (0.1: 1 mrad counts as 0.1 mm). Convergence is judged on the
    /// two tolerances separately, whatever this weight.
    pub orientation_weight: f64,
    /// Seed of the pseudo-random restart seeds (same seed, same answers).
    pub rng_seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            max_iterations: 150,
            restarts: 40,
            initial_damping: 1e-3,
            max_joint_step: 0.4,
            orientation_weight: 0.1,
            rng_seed: 0x5eed_1c0d_e000_0001,
        }
    }
}

impl IkOptions {
    fn check(&self) -> Result<(), IkError> {
        let positive = [
            ("position_tolerance", self.position_tolerance),
            ("orientation_tolerance", self.orientation_tolerance),
            ("initial_damping", self.initial_damping),
            ("max_joint_step", self.max_joint_step),
            ("orientation_weight", self.orientation_weight),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(IkError::InvalidOptions(format!(
                    "{name} must be positive and finite, got {v}"
                )));
            }
        }
        if self.max_iterations == 0 {
            return Err(IkError::InvalidOptions(
                "max_iterations must be at least 1".to_string(),
            ));
        }
        Ok(())
    }
}

/// A solution of [`Chain::inverse_kinematics`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint values in the chain's joint order, inside the limits, rad.
    pub q: Vec<f64>,
    /// Distance between the reached and the target tip position, m.
    pub position_error: f64,
    /// Angle between the reached and the target tip orientation, rad.
    pub orientation_error: f64,
    /// Iterations spent, over all attempts.
    pub iterations: usize,
    /// Attempts made (1: the caller's seed was enough).
    pub attempts: usize,
}

/// Why IK or a Cartesian path has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No attempt met the tolerances; the best one's residual is given.
    #[error(
        "target unreachable within the joint limits: the best of {attempts} attempts \
         ({iterations} iterations) stays {position_error:.3e} m and {orientation_error:.3e} rad \
         away (tolerances {position_tolerance:.1e} m, {orientation_tolerance:.1e} rad)"
    )]
    Unreachable {
        /// Best attempt's position error, m.
        position_error: f64,
        /// Best attempt's orientation error, rad.
        orientation_error: f64,
        /// The position tolerance asked for, m.
        position_tolerance: f64,
        /// The orientation tolerance asked for, rad.
        orientation_tolerance: f64,
        /// Attempts made.
        attempts: usize,
        /// Iterations spent over all attempts.
        iterations: usize,
        /// The joint values of the best attempt.
        best_q: Vec<f64>,
    },
    /// The target pose has a NaN or infinite component.
    #[error("target pose is not finite")]
    InvalidTarget,
    /// An option is out of range.
    #[error("invalid IK options: {0}")]
    InvalidOptions(String),
    /// The seed or start joint values are unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A waypoint of a Cartesian path has no IK solution near the previous one.
    #[error("Cartesian path: waypoint {step} of {steps} is unreachable: {source}")]
    PathUnreachable {
        /// The waypoint (1-based; 0 is the start).
        step: usize,
        /// Number of waypoints after the start.
        steps: usize,
        /// The IK failure.
        source: Box<IkError>,
    },
    /// A joint moves more than allowed between two waypoints of a Cartesian path.
    #[error(
        "Cartesian path: joint {joint:?} moves {jump:.3} rad into waypoint {step} of {steps} \
         (limit {limit} rad per waypoint)"
    )]
    PathJump {
        /// The waypoint (1-based).
        step: usize,
        /// Number of waypoints after the start.
        steps: usize,
        /// The joint.
        joint: String,
        /// Its change, rad.
        jump: f64,
        /// The allowed change, rad.
        limit: f64,
    },
}

/// Settings of [`Chain::cartesian_path`].
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianPathOptions {
    /// Longest translation between two waypoints, m.
    pub step_m: f64,
    /// Largest rotation between two waypoints, rad.
    pub step_rad: f64,
    /// Largest change of any joint between two waypoints, rad; more fails the path.
    pub max_joint_step: f64,
    /// IK settings for each waypoint (`restarts` is ignored: waypoints are solved from the
    /// previous one only, a restart would jump branches).
    pub ik: IkOptions,
}

/// One straight-line path being solved (see `cartesian_path`).
struct Line<'a> {
    from: &'a Isometry3<f64>,
    to: &'a Isometry3<f64>,
    steps: usize,
    ik: &'a IkOptions,
    max_joint_step: f64,
}

impl Default for CartesianPathOptions {
    fn default() -> Self {
        Self {
            step_m: 0.005,
            step_rad: 0.02,
            max_joint_step: 0.1,
            ik: IkOptions {
                restarts: 0,
                max_iterations: 300,
                ..IkOptions::default()
            },
        }
    }
}

/// One attempt's outcome.
struct Attempt {
    q: Vec<f64>,
    position_error: f64,
    orientation_error: f64,
    iterations: usize,
}

/// A small deterministic generator (splitmix64) for restart seeds.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn finite_pose(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// Brings `v` to the angle equal to it modulo 2 pi that is nearest to `reference`.
fn wrap_near(v: f64, reference: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    reference + (v - reference + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

impl Chain {
    /// Joint values that put the tip at `target` (a pose in the base frame), starting from
    /// `seed` (e.g. the current joint state; clamped into the limits if outside), then from
    /// up to [`IkOptions::restarts`] pseudo-random seeds. The answer is inside the joint
    /// limits, meets both tolerances, and has its continuous joints within pi of `seed`.
    pub fn inverse_kinematics(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        opts.check()?;
        if !finite_pose(target) {
            return Err(IkError::InvalidTarget);
        }
        self.validate(seed)?;
        let start: Vec<f64> = self
            .limits
            .iter()
            .zip(seed)
            .map(|(l, &v)| match l.position {
                PositionLimit::Continuous => v,
                PositionLimit::Range { min, max } => v.clamp(min, max),
            })
            .collect();
        let mut rng = SplitMix(opts.rng_seed);
        let mut best: Option<Attempt> = None;
        let mut iterations = 0;
        let mut attempts = 0;
        for k in 0..=opts.restarts {
            let q0 = if k == 0 {
                start.clone()
            } else {
                self.random_seed(&start, &mut rng)
            };
            let attempt = self.solve_from(target, q0, opts);
            iterations += attempt.iterations;
            attempts += 1;
            let done = attempt.position_error <= opts.position_tolerance
                && attempt.orientation_error <= opts.orientation_tolerance;
            let score = |a: &Attempt| {
                a.position_error / opts.position_tolerance
                    + a.orientation_error / opts.orientation_tolerance
            };
            if best.as_ref().is_none_or(|b| score(&attempt) < score(b)) {
                best = Some(attempt);
            }
            if done {
                break;
            }
        }
        let Some(mut best) = best else {
            return Err(IkError::InvalidOptions("no attempt was made".to_string()));
        };
        for ((l, v), &s) in self.limits.iter().zip(best.q.iter_mut()).zip(seed) {
            if l.position == PositionLimit::Continuous {
                *v = wrap_near(*v, s);
            }
        }
        if best.position_error <= opts.position_tolerance
            && best.orientation_error <= opts.orientation_tolerance
        {
            Ok(IkSolution {
                q: best.q,
                position_error: best.position_error,
                orientation_error: best.orientation_error,
                iterations,
                attempts,
            })
        } else {
            Err(IkError::Unreachable {
                position_error: best.position_error,
                orientation_error: best.orientation_error,
                position_tolerance: opts.position_tolerance,
                orientation_tolerance: opts.orientation_tolerance,
                attempts,
                iterations,
                best_q: best.q,
            })
        }
    }

    /// Joint waypoints that move the tip from its pose at `from_q` to `to` along a straight
    /// line, the orientation turning by slerp, with no more than `step_m` / `step_rad`
    /// between waypoints. The first waypoint is `from_q` itself (which must be inside the
    /// limits), the last reaches `to`; each is solved from the one before, and the path is
    /// refused if any joint moves more than `max_joint_step` between two waypoints.
    pub fn cartesian_path(
        &self,
        from_q: &[f64],
        to: &Isometry3<f64>,
        opts: &CartesianPathOptions,
    ) -> Result<Vec<Vec<f64>>, IkError> {
        for (name, v) in [
            ("step_m", opts.step_m),
            ("step_rad", opts.step_rad),
            ("max_joint_step", opts.max_joint_step),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(IkError::InvalidOptions(format!(
                    "{name} must be positive and finite, got {v}"
                )));
            }
        }
        if !finite_pose(to) {
            return Err(IkError::InvalidTarget);
        }
        let from_q = self.check_positions(from_q, crate::LimitPolicy::Error)?;
        let from = self.forward_kinematics(&from_q)?;
        let distance = (to.translation.vector - from.translation.vector).norm();
        let angle = from.rotation.angle_to(&to.rotation);
        let steps = ((distance / opts.step_m)
            .ceil()
            .max((angle / opts.step_rad).ceil()) as usize)
            .max(1);
        let ik = IkOptions {
            restarts: 0,
            ..opts.ik.clone()
        };
        let mut path = Vec::with_capacity(steps + 1);
        path.push(from_q);
        let line = Line {
            from: &from,
            to,
            steps,
            ik: &ik,
            max_joint_step: opts.max_joint_step,
        };
        for step in 1..=steps {
            let t0 = (step - 1) as f64 / steps as f64;
            let t1 = step as f64 / steps as f64;
            let previous = path[path.len() - 1].clone();
            let waypoints = self.path_segment(&line, step, &previous, t0, t1, 0)?;
            path.extend(waypoints);
        }
        Ok(path)
    }

    /// The waypoints from `previous` (at `t0` of the line) to `t1`: one, or, where a joint
    /// would move more than the limit in one step (near a wrist singularity the joints turn
    /// fast for a little tip motion), the two halves, down to an eighth of a step.
    fn path_segment(
        &self,
        line: &Line<'_>,
        step: usize,
        previous: &[f64],
        t0: f64,
        t1: f64,
        depth: u32,
    ) -> Result<Vec<Vec<f64>>, IkError> {
        let position = line
            .from
            .translation
            .vector
            .lerp(&line.to.translation.vector, t1);
        let rotation = line.from.rotation.slerp(&line.to.rotation, t1);
        let pose = Isometry3::from_parts(position.into(), rotation);
        let solution = self
            .inverse_kinematics(&pose, previous, line.ik)
            .map_err(|e| IkError::PathUnreachable {
                step,
                steps: line.steps,
                source: Box::new(e),
            })?;
        let worst = self
            .limits
            .iter()
            .zip(previous.iter().zip(&solution.q))
            .map(|(l, (a, b))| (l, (b - a).abs()))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        match worst {
            Some((l, jump)) if jump > line.max_joint_step => {
                if depth >= 3 {
                    return Err(IkError::PathJump {
                        step,
                        steps: line.steps,
                        joint: l.joint.clone(),
                        jump,
                        limit: line.max_joint_step,
                    });
                }
                let mid = 0.5 * (t0 + t1);
                let mut first = self.path_segment(line, step, previous, t0, mid, depth + 1)?;
                let last = first[first.len() - 1].clone();
                first.extend(self.path_segment(line, step, &last, mid, t1, depth + 1)?);
                Ok(first)
            }
            _ => Ok(vec![solution.q]),
        }
    }

    /// A seed anywhere in the limited joints' ranges, and within pi of `around` for the
    /// continuous ones.
    fn random_seed(&self, around: &[f64], rng: &mut SplitMix) -> Vec<f64> {
        self.limits
            .iter()
            .zip(around)
            .map(|(l, &c)| match l.position {
                PositionLimit::Continuous => {
                    c + (2.0 * rng.next_f64() - 1.0) * std::f64::consts::PI
                }
                PositionLimit::Range { min, max } => min + rng.next_f64() * (max - min),
            })
            .collect()
    }

    /// Weighted pose error [position; w * rotation vector] of `pose` against `target`, with
    /// the plain position and orientation errors.
    fn pose_error(
        target: &Isometry3<f64>,
        pose: &Isometry3<f64>,
        w: f64,
    ) -> (Vector6<f64>, f64, f64) {
        let dp: Vector3<f64> = target.translation.vector - pose.translation.vector;
        let dr: Vector3<f64> = (target.rotation * pose.rotation.inverse()).scaled_axis();
        let e = Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z);
        (e, dp.norm(), dr.norm())
    }

    /// One damped-least-squares descent from `q` (inside the limits).
    fn solve_from(&self, target: &Isometry3<f64>, mut q: Vec<f64>, opts: &IkOptions) -> Attempt {
        let w = opts.orientation_weight;
        let (pose, mut jac) = self.pose_and_jacobian(&q);
        let (mut e, mut ep, mut er) = Self::pose_error(target, &pose, w);
        let mut cost = e.norm_squared();
        let mut lambda = opts.initial_damping;
        let mut iterations = 0;
        while iterations < opts.max_iterations {
            if ep <= opts.position_tolerance && er <= opts.orientation_tolerance {
                break;
            }
            iterations += 1;
            let Some(dq) = self.limited_step(&q, &jac, &e, lambda, opts) else {
                break;
            };
            let candidate: Vec<f64> = self
                .limits
                .iter()
                .zip(q.iter().zip(dq.iter()))
                .map(|(l, (&v, &d))| match l.position {
                    PositionLimit::Continuous => v + d,
                    PositionLimit::Range { min, max } => (v + d).clamp(min, max),
                })
                .collect();
            let (cand_pose, cand_jac) = self.pose_and_jacobian(&candidate);
            let (ce, cep, cer) = Self::pose_error(target, &cand_pose, w);
            let ccost = ce.norm_squared();
            if ccost < cost {
                q = candidate;
                jac = cand_jac;
                (e, ep, er, cost) = (ce, cep, cer, ccost);
                lambda = (lambda * 0.3).max(1e-12);
            } else {
                lambda *= 10.0;
                if lambda > 1e3 {
                    break;
                }
            }
        }
        Attempt {
            q,
            position_error: ep,
            orientation_error: er,
            iterations,
        }
    }

    /// The damped-least-squares step, without the joints that rest on a bound and would be
    /// pushed out of it, scaled so no joint moves more than `max_joint_step`.
    fn limited_step(
        &self,
        q: &[f64],
        jac: &Matrix6xX<f64>,
        e: &Vector6<f64>,
        lambda: f64,
        opts: &IkOptions,
    ) -> Option<Vec<f64>> {
        let w = opts.orientation_weight;
        let mut jw = jac.clone();
        for r in 3..6 {
            for c in 0..jw.ncols() {
                jw[(r, c)] *= w;
            }
        }
        let mut frozen = vec![false; self.dof()];
        for _ in 0..=self.dof() {
            let mut j = jw.clone();
            for (c, &f) in frozen.iter().enumerate() {
                if f {
                    j.column_mut(c).fill(0.0);
                }
            }
            let a: Matrix6<f64> = &j * j.transpose() + Matrix6::identity() * lambda;
            let y = a.cholesky()?.solve(e);
            let dq = j.transpose() * y;
            let mut changed = false;
            for (i, l) in self.limits.iter().enumerate() {
                if let PositionLimit::Range { min, max } = l.position {
                    let at_min = q[i] <= min + 1e-12 && dq[i] < 0.0;
                    let at_max = q[i] >= max - 1e-12 && dq[i] > 0.0;
                    if !frozen[i] && (at_min || at_max) {
                        frozen[i] = true;
                        changed = true;
                    }
                }
            }
            if !changed {
                let largest = dq.amax();
                if !largest.is_finite() {
                    return None;
                }
                let scale = if largest > opts.max_joint_step {
                    opts.max_joint_step / largest
                } else {
                    1.0
                };
                return Some(dq.iter().map(|d| d * scale).collect());
            }
        }
        None
    }
}
