"""ROS 2 launch file of the feeding graph, for a machine with ROS 2 installed:

    ros2 launch launch_scripts/feeding.launch.py              # the nodes of graph.yaml
    ros2 launch launch_scripts/feeding.launch.py sim:=true    # plus the MuJoCo simulator

Starts the same processes as launch_scripts/run_graph.py (the list is
launch_scripts/graph.yaml), each with its parameter file from config/, and restarts a node
that dies (respawn, 2 s delay). Run from the repository root.
"""
from pathlib import Path

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration

ROOT = Path(__file__).resolve().parent.parent


def generate_launch_description():
    graph = yaml.safe_load((ROOT / "launch_scripts" / "graph.yaml").read_text())
    actions = [DeclareLaunchArgument("sim", default_value="false", description="start the MuJoCo simulator")]
    for n in graph["nodes"]:
        cmd = [str(ROOT / "target" / "release" / n["executable"]), "--ros-args", "-r", f"__node:={n['name']}"]
        if n.get("params"):
            cmd += ["--params-file", str(ROOT / n["params"])]
        actions.append(ExecuteProcess(cmd=cmd, name=n["name"], cwd=str(ROOT), output="screen", respawn=True,
                                      respawn_delay=2.0))
    sim = graph.get("simulator")
    if sim:
        actions.append(ExecuteProcess(
            cmd=["python3", "-m", sim["module"], *[str(x) for x in sim.get("args", [])]],
            name=sim["name"], cwd=str(ROOT), output="screen",
            additional_env={"PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "egl"},
            condition=IfCondition(LaunchConfiguration("sim"))))
    return LaunchDescription(actions)
