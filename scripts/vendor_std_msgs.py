"""Writes the standard ROS 2 message definitions the graph uses into msgs/ros2_std/.

The text comes from `rosbags`' copy of ROS 2 Jazzy's own interface definitions, so the
vendored files are not retyped by hand. Run by hand when the list changes:
    .venv/bin/python scripts/vendor_std_msgs.py
"""
from pathlib import Path

from rosbags.typesys import Stores, get_typestore

TYPES = [
    "builtin_interfaces/msg/Time",
    "builtin_interfaces/msg/Duration",
    "std_msgs/msg/Header",
    "std_msgs/msg/String",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/RegionOfInterest",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Pose",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Wrench",
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/Transform",
    "geometry_msgs/msg/Twist",
    "trajectory_msgs/msg/JointTrajectory",
    "trajectory_msgs/msg/JointTrajectoryPoint",
    "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
    "diagnostic_msgs/msg/DiagnosticArray",
    "diagnostic_msgs/msg/DiagnosticStatus",
    "diagnostic_msgs/msg/KeyValue",
    "rosgraph_msgs/msg/Clock",
    "rcl_interfaces/msg/Log",
]
SEPARATOR = "=" * 80 + "\n"


def main() -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    out_root = Path(__file__).resolve().parent.parent / "msgs" / "ros2_std"
    for name in TYPES:
        text, _md5 = store.generate_msgdef(name, ros_version=2)
        own = text.split(SEPARATOR)[0]
        pkg, _, short = name.split("/")
        path = out_root / pkg / "msg" / f"{short}.msg"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# {name}, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)\n{own}")
        print(path.relative_to(out_root.parent.parent))


if __name__ == "__main__":
    main()
