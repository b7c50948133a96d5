# trajectory_msgs/msg/MultiDOFJointTrajectoryPoint, from ROS 2 Jazzy (vendored by scripts/vendor_std_msgs.py)
geometry_msgs/Transform[] transforms
geometry_msgs/Twist[] velocities
geometry_msgs/Twist[] accelerations
builtin_interfaces/Duration time_from_start
