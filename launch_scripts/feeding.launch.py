"""ROS 2 launch file of the feeding graph, for a machine with ROS 2 installed:

    ros2 launch launch_scripts/feeding.launch.py              # the nodes of graph.yaml
    ros2 launch launch_scripts/feeding.launch.py sim:=true    # plus the MuJoCo simulator
    ros2 launch launch_scripts/feeding.launch.py sim:=true use_sim_time:=true   # in its /clock

Starts the same processes as launch_scripts/run_graph.py (the list is
launch_scripts/graph.yaml), each with its parameter file from config/, and restarts a node
that dies (respawn, 2 s delay). With use_sim_time:=true every node also takes
config/sim_time.yaml and the simulator publishes /clock (as run_graph.py --sim-time). Run
from the repository root.
"""
from pathlib import Path

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression

ROOT = Path(__file__).resolve().parent.parent


def generate_launch_description():
    graph = yaml.safe_load((ROOT / "launch_scripts" / "graph.yaml").read_text())
    actions = [DeclareLaunchArgument("sim", default_value="false", description="start the MuJoCo simulator"),
               DeclareLaunchArgument("use_sim_time", default_value="false",
                                     description="the simulator's /clock for every node")]
    sim_time = LaunchConfiguration("use_sim_time")
    for n in graph["nodes"]:
        cmd = [str(ROOT / "target" / "release" / n["executable"]), "--ros-args", "-r", f"__node:={n['name']}"]
        if n.get("params"):
            cmd += ["--params-file", str(ROOT / n["params"])]
        for extra, cond in (([], UnlessCondition(sim_time)),
                            (["--params-file", str(ROOT / "config" / "sim_time.yaml")], IfCondition(sim_time))):
            actions.append(ExecuteProcess(cmd=cmd + extra, name=n["name"], cwd=str(ROOT), output="screen",
                                          respawn=True, respawn_delay=2.0, condition=cond))
    sim = graph.get("simulator")
    if sim:
        args = ["python3", "-m", sim["module"], *[str(x) for x in sim.get("args", [])]]
        for extra, cond in (([], "false"), (["--clock"], "true")):
            actions.append(ExecuteProcess(
                cmd=args + extra, name=sim["name"], cwd=str(ROOT), output="screen",
                additional_env={"PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "egl"},
                condition=IfCondition(PythonExpression(["'", LaunchConfiguration("sim"), "' == 'true' and '",
                                                        sim_time, f"' == '{cond}'"]))))
    return LaunchDescription(actions)
