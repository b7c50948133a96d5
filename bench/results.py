"""Collects one run of every benchmark (`scripts/bench.sh`) into bench/RESULTS.md: the
machine, the targets of issue 7 each with its measured figure, its peer and the ratio, then
every report in full. Reads the JSON each benchmark wrote next to its report
(foundation.json, perception.json, control.json, transport.jsonl, scaling.json); a missing
one is reported as not run, never filled in.

    .venv/bin/python bench/results.py
"""
import datetime
import json
import os
import platform
import statistics
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
REPORTS = ["TRANSPORT.md", "PERCEPTION.md", "SCALING.md", "FOUNDATION.md", "CONTROL.md", "BRIDGE.md"]
# Run outside bench.sh (100 minutes), included for the memory of every node over a long run.
LONG_RUNS = ["SOAK.md"]


def load(name):
    p = BENCH / name
    if not p.exists():
        return None
    if name.endswith(".jsonl"):
        return [json.loads(ln) for ln in p.read_text().splitlines() if ln.strip()]
    return json.loads(p.read_text())


def med(v):
    v = [x for x in v if x is not None]
    return statistics.median(v) if v else float("nan")


def machine():
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    mem = subprocess.run(["sh", "-c", "grep MemTotal /proc/meminfo | awk '{print $2}'"], capture_output=True,
                         text=True).stdout.strip()
    gib = f"{int(mem) / 1024 / 1024:.0f} GiB" if mem.isdigit() else "?"
    return f"{os.cpu_count()} cores ({cpu}), {gib} RAM, Linux {platform.release()}, Python {platform.python_version()}"


def targets():
    rows = []

    def row(what, target, measured, peer, ratio, met):
        mark = "n/a" if met is None else ("yes" if met else "NO")
        rows.append(f"| {what} | {target} | {measured} | {peer} | {ratio} | {mark} |")

    tr = load("transport.jsonl")
    if tr:
        ru = [r for r in tr if r["stack"] == "rust" and r["kind"] == "image" and r["rate_hz"] == 30]
        cy = [r for r in tr if r["stack"] == "cyclone" and r["kind"] == "image" and r["rate_hz"] == 30]
        ratio = med([r["p50_ms"] for r in ru]) / med([r["p50_ms"] for r in cy])
        loss = max(r["loss"] for r in ru)
        row("640x480 images at 30 Hz, one way", "no loss, p50 within 2x of Cyclone",
            f"p50 {med([r['p50_ms'] for r in ru]):.2f} ms, loss {loss * 100:.1f} %",
            f"Cyclone p50 {med([r['p50_ms'] for r in cy]):.2f} ms", f"{ratio:.2f}x", loss == 0 and ratio <= 2.0)
    else:
        rows.append("| images at 30 Hz | | not run | | | |")
    pe = load("perception.json")
    if pe:
        g = med(pe["graph_p50_ms"])
        row(f"frame -> scored items, running graph, {pe['items_per_frame']:.0f} items", "p50 under 40 ms",
            f"p50 {g:.1f} ms ({min(pe['graph_p50_ms']):.1f}-{max(pe['graph_p50_ms']):.1f})", "", "", g < 40)
        s = pe["spanet_ms"]
        r_py = med(s["ort_python"]) / med(s["ort_rust"])
        row("SPANet inference, batch 6, 1 thread", "at least as fast as Python onnxruntime",
            f"{med(s['ort_rust']):.2f} ms", f"Python ORT {med(s['ort_python']):.2f} ms"
            + (f", PyTorch eager {med(s['pytorch']):.2f} ms" if s.get("pytorch") else ""),
            f"{r_py:.2f}x" + (f" / {med(s['pytorch']) / med(s['ort_rust']):.2f}x" if s.get("pytorch") else ""),
            med(s["ort_rust"]) <= med(s["ort_python"]))
        e = pe.get("env_classifier_ms")
        if e:
            ratio = med(e["python"]) / med(e["rust"])
            row("environment classifier, per frame", "no target: beside Python OpenCV/NumPy",
                f"{med(e['rust']):.2f} ms", f"Python OpenCV/NumPy {med(e['python']):.2f} ms "
                f"({e['items_agree']}/{e['items']} labels the same)", f"{ratio:.2f}x", None)
        else:
            rows.append("| environment classifier vs Python | | not run | | | |")
    else:
        rows.append("| perception | | not run | | | |")
    fo = load("foundation.json")
    if fo:
        for what, key in (("MCAP replay (read)", "read_mb_s"), ("MCAP record (write)", "write_mb_s")):
            ru, py = med(fo[key]["rust"]), med(fo[key]["python"])
            row(what, "at least as fast as Python mcap", f"{ru:.0f} MB/s", f"Python mcap {py:.0f} MB/s",
                f"{ru / py:.2f}x", ru >= py)
        if fo.get("bag_info_1gb_s"):
            b = fo["bag_info_1gb_s"]
            row("`feeding bag info`, 1 GB bag", "no target: how long it takes", f"{med(b['feeding']):.3f} s",
                f"Python mcap summary {med(b['python']):.3f} s", f"{med(b['python']) / med(b['feeding']):.2f}x", None)
    else:
        rows.append("| MCAP | | not run | | | |")
    co = load("control.json")
    if co:
        row("wrench sample over the limit -> hold command (two DDS hops)", "within 10 ms",
            f"p50 {co['hold_p50_ms']:.2f} ms, p99 {co['hold_p99_ms']:.2f} ms (n {co['n']})", "", "",
            co["hold_p99_ms"] <= 10)
        row("control loop", "100 Hz", f"{co['loop_hz_p50']:.1f} Hz (min {co['loop_hz_min']:.1f})", "", "",
            co["loop_hz_min"] >= 99)
    else:
        rows.append("| control | | not run | | | |")
    return rows


def main():
    lines = [
        "# Benchmark results",
        "",
        f"One run of `scripts/bench.sh`, collected {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} "
        f"UTC on {machine()}. Every DDS process ran in a loopback-only network namespace. Ratios are measured "
        "in the same run against the peer named; each figure is a median over the repetitions its report "
        "gives (spread there). Rerun everything: `scripts/bench.sh` (about 20 minutes); one part: the command "
        "at the top of its report.",
        "",
        "## Targets (issue 7)",
        "",
        "| what | target | measured | peer | ratio | met |",
        "|---|---|---|---|---|---|",
        *targets(),
        "",
        "Ratio columns: latencies and times are ours / peer (below 1 is faster) for the images, and peer / ours "
        "for SPANet, the environment classifier and `bag info` (above 1 is faster); throughputs are ours / peer (above 1 is faster).",
        "",
    ]
    for name in REPORTS:
        p = BENCH / name
        if not p.exists():
            lines += [f"## {name}: not run", ""]
            continue
        body = p.read_text().splitlines()
        # Each report's headings one level down, under its own section.
        lines += [("#" + ln if ln.startswith("#") else ln) for ln in body] + [""]
    for name in LONG_RUNS:
        p = BENCH / name
        if p.exists():
            lines += ["## Outside the suite: " + name + " (`bench/soak.py`, its own run; the peak RSS of every node)",
                      ""] + [("##" + ln if ln.startswith("#") else ln) for ln in p.read_text().splitlines()] + [""]
    (BENCH / "RESULTS.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:30]))


if __name__ == "__main__":
    main()
