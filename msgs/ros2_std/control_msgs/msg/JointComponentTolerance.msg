# control_msgs/msg/JointComponentTolerance, as control_msgs 4.x (Humble) and 5.x (Jazzy)
# define it (ros-controls/control_msgs, BSD-3-Clause).
uint16 X_AXIS=1
uint16 Y_AXIS=2
uint16 Z_AXIS=3
uint16 TRANSLATION=4
uint16 ROTATION=5
string joint_name
uint16 component
float64 position
float64 velocity
float64 acceleration
