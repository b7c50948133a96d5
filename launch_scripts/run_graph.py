#!/usr/bin/env python3
"""Starts the feeding graph without ROS 2 installed (launch_scripts/graph.yaml lists the
nodes), optionally with the MuJoCo simulator, and supervises it: every process's stderr is
prefixed with its name; a node that dies is reported with its exit code and restarted, at
most --max-restarts times (then the whole graph stops with exit code 1); SIGINT/SIGTERM
stop every process cleanly (SIGINT, then SIGKILL after --stop-timeout s).

    launch_scripts/run_graph.py [--sim] [--only camera,detection] [--duration S]
        [--max-restarts N] [--keystore DIR] [-- EXTRA ROS ARGS FOR EVERY NODE]

With --keystore, every node runs with ROS 2 security enforced (ROS_SECURITY_ENABLE=true,
ROS_SECURITY_STRATEGY=Enforce, ROS_SECURITY_KEYSTORE=DIR) in its own enclave
/feeding/<node name>; make them with scripts/make_keystore.sh DIR /feeding/camera ...

DDS discovery reaches every interface the machine has: on a development machine run it
inside launch_scripts/netns_run.sh.
"""
import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load_graph(path: Path) -> dict:
    try:
        import yaml
    except ImportError:
        sys.exit("run_graph.py: needs PyYAML (the repo's .venv has it: .venv/bin/python launch_scripts/run_graph.py)")
    try:
        graph = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        sys.exit(f"run_graph.py: {path}: {e}")
    if not isinstance(graph, dict) or not isinstance(graph.get("nodes"), list):
        sys.exit(f"run_graph.py: {path}: needs a `nodes:` list")
    for n in graph["nodes"]:
        if not isinstance(n, dict) or "name" not in n or "executable" not in n:
            sys.exit(f"run_graph.py: {path}: every node needs `name` and `executable`: {n!r}")
    return graph


class Managed:
    """One supervised process."""

    def __init__(self, name, argv, env):
        self.name, self.argv, self.env = name, argv, env
        self.proc = None
        self.restarts = 0
        self.started_at = 0.0
        self.pump = None

    def start(self):
        self.proc = subprocess.Popen(self.argv, cwd=ROOT, env=self.env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.started_at = time.monotonic()
        self.pump = threading.Thread(target=self._pump, args=(self.proc,), name=f"log-{self.name}", daemon=True)
        self.pump.start()

    def drain(self, timeout: float = 2.0):
        """Waits until the exited process's last lines are relayed (its pipe closes when it
        exits), so its reason comes before ours and none is lost when we exit."""
        if self.pump is not None:
            self.pump.join(timeout)

    def _pump(self, proc):
        for line in iter(proc.stdout.readline, b""):
            sys.stderr.write(f"[{self.name}] {line.decode(errors='replace')}")
        proc.stdout.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--graph", type=Path, default=ROOT / "launch_scripts" / "graph.yaml")
    ap.add_argument("--sim", action="store_true", help="also start the MuJoCo simulator")
    ap.add_argument("--sim-args", default=None, help="simulator arguments instead of the graph file's")
    ap.add_argument("--sim-time", action="store_true",
                    help="simulated time: the simulator publishes /clock, every node takes config/sim_time.yaml")
    ap.add_argument("--only", default=None, help="comma-separated node names to start")
    ap.add_argument("--max-restarts", type=int, default=3)
    ap.add_argument("--stop-timeout", type=float, default=5.0)
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--keystore", type=Path, default=None,
                    help="run every node with ROS 2 security enforced, enclave /feeding/<node> of this keystore")
    ap.add_argument("ros_args", nargs=argparse.REMAINDER, help="after --: ROS arguments for every node")
    a = ap.parse_args()
    extra = [x for x in a.ros_args if x != "--"]
    graph = load_graph(a.graph)
    only = set(a.only.split(",")) if a.only else None
    env = dict(os.environ)
    if a.keystore is not None:
        if a.sim:
            print("run_graph.py: --keystore with --sim: the simulator speaks DDS without security, so a secured "
                  "graph could not hear it; secure the graph beside secured robot drivers", file=sys.stderr)
            return 2
        env.update({"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
                    "ROS_SECURITY_KEYSTORE": str(a.keystore.resolve())})
        env.pop("ROS_SECURITY_ENCLAVE_OVERRIDE", None)
    bins = Path(os.environ.get("FEEDING_BIN_DIR") or ROOT / "target" / "release")
    procs = []
    for n in graph["nodes"]:
        if only and n["name"] not in only:
            continue
        exe = bins / n["executable"]
        if not exe.exists():
            print(f"run_graph.py: {exe} is missing: build with `cargo build --release`", file=sys.stderr)
            return 2
        argv = [str(exe), "--ros-args"]
        if a.keystore is not None:
            argv += ["--enclave", f"/feeding/{n['name']}"]
        if n.get("params"):
            argv += ["--params-file", str(ROOT / n["params"])]
        if a.sim_time:
            argv += ["--params-file", str(ROOT / "config" / "sim_time.yaml")]
        argv += extra
        procs.append(Managed(n["name"], argv, env))
    if only and not procs:
        print(f"run_graph.py: no node named {a.only} in {a.graph}", file=sys.stderr)
        return 2
    if a.sim:
        sim = graph.get("simulator") or {}
        sim_env = {**env, "PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge"),
                   "MUJOCO_GL": env.get("MUJOCO_GL", "osmesa")}
        args = a.sim_args.split() if a.sim_args is not None else [str(x) for x in sim.get("args", [])]
        if a.sim_time and "--clock" not in args:
            args.append("--clock")
        venv_py = ROOT / ".venv" / "bin" / "python"
        py = str(venv_py) if venv_py.exists() else sys.executable
        procs.insert(0, Managed(sim.get("name", "mujoco_bridge"), [py, "-m", sim.get("module", "mujoco_bridge"), *args],
                                sim_env))
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    for p in procs:
        p.start()
        print(f"run_graph.py: started {p.name} (pid {p.proc.pid})", file=sys.stderr)
    deadline = time.monotonic() + a.duration if a.duration else None
    status = 0
    while not stop.is_set():
        if deadline and time.monotonic() >= deadline:
            break
        for p in procs:
            rc = p.proc.poll()
            if rc is None:
                continue
            p.drain()
            if p.restarts >= a.max_restarts:
                print(f"run_graph.py: {p.name} exited with code {rc} and was restarted {p.restarts} times "
                      "already: stopping the graph", file=sys.stderr)
                status = 1
                stop.set()
                break
            p.restarts += 1
            print(f"run_graph.py: {p.name} exited with code {rc}; restart {p.restarts}/{a.max_restarts}",
                  file=sys.stderr)
            p.start()
            print(f"run_graph.py: started {p.name} (pid {p.proc.pid})", file=sys.stderr)
        stop.wait(0.2)
    # Stop everything: SIGINT (each node shuts down cleanly), then SIGKILL.
    for p in procs:
        if p.proc.poll() is None:
            p.proc.send_signal(signal.SIGINT)
    end = time.monotonic() + a.stop_timeout
    for p in procs:
        try:
            p.proc.wait(max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"run_graph.py: {p.name} did not stop in {a.stop_timeout} s: killed", file=sys.stderr)
            p.proc.kill()
            p.proc.wait(5)
            status = status or 1
    for p in procs:
        p.drain()
    print("run_graph.py: stopped " + ", ".join(f"{p.name} ({p.proc.returncode})" for p in procs), file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
