# geometry_msgs/msg/PoseStamped, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
std_msgs/Header header
geometry_msgs/Pose pose
