# geometry_msgs/msg/Transform, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
geometry_msgs/Vector3 translation
geometry_msgs/Quaternion rotation
