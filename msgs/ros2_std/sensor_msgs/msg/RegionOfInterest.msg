# sensor_msgs/msg/RegionOfInterest, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
