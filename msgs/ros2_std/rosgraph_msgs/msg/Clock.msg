# rosgraph_msgs/msg/Clock, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
builtin_interfaces/Time clock
