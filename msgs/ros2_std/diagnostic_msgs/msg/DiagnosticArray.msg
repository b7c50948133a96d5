# diagnostic_msgs/msg/DiagnosticArray, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
std_msgs/Header header
diagnostic_msgs/DiagnosticStatus[] status
