# Parameters of feeding-arm-control (ROS 2 parameter file: node name, then ros__parameters).
# Hosts /feeding/acquire_food (feeding_msgs/action/AcquireFood); calls /feeding/select_target;
# subscribes /joint_states, /wireless_ft/ftSensor3 (best effort), /feeding/food_items/scored;
# publishes /jaco_arm_controller/joint_trajectory (or, with trajectory_output: action, sends
# goals to /jaco_arm_controller/follow_joint_trajectory), /feeding/acquisition/trials,
# /diagnostics.
arm_control:
  ros__parameters:
    urdf_path: urdf/jaco_forque.urdf
    base_frame: j2n6s200_link_base
    tip_frame: forkTip
    control_rate_hz: 100.0
    # The lab code's figures: start 8 cm above the food; 4 N while moving in free space;
    # 50 N with food on the fork.
    above_height_m: 0.08
    free_space_force_n: 4.0
    # Skewering is gated by phase, not by food (the robot cannot know an unseen food's
    # stiffness): the skewer ends, and the arm lifts, at 25 N (above the lab's 22 N grab
    # force, the stiffest food's) or at the end of its path; 40 N while skewering is a
    # fault (SAFETY_STOP), under ada_feeding's 50 N extraction limit.
    skewer_force_n: 25.0
    skewer_ceiling_n: 40.0
    food_on_fork_force_n: 50.0
    # Stop when the wrench is silent this long.
    wrench_timeout_ms: 100.0
    # Half the weight of the lightest item (5 g = 0.049 N).
    food_weight_threshold_n: 0.025
    # Success = food still on the fork this long after lifting (the paper: 5 s).
    check_s: 5.0
    # Then move back to where the goal started: the camera's view of the plate, where the
    # person takes the bite.
    return_to_start: true
    # Workspace box around the plate in the base frame; targets outside are refused.
    workspace_min: [0.25, -0.2, 0.0]
    workspace_max: [0.65, 0.2, 0.45]
    perception_max_age_s: 1.0
    selector_timeout_s: 3.0
    # Software tare: the mean of this many wrench samples while the arm is still.
    tare_samples: 25
    # Where commands go: the controller's topic, or its FollowJointTrajectory action
    # (ros2_controllers' joint_trajectory_controller offers both). With the action, a goal
    # the controller rejects, aborts or leaves unanswered for controller_timeout_s stops
    # the attempt (MOTION_FAILED); controller_rmw is the controller's RMW.
    trajectory_output: topic
    controller_rmw: rmw_cyclonedds_cpp
    controller_timeout_s: 1.0
