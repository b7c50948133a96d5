# geometry_msgs/msg/Quaternion, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
float64 x
float64 y
float64 z
float64 w
