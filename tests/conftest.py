"""Shared fixtures for the interop tests.

- ``domain_id``: a ROS domain id unique to the test (10, 11, ...); DDS tests refuse to run
  unless the process sits in a loopback-only network namespace
  (``launch_scripts/netns_run.sh .venv/bin/python -m pytest tests``).
- ``participant``: a Cyclone DDS participant on that domain.
- ``bin_path(name)``: ``<repo>/target/release/<name>`` (or ``$FEEDING_BIN_DIR/<name>``); if
  missing the test skips, or fails when ``CI=true``.
- ``launch(args)``: starts a child with ``ROS_DOMAIN_ID`` set, stdout/stderr in files; at
  teardown it gets SIGINT, then SIGKILL after 5 s, and its stderr is printed if the test failed.
"""

import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

# MuJoCo picks its GL backend when first imported: CPU rendering (OSMesa), no display.
os.environ.setdefault("MUJOCO_GL", "osmesa")

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "nodes" / "mujoco_bridge"))

REPO_ROOT = Path(__file__).resolve().parent.parent
# The graph's topic, service and action names (launch_scripts/graph.yaml `names:`, the same
# as node_shell::names on the Rust side: a test on each side checks it).
NAMES = yaml.safe_load((REPO_ROOT / "launch_scripts" / "graph.yaml").read_text())["names"]
RELEASE_DIR = Path(os.environ.get("FEEDING_BIN_DIR") or REPO_ROOT / "target" / "release")
_domain_ids = itertools.count(10)


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() == "true"


def require_loopback_netns() -> None:
    """Skip (fail under CI) unless lo is the only network interface: DDS stays off the LAN."""
    names = sorted(name for _, name in socket.if_nameindex())
    if names != ["lo"]:
        msg = (f"DDS tests must run in a loopback-only network namespace (interfaces: {names}); "
               "use launch_scripts/netns_run.sh .venv/bin/python -m pytest tests")
        pytest.fail(msg) if in_ci() else pytest.skip(msg)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def _failed(request) -> bool:
    node = request.node
    return any(getattr(node, f"rep_{w}", None) is not None and getattr(node, f"rep_{w}").failed
               for w in ("setup", "call"))


@pytest.fixture
def domain_id() -> int:
    require_loopback_netns()
    did = next(_domain_ids)
    assert did <= 232, "ran out of DDS domain ids"
    return did


@pytest.fixture
def participant(domain_id):
    from cyclonedds.domain import DomainParticipant

    dp = DomainParticipant(domain_id)
    yield dp
    del dp


@pytest.fixture
def bin_path():
    def find(name: str) -> Path:
        path = RELEASE_DIR / name
        if not (path.is_file() and os.access(path, os.X_OK)):
            msg = f"binary {path} is missing: build it with `cargo build --release`"
            if in_ci():
                pytest.fail(msg + " (CI=true, so this is an error)")
            pytest.skip(msg)
        return path

    return find


class Proc:
    """A child process whose stdout/stderr go to files."""

    def __init__(self, args, env, workdir: Path, tag: str):
        self.args = [str(a) for a in args]
        self.stdout_path = workdir / f"{tag}.stdout"
        self.stderr_path = workdir / f"{tag}.stderr"
        self._out = open(self.stdout_path, "wb")
        self._err = open(self.stderr_path, "wb")
        self.popen = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=self._out,
                                      stderr=self._err, env=env, cwd=REPO_ROOT)

    def running(self) -> bool:
        return self.popen.poll() is None

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def stdout_lines(self) -> list[str]:
        """Complete lines written so far (a trailing partial line is left out)."""
        text = self.stdout()
        lines = text.split("\n")
        return [ln for ln in lines[:-1] if ln.strip()]

    def json_lines(self) -> list[dict]:
        out = []
        for ln in self.stdout_lines():
            ln = ln.strip()
            if ln.startswith("{"):
                try:
                    out.append(json.loads(ln))
                except json.JSONDecodeError:
                    pass
        return out

    def interrupt(self, timeout: float = 5.0) -> int:
        """SIGINT, wait up to ``timeout`` s, then SIGKILL; returns the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=5)
        self._out.close()
        self._err.close()
        return self.popen.returncode

    def describe(self) -> str:
        return (f"$ {' '.join(self.args)}\n(exit code {self.popen.returncode})\n"
                f"--- stderr ---\n{self.stderr()[-20000:]}\n--- stdout (tail) ---\n"
                f"{self.stdout()[-4000:]}")


@pytest.fixture
def launch(request, domain_id, tmp_path):
    procs: list[Proc] = []

    def start(args, env=None, tag=None) -> Proc:
        full_env = dict(os.environ)
        full_env["ROS_DOMAIN_ID"] = str(domain_id)
        full_env.setdefault("RUST_BACKTRACE", "1")
        full_env.update(env or {})
        proc = Proc(args, full_env, tmp_path, tag or f"{Path(str(args[0])).name}-{len(procs)}")
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        proc.interrupt()
    if _failed(request):
        for proc in procs:
            print(proc.describe())


def started_recording(proc: Proc, topics) -> bool:
    """Whether ``feeding bag record`` has matched a publisher of each topic: its line
    "recording TOPIC (TYPE, QOS)", not the start-up line that lists the wanted topics."""
    return all(f"recording {t} (" in proc.stderr() for t in topics)


def wait_until(predicate, timeout: float, interval: float = 0.05, what: str = "condition"):
    """Poll ``predicate`` until it returns a truthy value (returned) or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def wait_matched(*endpoints, timeout: float = 20.0, settle: float = 0.5):
    """Wait until each Cyclone DataWriter has a matched subscription and each DataReader a
    matched publication, then ``settle`` s more for the remote side to match back (fails
    after ``timeout`` s). ROS topics here are volatile: a sample written before discovery
    matched both ends is not delivered, which a fixed sleep only makes unlikely."""
    def matched(e):
        return e.get_matched_subscriptions() if hasattr(e, "write") else e.get_matched_publications()
    for e in endpoints:
        wait_until(lambda: matched(e), timeout=timeout, what=f"{e.topic.name} to match")
    time.sleep(settle)


def wait_probe_catalogue(proc: Proc, timeout: float = 15.0) -> dict[str, dict]:
    """The JSON lines ``feeding-msg-probe publish`` prints on start, keyed by type name,
    once every type the contract requires is listed (fails after ``timeout`` s)."""
    from mujoco_bridge import ros2_types as rt

    def ready():
        if not proc.running():
            pytest.fail(f"feeding-msg-probe exited early\n{proc.describe()}")
        lines = {d["type"]: d for d in proc.json_lines() if "type" in d}
        return lines if all(t in lines for t in rt.REQUIRED_TYPES) else None

    deadline = time.monotonic() + timeout
    while True:
        lines = ready()
        if lines:
            return lines
        if time.monotonic() > deadline:
            have = sorted(d.get("type", "?") for d in proc.json_lines())
            missing = sorted(set(rt.REQUIRED_TYPES) - set(have))
            pytest.fail(f"feeding-msg-probe listed {have}; missing {missing} after {timeout} s")
        time.sleep(0.1)


def start_sim_graph(launch, scene: Path, sim_args: str = "", max_restarts: int = 0, ros_args=()):
    """The whole graph with the MuJoCo bridge on ``scene`` in simulated time
    (launch_scripts/run_graph.py --sim --sim-time), once its action server is up.
    ``ros_args`` go to every node (after their own parameter files); the page's server
    listens on a free port on loopback unless they say otherwise."""
    any_port = REPO_ROOT / "tests" / "data" / "web_ui_any_port.yaml"
    graph = launch([sys.executable, REPO_ROOT / "launch_scripts" / "run_graph.py", "--sim", "--sim-time",
                    "--sim-args", f"--scene {scene} --camera-rate 10 {sim_args}".strip(),
                    "--max-restarts", str(max_restarts), "--", "--params-file", any_port, *ros_args],
                   env={"MUJOCO_GL": "osmesa"}, tag="graph")
    wait_until(lambda: "action /feeding/acquire_food" in graph.stderr() or not graph.running(), timeout=60,
               what="the graph to start")
    assert graph.running(), graph.describe()
    return graph


def ros_time_now(offset_s: float = 0.0):
    """builtin_interfaces/Time of the wall clock plus ``offset_s``, for the Cyclone peers."""
    from mujoco_bridge import ros2_types as rt

    ns = time.time_ns() + int(offset_s * 1e9)
    return rt.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def scored_item(id_, label, rates, x):
    """A scored FoodItem as feeding-spanet publishes it (ISOLATED, in the camera frame)."""
    from mujoco_bridge import ros2_types as rt

    return rt.FoodItem(id=id_, label=label, detection_score=0.9, environment=1, success_rates=rates,
                       pose=rt.Pose(position=rt.Point(x=x, y=0.02, z=0.3),
                                    orientation=rt.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
