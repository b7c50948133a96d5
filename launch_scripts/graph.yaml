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
