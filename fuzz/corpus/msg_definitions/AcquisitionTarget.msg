# The chosen item and action, with the food's pose in the robot base frame.
uint8 VS0=0
uint8 VS90=1
uint8 TV0=2
uint8 TV90=3
uint8 TA0=4
uint8 TA90=5

# header: robot base frame.
std_msgs/Header header
string item_id
# One of VS0 .. TA90.
uint8 action
float32 expected_success
geometry_msgs/Pose food_pose
float32 skewer_force_n
