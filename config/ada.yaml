# Parameters for running beside an ADA-style robot (README: "Beside an ADA-style system").
# Give it to every node: run_graph.py -- --params-file config/ada.yaml; each node reads only
# its own section. The wrist camera crosses between ADA's computers compressed.
camera:
  ros__parameters:
    color_transport: compressed
    depth_transport: compressedDepth
# ADA's arm runs ros2_control's joint_trajectory_controller on rmw_cyclonedds: send the
# commands as FollowJointTrajectory goals, so that a goal the controller refuses or aborts
# stops the attempt at once.
arm_control:
  ros__parameters:
    trajectory_output: action
    controller_rmw: rmw_cyclonedds_cpp
