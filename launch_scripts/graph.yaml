# The node graph, one entry per process: what both launchers start
# (launch_scripts/run_graph.py without ROS 2, launch_scripts/feeding.launch.py with it).
# Binaries are target/release/<executable>; params files are relative to the repo root.
nodes:
  - name: camera
    executable: feeding-camera
    params: config/camera.yaml
  - name: detection
    executable: feeding-detection
    params: config/detection.yaml
  - name: env_classifier
    executable: feeding-env-classifier
    params: config/env_classifier.yaml
  - name: spanet
    executable: feeding-spanet
    params: config/spanet.yaml
  - name: action_selector
    executable: feeding-action-selector
    params: config/action_selector.yaml
  - name: arm_control
    executable: feeding-arm-control
    params: config/arm_control.yaml
  - name: debug_image
    executable: feeding-debug-image
  - name: web_ui
    executable: feeding-web-ui
    params: config/web_ui.yaml
# The simulator stands in for the JACO, the forque and the camera (run_graph.py --sim).
simulator:
  name: mujoco_bridge
  module: mujoco_bridge
  args: [--scene, config/scenes/demo_plate.yaml]
# The graph's topic, service and action names (the real drivers' names where they have
# one). The Rust side has the same names in node_shell/src/names.rs, and a test there
# fails when the two differ; the launchers, the simulator bridge and the Python tests read
# them from here. Remap any of them with --ros-args -r.
names:
  color_image: /camera/color/image_raw
  color_info: /camera/color/camera_info
  aligned_depth: /camera/aligned_depth_to_color/image_raw
  joint_states: /joint_states
  wrench: /wireless_ft/ftSensor3
  joint_trajectory: /jaco_arm_controller/joint_trajectory
  follow_joint_trajectory: /jaco_arm_controller/follow_joint_trajectory
  clock: /clock
  diagnostics: /diagnostics
  rgbd: /feeding/rgbd
  items_detected: /feeding/food_items/detected
  items_classified: /feeding/food_items/classified
  items_scored: /feeding/food_items/scored
  debug_image: /feeding/debug_image
  target: /feeding/acquisition/target
  trials: /feeding/acquisition/trials
  select_target: /feeding/select_target
  acquire_food: /feeding/acquire_food
  rosout: /rosout
