# geometry_msgs/msg/Wrench, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
geometry_msgs/Vector3 force
geometry_msgs/Vector3 torque
