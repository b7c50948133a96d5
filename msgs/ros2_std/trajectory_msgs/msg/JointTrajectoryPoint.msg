# trajectory_msgs/msg/JointTrajectoryPoint, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/Duration time_from_start
