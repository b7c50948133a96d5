"""Plate-clearing with three action policies, as the paper's plate experiments compare
them (issue 6): `greedy` (SPANet's best action, the paper), `random_action` (the greedy
item, a uniformly random action) and `oracle` (greedy over the true success rates of each
item's true food in its true environment: the simulator's ground truth and the table it
draws outcomes from). Each policy clears the same seeded random plates in the simulator
with the whole graph (launch_scripts/run_graph.py --sim --sim-time) and
`feeding clear-plate` (up to 3 tries per item).

Per run: tries, items acquired, the success rate per attempt, and the mean true success
rate of the actions the fork actually performed (from the simulator's log: a figure with
far less noise than the outcomes themselves). Writes bench/POLICIES.md and
bench/policies.png. Outside CI: about 2-4 minutes per run.

    launch_scripts/netns_run.sh .venv/bin/python bench/policies.py [--seeds 11 12 13] [--items 5]
"""
import argparse
import datetime
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
POLICIES = ["greedy", "random_action", "oracle"]
ATTEMPT = re.compile(r"skewering attempt on item_(\d+) \((\w+), (\w+)\): the fork did (\w+) .*rate ([\d.]+): "
                     r"(on the fork|pushed off)")


def run(policy, seed, items, tmp, domain):
    params = tmp / f"{policy}.yaml"
    params.write_text(f"action_selector:\n  ros__parameters:\n    policy: {policy}\n")
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "MUJOCO_GL": "osmesa"}
    log = tmp / f"graph_{policy}_{seed}.log"
    with open(log, "w") as lf:
        graph = subprocess.Popen([sys.executable, ROOT / "launch_scripts" / "run_graph.py", "--sim", "--sim-time",
                                  "--sim-args", f"--seed {seed} --items {items} --camera-rate 10 --outcome-seed {seed}",
                                  "--", "--params-file", str(params)], stderr=lf, stdout=lf, cwd=ROOT, env=env)
        deadline = time.monotonic() + 60
        while "action /feeding/acquire_food" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.5)
        report = tmp / f"report_{policy}_{seed}.json"
        t0 = time.monotonic()
        r = subprocess.run([BIN / "feeding", "clear-plate", "--report", report, "--timeout", "900"],
                           capture_output=True, text=True, cwd=ROOT, env=env, timeout=1000)
        wall = time.monotonic() - t0
        graph.send_signal(2)
        try:
            graph.wait(20)
        except subprocess.TimeoutExpired:
            graph.kill()
    text = log.read_text()
    performed = [(m.group(2), m.group(3), m.group(4), float(m.group(5)), m.group(6) == "on the fork")
                 for m in ATTEMPT.finditer(text)]
    placed = re.search(r"(\d+) items on the plate \(([^)]*)\)", text)
    rep = json.loads(report.read_text()) if report.exists() else {}
    print(f"{policy} seed {seed}: exit {r.returncode}, {rep.get('acquired')} acquired in {rep.get('tries')} tries, "
          f"{len(performed)} skewering contacts, {wall:.0f} s", file=sys.stderr, flush=True)
    return {"policy": policy, "seed": seed, "exit": r.returncode, "tries": rep.get("tries", 0),
            "acquired": rep.get("acquired", 0), "items": int(placed.group(1)) if placed else items,
            "plate": placed.group(2) if placed else "?", "performed": performed, "wall_s": wall,
            "stdout": r.stdout}


def plot(per_policy, path):
    """Bars per policy (Pillow: the test environment has no matplotlib): the median over
    plates of the success rate per attempt and of the true rate of the performed actions,
    with each plate as a dot."""
    from plotting import canvas

    w, h, left, bottom, top = 640, 360, 60, 50, 30
    img, d, font = canvas(w, h, 13)
    y = lambda v: h - bottom - v * (h - bottom - top)  # noqa: E731
    for k in range(6):
        v = k / 5
        d.line([(left, y(v)), (w - 10, y(v))], fill=(225, 225, 225))
        d.text((10, y(v) - 7), f"{v:.1f}", fill="black", font=font)
    colours = [(60, 110, 200), (230, 140, 40)]
    slot = (w - left - 10) / len(per_policy)
    for k, (name, series) in enumerate(per_policy.items()):
        x0 = left + k * slot + slot * 0.15
        for j, values in enumerate(series):
            vals = [v for v in values if v == v]
            bx = x0 + j * slot * 0.35
            if vals:
                m = statistics.median(vals)
                d.rectangle([bx, y(m), bx + slot * 0.3, y(0)], fill=colours[j])
                for v in vals:
                    cx = bx + slot * 0.15
                    d.ellipse([cx - 3, y(v) - 3, cx + 3, y(v) + 3], outline="black")
        d.text((x0, h - bottom + 8), name, fill="black", font=font)
    d.rectangle([left, 6, left + 12, 18], fill=colours[0])
    d.text((left + 18, 5), "success per attempt", fill="black", font=font)
    d.rectangle([left + 200, 6, left + 212, 18], fill=colours[1])
    d.text((left + 218, 5), "true rate of the action performed", fill="black", font=font)
    img.save(path)


def replot():
    """bench/policies.png from the runs table of bench/POLICIES.md (the same figures)."""
    per = {p: ([], []) for p in POLICIES}
    for line in (ROOT / "bench" / "POLICIES.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 7 and cells[0] in per and cells[1].isdigit():
            tries, acquired = int(cells[4]), int(cells[5])
            rates = [float(c.split("/")[3]) for c in cells[6].split("; ") if c.count("/") == 4]
            per[cells[0]][0].append(acquired / tries if tries else float("nan"))
            per[cells[0]][1].append(statistics.mean(rates) if rates else float("nan"))
    plot(per, ROOT / "bench" / "policies.png")


def med(v):
    v = [x for x in v if x == x]
    return f"{statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})" if v else "n/a"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13])
    ap.add_argument("--items", type=int, default=5)
    ap.add_argument("--replot", action="store_true", help="only redraw bench/policies.png from bench/POLICIES.md")
    a = ap.parse_args()
    if a.replot:
        return replot()
    tmp = Path(tempfile.mkdtemp(prefix="policies-"))
    runs = []
    domain = 60
    for seed in a.seeds:
        for policy in POLICIES:
            runs.append(run(policy, seed, a.items, tmp, domain))
            domain += 1
    rows = []
    per_policy = {}
    for p in POLICIES:
        rs = [r for r in runs if r["policy"] == p]
        rate = [r["acquired"] / r["tries"] if r["tries"] else float("nan") for r in rs]
        true_rate = [statistics.mean(x[3] for x in r["performed"]) if r["performed"] else float("nan") for r in rs]
        cleared = sum(r["acquired"] for r in rs)
        total = sum(r["items"] for r in rs)
        per_policy[p] = (rate, true_rate)
        rows.append(f"| {p} | {len(rs)} | {sum(r['tries'] for r in rs)} | {cleared}/{total} | {med(rate)} | "
                    f"{med(true_rate)} |")
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    lines = [
        "# Plate clearing: greedy (SPANet) beside random-action and oracle policies",
        "",
        f"Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on {os.cpu_count()} cores ({cpu}), "
        f"Linux {platform.release()}. Random plates of {a.items} items, seeds {', '.join(map(str, a.seeds))} "
        "(the same plates and outcome seeds for every policy), the whole graph over DDS in simulated time, "
        "`feeding clear-plate` with up to 3 tries per item. Rerun: "
        "`launch_scripts/netns_run.sh .venv/bin/python bench/policies.py`.",
        "",
        "| policy | plates | tries | items acquired | success rate per attempt, median (min-max) over plates | "
        "true rate of the actions performed |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        "The last column is the simulator's success rate (config/food_success_rates.yaml, from the paper's "
        "trials) of the action the fork actually performed against the item in its actual environment, "
        "averaged over the skewering contacts: what each policy would score over many repetitions.",
        "",
        "## Runs",
        "",
        "| policy | seed | plate | exit | tries | acquired | contacts: food/env/action/rate/outcome |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        perf = "; ".join(f"{f}/{e}/{act}/{rate:.2f}/{'ok' if ok else 'no'}" for f, e, act, rate, ok in r["performed"])
        lines.append(f"| {r['policy']} | {r['seed']} | {r['plate']} | {r['exit']} | {r['tries']} | {r['acquired']} "
                     f"| {perf} |")
    (ROOT / "bench" / "POLICIES.md").write_text("\n".join(lines) + "\n")
    plot(per_policy, ROOT / "bench" / "policies.png")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
