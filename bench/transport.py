"""Transport benchmark (issue 7): one-way latency and loss of 640x480 rgb8 images and of
small wrench messages, Rust to Rust over ros2-client/RustDDS (the project's stack) beside
Cyclone DDS to Cyclone DDS (the Python `cyclonedds` package, the DDS under
rmw_cyclonedds_cpp), on the same loopback, in the same run.

- Images at 30 Hz, then at rising rates (60, 90, 120, 180, 240 Hz) to find the highest
  rate each stack sustains without loss; best effort (sensor data QoS, what cameras use).
- Wrenches at 500 Hz (a force/torque sensor), best effort.
- Latency: the receiver's wall clock at take minus the stamp the sender put in the header
  just before publishing (same host, same clock), so it includes serialization,
  fragmentation, the kernel, reassembly and deserialization on both ends.

    launch_scripts/netns_run.sh .venv/bin/python bench/transport.py [--quick]

Prints JSON lines and, unless --quick, writes bench/TRANSPORT.md. Each sender and receiver
is its own process; Cyclone gets 8 MiB socket receive buffers, as RustDDS asks for.
"""
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("FEEDING_BIN_DIR") or ROOT / "target" / "release")
PROBE = BIN / "feeding-msg-probe"
DOMAIN = os.environ.get("ROS_DOMAIN_ID", "41")
CYCLONE_URI = ("<CycloneDDS><Domain><Internal><SocketReceiveBufferSize min='8MB'/></Internal>"
               "</Domain></CycloneDDS>")
ENV = {**os.environ, "ROS_DOMAIN_ID": DOMAIN, "CYCLONEDDS_URI": CYCLONE_URI,
       "PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge")}
W, H = 640, 480


# --- the Cyclone peer (run as a child: python bench/transport.py --cyclone pub|sub ...) ---

def cyclone_main(args):
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.internal import InvalidSample
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
    from mujoco_bridge import ros2_types as rt

    role, kind, rate, count = args[0], args[1], float(args[2]), int(args[3])
    dp = DomainParticipant(int(DOMAIN))
    ty = rt.Image if kind == "image" else rt.WrenchStamped
    name = "rt/bench/image" if kind == "image" else "rt/bench/wrench"
    qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5),
              Policy.DataRepresentation(use_cdrv0_representation=True))
    topic = Topic(dp, name, ty)
    if role == "pub":
        w = DataWriter(dp, topic, qos=qos)
        pixels = bytes(i % 251 for i in range(W * H * 3))
        deadline = time.monotonic() + 10
        while not w.get_matched_subscriptions() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        period = 1.0 / rate
        start = time.monotonic()
        for i in range(count):
            due = start + i * period
            while time.monotonic() < due:
                time.sleep(max(0.0, min(due - time.monotonic(), 0.001)))
            ns = time.time_ns()
            header = rt.Header(stamp=rt.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=str(i))
            if kind == "image":
                w.write(rt.Image(header=header, height=H, width=W, encoding="rgb8", step=W * 3, data=pixels))
            else:
                w.write(rt.WrenchStamped(header=header))
        secs = time.monotonic() - start
        time.sleep(1.0)
        print(json.dumps({"sent": count, "seconds": secs, "achieved_hz": count / secs}), flush=True)
        return
    rd = DataReader(dp, topic, qos=qos)
    from cyclonedds.core import ReadCondition, SampleState, ViewState, InstanceState
    from cyclonedds.core import WaitSet
    cond = ReadCondition(rd, SampleState.Any | ViewState.Any | InstanceState.Any)
    ws = WaitSet(dp)
    ws.attach(cond)
    print(json.dumps({"ready": True}), flush=True)
    latency, seen = [], set()
    deadline = time.monotonic() + float(args[4])
    while len(latency) < count and time.monotonic() < deadline:
        ws.wait(duration(milliseconds=50))
        for s in rd.take(N=64):
            if isinstance(s, InvalidSample):
                continue
            now = time.time_ns()
            latency.append((now - (s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec)) / 1e6)
            seen.add(s.header.frame_id)
    print(json.dumps({"received": len(latency), "distinct": len(seen), "latency_ms": latency}), flush=True)


# --- the benchmark ---------------------------------------------------------------------

def pct(v, q):
    if not v:
        return float("nan")
    s = sorted(v)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def run_pair(stack, kind, rate, count):
    """One sender and one receiver process of `stack` ("rust" or "cyclone")."""
    timeout = count / rate + 12.0
    if stack == "rust":
        sub = [PROBE, "transport-sub", "--kind", kind, "--count", str(count), "--timeout", str(timeout)]
        pub = [PROBE, "transport-pub", "--kind", kind, "--rate", str(rate), "--count", str(count)]
    else:
        me = [sys.executable, __file__, "--cyclone"]
        sub = me + ["sub", kind, str(rate), str(count), str(timeout)]
        pub = me + ["pub", kind, str(rate), str(count)]
    rx = subprocess.Popen([str(a) for a in sub], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                          env=ENV, cwd=ROOT)
    ready = rx.stdout.readline()
    if "ready" not in ready:
        rx.kill()
        raise RuntimeError(f"{stack} receiver did not start: {ready!r}")
    tx = subprocess.run([str(a) for a in pub], capture_output=True, text=True, env=ENV, cwd=ROOT,
                        timeout=timeout + 30)
    out, _ = rx.communicate(timeout=timeout + 30)
    res = json.loads(out.strip().splitlines()[-1])
    sent = json.loads(tx.stdout.strip().splitlines()[-1]) if tx.stdout.strip() else {"sent": count}
    lat = res["latency_ms"]
    return {"stack": stack, "kind": kind, "rate_hz": rate, "sent": sent.get("sent", count),
            "achieved_hz": round(sent.get("achieved_hz", float("nan")), 1), "received": res["distinct"],
            "loss": 1 - res["distinct"] / max(count, 1), "p50_ms": round(pct(lat, 50), 3),
            "p99_ms": round(pct(lat, 99), 3)}


def main():
    quick = "--quick" in sys.argv
    reps = 1 if quick else int(os.environ.get("BENCH_REPEATS", "3"))
    seconds = 4 if quick else 10
    rows = []

    def bench(kind, rate, count):
        for r in range(reps):
            for stack in (("rust", "cyclone") if r % 2 == 0 else ("cyclone", "rust")):
                row = run_pair(stack, kind, rate, count)
                row["rep"] = r
                rows.append(row)
                print(json.dumps(row), flush=True)

    bench("image", 30, 30 * seconds)
    rates = [60, 90, 120, 180, 240]
    for rate in rates:
        bench("image", rate, int(rate * seconds / 2))
    bench("wrench", 500, 500 * seconds)
    if quick:
        return
    write_report(rows, reps)


def write_report(rows, reps):
    def sel(stack, kind, rate):
        return [r for r in rows if r["stack"] == stack and r["kind"] == kind and r["rate_hz"] == rate]

    def med(v):
        return statistics.median(v) if v else float("nan")

    def spread(v, f="{:.2f}"):
        return (f.format(med(v)) + " (" + f.format(min(v)) + "-" + f.format(max(v)) + ")") if v else "n/a"

    def sustained(stack):
        ok = [rate for rate in sorted({r["rate_hz"] for r in rows if r["kind"] == "image"})
              if sel(stack, "image", rate) and all(r["loss"] == 0 for r in sel(stack, "image", rate))
              and med([r["achieved_hz"] for r in sel(stack, "image", rate)]) >= 0.95 * rate]
        return max(ok) if ok else None

    lines = [
        "# Transport: the project's DDS (ros2-client over RustDDS) beside Cyclone DDS",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores, "
        f"Linux {platform.release()}, loopback in a network namespace. Sender and receiver are separate "
        f"processes; Rust: `feeding-msg-probe transport-pub/-sub`; Cyclone: the Python `cyclonedds` package "
        f"with 8 MiB socket receive buffers. Best effort, keep-last 5. Median (min-max) over {reps} runs, "
        "stacks alternating. Rerun: `launch_scripts/netns_run.sh .venv/bin/python bench/transport.py`.",
        "",
        "## 640x480 rgb8 images (921 600 bytes of pixels)",
        "",
        "| rate Hz | Rust p50 ms | Rust p99 ms | Rust loss | Cyclone p50 ms | Cyclone p99 ms | Cyclone loss | "
        "p50 ratio Rust/Cyclone |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for rate in sorted({r["rate_hz"] for r in rows if r["kind"] == "image"}):
        ru, cy = sel("rust", "image", rate), sel("cyclone", "image", rate)
        ratio = [a["p50_ms"] / b["p50_ms"] for a, b in zip(ru, cy) if b["p50_ms"] > 0]
        lines.append(f"| {rate} | {spread([r['p50_ms'] for r in ru])} | {spread([r['p99_ms'] for r in ru])} | "
                     f"{spread([r['loss'] * 100 for r in ru], '{:.1f} %')} | {spread([r['p50_ms'] for r in cy])} | "
                     f"{spread([r['p99_ms'] for r in cy])} | {spread([r['loss'] * 100 for r in cy], '{:.1f} %')} | "
                     f"{spread(ratio)} |")
    lines += [
        "",
        f"Highest image rate with no loss in every run (and the sender keeping 95 % of it): Rust "
        f"{sustained('rust')} Hz, Cyclone {sustained('cyclone')} Hz (tried 30-240 Hz).",
        "",
        "## Wrench (geometry_msgs/WrenchStamped) at 500 Hz",
        "",
        "| stack | p50 ms | p99 ms | loss |",
        "|---|---|---|---|",
    ]
    for stack in ("rust", "cyclone"):
        s = sel(stack, "wrench", 500)
        lines.append(f"| {stack} | {spread([r['p50_ms'] for r in s], '{:.3f}')} | "
                     f"{spread([r['p99_ms'] for r in s], '{:.3f}')} | {spread([r['loss'] * 100 for r in s], '{:.2f} %')} |")
    lines += ["", "Raw rows: `bench/transport.jsonl`."]
    (ROOT / "bench" / "TRANSPORT.md").write_text("\n".join(lines) + "\n")
    (ROOT / "bench" / "transport.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--cyclone":
        cyclone_main(sys.argv[2:])
    else:
        main()
