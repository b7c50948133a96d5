# std_msgs/msg/String, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
string data
