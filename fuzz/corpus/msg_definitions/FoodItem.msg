# One food item on the plate, filled in stage by stage.
uint8 UNKNOWN=0
uint8 ISOLATED=1
uint8 WALL=2
uint8 STACK=3

# Stable across frames (nearest-box tracker).
string id
string label
float32 detection_score
sensor_msgs/RegionOfInterest box
# One of UNKNOWN, ISOLATED, WALL, STACK.
uint8 environment
# 6 values in the action order VS0 VS90 TV0 TV90 TA0 TA90; empty until scored.
float32[] success_rates
# The two end points of the skewering axis in image pixels; empty until scored.
geometry_msgs/Point[] skewer_axis_px
# Item centre in the camera optical frame, x along the skewering axis.
geometry_msgs/Pose pose
