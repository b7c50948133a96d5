//! A kinematic fake arm that follows commanded joint trajectories exactly (interpolating
//! the points over time from where the arm was when the command arrived), a scripted
//! forque (noise, a contact force rising once the fork tip goes below the food's top, the
//! food's weight once it is skewered and lifted, the fork's own weight seen from a new
//! orientation after the tare, faults), and a loop that drives the controller as the ROS
//! shell would: joint states at 100 Hz, wrench samples at 100 Hz to `on_wrench`, ticks at
//! 100 Hz. Shared by the tests and the timing example.

#![allow(dead_code)]

use std::time::Instant;

use feeding_arm_control::{Command, Controller, JointStateSample, Outcome, Phase, TickInput};
use feeding_msgs::trajectory_msgs::JointTrajectory;
use feeding_robot_model::{Chain, IkOptions, RobotModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// The URDF.
pub const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/jaco_forque.urdf");
/// One millisecond, ns.
pub const MS: u64 = 1_000_000;
/// The bridge's home seed.
pub const HOME_SEED: [f64; 6] = [0.0, 3.0, 1.5, -2.0, 1.4, 0.0];

/// The base -> forkTip chain.
pub fn chain() -> Result<Chain, String> {
    let model = RobotModel::from_file(URDF).map_err(|e| e.to_string())?;
    model
        .chain("j2n6s200_link_base", "forkTip")
        .map_err(|e| e.to_string())
}

/// Joint values with the fork tip 0.26 m above the plate centre, tines down.
pub fn home_q(chain: &Chain) -> Result<Vec<f64>, String> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    let target = Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.27), down);
    chain
        .inverse_kinematics(&target, &HOME_SEED, &IkOptions::default())
        .map(|s| s.q)
        .map_err(|e| e.to_string())
}

/// A food pose in the base frame: centre at (x, y, z), skewering axis at `yaw_deg`.
pub fn food_pose(x: f64, y: f64, z: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    )
}

/// The arm: follows the last trajectory exactly.
#[derive(Debug, Clone)]
pub struct FakeArm {
    q_start: Vec<f64>,
    start_ns: u64,
    points: Vec<(f64, Vec<f64>)>,
}

impl FakeArm {
    /// At rest at `q`.
    pub fn new(q: Vec<f64>) -> Self {
        Self {
            q_start: q,
            start_ns: 0,
            points: Vec::new(),
        }
    }

    /// A new trajectory at `now_ns` replaces the old one (stamp 0: start now).
    pub fn command(&mut self, now_ns: u64, traj: &JointTrajectory) {
        self.q_start = self.position(now_ns);
        self.start_ns = now_ns;
        self.points = traj
            .points
            .iter()
            .map(|p| (p.time_from_start.as_secs_f64(), p.positions.clone()))
            .collect();
    }

    /// Stops where it is at `now_ns`, whatever it was commanded (blocked); the next
    /// command moves it again.
    pub fn block(&mut self, now_ns: u64) {
        self.q_start = self.position(now_ns);
        self.start_ns = now_ns;
        self.points.clear();
    }

    /// Joint values at `now_ns`.
    pub fn position(&self, now_ns: u64) -> Vec<f64> {
        let t = now_ns.saturating_sub(self.start_ns) as f64 / 1e9;
        let mut t0 = 0.0;
        let mut q0 = &self.q_start;
        for (t1, q1) in &self.points {
            if t <= *t1 {
                let f = if *t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                return q0.iter().zip(q1).map(|(a, b)| a + (b - a) * f).collect();
            }
            t0 = *t1;
            q0 = q1;
        }
        q0.clone()
    }

    /// Joint speeds at `now_ns` (difference over 1 ms).
    pub fn velocity(&self, now_ns: u64) -> Vec<f64> {
        let a = self.position(now_ns.saturating_sub(MS));
        let b = self.position(now_ns);
        a.iter().zip(&b).map(|(a, b)| (b - a) / 1e-3).collect()
    }
}

/// The food under the fork and the forque's figures.
#[derive(Debug, Clone)]
pub struct FoodScene {
    /// Centre of the food in the base frame, m.
    pub center: Vector3<f64>,
    /// Half height, m (its top is `center.z + half_height`).
    pub half_height: f64,
    /// Footprint radius, m.
    pub radius: f64,
    /// Contact stiffness before the food gives way, N/m.
    pub stiffness: f64,
    /// Force at which the food is skewered, N.
    pub skewer_force_n: f64,
    /// Depth of the tip inside the food at which it is skewered anyway (a light item the
    /// tines slide into), m.
    pub inside_depth_m: f64,
    /// Mass of the piece, kg (0: it never stays on the fork).
    pub mass_kg: f64,
    /// Force noise (standard deviation per axis), N.
    pub noise_n: f64,
    /// Mass of the fork beyond the sensor, kg.
    pub tool_mass_kg: f64,
}

impl FoodScene {
    /// A 12 g piece of apple 2.5 cm high at (x, y), skewered at 10 N.
    pub fn apple(x: f64, y: f64) -> Self {
        Self {
            center: Vector3::new(x, y, 0.0225),
            half_height: 0.0125,
            radius: 0.03,
            stiffness: 1500.0,
            skewer_force_n: 10.0,
            inside_depth_m: 0.015,
            mass_kg: 0.012,
            noise_n: 0.03,
            tool_mass_kg: 0.03,
        }
    }

    /// The top of the food, m.
    pub fn top(&self) -> f64 {
        self.center.z + self.half_height
    }
}

/// Faults the forque can show.
#[derive(Debug, Clone, Default)]
pub struct Faults {
    /// No sample from this time on.
    pub silent_from_ns: Option<u64>,
    /// The same sample repeated from this time on (a dead driver).
    pub frozen_from_ns: Option<u64>,
    /// Extra force (N, along the sensor's x) over [from, to).
    pub spike: Option<(u64, u64, f64)>,
}

/// The scripted forque.
#[derive(Debug, Clone)]
pub struct Forque {
    /// The food.
    pub scene: FoodScene,
    /// Faults.
    pub faults: Faults,
    /// Whether the food is on the fork.
    pub skewered: bool,
    tare: [f64; 3],
    rng: u64,
    last: Option<[f64; 6]>,
}

const G: f64 = 9.81;

impl Forque {
    /// A forque over `scene`.
    pub fn new(scene: FoodScene) -> Self {
        Self {
            scene,
            faults: Faults::default(),
            skewered: false,
            tare: [0.0; 3],
            rng: 0x1234_5678_9abc_def1,
            last: None,
        }
    }

    fn uniform(&mut self) -> f64 {
        self.rng = self
            .rng
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.rng >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gauss(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    /// The untared force in the sensor frame at tip pose `tip`.
    fn raw(&mut self, tip: &Isometry3<f64>) -> Vector3<f64> {
        let s = &self.scene;
        let p = tip.translation.vector;
        let depth = s.top() - p.z;
        let over = (p.xy() - s.center.xy()).norm() <= s.radius;
        let mut world = Vector3::new(0.0, 0.0, -s.tool_mass_kg * G);
        if over && depth > 0.0 {
            if !self.skewered {
                let f = s.stiffness * depth;
                if f >= s.skewer_force_n || depth >= s.inside_depth_m {
                    self.skewered = s.mass_kg > 0.0;
                }
                world.z += f;
            } else {
                world.z += 0.5 + 0.2 * s.stiffness * depth.min(0.01);
            }
        } else if self.skewered {
            world.z -= s.mass_kg * G;
        }
        tip.rotation.inverse() * world
    }

    /// Tares at tip pose `tip`.
    pub fn tare(&mut self, tip: &Isometry3<f64>) {
        let r = self.raw(tip);
        self.tare = [r.x, r.y, r.z];
    }

    /// A tared, noisy sample at `now_ns`, or None when silent.
    pub fn sample(&mut self, now_ns: u64, tip: &Isometry3<f64>) -> Option<[f64; 6]> {
        if self.faults.silent_from_ns.is_some_and(|t| now_ns >= t) {
            return None;
        }
        if self.faults.frozen_from_ns.is_some_and(|t| now_ns >= t) {
            if let Some(w) = self.last {
                return Some(w);
            }
        }
        let f = self.raw(tip);
        let n = self.scene.noise_n;
        let mut w = [
            f.x - self.tare[0] + n * self.gauss(),
            f.y - self.tare[1] + n * self.gauss(),
            f.z - self.tare[2] + n * self.gauss(),
            0.0015 * self.gauss(),
            0.0015 * self.gauss(),
            0.0015 * self.gauss(),
        ];
        if let Some((from, to, extra)) = self.faults.spike {
            if now_ns >= from && now_ns < to {
                w[0] += extra;
            }
        }
        self.last = Some(w);
        Some(w)
    }
}

/// A command and when (and from where) it was sent.
#[derive(Debug, Clone)]
pub struct Sent {
    /// When, ns.
    pub at_ns: u64,
    /// From `on_wrench` (true) or `tick` (false).
    pub from_wrench: bool,
    /// Where the arm was when it was sent.
    pub q_arm: Vec<f64>,
    /// The command.
    pub traj: JointTrajectory,
    /// Whether the gate made it as a hold.
    pub hold: bool,
}

/// The simulated attempt.
pub struct Sim {
    /// The chain.
    pub chain: Chain,
    /// The arm.
    pub arm: FakeArm,
    /// The forque.
    pub forque: Forque,
    /// Now, ns.
    pub now_ns: u64,
    /// Every command sent.
    pub sent: Vec<Sent>,
    /// (time, phase name) of every feedback.
    pub feedback: Vec<(u64, &'static str)>,
    /// Arrival times of wrench samples.
    pub wrench_times: Vec<u64>,
    /// Lowest tip height seen and the joint values there.
    pub lowest: (f64, Vec<f64>),
    /// Durations of ticks, ns.
    pub tick_ns: Vec<u64>,
    /// Durations of `on_wrench` calls that returned a command, ns.
    pub stop_ns: Vec<u64>,
    /// Tare requests seen.
    pub tare_requests: usize,
    /// How long the sensor takes to confirm a tare, ns.
    pub tare_delay_ns: u64,
    /// No joint state reaches the controller from this time on.
    pub joint_silent_from_ns: Option<u64>,
    /// The arm is blocked this long after the skewer phase begins (the food pinned against
    /// the rim: the fork stops short of the skewer's end with the force under its
    /// threshold).
    pub block_in_skewer_after_ns: Option<u64>,
    skewer_since_ns: Option<u64>,
    tare_due: Option<u64>,
}

impl Sim {
    /// The arm at `q`, the forque over `scene`, at time `now_ns`.
    pub fn new(chain: Chain, q: Vec<f64>, scene: FoodScene, now_ns: u64) -> Self {
        Self {
            chain,
            arm: FakeArm::new(q),
            forque: Forque::new(scene),
            now_ns,
            sent: Vec::new(),
            feedback: Vec::new(),
            wrench_times: Vec::new(),
            lowest: (f64::INFINITY, Vec::new()),
            tick_ns: Vec::new(),
            stop_ns: Vec::new(),
            tare_requests: 0,
            tare_delay_ns: 20 * MS,
            joint_silent_from_ns: None,
            block_in_skewer_after_ns: None,
            skewer_since_ns: None,
            tare_due: None,
        }
    }

    /// The tip pose now.
    pub fn tip(&self) -> Isometry3<f64> {
        self.chain
            .forward_kinematics(&self.arm.position(self.now_ns))
            .unwrap_or_else(|_| Isometry3::identity())
    }

    /// The joint state now.
    pub fn joint_state(&self) -> JointStateSample {
        JointStateSample {
            stamp_ns: self.now_ns,
            position: self.arm.position(self.now_ns),
            velocity: self.arm.velocity(self.now_ns),
        }
    }

    /// Feeds idle wrench samples for `ms` milliseconds (before a start).
    pub fn idle(&mut self, ctrl: &mut Controller, ms: u64) {
        for _ in 0..ms {
            self.now_ns += MS;
            if self.now_ns % (10 * MS) == 5 * MS {
                let tip = self.tip();
                if let Some(w) = self.forque.sample(self.now_ns, &tip) {
                    ctrl.on_wrench(self.now_ns, w);
                }
            }
        }
    }

    /// Sends `cmd` to the fake arm now (`from_wrench`: sent on a wrench sample). Like the
    /// node's command sink, the fake arm takes only a gated [`Command`].
    pub fn send(&mut self, cmd: Command, from_wrench: bool) {
        let hold = cmd.is_hold();
        let traj = cmd.into_trajectory();
        let q_arm = self.arm.position(self.now_ns);
        self.arm.command(self.now_ns, &traj);
        self.sent.push(Sent {
            at_ns: self.now_ns,
            from_wrench,
            q_arm,
            traj,
            hold,
        });
    }

    /// Runs 1 ms steps until the goal ends or `max_ms` passed; `cancel` is asked at each
    /// tick. Returns the outcome.
    pub fn run(
        &mut self,
        ctrl: &mut Controller,
        max_ms: u64,
        mut cancel: impl FnMut(&Controller, &mut Forque, u64) -> bool,
    ) -> Option<Outcome> {
        for _ in 0..max_ms {
            self.now_ns += MS;
            let tip = self.tip();
            if tip.translation.vector.z < self.lowest.0 {
                self.lowest = (tip.translation.vector.z, self.arm.position(self.now_ns));
            }
            if self.tare_due.is_some_and(|t| self.now_ns >= t) {
                self.tare_due = None;
                self.forque.tare(&tip);
                ctrl.tare_done(true);
            }
            if self.now_ns % (10 * MS) == 5 * MS {
                if let Some(w) = self.forque.sample(self.now_ns, &tip) {
                    self.wrench_times.push(self.now_ns);
                    let t0 = Instant::now();
                    let cmd = ctrl.on_wrench(self.now_ns, w);
                    if let Some(c) = cmd {
                        self.stop_ns.push(t0.elapsed().as_nanos() as u64);
                        self.send(c, true);
                    }
                }
            }
            if let Some(after) = self.block_in_skewer_after_ns {
                if ctrl.phase() == Phase::Skewering {
                    let since = *self.skewer_since_ns.get_or_insert(self.now_ns);
                    if self.now_ns == since + after {
                        self.arm.block(self.now_ns);
                    }
                }
            }
            if self.now_ns.is_multiple_of(10 * MS) {
                let js = self.joint_state();
                let c = cancel(ctrl, &mut self.forque, self.now_ns);
                let t0 = Instant::now();
                let js_silent = self.joint_silent_from_ns.is_some_and(|t| self.now_ns >= t);
                let out = ctrl.tick(
                    self.now_ns,
                    TickInput {
                        joint_state: (!js_silent).then_some(&js),
                        wrench: &[],
                        cancel_requested: c,
                    },
                );
                self.tick_ns.push(t0.elapsed().as_nanos() as u64);
                for cmd in out.commands {
                    self.send(cmd, false);
                }
                if let Some(f) = out.feedback {
                    self.feedback.push((self.now_ns, f.phase));
                }
                if out.tare_request {
                    self.tare_requests += 1;
                    self.tare_due = Some(self.now_ns + self.tare_delay_ns);
                }
                if out.done.is_some() {
                    return out.done;
                }
            }
        }
        None
    }

    /// Whether the phase names seen in feedback include `phase`.
    pub fn saw(&self, phase: Phase) -> bool {
        self.feedback.iter().any(|(_, p)| *p == phase.name())
    }
}
