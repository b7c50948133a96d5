# geometry_msgs/msg/Twist, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular
