# sensor_msgs/msg/Image, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
