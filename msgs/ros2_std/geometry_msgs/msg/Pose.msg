# geometry_msgs/msg/Pose, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
