//! The graph's topic, service and action names, once. The nodes, the `feeding` CLI and the
//! Rust tests use these constants; the launchers, the simulator bridge and the Python tests
//! read the same names from `launch_scripts/graph.yaml` (`names:`), and a test here fails
//! when the two differ. The defaults are the real drivers' names (RealSense, Kinova JACO's
//! ros2_control, the ATI forque), so the graph runs beside them without remapping; every
//! name is still remappable with `--ros-args -r`.

/// RealSense colour image (`sensor_msgs/Image`).
pub const COLOR_IMAGE: &str = "/camera/color/image_raw";
/// RealSense colour camera info (`sensor_msgs/CameraInfo`).
pub const COLOR_INFO: &str = "/camera/color/camera_info";
/// RealSense depth aligned to colour (`sensor_msgs/Image`).
pub const ALIGNED_DEPTH: &str = "/camera/aligned_depth_to_color/image_raw";
/// Arm joint states (`sensor_msgs/JointState`).
pub const JOINT_STATES: &str = "/joint_states";
/// The forque's F/T sensor (`geometry_msgs/WrenchStamped`).
pub const WRENCH: &str = "/wireless_ft/ftSensor3";
/// The arm controller's trajectory topic (`trajectory_msgs/JointTrajectory`).
pub const JOINT_TRAJECTORY: &str = "/jaco_arm_controller/joint_trajectory";
/// The arm controller's action (`control_msgs/action/FollowJointTrajectory`).
pub const FOLLOW_JOINT_TRAJECTORY: &str = "/jaco_arm_controller/follow_joint_trajectory";
/// Simulated time (`rosgraph_msgs/Clock`).
pub const CLOCK: &str = "/clock";
/// Diagnostics (`diagnostic_msgs/DiagnosticArray`).
pub const DIAGNOSTICS: &str = "/diagnostics";
/// Synchronised RGB-D frames (`feeding_msgs/RgbdFrame`).
pub const RGBD: &str = "/feeding/rgbd";
/// Detected items (`feeding_msgs/FoodItemArray`).
pub const ITEMS_DETECTED: &str = "/feeding/food_items/detected";
/// Items with their environment (`feeding_msgs/FoodItemArray`).
pub const ITEMS_CLASSIFIED: &str = "/feeding/food_items/classified";
/// Items with SPANet's rates (`feeding_msgs/FoodItemArray`).
pub const ITEMS_SCORED: &str = "/feeding/food_items/scored";
/// The annotated plate (`sensor_msgs/Image`).
pub const DEBUG_IMAGE: &str = "/feeding/debug_image";
/// The chosen target (`feeding_msgs/AcquisitionTarget`).
pub const TARGET: &str = "/feeding/acquisition/target";
/// Attempts and the person's verdicts (`feeding_msgs/AcquisitionTrial`).
pub const TRIALS: &str = "/feeding/acquisition/trials";
/// The action selector's service (`feeding_msgs/srv/SelectTarget`).
pub const SELECT_TARGET: &str = "/feeding/select_target";
/// Arm control's action (`feeding_msgs/action/AcquireFood`).
pub const ACQUIRE_FOOD: &str = "/feeding/acquire_food";

/// Every name, by the key `launch_scripts/graph.yaml` gives it.
pub const ALL: [(&str, &str); 19] = [
    ("color_image", COLOR_IMAGE),
    ("color_info", COLOR_INFO),
    ("aligned_depth", ALIGNED_DEPTH),
    ("joint_states", JOINT_STATES),
    ("wrench", WRENCH),
    ("joint_trajectory", JOINT_TRAJECTORY),
    ("follow_joint_trajectory", FOLLOW_JOINT_TRAJECTORY),
    ("clock", CLOCK),
    ("diagnostics", DIAGNOSTICS),
    ("rgbd", RGBD),
    ("items_detected", ITEMS_DETECTED),
    ("items_classified", ITEMS_CLASSIFIED),
    ("items_scored", ITEMS_SCORED),
    ("debug_image", DEBUG_IMAGE),
    ("target", TARGET),
    ("trials", TRIALS),
    ("select_target", SELECT_TARGET),
    ("acquire_food", ACQUIRE_FOOD),
    ("rosout", "/rosout"),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// `names:` of launch_scripts/graph.yaml as (key, name), in file order.
    fn graph_yaml_names() -> Vec<(String, String)> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../launch_scripts/graph.yaml");
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut out = Vec::new();
        let mut inside = false;
        for line in text.lines() {
            if line.starts_with("names:") {
                inside = true;
                continue;
            }
            if inside && !line.starts_with(' ') && !line.trim().is_empty() && !line.starts_with('#')
            {
                break;
            }
            let l = line.trim();
            if !inside || l.is_empty() || l.starts_with('#') {
                continue;
            }
            if let Some((k, v)) = l.split_once(':') {
                out.push((k.trim().to_string(), v.trim().trim_matches('"').to_string()));
            }
        }
        out
    }

    #[test]
    fn the_names_are_the_ones_graph_yaml_gives_the_launchers_and_the_python_side() {
        let yaml = graph_yaml_names();
        let rust: Vec<(String, String)> = ALL
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        assert_eq!(
            yaml, rust,
            "launch_scripts/graph.yaml names: and node_shell::names::ALL differ"
        );
    }

    #[test]
    fn every_name_is_absolute_and_used_once() {
        let mut seen = std::collections::BTreeSet::new();
        for (k, v) in ALL {
            assert!(v.starts_with('/') && !v.ends_with('/'), "{k}: {v}");
            assert!(seen.insert(v), "{v} twice");
        }
    }
}
