//! `builtin_interfaces`: Time and Duration.

use serde::{Deserialize, Serialize};

use crate::ros_message;

/// `builtin_interfaces/Time`: seconds and nanoseconds since the epoch (or sim start).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second, 0..1e9.
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces/msg/Time");

impl Time {
    /// From nanoseconds; saturates at the i32 seconds range.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }

    /// To nanoseconds.
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// The system clock now.
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self::from_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
    }
}

/// `builtin_interfaces/Duration`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}
ros_message!(Duration, "builtin_interfaces/msg/Duration");

impl Duration {
    /// From seconds as a float (negative or non-finite input gives zero).
    pub fn from_secs_f64(s: f64) -> Self {
        if !s.is_finite() || s <= 0.0 {
            return Self::default();
        }
        let t = Time::from_nanos((s * 1e9) as i64);
        Self {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }

    /// To seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}
