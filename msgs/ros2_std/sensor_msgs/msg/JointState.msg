# sensor_msgs/msg/JointState, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
