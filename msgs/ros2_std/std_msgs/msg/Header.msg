# std_msgs/msg/Header, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
builtin_interfaces/Time stamp
string frame_id
