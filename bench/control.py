"""Control benchmarks of feeding-arm-control as a process over DDS (issue 6): the control
loop's rate and period jitter (the node's own /diagnostics: tick-to-tick p50/p99/max over
each second), and the delay from a wrench sample over the free-space limit to the hold
command, measured at the node's boundary: a Cyclone DDS peer (this script) plays the arm
and the forque (joint states 100 Hz, wrench 500 Hz, as the Bota/ATI forques can stream),
and perception (one scored item from the replay golden, restamped); for each of N goals
(`feeding acquire`) it publishes one spiking sample (20 N) once the goal is moving above
the food and times the one-point hold trajectory's arrival (both clocks on this host).

Run by `launch_scripts/netns_run.sh .venv/bin/python bench/control.py [N]`; writes
bench/CONTROL.md. Targets: loop at 100 Hz or faster, stop within 10 ms of the sample.
"""
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))
from mujoco_bridge import ros2_types as rt  # noqa: E402

DOMAIN = 77
JOINTS = [f"j2n6s200_joint_{i}" for i in range(1, 7)]


def home_q():
    from mujoco_bridge import scene as scene_mod
    from mujoco_bridge.__main__ import home_pose
    from mujoco_bridge.sim import Sim, load_success_table

    sc = scene_mod.load(ROOT / "config" / "scenes" / "demo_plate.yaml")
    sim = Sim(sc, ROOT / "urdf" / "jaco_forque.urdf", load_success_table(ROOT / "config" / "food_success_rates.yaml"))
    q, _, _ = home_pose(sim, 0.26)
    return [float(x) for x in q]


def golden_item():
    for line in open(ROOT / "tests" / "golden" / "plate_demo.replay.jsonl"):
        doc = json.loads(line)
        if doc.get("topic") == "/feeding/food_items/scored" and doc.get("items"):
            for it in doc["items"]:
                if it["label"] == "carrot":
                    return it
    raise SystemExit("no scored carrot in the golden file")


def stamp_now():
    ns = time.time_ns()
    return rt.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def pct(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(round((len(v) - 1) * p)))] if v else float("nan")


def main():
    n_goals = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN)
    env = {**os.environ}
    from cyclonedds.domain import DomainParticipant

    dp = DomainParticipant(DOMAIN)
    w_js = rt.writer(dp, "sensor_msgs/msg/JointState", "/joint_states", rt.qos(depth=10))
    w_ft = rt.writer(dp, "geometry_msgs/msg/WrenchStamped", "/wireless_ft/ftSensor3", rt.qos(reliable=False, depth=5))
    w_sc = rt.writer(dp, "feeding_msgs/msg/FoodItemArray", "/feeding/food_items/scored", rt.qos(depth=5))
    r_cmd = rt.reader(dp, "trajectory_msgs/msg/JointTrajectory", "/jaco_arm_controller/joint_trajectory",
                      rt.qos(depth=100))
    r_diag = rt.reader(dp, "diagnostic_msgs/msg/DiagnosticArray", "/diagnostics", rt.qos(depth=1000))
    q = home_q()
    g = golden_item()
    x, y, w, h = g["box"]
    ox, oy, oz, ow = g["orientation"]
    item = rt.FoodItem(id="item-1", label=g["label"], detection_score=g["score"],
                       box=rt.RegionOfInterest(x_offset=x, y_offset=y, width=w, height=h, do_rectify=False),
                       environment=g["env"], success_rates=[float(r) for r in g["rates"]],
                       skewer_axis_px=[rt.Point(x=p[0], y=p[1], z=0.0) for p in g["axis_px"]],
                       pose=rt.Pose(position=rt.Point(*g["position"]), orientation=rt.Quaternion(ox, oy, oz, ow)))

    cfg = ROOT / "config"
    procs = [subprocess.Popen([BIN / "feeding-arm-control", "--ros-args", "--params-file", cfg / "arm_control.yaml"],
                              stderr=open("/tmp/bench_control_arm.log", "w"), env=env, cwd=ROOT),
             subprocess.Popen([BIN / "feeding-action-selector", "--ros-args", "--params-file",
                               cfg / "action_selector.yaml"], stderr=open("/tmp/bench_control_sel.log", "w"),
                              env=env, cwd=ROOT)]
    state = {"spike": False, "t_spike": None, "stop": False}
    holds = []
    lock = threading.Lock()
    rng = np.random.default_rng(0)

    def publish():
        t0 = time.perf_counter()
        k = 0
        while not state["stop"]:
            k += 1
            due = t0 + k * 0.002
            time.sleep(max(0.0, due - time.perf_counter()))
            f = rng.normal(0, 0.03, 3)
            with lock:
                spike = state["spike"]
                state["spike"] = False
                if spike:
                    f[2] += 20.0
                    state["t_spike"] = time.perf_counter_ns()
            w_ft.write(rt.WrenchStamped(header=rt.Header(stamp=stamp_now(), frame_id="forque_ft_sensor"),
                                        wrench=rt.Wrench(force=rt.Vector3(*map(float, f)),
                                                         torque=rt.Vector3(0.0, 0.0, 0.0))))
            if k % 5 == 0:
                w_js.write(rt.JointState(header=rt.Header(stamp=stamp_now(), frame_id=""), name=JOINTS,
                                         position=q, velocity=[0.0] * 6, effort=[]))
            if k % 50 == 0:
                w_sc.write(rt.FoodItemArray(header=rt.Header(stamp=stamp_now(), frame_id="camera_color_optical_frame"),
                                            items=[item], plate=rt.Plate()))

    def listen():
        while not state["stop"]:
            for c in rt.take_all(r_cmd):
                t = time.perf_counter_ns()
                with lock:
                    ts = state["t_spike"]
                if len(c.points) == 1 and ts is not None:
                    holds.append((t - ts) / 1e6)
                    with lock:
                        state["t_spike"] = None
            time.sleep(0.0002)

    threads = [threading.Thread(target=publish, name="fake-arm"), threading.Thread(target=listen, name="listener")]
    for t in threads:
        t.start()
    time.sleep(3.0)
    results = []
    try:
        for _ in range(n_goals):
            p = subprocess.Popen([BIN / "feeding", "acquire", "--timeout", "20"], stdout=subprocess.PIPE, text=True,
                                 env=env, cwd=ROOT)
            spiked = False
            for line in p.stdout:
                if '"moving_above"' in line and not spiked:
                    time.sleep(0.2)
                    with lock:
                        state["spike"] = True
                    spiked = True
                if '"result"' in line:
                    results.append(json.loads(line)["result"]["status"])
            p.wait(30)
            time.sleep(0.3)
        time.sleep(1.5)
        diags = []
        for d in rt.take_all(r_diag):
            vals = {kv.key: kv.value for kv in d.status[0].values}
            if "loop_rate_hz" in vals:
                diags.append({k: float(vals[k]) for k in ("loop_rate_hz", "loop_period_p50_ms", "loop_period_p99_ms",
                                                          "loop_period_max_ms")})
    finally:
        state["stop"] = True
        for t in threads:
            t.join()
        for p in procs:
            p.send_signal(2)
            p.wait(10)
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    rates = [d["loop_rate_hz"] for d in diags]
    p99s = [d["loop_period_p99_ms"] for d in diags]
    maxs = [d["loop_period_max_ms"] for d in diags]
    lines = [
        "# Control benchmarks (feeding-arm-control over DDS)",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}. The node with config/arm_control.yaml (100 Hz) and the action selector; a "
        "Cyclone DDS peer plays the arm (joint states 100 Hz), the forque (wrench 500 Hz, best effort) and "
        f"perception. {n_goals} AcquireFood goals, each stopped by one 20 N sample while moving above the food. "
        "Rerun: `launch_scripts/netns_run.sh .venv/bin/python bench/control.py`.",
        "",
        "| measure | p50 | p99 | max | n |",
        "|---|---|---|---|---|",
        f"| wrench sample over the limit -> hold command received, ms | {pct(holds, 0.5):.2f} | {pct(holds, 0.99):.2f} "
        f"| {max(holds) if holds else float('nan'):.2f} | {len(holds)} |",
        f"| control loop rate per second, Hz | {pct(rates, 0.5):.1f} | min {min(rates) if rates else float('nan'):.1f} "
        f"| | {len(rates)} s |",
        f"| tick-to-tick period p99 within each second, ms | {pct(p99s, 0.5):.2f} | {pct(p99s, 0.99):.2f} "
        f"| {max(maxs) if maxs else float('nan'):.2f} (longest period) | {len(p99s)} s |",
        "",
        f"Goal results (AcquireFoodResult.status): {dict((s, results.count(s)) for s in sorted(set(results)))} "
        "(5 = SAFETY_STOP).",
        "",
        "The hold delay includes both DDS hops on loopback (peer -> node, node -> peer) and the peer's polling "
        "(0.2 ms). Targets (issue 6): loop at 100 Hz or faster; stop within 10 ms of the sample. In process "
        "(no DDS), `cargo run --release -p feeding-arm-control --example control_loop_timing` times the "
        "controller alone.",
    ]
    (ROOT / "bench" / "CONTROL.md").write_text("\n".join(lines) + "\n")
    (ROOT / "bench" / "control.json").write_text(json.dumps({
        "hold_p50_ms": pct(holds, 0.5), "hold_p99_ms": pct(holds, 0.99), "hold_max_ms": max(holds) if holds else None,
        "n": len(holds), "loop_hz_p50": pct(rates, 0.5), "loop_hz_min": min(rates) if rates else None,
        "period_p99_ms": pct(p99s, 0.5)}, indent=1) + "\n")
    print("\n".join(lines))
    return 0 if holds else 1


if __name__ == "__main__":
    sys.exit(main())
