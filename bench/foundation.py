"""Benchmarks of the foundation (issue 2), each against a peer in the same run:

- camera node added latency at 30 Hz 640x480 RGB-D (p50/p99): RgbdFrame arrival minus the
  raw colour image's arrival at the same subscriber (a `feeding bag record` process);
- replay timing: `feeding bag play` send times against the original log times;
- bag read/write throughput (MB/s): the project's MCAP reader/writer beside Python `mcap`
  on the same messages.

Run by `scripts/bench.sh` (inside a loopback-only network namespace); writes
bench/FOUNDATION.md.
"""
import datetime
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
CAMERA_TOPICS = ["/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw",
                 "/camera/color/camera_info"]
REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))


def start(args, log):
    return subprocess.Popen([str(a) for a in args], stdout=subprocess.DEVNULL, stderr=open(log, "wb"),
                            cwd=ROOT)


def stop(p, timeout=10):
    p.send_signal(signal.SIGINT)
    try:
        p.wait(timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
    return p.returncode


def stamp_ns(cdr: bytes) -> int:
    """header.stamp of a message whose first field is a std_msgs/Header (after the 4-byte
    encapsulation): int32 sec, uint32 nanosec."""
    sec = int.from_bytes(cdr[4:8], "little", signed=True)
    nsec = int.from_bytes(cdr[8:12], "little")
    return sec * 1_000_000_000 + nsec


def read_bag(path):
    out = defaultdict(list)
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out[ch.topic].append((m.log_time, m.publish_time, bytes(m.data)))
    return out


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


def camera_latency(tmp: Path, run: int):
    bag = tmp / f"cam{run}.mcap"
    cam = start([BIN / "feeding-camera", "--ros-args", "-p", "input_qos:=default"], tmp / "camera.log")
    rec = start([BIN / "feeding", "bag", "record", "-o", bag, "--topics", "/camera/color/image_raw",
                 "/feeding/rgbd"], tmp / "rec.log")
    time.sleep(1.0)
    src = subprocess.run([BIN / "feeding-msg-probe", "realsense", "--rate", "30", "--duration", "10"],
                         capture_output=True, cwd=ROOT)
    assert src.returncode == 0, src.stderr
    time.sleep(0.5)
    stop(rec)
    stop(cam)
    b = read_bag(bag)
    direct = {stamp_ns(d): lt for lt, _, d in b["/camera/color/image_raw"]}
    through = {stamp_ns(d): lt for lt, _, d in b["/feeding/rgbd"]}
    both = sorted(set(direct) & set(through))
    added = [(through[s] - direct[s]) / 1e6 for s in both]
    total = [(through[s] - s) / 1e6 for s in both]
    return {"frames_in": len(direct), "frames_out": len(through), "added_ms": added, "total_ms": total}


def replay_timing(tmp: Path):
    a, bpath = tmp / "A.mcap", tmp / "B.mcap"
    rec = start([BIN / "feeding", "bag", "record", "-o", a, "--topics", *CAMERA_TOPICS], tmp / "recA.log")
    time.sleep(1.0)
    subprocess.run([BIN / "feeding-msg-probe", "realsense", "--rate", "30", "--duration", "10"],
                   capture_output=True, cwd=ROOT, check=True)
    time.sleep(0.5)
    stop(rec)
    rec = start([BIN / "feeding", "bag", "record", "-o", bpath, "--topics", *CAMERA_TOPICS], tmp / "recB.log")
    subprocess.run([BIN / "feeding", "bag", "play", a, "--start-delay", "3"], capture_output=True, cwd=ROOT, check=True)
    time.sleep(0.5)
    stop(rec)
    A, B = read_bag(a), read_bag(bpath)
    a0 = min(m[0] for ms in A.values() for m in ms)
    b0 = min(m[1] for ms in B.values() for m in ms)
    c0 = min(m[0] for ms in B.values() for m in ms)
    send, e2e, identical, count_a, count_b = [], [], True, 0, 0
    for t in CAMERA_TOPICS:
        count_a += len(A[t])
        count_b += len(B[t])
        for ma, mb in zip(A[t], B[t]):
            send.append(abs((mb[1] - b0) - (ma[0] - a0)) / 1e6)
            e2e.append(abs((mb[0] - c0) - (ma[0] - a0)) / 1e6)
            identical &= ma[2] == mb[2]
    mb_total = sum(len(m[2]) for ms in A.values() for m in ms) / 1e6
    duration = (max(m[0] for ms in A.values() for m in ms) - a0) / 1e9
    return {"recorded": count_a, "replayed": count_b, "identical": identical and count_a == count_b,
            "send_ms": send, "e2e_ms": e2e, "stream_mb_s": mb_total / duration, "bag": a}


def python_io(bag: Path, out: Path):
    """Python `mcap` reads every message into memory, then writes them to a new bag; in a
    fresh interpreter, as `bag_io` is a fresh process: a warm heap (memory freed by an
    earlier pass) reads about twice as fast as fresh pages, for either side."""
    r = subprocess.run([sys.executable, __file__, "--python-io", str(bag), str(out)], capture_output=True, text=True,
                       check=True)
    j = json.loads(r.stdout)
    return j["read_mb_s"], j["write_mb_s"]


def python_io_main(bag: Path, out: Path):
    t = time.perf_counter()
    msgs = []
    with open(bag, "rb") as f:
        for schema, ch, m in make_reader(f).iter_messages(log_time_order=False):
            msgs.append((schema, ch, m.log_time, m.publish_time, m.data))
    read_s = time.perf_counter() - t
    nbytes = sum(len(m[4]) for m in msgs)
    t = time.perf_counter()
    with open(out, "wb") as f:
        # Uncompressed, as the Rust side writes (Python mcap's default is zstd).
        w = Writer(f, chunk_size=4 * 1024 * 1024, compression=CompressionType.NONE)
        w.start(profile="ros2", library="python mcap")
        ids = {}
        for schema, ch, lt, pt, data in msgs:
            if ch.id not in ids:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, sid, ch.metadata)
            w.add_message(ids[ch.id], lt, data, pt)
        w.finish()
    write_s = time.perf_counter() - t
    print(json.dumps({"read_mb_s": nbytes / read_s / 1e6, "write_mb_s": nbytes / write_s / 1e6}))


def rust_io(bag: Path, out: Path):
    r = subprocess.run([BIN / "examples" / "bag_io", bag, out], capture_output=True, text=True, check=True)
    j = json.loads(r.stdout)
    return j["read_mb_s"][0], j["write_mb_s"][0]


def bag_info_1gb(tmp: Path):
    """`feeding bag info` on a 1 GB bag (1100 uncompressed 640x480 images) beside Python
    `mcap` reading the same summary, each timed as a whole command (median of 5)."""
    import os as _os
    bag = tmp / "big.mcap"
    blob = _os.urandom(921600 * 8)
    with open(bag, "wb") as f:
        w = Writer(f, chunk_size=4 * 1024 * 1024, compression=CompressionType.NONE)
        w.start(profile="ros2", library="bench")
        sid = w.register_schema("sensor_msgs/msg/Image", "ros2msg", b"uint32 height\n")
        cid = w.register_channel("/camera/color/image_raw", "cdr", sid, {})
        for i in range(1100):
            k = i % 8
            w.add_message(cid, i * 33_000_000, blob[k * 921600:(k + 1) * 921600], i * 33_000_000)
        w.finish()
    py = [sys.executable, "-c", "import sys; from mcap.reader import make_reader; "
          "s = make_reader(open(sys.argv[1], 'rb')).get_summary(); print(s.statistics.message_count)", str(bag)]
    times = {"feeding": [], "python": []}
    for _ in range(5):
        for name, cmd in (("feeding", [str(BIN / "feeding"), "bag", "info", str(bag)]), ("python", py)):
            t = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            times[name].append(time.perf_counter() - t)
            assert "1100" in out, out
    size = bag.stat().st_size
    bag.unlink()
    return {"bytes": size, **times}


def spread(v):
    return f"{statistics.median(v):.0f} ({min(v):.0f}-{max(v):.0f})"


def main():
    tmp = Path(tempfile.mkdtemp(prefix="feeding-bench-"))
    print("camera latency ...", flush=True)
    cams = [camera_latency(tmp, i) for i in range(REPEATS)]
    print("replay timing ...", flush=True)
    rep = replay_timing(tmp)
    print("bag I/O ...", flush=True)
    rust, py = [], []
    for i in range(max(REPEATS, 3)):
        # Alternate who goes first so page-cache effects do not favour one side.
        order = [("rust", rust_io), ("python", python_io)] if i % 2 == 0 else [("python", python_io), ("rust", rust_io)]
        for name, fn in order:
            (rust if name == "rust" else py).append(fn(rep["bag"], tmp / f"{name}.mcap"))

    print("bag info on 1 GB ...", flush=True)
    info = bag_info_1gb(tmp)
    added = [x for c in cams for x in c["added_ms"]]
    total = [x for c in cams for x in c["total_ms"]]
    per_run_added_p50 = [statistics.median(c["added_ms"]) for c in cams]
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True, text=True).stdout.strip()
    lines = [
        "# Foundation benchmarks",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {platform.node()}: "
        f"{os.cpu_count()} cores ({cpu}), Linux {platform.release()}, all DDS on loopback inside a network namespace. "
        "Rerun: `scripts/bench.sh` (about 2 minutes).",
        "",
        "## Camera node (30 Hz, 640x480 rgb8 + 16UC1 aligned depth + camera_info)",
        "",
        "Added latency = arrival of the RgbdFrame minus arrival of the raw colour image it was made from, "
        "both at the same subscriber (a `feeding bag record` process), so DDS transport of the input is "
        "subtracted out. Total = RgbdFrame arrival minus the colour image's header stamp.",
        "",
        "| runs | frames in / out | added p50 | added p99 | total p50 | total p99 | per-run added p50 |",
        "|---|---|---|---|---|---|---|",
        f"| {len(cams)} | {sum(c['frames_in'] for c in cams)} / {sum(c['frames_out'] for c in cams)} | "
        f"{statistics.median(added):.2f} ms | {pct(added, 0.99):.2f} ms | {statistics.median(total):.2f} ms | "
        f"{pct(total, 0.99):.2f} ms | {', '.join(f'{x:.2f}' for x in per_run_added_p50)} ms |",
        "",
        "## Replay timing (`feeding bag record` of the same stream for 10 s, then `feeding bag play` into a second recorder)",
        "",
        f"Messages recorded {rep['recorded']}, replayed {rep['replayed']}, byte-for-byte identical: {rep['identical']}; "
        f"stream {rep['stream_mb_s']:.1f} MB/s.",
        "",
        "| measure | p50 | p99 | max |",
        "|---|---|---|---|",
        f"| send-time error (player's write time vs original log time) | {statistics.median(rep['send_ms']):.3f} ms | "
        f"{pct(rep['send_ms'], 0.99):.3f} ms | {max(rep['send_ms']):.3f} ms |",
        f"| end-to-end error (replay arrival vs original arrival; includes two DDS hops' jitter) | "
        f"{statistics.median(rep['e2e_ms']):.3f} ms | {pct(rep['e2e_ms'], 0.99):.3f} ms | {max(rep['e2e_ms']):.3f} ms |",
        "",
        "## Bag file throughput (the recorded 10 s bag, uncompressed, 4 MiB chunks)",
        "",
        "Same messages, same machine, alternating order; median (min-max) of "
        f"{len(rust)} runs, MB/s of message payload.",
        "",
        "| | read | write |",
        "|---|---|---|",
        f"| feeding (Rust, mcap-rs) | {spread([r for r, _ in rust])} | {spread([w for _, w in rust])} |",
        f"| Python `mcap` 1.6 | {spread([r for r, _ in py])} | {spread([w for _, w in py])} |",
        f"| ratio | {statistics.median([r for r, _ in rust]) / statistics.median([r for r, _ in py]):.1f}x | "
        f"{statistics.median([w for _, w in rust]) / statistics.median([w for _, w in py]):.1f}x |",
        "",
        f"## `bag info` on a 1 GB bag ({info['bytes'] / 1e9:.2f} GB, 1100 uncompressed images, 4 MiB chunks)",
        "",
        "Whole commands, median (min-max) of 5, the file in the page cache.",
        "",
        "| command | seconds |",
        "|---|---|",
        f"| `feeding bag info` (summary section, CRC checked) | {statistics.median(info['feeding']):.3f} "
        f"({min(info['feeding']):.3f}-{max(info['feeding']):.3f}) |",
        f"| Python `mcap` `get_summary()` (interpreter start included) | {statistics.median(info['python']):.3f} "
        f"({min(info['python']):.3f}-{max(info['python']):.3f}) |",
        "",
    ]
    out = ROOT / "bench" / "FOUNDATION.md"
    out.write_text("\n".join(lines))
    (ROOT / "bench" / "foundation.json").write_text(json.dumps({
        "read_mb_s": {"rust": [r for r, _ in rust], "python": [r for r, _ in py]},
        "write_mb_s": {"rust": [w for _, w in rust], "python": [w for _, w in py]},
        "camera_added_p50_ms": statistics.median(added) if added else None,
        "bag_info_1gb_s": {"feeding": info["feeding"], "python": info["python"], "bytes": info["bytes"]}},
        indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--python-io":
        python_io_main(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        sys.exit(main())
