# geometry_msgs/msg/Point, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
float64 x
float64 y
float64 z
