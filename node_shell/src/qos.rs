//! QoS presets equal to ROS 2's (`rmw_qos_profile_default`, `rmw_qos_profile_sensor_data`,
//! and the "latched" transient-local profile). ros2-client's own defaults differ
//! (keep-last 1, best-effort subscriptions), so every topic in the graph uses one of these.

use std::time::Duration;

pub use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

/// How long a reliable writer may block when a reader's window is full.
pub const MAX_BLOCKING: Duration = Duration::from_millis(100);

const RELIABLE: Reliability = Reliability::Reliable {
    when_full: WhenFull::Wait(MAX_BLOCKING),
};

/// ROS 2 default: reliable, volatile, keep-last 10.
pub fn default_qos() -> QosProfile {
    reliable(10)
}

/// Reliable, volatile, keep-last `depth`.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability(RELIABLE)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// ROS 2 sensor data: best-effort, volatile, keep-last 5.
pub fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Latched: reliable, transient-local, keep-last 1 (late joiners get the last sample).
pub fn latched() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(RELIABLE)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// The DDS QoS of a profile, with at most `max_samples` kept (resource limits, which
/// ros2-client's profiles cannot express); `None` keeps RustDDS's own limits.
///
/// Readers: RustDDS's reader caches keep 64 samples per topic unless told otherwise (96 MB
/// of 1.5 MB frames per subscriber), so subscriptions are limited to their depth.
///
/// Writers: RustDDS 0.15 keeps a reliable writer's samples until every reliable reader has
/// acknowledged them, bounded only by `max_samples` (default 8192): one slow reliable
/// subscriber to `/feeding/rgbd` made feeding-camera grow by 22 MB/s. But at the bound a
/// reliable writer blocks (and then fails the write) rather than drop the oldest, and a
/// killed reader counts as unacknowledging until its lease runs out: with the bound at the
/// depth, a killed classifier stopped the detector's item writes for that time. So only
/// writers of large samples are bounded ([`crate::NodeShell::publisher_bounded`]), a few
/// depths deep; small ones keep RustDDS's default.
pub fn to_dds(q: &QosProfile, max_samples: Option<usize>) -> rustdds::QosPolicies {
    let base: rustdds::QosPolicies = q.into();
    match (q.history, max_samples) {
        (History::KeepLast { .. }, Some(n)) => {
            let n = i32::try_from(n.max(1)).unwrap_or(i32::MAX);
            base.modify_by(
                &rustdds::QosPolicyBuilder::new()
                    .resource_limits(rustdds::policy::ResourceLimits {
                        max_samples: n,
                        max_instances: 1,
                        max_samples_per_instance: n,
                    })
                    .build(),
            )
        }
        _ => base,
    }
}

/// The depth of a keep-last profile (`None` for keep-all).
pub fn depth(q: &QosProfile) -> Option<usize> {
    match q.history {
        History::KeepLast { depth } => Some(depth),
        History::KeepAll => None,
    }
}

/// A preset by the name a parameter gives: `default`, `sensor_data`, `latched`.
pub fn by_name(name: &str) -> Option<QosProfile> {
    match name {
        "default" | "reliable" => Some(default_qos()),
        "sensor_data" | "best_effort" => Some(sensor_data()),
        "latched" | "transient_local" => Some(latched()),
        _ => None,
    }
}

/// The QoS as rosbag2's `offered_qos_profiles` YAML list entry (Jazzy's spelling).
pub fn to_rosbag2_yaml(q: &QosProfile) -> String {
    let (history, depth) = match q.history {
        History::KeepAll => ("keep_all", 0),
        History::KeepLast { depth } => ("keep_last", depth),
    };
    let reliability = match q.reliability {
        Reliability::BestEffort => "best_effort",
        Reliability::Reliable { .. } => "reliable",
    };
    let durability = match q.durability {
        Durability::TransientLocal => "transient_local",
        Durability::Volatile => "volatile",
    };
    let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
    format!(
        "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  durability: {durability}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: automatic\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false\n"
    )
}

/// Parses the first entry of rosbag2's `offered_qos_profiles` YAML (both the Jazzy
/// string spelling and Humble's integers); `None` when absent or unreadable.
pub fn from_rosbag2_yaml(text: &str) -> Option<QosProfile> {
    let doc: serde_yaml::Value = serde_yaml::from_str(text).ok()?;
    let first = doc.as_sequence()?.first()?;
    let field = |k: &str| first.get(k);
    let as_name = |v: Option<&serde_yaml::Value>, names: &[(&str, i64)]| -> Option<String> {
        let v = v?;
        if let Some(s) = v.as_str() {
            return Some(s.to_owned());
        }
        let n = v.as_i64()?;
        names
            .iter()
            .find(|(_, i)| *i == n)
            .map(|(s, _)| (*s).to_owned())
    };
    let history = as_name(
        field("history"),
        &[("keep_last", 1), ("keep_all", 2), ("keep_last", 0)],
    )
    .unwrap_or_else(|| "keep_last".into());
    let depth = field("depth")
        .and_then(|d| d.as_i64())
        .unwrap_or(10)
        .clamp(1, 100_000) as usize;
    let reliability = as_name(
        field("reliability"),
        &[("reliable", 1), ("best_effort", 2), ("reliable", 0)],
    )
    .unwrap_or_else(|| "reliable".into());
    let durability = as_name(
        field("durability"),
        &[("transient_local", 1), ("volatile", 2), ("volatile", 0)],
    )
    .unwrap_or_else(|| "volatile".into());
    Some(
        QosProfile::subscription_default()
            .history(if history == "keep_all" {
                History::KeepAll
            } else {
                History::KeepLast { depth }
            })
            .reliability(if reliability == "best_effort" {
                Reliability::BestEffort
            } else {
                RELIABLE
            })
            .durability(if durability == "transient_local" {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_ros2s() {
        assert_eq!(default_qos().history, History::KeepLast { depth: 10 });
        assert!(matches!(
            default_qos().reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(sensor_data().reliability, Reliability::BestEffort);
        assert_eq!(sensor_data().history, History::KeepLast { depth: 5 });
        assert_eq!(latched().durability, Durability::TransientLocal);
    }

    #[test]
    fn rosbag2_yaml_round_trips() {
        for q in [default_qos(), sensor_data(), latched()] {
            assert_eq!(from_rosbag2_yaml(&to_rosbag2_yaml(&q)).unwrap(), q);
        }
        let humble = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 2\n";
        assert_eq!(from_rosbag2_yaml(humble).unwrap(), sensor_data());
        assert!(from_rosbag2_yaml("not: [yaml").is_none());
    }
}
