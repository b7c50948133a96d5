# Simulated time for every node that keeps time (ROS 2's use_sim_time): the simulator's
# /clock (mujoco_bridge --clock) instead of the system clock. launch_scripts/run_graph.py
# --sim-time adds this file to every node and --clock to the simulator. A simulator that
# falls behind the wall clock (a loaded machine) then slows the whole graph's time with it
# instead of looking like a silent sensor.
/**:
  ros__parameters:
    use_sim_time: true
