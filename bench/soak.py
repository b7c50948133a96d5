"""Soak test (issue 8, outside CI): the whole graph with the simulator in simulated time
clears the same plate again and again (`feeding clear-plate`, the bridge reset between
plates through `/sim/faults`), and the memory (VmRSS every 2 s, the peak per plate),
threads and open file descriptors of every node are sampled from /proc. Reports the
growth from plate 2 to the last (target: RSS under 5 %, no thread or descriptor leak) and
writes bench/SOAK.md and bench/soak.png.

    launch_scripts/netns_run.sh .venv/bin/python bench/soak.py [PLATES]    # default 50
    .venv/bin/python bench/soak.py --report /tmp/soak_samples.jsonl       # report from a run's samples

Each plate's samples are appended to /tmp/soak_samples.jsonl as they come, so a run that is
stopped early can still be reported. Also plots bench/soak.png (RSS per node per plate).
"""
import datetime
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("FEEDING_BIN_DIR") or ROOT / "target" / "release")
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))
from mujoco_bridge import ros2_types as rt  # noqa: E402

DOMAIN = 88
SAMPLES = Path("/tmp/soak_samples.jsonl")
NODES = ["camera", "detection", "env_classifier", "spanet", "action_selector", "arm_control", "debug_image", "web_ui"]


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
    SAMPLES.write_text("")
    t0 = time.monotonic()
    try:
        for k in range(plates):
            faults.write(rt.String(data=json.dumps({"reset": True})))
            time.sleep(3.0)
            client = subprocess.Popen([BIN / "feeding", "clear-plate", "--timeout", "600", "--report",
                                       "/tmp/soak_plate.json"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=env, cwd=ROOT)
            # RSS every 2 s during the plate: its peak is the figure (the value at one
            # instant moves with the frame buffers in flight).
            peak = {}
            while True:
                for n in NODES:
                    st = proc_stats(pids[n]) if n in pids else None
                    if st and (n not in peak or st["rss_kb"] > peak[n]["rss_kb"]):
                        peak[n] = {**st, "rss_kb": st["rss_kb"]}
                    elif st and n in peak:
                        peak[n].update(threads=st["threads"], fds=st["fds"])
                try:
                    client.wait(timeout=2.0)
                    break
                except subprocess.TimeoutExpired:
                    pass
            rep = json.loads(Path("/tmp/soak_plate.json").read_text())
            outcomes.append((client.returncode, rep["acquired"], rep["tries"]))
            samples.append(peak)
            r = client
            with open(SAMPLES, "a") as f:
                f.write(json.dumps({"plate": k + 1, "exit": r.returncode, "acquired": rep["acquired"],
                                    "tries": rep["tries"], "wall_s": round(time.monotonic() - t0, 1),
                                    "nodes": samples[-1]}) + "\n")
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
    report(samples, outcomes, time.monotonic() - t0)


def growth_rows(samples):
    """Per node: RSS after plate 2 and at the end, the growth between them, the trend (a
    least-squares line through plates 2..N, in % of the plate-2 RSS per 10 plates), the
    range, and threads and descriptors at both ends."""
    base_k = 1 if len(samples) > 2 else 0
    rows, worst, worst_med = [], 0.0, 0.0
    for n in NODES:
        series = [(k + 1, s[n]) for k, s in enumerate(samples) if k >= base_k and s.get(n)]
        if len(series) < 2:
            rows.append(f"| {n} | gone | | | | | | | |")
            continue
        (k0, a), (_, b) = series[0], series[-1]
        rss = [x["rss_kb"] for _, x in series]
        xs = [k for k, _ in series]
        mx, my = statistics.mean(xs), statistics.mean(rss)
        slope = sum((x - mx) * (y - my) for x, y in zip(xs, rss)) / max(sum((x - mx) ** 2 for x in xs), 1e-9)
        growth = (b["rss_kb"] - a["rss_kb"]) / a["rss_kb"] * 100
        # The same from the median of the first five plates to that of the last five: a
        # plate's peak moves with the frames in flight at the sampling instant.
        m0, m1 = statistics.median(rss[:5]), statistics.median(rss[-5:])
        growth_med = (m1 - m0) / m0 * 100
        worst = max(worst, growth)
        worst_med = max(worst_med, growth_med)
        rows.append(f"| {n} | {a['rss_kb'] / 1024:.1f} -> {b['rss_kb'] / 1024:.1f} | {growth:+.1f} % | "
                    f"{m0 / 1024:.1f} -> {m1 / 1024:.1f} | {growth_med:+.1f} % | "
                    f"{slope * 10 / a['rss_kb'] * 100:+.2f} % | {min(rss) / 1024:.0f}-{max(rss) / 1024:.0f} | "
                    f"{a['threads']} -> {b['threads']} | {a['fds']} -> {b['fds']} |")
    return rows, worst, worst_med


def plot(samples, path):
    """RSS per node per plate, relative to plate 2 (Pillow; no matplotlib in .venv)."""
    from plotting import canvas

    w, h, left, bottom, top, right = 720, 380, 60, 40, 40, 150
    img, d, font = canvas(w, h, 12)
    base_k = 1 if len(samples) > 2 else 0
    lo, hi = -10.0, 10.0
    series = {}
    for n in NODES:
        pts = [(k + 1, s[n]["rss_kb"]) for k, s in enumerate(samples) if k >= base_k and s.get(n)]
        if pts:
            series[n] = [(k, (v - pts[0][1]) / pts[0][1] * 100) for k, v in pts]
            lo, hi = min(lo, *(v for _, v in series[n])), max(hi, *(v for _, v in series[n]))
    n_plates = max(len(samples), 2)
    x = lambda k: left + (k - 1) / max(n_plates - 1, 1) * (w - left - right)  # noqa: E731
    y = lambda v: top + (hi - v) / (hi - lo) * (h - top - bottom)  # noqa: E731
    step = 5 if hi - lo <= 40 else 10
    v = step * (lo // step)
    while v <= hi:
        d.line([(left, y(v)), (w - right, y(v))], fill=(200, 200, 200) if v else (120, 120, 120))
        d.text((8, y(v) - 7), f"{v:+.0f} %", fill="black", font=font)
        v += step
    for v in (5, -5):
        d.line([(left, y(v)), (w - right, y(v))], fill=(230, 120, 120))
    colours = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
               (227, 119, 194)]
    for j, (n, pts) in enumerate(series.items()):
        c = colours[j % len(colours)]
        d.line([(x(k), y(v)) for k, v in pts], fill=c, width=2)
        d.text((w - right + 10, top + 16 * j), n, fill=c, font=font)
    d.text((left, 10), "peak RSS per node per plate, relative to plate 2 (red: the 5 % target)", fill="black",
           font=font)
    d.text((left, h - bottom + 10), f"plate 1 .. {n_plates}", fill="black", font=font)
    img.save(path)


HEAP = re.compile(r"^\[(\w+)\] .*heap: in use ([\d.]+) MB \(of which mapped ([\d.]+) MB\), freed but kept ([\d.]+) MB")


def heap_rows(log: Path):
    """Each node's heap figures (node_shell::memory, logged every 5 min): the first and the
    last, so a growth shows as memory in use (kept by the program) or freed but kept (the
    allocator's fragmentation)."""
    per = {}
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return []
    for ln in text.splitlines():
        m = HEAP.match(ln)
        if m:
            per.setdefault(m.group(1), []).append(tuple(float(x) for x in m.groups()[1:]))
    rows = []
    for node in NODES:
        v = per.get(node)
        if not v or len(v) < 2:
            continue
        (u0, m0, f0), (u1, m1, f1) = v[0], v[-1]
        rows.append(f"| {node} | {len(v)} | {u0:.2f} -> {u1:.2f} ({u1 - u0:+.2f}) | {m0:.2f} -> {m1:.2f} | "
                    f"{f0:.2f} -> {f1:.2f} ({f1 - f0:+.2f}) |")
    return rows


def report(samples, outcomes, wall, log=Path("/tmp/soak_graph.log")):
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    rows, worst, worst_med = growth_rows(samples)
    cleared = sum(1 for c, a, t in outcomes if c == 0)
    plot(samples, ROOT / "bench" / "soak.png")
    lines = [
        "# Soak: the same plate cleared again and again",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}: {len(outcomes)} plates (config/scenes/ci_plate.yaml, reset between plates), "
        f"{wall / 60:.0f} min; {cleared} cleared, {sum(a for _, a, _ in outcomes)} items acquired in "
        f"{sum(t for _, _, t in outcomes)} tries. Rerun: `launch_scripts/netns_run.sh .venv/bin/python bench/soak.py "
        f"{len(outcomes)}`.",
        "",
        "RSS is sampled from /proc every 2 s; each plate's figure is its peak. Growth is from plate 2 (models loaded, DDS "
        "discovery and histories filled) to the last plate; the trend is a least-squares line through "
        "those plates, per 10 plates. A plate's peak moves with the frames in flight when it is sampled, so "
        "growth is also given between the medians of the first five plates (2-6) and of the last five. "
        "Target: growth under 5 %, threads and descriptors unchanged.",
        "",
        "| node | peak RSS MB, plate 2 -> last | growth | median MB, plates 2-6 -> last 5 | growth | "
        "trend per 10 plates | range MB | threads | open fds |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"Largest growth: {worst:+.1f} % (plate 2 to the last), {worst_med:+.1f} % (medians of five plates).",
        "",
        "![RSS per plate](soak.png)",
    ]
    heap = heap_rows(log)
    if heap:
        lines += [
            "",
            "## The heap, as glibc counts it",
            "",
            "Logged by every node every 5 minutes (`node_shell::memory`, mallinfo2 over every heap), first reading "
            "against the last. Memory in use that grows is kept by the program (a leak, or a cache); memory freed "
            "but kept that grows is the allocator's fragmentation.",
            "",
            "| node | readings | in use MB | of which mapped MB | freed but kept MB |",
            "|---|---|---|---|---|",
            *heap,
        ]
    (ROOT / "bench" / "SOAK.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def report_from(path):
    recs = [json.loads(ln) for ln in Path(path).read_text().splitlines() if ln.strip()]
    report([r["nodes"] for r in recs], [(r["exit"], r["acquired"], r["tries"]) for r in recs],
           recs[-1]["wall_s"] if recs else 0.0)


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--report":
        report_from(sys.argv[2])
    else:
        main()
