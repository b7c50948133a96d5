"""Soak test (issue 8, outside CI): the whole graph with the simulator in simulated time
clears the same plate again and again (`feeding clear-plate`, the bridge reset between
plates through `/sim/faults`), and the memory (VmRSS), threads and open file descriptors
of every node are sampled from /proc after each plate. Reports the growth from the
first plate to the last (target: RSS under 5 %, no thread or descriptor leak) and writes
bench/SOAK.md.

    launch_scripts/netns_run.sh .venv/bin/python bench/soak.py [PLATES]    # default 50
"""
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))
from mujoco_bridge import ros2_types as rt  # noqa: E402

DOMAIN = 88
NODES = ["camera", "detection", "env_classifier", "spanet", "action_selector", "arm_control", "debug_image"]


def proc_stats(pid):
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        rss = int(re.search(r"VmRSS:\s+(\d+) kB", status).group(1))
        threads = int(re.search(r"Threads:\s+(\d+)", status).group(1))
        fds = len(os.listdir(f"/proc/{pid}/fd"))
        return {"rss_kb": rss, "threads": threads, "fds": fds}
    except (OSError, AttributeError):
        return None


def main():
    plates = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "MUJOCO_GL": "osmesa"}
    log = Path("/tmp/soak_graph.log")
    from cyclonedds.domain import DomainParticipant

    dp = DomainParticipant(DOMAIN)
    faults = rt.writer(dp, "std_msgs/msg/String", "/sim/faults", rt.qos(depth=10))
    graph = subprocess.Popen([sys.executable, ROOT / "launch_scripts" / "run_graph.py", "--sim", "--sim-time",
                              "--sim-args", "--scene config/scenes/ci_plate.yaml --camera-rate 10",
                              "--max-restarts", "0"], stderr=open(log, "w"), env=env, cwd=ROOT)
    deadline = time.monotonic() + 60
    while "action /feeding/acquire_food" not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.5)
    pids = {n: int(p) for n, p in re.findall(r"started (\w+) \(pid (\d+)\)", log.read_text())}
    samples, outcomes = [], []
    t0 = time.monotonic()
    try:
        for k in range(plates):
            faults.write(rt.String(data=json.dumps({"reset": True})))
            time.sleep(3.0)
            r = subprocess.run([BIN / "feeding", "clear-plate", "--timeout", "600", "--report", "/tmp/soak_plate.json"],
                               capture_output=True, text=True, env=env, cwd=ROOT, timeout=700)
            rep = json.loads(Path("/tmp/soak_plate.json").read_text())
            outcomes.append((r.returncode, rep["acquired"], rep["tries"]))
            samples.append({n: proc_stats(pids[n]) for n in NODES if n in pids})
            alive = graph.poll() is None
            print(f"plate {k + 1}/{plates}: exit {r.returncode}, {rep['acquired']} acquired in {rep['tries']} tries; "
                  f"RSS MB " + ", ".join(f"{n} {s['rss_kb'] / 1024:.0f}" for n, s in samples[-1].items() if s),
                  file=sys.stderr, flush=True)
            if not alive:
                print("the graph stopped", file=sys.stderr)
                break
    finally:
        graph.send_signal(2)
        graph.wait(30)
    wall = time.monotonic() - t0
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    rows = []
    # Growth from after the second plate (caches, models and DDS discovery settled) to the end.
    base = samples[1] if len(samples) > 2 else samples[0]
    last = samples[-1]
    for n in NODES:
        a, b = base.get(n), last.get(n)
        if not a or not b:
            rows.append(f"| {n} | gone | | | |")
            continue
        growth = (b["rss_kb"] - a["rss_kb"]) / a["rss_kb"] * 100
        rows.append(f"| {n} | {a['rss_kb'] / 1024:.1f} -> {b['rss_kb'] / 1024:.1f} | {growth:+.1f} % | "
                    f"{a['threads']} -> {b['threads']} | {a['fds']} -> {b['fds']} |")
    cleared = sum(1 for c, a, t in outcomes if c == 0)
    lines = [
        "# Soak: the same plate cleared again and again",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}: {len(outcomes)} plates (config/scenes/ci_plate.yaml, reset between plates), "
        f"{wall / 60:.0f} min; {cleared} cleared, {sum(a for _, a, _ in outcomes)} items acquired in "
        f"{sum(t for _, _, t in outcomes)} tries. Rerun: `launch_scripts/netns_run.sh .venv/bin/python bench/soak.py "
        f"{plates}`.",
        "",
        "| node | RSS MB after plate 2 -> last | growth | threads | open fds |",
        "|---|---|---|---|---|",
        *rows,
    ]
    (ROOT / "bench" / "SOAK.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
