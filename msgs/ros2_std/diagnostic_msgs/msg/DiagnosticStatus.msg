# diagnostic_msgs/msg/DiagnosticStatus, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3
byte level
string name
string message
string hardware_id
diagnostic_msgs/KeyValue[] values
