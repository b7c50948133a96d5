# For tests/test_follow_joint_trajectory.py: arm_control sends its trajectories as goals of
# the controller's follow_joint_trajectory action (the simulator serves it in
# rmw_cyclonedds' layout), not on the topic.
arm_control:
  ros__parameters:
    trajectory_output: action
    controller_rmw: rmw_cyclonedds_cpp
