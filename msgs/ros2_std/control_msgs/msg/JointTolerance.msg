# control_msgs/msg/JointTolerance, as control_msgs 4.x (Humble) and 5.x (Jazzy) define it
# (ros-controls/control_msgs, BSD-3-Clause; not in rosbags' store, so written out here).
# 0 = use the controller's default, negative = no limit.
string name
float64 position
float64 velocity
float64 acceleration
