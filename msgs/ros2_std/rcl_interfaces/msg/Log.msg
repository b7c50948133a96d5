# rcl_interfaces/msg/Log, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
uint8 DEBUG=10
uint8 INFO=20
uint8 WARN=30
uint8 ERROR=40
uint8 FATAL=50
builtin_interfaces/Time stamp
uint8 level
string name
string msg
string file
string function
uint32 line
