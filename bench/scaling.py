"""Perception scaling benchmark (issue 7): how the per-stage latency grows with the items on
the plate (seeded random plates of 1..20 items) and with the image size (640x480 and
1280x720, the demo plate), in process as `feeding replay` runs the three nodes
(`perception_stages`); and the whole graph over DDS, camera stamp to scored items, with 1, 6
and 12 items (bench/perception.py's graph measurement on each plate's recording).

    launch_scripts/netns_run.sh .venv/bin/python bench/scaling.py [--quick]
    .venv/bin/python bench/scaling.py --replot      # the plot again from bench/scaling.json

Writes bench/SCALING.md and bench/scaling.png (unless --quick).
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
import perception  # noqa: E402  (its graph measurement and environment)

BIN = perception.BIN
ENV = perception.ENV
ITEMS = [1, 2, 4, 6, 9, 12, 16, 20]
GRAPH_ITEMS = [1, 6, 12]
SEED = 31


def record(tmp: Path, name: str, sim_args: list, seconds: float = 4.0, rate: float = 15.0) -> Path:
    bag = tmp / f"{name}.mcap"
    rec = subprocess.Popen([BIN / "feeding", "bag", "record", "-o", bag, "--compression", "zstd", "--topics",
                            "/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw",
                            "/camera/color/camera_info"], stderr=subprocess.DEVNULL, cwd=ROOT, env=ENV)
    time.sleep(1.0)
    subprocess.run([sys.executable, "-m", "mujoco_bridge", *sim_args, "--camera-rate", str(rate),
                    "--duration", str(seconds)], env=ENV, cwd=ROOT, capture_output=True, check=True)
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    rec.wait(20)
    return bag


def stages(bag: Path, reps: int) -> dict:
    out = subprocess.run([BIN / "examples" / "perception_stages", bag, "--reps", str(reps),
                          "-p", "spanet:threads:=1"], cwd=ROOT,
                         capture_output=True, text=True, check=True, env=ENV)
    return json.loads(out.stdout)


def plot(rows, path):
    """Per-stage p50 against items detected per frame (Pillow), in order of items detected."""
    rows = sorted(rows, key=lambda r: r["items_per_frame"])
    from plotting import canvas

    w, h, left, bottom, top, right = 720, 400, 60, 45, 40, 150
    img, d, font = canvas(w, h, 12)
    xs = [r["items_per_frame"] for r in rows]
    xmax = max(max(xs), 1.0)
    ymax = max(r["stages"]["total"]["p50_ms"] for r in rows) * 1.15
    x = lambda v: left + v / xmax * (w - left - right)  # noqa: E731
    y = lambda v: h - bottom - v / ymax * (h - top - bottom)  # noqa: E731
    step = 10 if ymax > 40 else 5
    v = 0
    while v <= ymax:
        d.line([(left, y(v)), (w - right, y(v))], fill=(220, 220, 220))
        d.text((10, y(v) - 7), f"{v} ms", fill="black", font=font)
        v += step
    for k in range(0, int(xmax) + 1, 2):
        d.text((x(k) - 4, h - bottom + 6), str(k), fill="black", font=font)
    colours = {"detection": (31, 119, 180), "env_classifier": (44, 160, 44), "spanet": (214, 39, 40),
               "total": (0, 0, 0)}
    for j, (stage, c) in enumerate(colours.items()):
        pts = [(x(r["items_per_frame"]), y(r["stages"][stage]["p50_ms"])) for r in rows]
        d.line(pts, fill=c, width=2)
        for px, py in pts:
            d.ellipse([px - 3, py - 3, px + 3, py + 3], fill=c)
        d.text((w - right + 10, top + 16 * j), stage, fill=c, font=font)
    d.text((left, 10), "p50 per stage, in process, against items detected per frame (640x480)", fill="black",
           font=font)
    d.text((left + (w - left - right) / 2 - 60, h - 20), "items detected per frame", fill="black", font=font)
    img.save(path)


def main():
    quick = "--quick" in sys.argv
    reps = 2 if quick else 5
    tmp = Path(tempfile.mkdtemp(prefix="scaling-bench-"))
    rows = []
    for n in ([1, 6, 12] if quick else ITEMS):
        bag = record(tmp, f"items_{n}", ["--seed", str(SEED + n), "--items", str(n)])
        st = stages(bag, reps)
        row = {"items": n, "bag": str(bag), "items_per_frame": st["items_per_frame"],
               "stages": {k: st["stages"][k] for k in ("detection", "env_classifier", "spanet", "total")}}
        rows.append(row)
        print(json.dumps({k: row[k] for k in ("items", "items_per_frame")} |
                         {s: round(v["p50_ms"], 2) for s, v in row["stages"].items()}), flush=True)
    sizes = []
    for size in ("640x480", "1280x720"):
        bag = record(tmp, f"size_{size}", ["--scene", str(ROOT / "config/scenes/demo_plate.yaml"),
                                           "--image-size", size])
        st = stages(bag, reps)
        sizes.append({"size": size, "items_per_frame": st["items_per_frame"],
                      "stages": {k: st["stages"][k] for k in ("detection", "env_classifier", "spanet", "total")}})
        print(json.dumps({"size": size} | {s: round(v["p50_ms"], 2) for s, v in sizes[-1]["stages"].items()}),
              flush=True)
    graph = []
    for n in GRAPH_ITEMS:
        bag = next((Path(r["bag"]) for r in rows if r["items"] == n), None)
        if bag is None:
            continue
        runs = [perception.graph_latency(bag, 2.0, 4.0) for _ in range(1 if quick else 3)]
        graph.append({"items": n, "p50": [perception.pct(g["latency_ms"], 50) for g in runs],
                      "p99": [perception.pct(g["latency_ms"], 99) for g in runs],
                      "scored": [g["frames_scored"] / max(g["frames_sent"], 1) for g in runs]})
        print(json.dumps({"graph_items": n, "p50_ms": [round(v, 1) for v in graph[-1]["p50"]]}), flush=True)
    if quick:
        return
    plot(rows, ROOT / "bench" / "scaling.png")

    def spread(v):
        return f"{statistics.median(v):.1f} ({min(v):.1f}-{max(v):.1f})" if v else "n/a"

    lines = [
        "# Perception scaling: items per plate and image size",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores, "
        f"Linux {platform.release()}. Frames from the simulator (seeded random plates, seed {SEED}+items; the "
        f"demo plate for the image sizes), in process with `perception_stages` ({reps} passes over each "
        "recording), one ONNX Runtime thread per stage. Rerun: "
        "`launch_scripts/netns_run.sh .venv/bin/python bench/scaling.py`.",
        "",
        "## Items per plate (640x480)",
        "",
        "| items on the plate | detected per frame | detection p50 ms | env_classifier p50 ms | spanet p50 ms | "
        "total p50 ms | total p99 ms |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["stages"]
        lines.append(f"| {r['items']} | {r['items_per_frame']:.1f} | {s['detection']['p50_ms']:.2f} | "
                     f"{s['env_classifier']['p50_ms']:.2f} | {s['spanet']['p50_ms']:.2f} | "
                     f"{s['total']['p50_ms']:.2f} | {s['total']['p99_ms']:.2f} |")
    lines += ["", "![p50 per stage against items](scaling.png)", "",
              "A random plate of 0.11 m radius holds at most about 12-14 of these foods without overlap: "
              "the generator leaves out what does not fit, so the larger plates carry fewer items than asked.",
              "", "## Image size (demo plate)", "",
              "| image | detected per frame | detection p50 ms | env_classifier p50 ms | spanet p50 ms | total p50 ms |",
              "|---|---|---|---|---|---|"]
    for r in sizes:
        s = r["stages"]
        lines.append(f"| {r['size']} | {r['items_per_frame']:.1f} | {s['detection']['p50_ms']:.2f} | "
                     f"{s['env_classifier']['p50_ms']:.2f} | {s['spanet']['p50_ms']:.2f} | {s['total']['p50_ms']:.2f} |")
    if len(sizes) == 2 and sizes[0]["stages"]["total"]["p50_ms"] > 0:
        lines += ["", f"1280x720 / 640x480 total: "
                  f"{sizes[1]['stages']['total']['p50_ms'] / sizes[0]['stages']['total']['p50_ms']:.2f}x "
                  f"for {1280 * 720 / (640 * 480):.1f}x the pixels."]
    lines += ["", "## The running graph over DDS, camera stamp to scored items (30 Hz playback)", "",
              "| items on the plate | p50 ms | p99 ms | frames scored |", "|---|---|---|---|"]
    for g in graph:
        lines.append(f"| {g['items']} | {spread(g['p50'])} | {spread(g['p99'])} | {spread(g['scored'])} |")
    (ROOT / "bench" / "SCALING.md").write_text("\n".join(lines) + "\n")
    (ROOT / "bench" / "scaling.json").write_text(json.dumps({
        "items": [{k: r[k] for k in ("items", "items_per_frame", "stages")} for r in rows], "sizes": sizes,
        "graph": graph}, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--replot":
        plot(json.loads((ROOT / "bench" / "scaling.json").read_text())["items"], ROOT / "bench" / "scaling.png")
    else:
        main()
