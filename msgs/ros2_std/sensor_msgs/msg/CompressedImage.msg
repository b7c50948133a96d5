# sensor_msgs/msg/CompressedImage, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
std_msgs/Header header
string format
uint8[] data
