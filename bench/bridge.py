"""Benchmarks of the MuJoCo bridge (issue 3): achieved camera rate (default 15 Hz and as
fast as it goes) counted at a subscriber (`feeding bag record`), and the physics
real-time factor without rendering, each over several runs. Run by `scripts/bench.sh`
inside a loopback-only network namespace; writes bench/BRIDGE.md.
"""
import datetime
import os
import platform
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa"}
REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))


def bridge(*args, duration):
    return subprocess.run([sys.executable, "-m", "mujoco_bridge", "--scene", str(ROOT / "config/scenes/demo_plate.yaml"),
                           "--duration", str(duration), *args], env=ENV, capture_output=True, text=True, cwd=ROOT)


def camera_rate(rate, tmp, i, seconds=10.0):
    bag = tmp / f"cam{rate}_{i}.mcap"
    rec = subprocess.Popen([BIN / "feeding", "bag", "record", "-o", bag, "--topics", "/camera/color/image_raw"],
                           stderr=subprocess.DEVNULL, cwd=ROOT)
    r = bridge("--camera-rate", str(rate), duration=seconds + 3)
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    rec.wait(10)
    with open(bag, "rb") as f:
        times = [m.log_time for _s, _c, m in make_reader(f).iter_messages()]
    # Skip the first 2 s (discovery); count frames over the rest.
    t0 = times[0] + 2e9
    steady = [t for t in times if t >= t0]
    hz = (len(steady) - 1) / ((steady[-1] - steady[0]) / 1e9)
    m = re.search(r"([\d.]+) s simulated in ([\d.]+) s", r.stderr)
    rtf = float(m.group(1)) / float(m.group(2)) if m else float("nan")
    return hz, rtf


def physics_rtf(seconds=10.0):
    r = bridge("--camera-rate", "0", "--real-time-factor", "1000", duration=seconds)
    m = re.search(r"([\d.]+) s simulated in ([\d.]+) s", r.stderr)
    return float(m.group(1)) / float(m.group(2))


def fmt(v):
    return f"{statistics.median(v):.1f} ({min(v):.1f}-{max(v):.1f})"


def main():
    tmp = Path(tempfile.mkdtemp(prefix="bridge-bench-"))
    default = [camera_rate(15, tmp, i) for i in range(REPEATS)]
    fastest = [camera_rate(60, tmp, i) for i in range(REPEATS)]
    physics = [physics_rtf() for _ in range(REPEATS)]
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    import mujoco

    lines = [
        "# MuJoCo bridge benchmarks",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}; MuJoCo {mujoco.__version__}, renderer OSMesa (CPU), shadows off, "
        "640x480 colour + depth per frame, scene config/scenes/demo_plate.yaml (6 items). "
        f"Median (min-max) of {REPEATS} runs. Rerun: `scripts/bench.sh`.",
        "",
        "| measure | result |",
        "|---|---|",
        f"| camera rate at the default 15 Hz, counted at a subscriber | {fmt([h for h, _ in default])} Hz |",
        f"| real-time factor while rendering at 15 Hz | {fmt([r for _, r in default])} |",
        f"| highest camera rate (asked for 60 Hz) | {fmt([h for h, _ in fastest])} Hz |",
        f"| real-time factor while rendering as fast as it can | {fmt([r for _, r in fastest])} |",
        f"| physics real-time factor, no rendering (2 ms steps, skewer checks, DDS publishing) | {fmt(physics)} |",
        "",
        "The bridge never lets the simulation run ahead of the wall clock at a real-time factor of 1; "
        "when rendering cannot keep up, frames are dropped (the next one is due a period after the "
        "last), not queued.",
        "",
    ]
    (ROOT / "bench" / "BRIDGE.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
