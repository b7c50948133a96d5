"""The plain launcher (launch_scripts/run_graph.py): starts the graph's nodes with their
parameter files, reports a node that dies and restarts it (up to a limit, then stops the
graph with exit 1), and stops everything cleanly on SIGINT. The ROS 2 launch file reads
the same graph file; without ROS 2 here it is only compiled."""

import os
import py_compile
import re
import signal
import subprocess
import sys

from conftest import REPO_ROOT, wait_until

LAUNCHER = REPO_ROOT / "launch_scripts" / "run_graph.py"


def start(domain_id, tmp_path, *args):
    log = open(tmp_path / "launcher.log", "wb")
    p = subprocess.Popen([sys.executable, str(LAUNCHER), *args], cwd=REPO_ROOT, stdout=log, stderr=log,
                         env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
    return p, tmp_path / "launcher.log"


def pid_of(text, name):
    found = re.findall(rf"started {name} \(pid (\d+)\)", text)
    return int(found[-1]) if found else None


def test_restarts_a_killed_node_and_stops_cleanly(bin_path, domain_id, tmp_path):
    bin_path("feeding-camera")
    bin_path("feeding-action-selector")
    p, log = start(domain_id, tmp_path, "--only", "camera,action_selector", "--max-restarts", "2")
    try:
        text = lambda: log.read_text(errors="replace")  # noqa: E731
        wait_until(lambda: text().count("started on ROS domain") >= 2 or p.poll() is not None, timeout=30,
                   what="both nodes up")
        assert p.poll() is None, text()
        assert "[camera]" in text() and "[action_selector]" in text()
        first = pid_of(text(), "camera")
        os.kill(first, signal.SIGKILL)
        wait_until(lambda: "camera exited with code -9; restart 1/2" in text(), timeout=10, what="the restart report")
        wait_until(lambda: pid_of(text(), "camera") not in (None, first), timeout=10, what="a new camera")
        wait_until(lambda: text().count("started on ROS domain") >= 3, timeout=20, what="the new camera up")
        p.send_signal(signal.SIGINT)
        assert p.wait(30) == 0, text()
        assert re.search(r"stopped camera \(0\), action_selector \(0\)", text()), text()
    finally:
        if p.poll() is None:
            p.kill()


def test_a_node_that_keeps_dying_stops_the_graph(bin_path, domain_id, tmp_path):
    bin_path("feeding-camera")
    # A bad parameter makes the camera exit 2 at once, every time.
    p, log = start(domain_id, tmp_path, "--only", "camera", "--max-restarts", "2", "--", "-p", "queue_size:=0")
    try:
        assert p.wait(60) == 1
        text = log.read_text(errors="replace")
        assert "camera exited with code 2; restart 2/2" in text, text
        assert "restarted 2 times already: stopping the graph" in text, text
        assert "queue_size" in text
    finally:
        if p.poll() is None:
            p.kill()


def test_the_ros2_launch_file_compiles_and_lists_the_graph():
    py_compile.compile(str(REPO_ROOT / "launch_scripts" / "feeding.launch.py"), doraise=True)
    import yaml

    graph = yaml.safe_load((REPO_ROOT / "launch_scripts" / "graph.yaml").read_text())
    for n in graph["nodes"]:
        assert (REPO_ROOT / "target" / "release").exists()
        if n.get("params"):
            assert (REPO_ROOT / n["params"]).is_file(), n


def test_the_simulator_bridge_speaks_the_graphs_names():
    """The names the bridge publishes and serves under are graph.yaml's (the Rust side's
    node_shell::names is checked against the same file by its own test)."""
    import yaml

    sys.path.insert(0, str(REPO_ROOT / "nodes" / "mujoco_bridge"))
    from mujoco_bridge.transport import Topics

    names = yaml.safe_load((REPO_ROOT / "launch_scripts" / "graph.yaml").read_text())["names"]
    t = Topics()
    pairs = {"color": "color_image", "depth": "aligned_depth", "camera_info": "color_info",
             "joint_states": "joint_states", "wrench": "wrench", "trajectory": "joint_trajectory",
             "trajectory_action": "follow_joint_trajectory", "clock": "clock"}
    assert {k: getattr(t, k) for k in pairs} == {k: names[v] for k, v in pairs.items()}
