# builtin_interfaces/msg/Time, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
int32 sec
uint32 nanosec
