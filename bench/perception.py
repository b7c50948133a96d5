"""Perception benchmarks (issue 4): per-stage latency (detection, environment classifier,
SPANet) on 640x480 frames of the simulated demo plate (6 items), in process as
`feeding replay` runs them; SPANet inference through ort (Rust) beside Python
onnxruntime and PyTorch eager on the same model, batch and thread count; the environment
classifier beside the same algorithm in Python OpenCV/NumPy (bench/env_classifier_py.py)
on the same rendered frames; and the whole
graph over DDS: a recording played at 30 Hz through feeding-camera, -detection,
-env-classifier and -spanet, latency from the camera's publish (its camera_info, sent with
the colour image, same stamp) to the scored items, matched by stamp, with when each stage's
output arrived (detected, classified), each node's CPU use and the UDP datagrams the
namespace dropped for full receive buffers.

`--graph-only` runs just the graph (BENCH_REPEATS times) and prints one JSON line per run
without writing the report; `--bag FILE` reuses a recording instead of making one, so two
builds can be compared on the same frames.

Run by `scripts/bench.sh` inside a loopback-only network namespace; writes
bench/PERCEPTION.md. PyTorch comes from the training environment (.venv-train,
`training/setup.sh`); without it that column says so.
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
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa",
       "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "17")}
REPEATS = int(os.environ.get("BENCH_REPEATS", "3"))
SPANET = ROOT / "models" / "spanet.onnx"
# SPANet alone, the same batch for ort (Rust), Python onnxruntime and PyTorch: 8, a size
# the node runs as it is (it pads a batch to the next power of two, so 6 items run as 8).
BATCH = 8


def pct(v, p):
    return float(np.percentile(np.asarray(v), p)) if len(v) else float("nan")


def record_plate(tmp: Path, rate: float, seconds: float) -> Path:
    """Records the bridge's camera topics (demo plate) for `seconds`."""
    bag = tmp / f"plate_{rate:g}hz.mcap"
    rec = subprocess.Popen([BIN / "feeding", "bag", "record", "-o", bag, "--compression", "zstd", "--topics",
                            "/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw",
                            "/camera/color/camera_info"], stderr=subprocess.DEVNULL, cwd=ROOT, env=ENV)
    time.sleep(1.0)
    subprocess.run([sys.executable, "-m", "mujoco_bridge", "--scene", str(ROOT / "config/scenes/demo_plate.yaml"),
                    "--camera-rate", str(rate), "--duration", str(seconds)], env=ENV, cwd=ROOT,
                   capture_output=True, check=True)
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    rec.wait(10)
    return bag


def stages(bag: Path) -> dict:
    out = subprocess.run([BIN / "examples" / "perception_stages", bag, "--reps", "10", "--batch", str(BATCH),
                          # One thread, as the Python onnxruntime and PyTorch peers get.
                          "-p", "spanet:threads:=1"],
                         cwd=ROOT, capture_output=True, text=True, check=True, env=ENV)
    return json.loads(out.stdout)


def python_onnxruntime(size: int, reps: int) -> list:
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    s = ort.InferenceSession(str(SPANET), so, providers=["CPUExecutionProvider"])
    image, env = batch_inputs(size)
    for _ in range(3):
        s.run(None, {"image": image, "env": env})
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        s.run(None, {"image": image, "env": env})
        times.append((time.perf_counter() - t) * 1e3)
    return times


def batch_inputs(size: int):
    """The batch perception_stages times: value i*7919 mod 256 / 255, env one-hot k mod 3."""
    n = BATCH * 3 * size * size
    image = ((np.arange(n, dtype=np.int64) * 7919) % 256).astype(np.float32) / 255.0
    env = np.zeros((BATCH, 3), np.float32)
    env[np.arange(BATCH), np.arange(BATCH) % 3] = 1.0
    return image.reshape(BATCH, 3, size, size), env


TORCH_SNIPPET = r"""
import json, sys, time
import numpy as np
import torch
sys.path.insert(0, sys.argv[1])
import spanet as sp
torch.set_num_threads(1)
size, batch, reps = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
from pathlib import Path
model = sp.build_model()
ckpt = Path(sys.argv[1]).parent / "out" / "spanet.pt"
weights = "random (architecture only)"
if ckpt.exists():
    model.load_state_dict(torch.load(ckpt, map_location="cpu", weights_only=False)["state_dict"])
    weights = "trained (out/spanet.pt)"
model.eval()
n = batch * 3 * size * size
image = torch.from_numpy((((np.arange(n, dtype=np.int64) * 7919) % 256).astype(np.float32) / 255.0).reshape(batch, 3, size, size))
env = torch.zeros(batch, 3)
env[torch.arange(batch), torch.arange(batch) % 3] = 1.0
times = []
with torch.no_grad():
    for _ in range(3):
        model(image, env)
    for _ in range(reps):
        t = time.perf_counter(); model(image, env); times.append((time.perf_counter() - t) * 1e3)
print(json.dumps({"times": times, "torch": torch.__version__, "weights": weights}))
"""


def pytorch_eager(size: int, reps: int):
    py = ROOT / ".venv-train" / "bin" / "python"
    if not py.exists():
        return None, "no .venv-train (training/setup.sh): not measured"
    r = subprocess.run([py, "-c", TORCH_SNIPPET, str(ROOT / "training"), str(size), str(BATCH), str(reps)],
                       capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        return None, f"failed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}"
    d = json.loads(r.stdout.strip().splitlines()[-1])
    return d["times"], f"PyTorch {d['torch']} eager, 1 thread, weights {d['weights']}"


ENV_PLATES = 20


def env_classifier_vs_python(tmp: Path) -> dict:
    """The environment classifier, Rust (feeding-env-classifier-eval) against the same
    algorithm in Python OpenCV/NumPy (bench/env_classifier_py.py), on the same rendered
    frames with the node's parameter file: per-plate classify time (median of 5 calls,
    decode included, file loading not), alternating the two REPEATS times, and how many
    items got the same label."""
    eval_set = tmp / "env_eval"
    subprocess.run([sys.executable, ROOT / "nodes" / "env_classifier" / "tools" / "render_eval_set.py", eval_set,
                    "--plates", str(ENV_PLATES), "--seed", "3000"], env=ENV, cwd=ROOT, capture_output=True, check=True)
    params = ["--params-file", str(ROOT / "config" / "env_classifier.yaml")]
    runs = {"rust": [], "python": []}
    agree = total = 0
    for _ in range(REPEATS):
        dumps = {}
        for who, cmd in (("rust", [BIN / "feeding-env-classifier-eval"]),
                         ("python", [sys.executable, ROOT / "bench" / "env_classifier_py.py"])):
            out = tmp / f"env_{who}.json"
            subprocess.run([*cmd, eval_set, *params, "--dump", out, "--reps", "5"], env=ENV, cwd=ROOT,
                           capture_output=True, check=True)
            dumps[who] = json.loads(out.read_text())["plates"]
            runs[who].append(statistics.median(p["classify_ms"] for p in dumps[who]))
        for pr, pp in zip(dumps["rust"], dumps["python"]):
            for a, b in zip(pr["items"], pp["items"]):
                total += 1
                agree += a["raw"] == b["raw"]
    import cv2  # the Python peer's OpenCV, for the report
    return {"rust_ms": runs["rust"], "python_ms": runs["python"], "items_agree": agree, "items": total,
            "plates": ENV_PLATES, "cv2": cv2.__version__}


def udp_counters() -> dict:
    """This network namespace's UDP counters (/proc/net/snmp): datagrams dropped for a full
    socket receive buffer show up in RcvbufErrors."""
    try:
        rows = [ln.split() for ln in Path("/proc/net/snmp").read_text().splitlines() if ln.startswith("Udp:")]
        return {k: int(v) for k, v in zip(rows[0][1:], rows[1][1:])}
    except (OSError, IndexError, ValueError):
        return {}


def cpu_ticks(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def graph_latency(bag: Path, play_rate: float, seconds_expected: float):
    """Plays `bag` at `play_rate` through the four nodes; latency camera_info -> scored, and
    when each stage's output arrived (detected, classified), all matched by stamp."""
    from cyclonedds.domain import DomainParticipant

    from mujoco_bridge import ros2_types as rt

    dp = DomainParticipant(int(ENV["ROS_DOMAIN_ID"]))
    info = rt.reader(dp, "sensor_msgs/msg/CameraInfo", "/camera/color/camera_info", rt.qos(depth=100))
    outs = {name: rt.reader(dp, "feeding_msgs/msg/FoodItemArray", f"/feeding/food_items/{name}", rt.qos(depth=100))
            for name in ["detected", "classified", "scored"]}
    cfg = ROOT / "config"
    names = ["camera", "detection", "env_classifier", "spanet"]
    procs = [subprocess.Popen([BIN / name, "--ros-args", "--params-file", cfg / f"{p}.yaml"], cwd=ROOT, env=ENV,
                              stderr=subprocess.DEVNULL)
             for name, p in [("feeding-camera", "camera"), ("feeding-detection", "detection"),
                             ("feeding-env-classifier", "env_classifier"), ("feeding-spanet", "spanet")]]
    rss = {}
    try:
        time.sleep(3.0)
        sent, arrived, items = {}, {k: {} for k in outs}, []
        udp0 = udp_counters()
        cpu0 = {n: cpu_ticks(p.pid) for n, p in zip(names, procs)}
        play = subprocess.Popen([BIN / "feeding", "bag", "play", bag, "--rate", str(play_rate)], cwd=ROOT, env=ENV,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        got = arrived["scored"]
        deadline = time.monotonic() + seconds_expected + 20
        while time.monotonic() < deadline:
            now = time.monotonic()
            for m in rt.take_all(info):
                sent.setdefault((m.header.stamp.sec, m.header.stamp.nanosec), now)
            for name, rd in outs.items():
                for m in rt.take_all(rd):
                    arrived[name].setdefault((m.header.stamp.sec, m.header.stamp.nanosec), now)
                    if name == "scored":
                        items.append(len(m.items))
            if play.poll() is not None and now - max(list(got.values()) or [now]) > 2.0:
                break
            time.sleep(0.0005)
        # CPU time of each node over the run, per frame the camera sent.
        cpu = {n: (cpu_ticks(p.pid) - cpu0[n]) * 1e3 / max(len(sent), 1) for n, p in zip(names, procs)}
        udp1 = udp_counters()
        for p, name in zip(procs, names):
            try:
                status = Path(f"/proc/{p.pid}/status").read_text()
                rss[name] = int(next(ln.split()[1] for ln in status.splitlines() if ln.startswith("VmHWM"))) / 1024
            except (OSError, StopIteration):
                rss[name] = float("nan")
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    lat = [(got[k] - sent[k]) * 1e3 for k in sorted(got) if k in sent]
    # Per stage: from the previous stage's output (the camera publish for detection) to this
    # stage's, over the frames every stage handled.
    full = [k for k in sorted(got) if k in sent and all(k in arrived[n] for n in ["detected", "classified"])]
    chain = [("detection", sent, arrived["detected"]), ("env_classifier", arrived["detected"], arrived["classified"]),
             ("spanet", arrived["classified"], got)]
    hops = {name: [(b[k] - a[k]) * 1e3 for k in full] for name, a, b in chain}
    half = len(lat) // 2
    return {"frames_sent": len(sent), "frames_scored": len(got), "latency_ms": lat,
            "first_half_p50": pct(lat[:half], 50), "second_half_p50": pct(lat[half:], 50),
            "items": statistics.mean(items) if items else 0, "rss_mb": rss, "hops_ms": hops,
            "cpu": cpu, "udp_rcvbuf_errors": udp1.get("RcvbufErrors", 0) - udp0.get("RcvbufErrors", 0),
            "udp_in": udp1.get("InDatagrams", 0) - udp0.get("InDatagrams", 0)}


def main():
    if not SPANET.exists():
        print(f"{SPANET} missing: train it first (training/README.md)")
        return 1
    tmp = Path(tempfile.mkdtemp(prefix="perception-bench-"))
    args = sys.argv[1:]
    # --bag FILE: reuse a recording (e.g. one kept from an earlier run) instead of a new one.
    bag = Path(args[args.index("--bag") + 1]) if "--bag" in args else record_plate(tmp, 15, 4.0)
    if "--graph-only" in args:
        # A quick look at the running graph alone (nothing written): p50 end to end, per
        # stage, fraction scored, CPU per node, UDP receive-buffer drops.
        for _ in range(REPEATS):
            g = graph_latency(bag, 2.0, 4.0)
            print(json.dumps({"p50_ms": round(pct(g["latency_ms"], 50), 2),
                              "p99_ms": round(pct(g["latency_ms"], 99), 2),
                              "scored": g["frames_scored"], "sent": g["frames_sent"],
                              "halves_p50": [round(g["first_half_p50"], 1), round(g["second_half_p50"], 1)],
                              "stage_p50_ms": {k: round(pct(v, 50), 2) for k, v in g["hops_ms"].items()},
                              "cpu_ms_per_frame": {k: round(v, 2) for k, v in g["cpu"].items()},
                              "udp_rcvbuf_errors": g["udp_rcvbuf_errors"], "udp_in": g["udp_in"],
                              "loadavg": os.getloadavg()[0]}), flush=True)
        return 0
    st = [stages(bag) for _ in range(REPEATS)]
    size = st[0]["spanet_inference"]["input_size"]
    ort_rust = [t for s in st for t in [s["spanet_inference"]["timing"]["p50_ms"]]]
    ort_py = [pct(python_onnxruntime(size, 50), 50) for _ in range(REPEATS)]
    torch_runs, torch_note = [], ""
    for _ in range(REPEATS):
        t, torch_note = pytorch_eager(size, 50)
        if t is None:
            break
        torch_runs.append(pct(t, 50))
    graph = [graph_latency(bag, 2.0, 4.0) for _ in range(REPEATS)]
    envc = env_classifier_vs_python(tmp)
    decode = [json.loads(subprocess.run([BIN / "examples" / "decode_cost"], capture_output=True, text=True,
                                        check=True, cwd=ROOT).stdout) for _ in range(REPEATS)]

    def med(v):
        return statistics.median(v) if v else float("nan")

    def spread(v):
        return f"{med(v):.2f} ({min(v):.2f}-{max(v):.2f})" if v else "n/a"

    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    rows = []
    names = {"env_classifier_frame": "env_classifier, frame-level half (decode, plate, table plane)",
             "env_classifier_items": "env_classifier, per-item half"}
    for stage in ["detection", "env_classifier", "spanet", "total", "env_classifier_frame", "env_classifier_items"]:
        if stage not in st[0]["stages"]:
            continue
        p50 = [s["stages"][stage]["p50_ms"] for s in st]
        p99 = [s["stages"][stage]["p99_ms"] for s in st]
        rows.append(f"| {names.get(stage, stage)} | {spread(p50)} | {spread(p99)} |")
    g_p50 = [pct(g["latency_ms"], 50) for g in graph]
    g_p99 = [pct(g["latency_ms"], 99) for g in graph]
    kept = [g["frames_scored"] / max(g["frames_sent"], 1) for g in graph]
    lines = [
        "# Perception benchmarks",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}. Frames: the simulated demo plate (config/scenes/demo_plate.yaml, "
        f"{st[0]['items_per_frame']:.1f} items detected per frame on average), 640x480 rgb8 + 16UC1 depth. "
        f"Models: models/detector.onnx and models/spanet.onnx ({size}x{size} crops), ONNX Runtime threads as in config/ (the graph: detector 1, SPANet 2; in process: 1). "
        f"Median (min-max) over {REPEATS} runs. Rerun: `scripts/bench.sh`.",
        "",
        "## Per stage, in process (as `feeding replay` runs them)",
        "",
        "| stage | p50 ms | p99 ms |",
        "|---|---|---|",
        *rows,
        "",
        f"## SPANet inference alone, batch {BATCH}, same model and inputs, 1 thread",
        "",
        "| runtime | p50 ms | ratio to ort (Rust) |",
        "|---|---|---|",
        f"| ort 2.0.0-rc.15 (Rust, this project) | {spread(ort_rust)} | 1.00 |",
        f"| Python onnxruntime | {spread(ort_py)} | {med(ort_py) / med(ort_rust):.2f} |",
        (f"| PyTorch eager | {spread(torch_runs)} | {med(torch_runs) / med(ort_rust):.2f} |" if torch_runs
         else f"| PyTorch eager | {torch_note} | |"),
        "",
        (f"PyTorch: {torch_note}." if torch_runs else ""),
        "",
        "## Environment classifier beside the same algorithm in Python OpenCV/NumPy",
        "",
        f"The lab code is Python, so the peer is bench/env_classifier_py.py: the node's algorithm with cv2 "
        f"{envc['cv2']} and vectorised NumPy (tests/test_env_classifier_python_peer.py shows both give the "
        f"same plates, planes, sectors and labels). Same {envc['plates']} rendered frames "
        f"(nodes/env_classifier/tools/render_eval_set.py, seeds 3000..), config/env_classifier.yaml; "
        f"time per frame of one classify call (decode included), median over the frames of 5 calls each; "
        f"OpenCV's default threads on both sides; median (min-max) over {REPEATS} alternating runs.",
        "",
        "| implementation | ms per frame | ratio to Rust |",
        "|---|---|---|",
        f"| feeding-env-classifier (Rust, opencv crate on Debian's OpenCV 4.6) | {spread(envc['rust_ms'])} | 1.00 |",
        f"| Python OpenCV/NumPy | {spread(envc['python_ms'])} | {med(envc['python_ms']) / med(envc['rust_ms']):.2f} |",
        "",
        f"Labels agreeing: {envc['items_agree']} of {envc['items']} items.",
        "",
        "## The running graph over DDS (loopback), recording played at 30 Hz",
        "",
        "Camera publish (its camera_info, same stamp as the colour image) to scored items, through "
        "feeding-camera, -detection, -env-classifier and -spanet, each its own process, with the "
        "parameter files in config/ (frames best effort; the classifier prepares the newest frame "
        "while the detector works on it; SPANet runs ahead on the detections). Per stage: from the "
        "previous stage's output arriving here to this stage's arriving (detection: from the camera "
        "publish, so it includes feeding-camera and the frame's transfer). The machine's other work "
        "shows in the load average; on 2 cores it moves these figures a lot.",
        "",
        "| measure | result |",
        "|---|---|",
        f"| frame -> scored items p50 | {spread(g_p50)} ms |",
        f"| frame -> scored items p99 | {spread(g_p99)} ms |",
        f"| frames scored / frames sent | {spread(kept)} |",
        f"| p50 first half / second half of the run (no growing queue) | "
        f"{med([g['first_half_p50'] for g in graph]):.1f} / {med([g['second_half_p50'] for g in graph]):.1f} ms |",
        *[f"| {stage}: previous stage's output -> its output, p50 | "
          f"{spread([pct(g['hops_ms'][stage], 50) for g in graph])} ms |"
          for stage in ["detection", "env_classifier", "spanet"]],
        "| CPU time per frame sent (ms): camera, detection, env_classifier, spanet | "
        + ", ".join(f"{med([g['cpu'][n] for g in graph]):.1f}" for n in ["camera", "detection", "env_classifier", "spanet"])
        + " |",
        f"| UDP datagrams dropped for a full receive buffer | {spread([g['udp_rcvbuf_errors'] for g in graph])} |",
        f"| load average (1 min) at the end, other work on the machine included | {os.getloadavg()[0]:.2f} |",
        f"| peak RSS (MB): camera, detection, env_classifier, spanet | "
        + ", ".join(f"{med([g['rss_mb'][n] for g in graph]):.0f}" for n in ["camera", "detection", "env_classifier", "spanet"])
        + " |",
        "",
        "## Image transports: decoding one 640x480 frame (feeding-camera, OpenCV)",
        "",
        "| format | bytes | decode p50 ms | p99 ms |",
        "|---|---|---|---|",
        *[f"| {k} | {decode[0][k]['bytes']} | {spread([d[k]['p50_ms'] for d in decode])} | "
          f"{spread([d[k]['p99_ms'] for d in decode])} |" for k in ["jpeg_colour", "png_colour", "compressed_depth"]],
        "",
        "Targets (issue 4): frame -> scored items p50 under 40 ms with 6 items; the graph keeps up with "
        "a 30 Hz camera, always on the newest frame (a node that is still busy drops the frames that "
        "queued meanwhile, so the fraction scored can be below 1 while latency stays flat).",
        "",
    ]
    (ROOT / "bench" / "PERCEPTION.md").write_text("\n".join(lines))
    (ROOT / "bench" / "perception.json").write_text(json.dumps({
        "graph_p50_ms": g_p50, "graph_p99_ms": g_p99, "scored_fraction": kept,
        "items_per_frame": st[0]["items_per_frame"], "spanet_ms": {"ort_rust": ort_rust, "ort_python": ort_py,
                                                                  "pytorch": torch_runs},
        "total_in_process_p50_ms": [s["stages"]["total"]["p50_ms"] for s in st],
        "env_classifier_ms": {"rust": envc["rust_ms"], "python": envc["python_ms"],
                              "items_agree": envc["items_agree"], "items": envc["items"]},
        "peak_rss_mb": {n: med([g["rss_mb"][n] for g in graph]) for n in ["camera", "detection", "env_classifier",
                                                                          "spanet"]}}, indent=1) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
