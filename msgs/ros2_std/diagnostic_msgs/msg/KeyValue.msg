# diagnostic_msgs/msg/KeyValue, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
string key
string value
