//! The always-on safety monitor of the arm controller (the robot works next to a person's
//! face): every wrench sample is checked the moment it arrives, and every control tick
//! checks that the wrench is still coming. It says *stop* when
//! - the wrench has been silent longer than `wrench_timeout` (default 100 ms),
//! - the wrench is frozen: no change on any of its six axes over `freeze_window` samples
//!   (a dead sensor driver repeating its last value),
//! - the force (or torque) exceeds the current phase's limit: 4 N / 4 Nm while moving in
//!   free space (a collision), the hard ceiling of 40 N / 4 Nm while skewering, 50 N / 2 Nm
//!   with food on the fork (the lab code's figures),
//! - a sample is not finite.
//!
//! Skewering ends normally well below the ceiling: the controller stops the skewer when the
//! force reaches its phase threshold (`ControllerConfig::skewer_force_n`, 25 N, the same for
//! every food: the robot cannot know an unseen food's stiffness). The ceiling is what the
//! monitor still refuses while the fork is in the food: the sample by sample overshoot of a
//! stop at 25 N stays far below it, and it is under ada_feeding's 50 N extraction limit, the
//! most that lab lets the fork press near a person. Reaching the ceiling is a fault.
//!
//! Times are nanoseconds on the caller's clock (injectable: replays and tests are
//! deterministic). The monitor latches: once it has said stop it keeps saying so until
//! [`SafetyMonitor::reset`].

use std::collections::VecDeque;

/// The controller's phases, as the AcquireFood feedback names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No motion.
    Idle,
    /// Choosing the item (no motion).
    Selecting,
    /// Zeroing the F/T sensor (no motion).
    Taring,
    /// Free-space move to the pre-skewer pose.
    MovingAbove,
    /// Free-space approach toward the food surface.
    Approaching,
    /// Moving into the food.
    Skewering,
    /// Lifting with (maybe) food on the fork.
    Lifting,
    /// Holding still to weigh what is on the fork.
    Checking,
    /// Moving away after a stop or cancel.
    BackingAway,
    /// Back to where the goal started (the camera's view of the plate), after the check.
    Returning,
}

impl Phase {
    /// The name used in feedback.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Idle => "idle",
            Phase::Selecting => "selecting",
            Phase::Taring => "taring",
            Phase::MovingAbove => "moving_above",
            Phase::Approaching => "approaching",
            Phase::Skewering => "skewering",
            Phase::Lifting => "lifting",
            Phase::Checking => "checking",
            Phase::BackingAway => "backing_away",
            Phase::Returning => "returning",
        }
    }
}

/// Force and torque limits (N, Nm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Largest force magnitude.
    pub force_n: f64,
    /// Largest torque magnitude.
    pub torque_nm: f64,
}

/// The monitor's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// Longest gap between wrench samples.
    pub wrench_timeout_ns: u64,
    /// Samples over which a wrench that never changes is frozen (0: no freeze check).
    pub freeze_window: usize,
    /// Free-space motion.
    pub free_space: Limit,
    /// Skewering: the hard ceiling (a fault when reached; the skewer itself ends at the
    /// controller's phase threshold, well below).
    pub skewer_ceiling: Limit,
    /// With food on the fork (lifting, checking).
    pub food_on_fork: Limit,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            wrench_timeout_ns: 100_000_000,
            freeze_window: 50,
            free_space: Limit {
                force_n: 4.0,
                torque_nm: 4.0,
            },
            skewer_ceiling: Limit {
                force_n: 40.0,
                torque_nm: 4.0,
            },
            food_on_fork: Limit {
                force_n: 50.0,
                torque_nm: 2.0,
            },
        }
    }
}

/// Why the arm must stop.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StopReason {
    /// No wrench sample for too long.
    #[error("no wrench sample for {silent_ms:.0} ms (limit {limit_ms:.0} ms)")]
    WrenchSilent {
        /// How long.
        silent_ms: f64,
        /// The limit.
        limit_ms: f64,
    },
    /// The wrench has not changed over the window.
    #[error("wrench frozen: {samples} identical samples")]
    WrenchFrozen {
        /// Window length.
        samples: usize,
    },
    /// A NaN or infinite component.
    #[error("wrench sample is not finite: {0:?}")]
    NotFinite([f64; 6]),
    /// Force over the phase's limit.
    #[error("force {force_n:.1} N over the {limit_n:.1} N limit while {phase}")]
    Force {
        /// Measured.
        force_n: f64,
        /// Limit.
        limit_n: f64,
        /// Phase name.
        phase: &'static str,
    },
    /// Torque over the phase's limit.
    #[error("torque {torque_nm:.2} Nm over the {limit_nm:.2} Nm limit while {phase}")]
    Torque {
        /// Measured.
        torque_nm: f64,
        /// Limit.
        limit_nm: f64,
        /// Phase name.
        phase: &'static str,
    },
    /// Motion asked for before any wrench arrived.
    #[error("no wrench sample yet")]
    NoWrench,
}

/// The monitor.
#[derive(Debug, Clone)]
pub struct SafetyMonitor {
    cfg: SafetyConfig,
    last_sample_ns: Option<u64>,
    window: VecDeque<[f64; 6]>,
    stopped: Option<StopReason>,
}

fn norm3(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl SafetyMonitor {
    /// A monitor with these settings.
    pub fn new(cfg: SafetyConfig) -> Self {
        Self {
            window: VecDeque::with_capacity(cfg.freeze_window + 1),
            cfg,
            last_sample_ns: None,
            stopped: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// The limit in force for `phase` (None: no motion, nothing to limit).
    pub fn limit(&self, phase: Phase) -> Option<Limit> {
        match phase {
            Phase::Idle | Phase::Selecting | Phase::Taring => None,
            Phase::MovingAbove | Phase::Approaching | Phase::BackingAway => {
                Some(self.cfg.free_space)
            }
            Phase::Skewering => Some(self.cfg.skewer_ceiling),
            Phase::Lifting | Phase::Checking | Phase::Returning => Some(self.cfg.food_on_fork),
        }
    }

    /// Clears a latched stop and the sample history (after the arm was brought to rest and
    /// the sensor tared).
    pub fn reset(&mut self) {
        self.stopped = None;
        self.window.clear();
    }

    /// Clears a latched stop but keeps the sample history, so that a sensor still frozen is
    /// still refused by [`Self::may_start`] (a new goal after a stop; a back-away move).
    pub fn clear_latch(&mut self) {
        self.stopped = None;
    }

    /// The latched stop, if any.
    pub fn stopped(&self) -> Option<&StopReason> {
        self.stopped.as_ref()
    }

    fn latch(&mut self, r: StopReason) -> Option<StopReason> {
        if self.stopped.is_none() {
            self.stopped = Some(r.clone());
        }
        Some(r)
    }

    /// A wrench sample (tared: force N, torque Nm) received at `now_ns`, during `phase`.
    /// Returns the reason to stop at once, if any.
    pub fn on_wrench(&mut self, now_ns: u64, w: [f64; 6], phase: Phase) -> Option<StopReason> {
        self.last_sample_ns = Some(now_ns);
        if w.iter().any(|v| !v.is_finite()) {
            return self.latch(StopReason::NotFinite(w));
        }
        if self.cfg.freeze_window > 0 {
            self.window.push_back(w);
            while self.window.len() > self.cfg.freeze_window {
                self.window.pop_front();
            }
        }
        if let Some(limit) = self.limit(phase) {
            let f = norm3(&w[..3]);
            if f > limit.force_n {
                return self.latch(StopReason::Force {
                    force_n: f,
                    limit_n: limit.force_n,
                    phase: phase.name(),
                });
            }
            let t = norm3(&w[3..]);
            if t > limit.torque_nm {
                return self.latch(StopReason::Torque {
                    torque_nm: t,
                    limit_nm: limit.torque_nm,
                    phase: phase.name(),
                });
            }
            if self.frozen() {
                return self.latch(StopReason::WrenchFrozen {
                    samples: self.cfg.freeze_window,
                });
            }
        }
        self.stopped.clone()
    }

    fn frozen(&self) -> bool {
        let n = self.cfg.freeze_window;
        n > 1
            && self.window.len() >= n
            && self
                .window
                .iter()
                .all(|s| s.iter().zip(&self.window[0]).all(|(a, b)| a == b))
    }

    /// A control tick at `now_ns` during `phase`: the watchdog. Returns the reason to stop,
    /// if any (always the latched one once stopped).
    pub fn on_tick(&mut self, now_ns: u64, phase: Phase) -> Option<StopReason> {
        if self.stopped.is_some() {
            return self.stopped.clone();
        }
        self.limit(phase)?;
        match self.last_sample_ns {
            None => self.latch(StopReason::NoWrench),
            Some(t) if now_ns.saturating_sub(t) > self.cfg.wrench_timeout_ns => {
                self.latch(StopReason::WrenchSilent {
                    silent_ms: now_ns.saturating_sub(t) as f64 / 1e6,
                    limit_ms: self.cfg.wrench_timeout_ns as f64 / 1e6,
                })
            }
            Some(_) => None,
        }
    }

    /// Whether a motion may start at `now_ns`: a fresh, live wrench and no latched stop.
    pub fn may_start(&self, now_ns: u64) -> Result<(), StopReason> {
        if let Some(r) = &self.stopped {
            return Err(r.clone());
        }
        match self.last_sample_ns {
            None => Err(StopReason::NoWrench),
            Some(t) if now_ns.saturating_sub(t) > self.cfg.wrench_timeout_ns => {
                Err(StopReason::WrenchSilent {
                    silent_ms: now_ns.saturating_sub(t) as f64 / 1e6,
                    limit_ms: self.cfg.wrench_timeout_ns as f64 / 1e6,
                })
            }
            Some(_) if self.frozen() => Err(StopReason::WrenchFrozen {
                samples: self.cfg.freeze_window,
            }),
            Some(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    const MS: u64 = 1_000_000;

    /// Sensor-like noise: a different small value every sample.
    fn noisy(k: u64, fz: f64) -> [f64; 6] {
        let n = ((k * 7919) % 13) as f64 * 0.01;
        [n, -n, fz + n, 0.001 * n, 0.0, -0.001 * n]
    }

    #[test]
    fn quiet_free_space_motion_is_fine() {
        let mut m = SafetyMonitor::new(SafetyConfig::default());
        for k in 0..500 {
            let t = k * 8 * MS;
            assert_eq!(m.on_wrench(t, noisy(k, 0.5), Phase::MovingAbove), None);
            assert_eq!(m.on_tick(t + MS, Phase::MovingAbove), None);
        }
        assert!(m.may_start(500 * 8 * MS).is_ok());
    }

    #[test]
    fn silence_beyond_the_timeout_stops_and_latches() {
        let mut m = SafetyMonitor::new(SafetyConfig::default());
        m.on_wrench(0, noisy(0, 0.0), Phase::Approaching);
        assert_eq!(m.on_tick(100 * MS, Phase::Approaching), None);
        let r = m.on_tick(101 * MS, Phase::Approaching).unwrap();
        assert!(matches!(r, StopReason::WrenchSilent { .. }), "{r}");
        // Latched: a sample arriving later does not clear it.
        assert!(m
            .on_wrench(102 * MS, noisy(1, 0.0), Phase::Approaching)
            .is_some());
        assert!(m.may_start(103 * MS).is_err());
        m.reset();
        assert!(m.may_start(103 * MS).is_ok());
        // Without motion there is nothing to watch.
        let mut idle = SafetyMonitor::new(SafetyConfig::default());
        assert_eq!(idle.on_tick(10_000 * MS, Phase::Idle), None);
        assert_eq!(idle.may_start(0), Err(StopReason::NoWrench));
    }

    #[test]
    fn phase_limits_are_the_lab_figures() {
        let m = SafetyMonitor::new(SafetyConfig::default());
        // 5 N: too much in free space, fine while skewering, fine with food on fork.
        let w = [0.0, 3.0, 4.0, 0.0, 0.0, 0.0];
        assert!(matches!(
            m.clone().on_wrench(0, w, Phase::MovingAbove),
            Some(StopReason::Force { limit_n, .. }) if limit_n == 4.0
        ));
        assert_eq!(m.clone().on_wrench(0, w, Phase::Skewering), None);
        assert_eq!(m.clone().on_wrench(0, w, Phase::Lifting), None);
        // 30 N while skewering: past the controller's 25 N end of the skewer, which is no
        // fault; 41 N is over the hard ceiling.
        assert_eq!(
            m.clone()
                .on_wrench(0, [0.0, 0.0, 30.0, 0.0, 0.0, 0.0], Phase::Skewering),
            None
        );
        assert!(matches!(
            m.clone().on_wrench(0, [0.0, 0.0, 41.0, 0.0, 0.0, 0.0], Phase::Skewering),
            Some(StopReason::Force { limit_n, .. }) if limit_n == 40.0
        ));
        // 51 N with food on the fork.
        assert!(m
            .clone()
            .on_wrench(0, [0.0, 0.0, 51.0, 0.0, 0.0, 0.0], Phase::Lifting)
            .is_some());
        // 4.5 Nm torque while skewering (2.5 Nm is not over the ceiling).
        assert_eq!(
            m.clone()
                .on_wrench(0, [0.0, 0.0, 1.0, 2.5, 0.0, 0.0], Phase::Skewering),
            None
        );
        assert!(matches!(
            m.clone()
                .on_wrench(0, [0.0, 0.0, 1.0, 4.5, 0.0, 0.0], Phase::Skewering),
            Some(StopReason::Torque { .. })
        ));
        // NaN always stops.
        assert!(matches!(
            m.clone()
                .on_wrench(0, [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], Phase::Idle),
            Some(StopReason::NotFinite(_))
        ));
    }

    #[test]
    fn a_frozen_wrench_stops() {
        let mut m = SafetyMonitor::new(SafetyConfig::default());
        let w = [0.1, 0.2, 0.3, 0.0, 0.0, 0.0];
        let mut stop = None;
        for k in 0..60 {
            stop = stop.or(m.on_wrench(k * 8 * MS, w, Phase::MovingAbove));
        }
        assert_eq!(stop, Some(StopReason::WrenchFrozen { samples: 50 }));
    }
}
