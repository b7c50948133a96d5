"""The plate benchmark (issue 24): seeded random plates, the demo plate and the paper's
plate compositions, cleared by the whole graph in the simulator (launch_scripts/run_graph.py
--sim --sim-time, `feeding clear-plate`), for several action policies on the same plates
and outcome seeds. Outside CI.

Each try is joined with the simulator's own record of what happened at the fork
(`sim_attempt` lines of the bridge: the food, the environment it was in before the fork
touched it, the action the fork performed, that action's true rate and the best rate
there, the outcome) by wall-clock time on this machine: the goal's span in the
clear-plate report against the bridge's decision time. A try with no simulator decision
in its span is a try with no contact, and its status says why (planning failed, a stop,
or a completed motion that never pressed food).

Per policy: success per attempt with a 95 % Wilson interval; items cleared per plate; the
mean true rate of the actions performed and the mean best rate (regret = best - performed,
over contacts, with a 95 % interval); tries with no contact and why; sessions ended by a
fault; how often the robot's environment, action and label agree with the simulator's;
peak skewer forces. Writes bench/PLATES.md, bench/plates.json, bench/plates.png.

    launch_scripts/netns_run.sh .venv/bin/python bench/plates.py            # the whole run
    launch_scripts/netns_run.sh .venv/bin/python bench/plates.py --seeds 300001 300002 \\
        --policies greedy --no-demo --no-paper                             # a quick look
    ... bench/plates.py --unknown-labels      # every detector label but lettuce -> "unknown"
    ... bench/plates.py --report-only         # tables and plot again from bench/plates.json

Seeds 300000 and up: training renders 0..2400, 100000.. and 200000..; the earlier
bench/policies.py (which this replaces) and the tuning here used 11..13.
"""
import argparse
import concurrent.futures
import datetime
import json
import math
import os
import platform
import queue
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("FEEDING_BIN_DIR") or ROOT / "target" / "release")
POLICIES = ["greedy", "random_action", "oracle", "linucb"]
# The learning loop's exploration (bench/loop.py): not in the default set.
ALL_POLICIES = POLICIES + ["epsilon_greedy", "thompson"]
# What `feeding dataset export` reads (`--record`).
RECORD_TOPICS = ["/camera/color/camera_info", "/feeding/rgbd", "/feeding/food_items/scored",
                 "/feeding/acquisition/target", "/feeding/acquisition/trials"]
ACTIONS = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]
# Random plates draw from every food but lettuce: lettuce is the base the paper's plates
# stand on, which the person leaves (leave_labels), not a piece to acquire.
RANDOM_FOODS = "apple,banana,bell_pepper,broccoli,cantaloupe,carrot,cauliflower,celery,cherry_tomato,grape," \
               "honeydew,kale,kiwi,spinach,strawberry"
NODES = "camera,detection,env_classifier,spanet,action_selector,arm_control"
# The code a session ran (a resumed run can hold sessions of several commits).
COMMIT = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                        cwd=ROOT).stdout.strip() or "?"
SIM_ATTEMPT = re.compile(r"sim_attempt (\{.*\})")
PLACED = re.compile(r"(\d+) items on the plate \(([^)]*)\)")


def plates(a):
    out = [{"name": f"random {s}", "kind": "random", "seed": s,
            "sim": f"--seed {s} --items {4 + (s % 5)} --foods {a.foods}"} for s in a.seeds]
    if not a.no_demo:
        out.append({"name": "demo", "kind": "demo", "seed": 1, "sim": "--scene config/scenes/demo_plate.yaml"})
    if not a.no_paper:
        out.append({"name": "paper in-class", "kind": "paper_in", "seed": 41,
                    "sim": "--scene config/scenes/paper_in_class.yaml"})
        for k in (1, 2):
            # SPANet trained without carrot, celery and bell pepper, as the paper's
            # out-of-class study (models/spanet_out_of_class.card.yaml).
            out.append({"name": f"paper out-of-class {k}", "kind": "paper_out", "seed": 41 + k,
                        "sim": f"--scene config/scenes/paper_out_of_class_{k}.yaml",
                        "spanet_model": a.out_of_class_model})
    return out


def class_names_unknown():
    """The detector card's class names with every food but lettuce renamed "unknown"."""
    import yaml

    card = yaml.safe_load((ROOT / "models" / "detector.card.yaml").read_text())
    return ["lettuce" if n == "lettuce" else "unknown" for n in card["class_names"]]


def session_tag(policy: str, kind: str, seed: int) -> str:
    """A session's name: its recording is ``<tag>.mcap``, its export ``dataset_<tag>``."""
    return f"{policy}_{kind}_{seed}"


def run(plate, policy, a, tmp, domain):
    """One clear-plate session; returns its record (robot attempts joined with the
    simulator's contacts)."""
    tag = session_tag(policy, plate["kind"], plate["seed"])
    params = tmp / f"{tag}.yaml"
    # The exploration generator seeded by the plate: with the node's default seed every
    # session drew the same short sequence of (item, action) picks (in 30 plates of
    # epsilon-greedy at 0.8, TA90 was never drawn once).
    lines = ["action_selector:", "  ros__parameters:", f"    policy: {policy}", f"    seed: {plate['seed']}"]
    if a.unknown_labels:
        lines += ["detection:", "  ros__parameters:", f"    class_names: {json.dumps(class_names_unknown())}"]
    if a.epsilon is not None:
        lines += [f"    epsilon: {a.epsilon}"]
    if a.thompson_trials is not None:
        lines += [f"    thompson_trials: {a.thompson_trials}"]
    if a.thompson_leader is not None:
        lines += [f"    thompson_leader: {a.thompson_leader}"]
    if a.state_file:
        lines += [f"    state_file: {Path(a.state_file).resolve()}"]
    model = a.spanet_model or plate.get("spanet_model")
    if model:
        lines += ["spanet:", "  ros__parameters:", f"    model_path: {model}"]
    params.write_text("\n".join(lines) + "\n")
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "MUJOCO_GL": "osmesa"}
    log = tmp / f"graph_{tag}.log"
    sim_args = (f"{plate['sim']} --camera-rate {a.camera_rate} --outcome-seed {plate['seed']} "
                f"--real-time-factor {a.real_time_factor}" + (" --camera-when-still" if a.camera_when_still else ""))
    report = tmp / f"report_{tag}.json"
    t0 = time.monotonic()
    with open(log, "w") as lf:
        graph = subprocess.Popen([sys.executable, ROOT / "launch_scripts" / "run_graph.py", "--sim", "--sim-time",
                                  "--only", NODES, "--sim-args", sim_args, "--", "--params-file", str(params)],
                                 stderr=lf, stdout=lf, cwd=ROOT, env=env)
        deadline = time.monotonic() + 90
        while "action /feeding/acquire_food" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        t_ready = time.monotonic()
        rec_proc = None
        if a.record:
            a.record.mkdir(parents=True, exist_ok=True)
            bag = a.record / f"{tag}.mcap"
            bag.unlink(missing_ok=True)
            rec_proc = subprocess.Popen([BIN / "feeding", "bag", "record", "-o", bag, "--topics", *RECORD_TOPICS],
                                        stderr=lf, stdout=lf, cwd=ROOT, env=env)
            time.sleep(1.0)  # the recorder's readers matched before the first try
        # After each try clear-plate waits settle_sim_s of simulated time (the person's
        # bite takes 1 s at the viewing pose) on /clock, however fast the simulator runs.
        r = subprocess.run([BIN / "feeding", "clear-plate", "--report", report, "--timeout", str(a.session_s),
                            "--settle", str(a.settle_sim_s), "--ros-args", "-p", "use_sim_time:=true"],
                           capture_output=True, text=True, cwd=ROOT, env=env, timeout=a.session_s + 120)
        t_done = time.monotonic()
        if rec_proc is not None:
            rec_proc.send_signal(2)
            try:
                rec_proc.wait(20)
            except subprocess.TimeoutExpired:
                rec_proc.kill()
        graph.send_signal(2)
        try:
            graph.wait(20)
        except subprocess.TimeoutExpired:
            graph.kill()
    if a.record:
        ds = a.record / f"dataset_{tag}"
        shutil.rmtree(ds, ignore_errors=True)
        x = subprocess.run([BIN / "feeding", "dataset", "export", a.record / f"{tag}.mcap", "-o", ds],
                           capture_output=True, text=True, cwd=ROOT, timeout=300)
        if x.returncode != 0:
            print(f"{tag}: dataset export failed: {x.stderr.strip()}", file=sys.stderr, flush=True)
        elif a.drop_bags:
            # Exported: the recording (about 170 MB) goes; a failed export keeps it.
            (a.record / f"{tag}.mcap").unlink(missing_ok=True)
    wall = time.monotonic() - t0
    # Where the session's wall time went: the graph starting, clear-plate, the graph stopping.
    phases = {"start": t_ready - t0, "clear_plate": t_done - t_ready, "stop": time.monotonic() - t_done}
    text = log.read_text()
    contacts = [json.loads(m.group(1)) for m in SIM_ATTEMPT.finditer(text)]
    placed = PLACED.search(text)
    rep = {"attempts": [], "exit_code": r.returncode}
    if report.exists():
        try:
            rep = json.loads(report.read_text())
        except ValueError as e:
            # A session cut short (a full disk) leaves its report empty or half written:
            # it is counted as a session without attempts, and said so.
            print(f"{tag}: the session's report {report} is unreadable ({e}); no attempts counted",
                  file=sys.stderr, flush=True)
            rep["report_error"] = str(e)
    tries = []
    used = set()
    for at in rep.get("attempts", []):
        lo, hi = at.get("wall_span_s") or [0, 0]
        mine = [k for k, c in enumerate(contacts) if lo - 0.2 <= c["wall_time"] <= hi + 0.2 and k not in used]
        used.update(mine)
        tries.append({"robot": at, "sim": [contacts[k] for k in mine]})
    rec = {"policy": policy, "plate": plate["name"], "kind": plate["kind"], "seed": plate["seed"], "commit": COMMIT,
           "exit": rep.get("exit_code", r.returncode), "ended": rep.get("ended", r.stdout[-300:]),
           "items": int(placed.group(1)) if placed else None, "placed": placed.group(2) if placed else "?",
           "tries": tries, "unmatched_contacts": [c for k, c in enumerate(contacts) if k not in used],
           "wall_s": wall, "phases_s": phases, "unknown_labels": a.unknown_labels,
           **({"report_error": rep["report_error"]} if "report_error" in rep else {})}
    n_try = sum(1 for t in tries if t["robot"]["status"] != 4)
    got = sum(1 for t in tries if t["robot"]["food_on_fork"])
    print(f"{policy:13s} {plate['name']:22s} exit {rec['exit']}, {got}/{rec['items']} acquired in {n_try} tries, "
          f"{len(contacts)} contacts, {wall:.0f} s (" + ", ".join(f"{k} {v:.1f}" for k, v in phases.items()) + ")",
          file=sys.stderr, flush=True)
    return rec


def wilson(k, n, z=1.96):
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def mean_ci(v, z=1.96):
    if not v:
        return (math.nan, math.nan, math.nan)
    m = statistics.mean(v)
    s = statistics.stdev(v) / math.sqrt(len(v)) if len(v) > 1 else math.nan
    return (m, m - z * s, m + z * s)


def two_proportion_p(k1, n1, k2, n2):
    """Two-sided p of the pooled two-proportion z test."""
    if n1 == 0 or n2 == 0:
        return math.nan
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))
    if se == 0:
        return 1.0
    z = (k1 / n1 - k2 / n2) / se
    return math.erfc(abs(z) / math.sqrt(2))


def summarise(runs):
    """Figures per policy over the given runs."""
    out = {}
    for p in sorted({r["policy"] for r in runs}, key=lambda x: POLICIES.index(x) if x in POLICIES else 99):
        rs = [r for r in runs if r["policy"] == p]
        tries = [t for r in rs for t in r["tries"] if t["robot"]["status"] != 4]
        k = sum(1 for t in tries if t["robot"]["food_on_fork"])
        contacts = [(t, c) for t in tries for c in t["sim"]]
        performed = [c["rate"] for _, c in contacts]
        best = [c["best_rate"] for _, c in contacts]
        regret = [c["best_rate"] - c["rate"] for _, c in contacts]
        no_contact = [t for t in tries if not t["sim"]]
        why = {}
        for t in no_contact:
            key = t["robot"]["outcome"] + (f": {t['robot']['reason'][:60]}" if t["robot"].get("reason") else "")
            why[key] = why.get(key, 0) + 1
        # Contacts made with an earlier bite still on the fork (the try came before the
        # person took it: the settle after each try was too short).
        on_fork = [c for _, c in contacts if c.get("on_fork")]
        faults = [r for r in rs if r["exit"] == 4]
        env_agree = [t["robot"]["environment"] == c["environment"] for t, c in contacts]
        act_agree = [t["robot"]["action"] == c["action"] for t, c in contacts]
        lab_agree = [t["robot"]["food"].replace(" ", "_") == c["food"] for t, c in contacts]
        peaks = [t["robot"]["peak_force_n"] for t in tries if t["sim"] and t["robot"].get("peak_force_n") is not None]
        items = [r["items"] or 0 for r in rs]
        cleared = [sum(1 for t in r["tries"] if t["robot"]["food_on_fork"]) for r in rs]
        out[p] = {
            "sessions": len(rs), "tries": len(tries), "acquired": k, "success": k / len(tries) if tries else math.nan,
            "success_ci": wilson(k, len(tries)), "items": sum(items), "cleared": sum(cleared),
            "cleared_per_plate": statistics.mean(c / i for c, i in zip(cleared, items) if i) if rs else math.nan,
            "plates_cleared": sum(1 for r in rs if r["exit"] == 0),
            "contacts": len(contacts), "performed": mean_ci(performed), "best": mean_ci(best),
            "regret": mean_ci(regret), "no_contact": len(no_contact), "no_contact_why": why,
            "with_food_on_fork": len(on_fork), "faults": len(faults), "fault_why": [r["ended"] for r in faults],
            "env_agree": statistics.mean(env_agree) if env_agree else math.nan,
            "action_agree": statistics.mean(act_agree) if act_agree else math.nan,
            "label_agree": statistics.mean(lab_agree) if lab_agree else math.nan,
            "peak_force": (statistics.median(peaks), max(peaks)) if peaks else (math.nan, math.nan),
            "wall_s": sum(r["wall_s"] for r in rs),
        }
    return out


def f2(v):
    return "n/a" if v != v else f"{v:.2f}"


def table(summary):
    rows = ["| policy | sessions | tries | success per attempt [95 % Wilson] | items cleared | per plate | "
            "true rate performed | best rate | regret [95 %] | no contact | fault ends | env / action / label agree | "
            "peak force median / max (N) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p, s in summary.items():
        lo, hi = s["success_ci"]
        rows.append(
            f"| {p} | {s['sessions']} | {s['tries']} | {f2(s['success'])} [{f2(lo)}, {f2(hi)}] | "
            f"{s['cleared']}/{s['items']} | {f2(s['cleared_per_plate'])} | {f2(s['performed'][0])} | {f2(s['best'][0])} | "
            f"{f2(s['regret'][0])} [{f2(s['regret'][1])}, {f2(s['regret'][2])}] | {s['no_contact']} | {s['faults']} | "
            f"{f2(s['env_agree'])} / {f2(s['action_agree'])} / {f2(s['label_agree'])} | "
            f"{s['peak_force'][0]:.1f} / {s['peak_force'][1]:.1f} |")
    return rows


def plot(summary, path, title):
    """Per policy: success per attempt (Wilson interval), true rate performed and best rate."""
    sys.path.insert(0, str(ROOT / "bench"))
    from plotting import grouped_bars

    grouped_bars(path, [([name], [(s["success"], s["success_ci"]), (s["performed"][0], s["performed"][1:]),
                                  (s["best"][0], s["best"][1:])]) for name, s in summary.items()],
                 ["success per attempt", "true rate performed", "best rate there"], title)


def write(doc, a):
    runs = doc["runs"]
    groups = [("Random plates", [r for r in runs if r["kind"] == "random"]),
              ("The demo plate", [r for r in runs if r["kind"] == "demo"]),
              ("The paper's in-class plate (honeydew, strawberry, broccoli on lettuce)",
               [r for r in runs if r["kind"] == "paper_in"]),
              ("The paper's out-of-class plates (carrot, celery, bell pepper, cantaloupe on lettuce), "
               "with the SPANet trained without carrot, celery and bell pepper (models/spanet_out_of_class.onnx)",
               [r for r in runs if r["kind"] == "paper_out"])]
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True,
                         text=True).stdout.strip()
    lines = ["# The plate benchmark", "",
             f"Run {doc['when']} on {os.cpu_count()} cores ({cpu}), Linux {platform.release()}: "
             f"{doc['wall_s'] / 60:.0f} min of running, resumed runs added. Command: `{doc['command']}`. "
             + "Sessions by commit: " + ", ".join(f"{c} ({n})" for c, n in sorted(
                 {c: sum(1 for r in runs if r.get("commit", "not recorded") == c)
                  for c in {r.get("commit", "not recorded") for r in runs}}.items())) + ". "
             + ("**Every detector label but lettuce replaced by \"unknown\".** " if doc.get("unknown_labels") else "")
             + "Each policy cleared the same plates with the same outcome seeds (`feeding clear-plate`, up to 3 "
               "tries per item, the lettuce base left on the plate). The rates are the simulator's "
               "(config/food_success_rates.yaml, from the paper's trials) for the item's food in the environment "
               "it was in before the fork touched it: *true rate performed* for the action the fork actually did, "
               "*best rate* for the best action there; regret is their difference per contact.", ""]
    summaries = {}
    for title, rs in groups:
        if not rs:
            continue
        s = summarise(rs)
        summaries[title] = s
        lines += [f"## {title}", "", *table(s), ""]
        if "greedy" in s and "oracle" in s:
            g, o = s["greedy"], s["oracle"]
            pv = two_proportion_p(g["acquired"], g["tries"], o["acquired"], o["tries"])
            lines += [f"Greedy against oracle, success per attempt: {f2(g['success'])} vs {f2(o['success'])}, "
                      f"two-proportion test p = {pv:.3f}.", ""]
        for p, v in s.items():
            if v["no_contact_why"]:
                lines.append(f"- {p}: tries with no contact: " + "; ".join(f"{k} ({n})" for k, n in v["no_contact_why"].items()))
            if v.get("with_food_on_fork"):
                lines.append(f"- {p}: contacts made with an earlier bite still on the fork: {v['with_food_on_fork']}")
            if v["fault_why"]:
                lines.append(f"- {p}: sessions ended by a fault: " + "; ".join(v["fault_why"]))
        lines.append("")
    lines += ["## Sessions", "", "| policy | plate | exit | tries | acquired | contacts: robot label/env/action "
              "-> sim food/env/action rate (best) outcome |", "|---|---|---|---|---|---|"]
    for r in runs:
        cells = []
        for t in r["tries"]:
            rb = t["robot"]
            if not t["sim"]:
                cells.append(f"{rb['food']}/{rb['environment']}/{rb['action']} -> no contact ({rb['outcome']})")
            for c in t["sim"]:
                cells.append(f"{rb['food']}/{rb['environment']}/{rb['action']} -> {c['food']}/{c['environment']}/"
                             f"{c['action']} {c['rate']:.2f} ({c['best_rate']:.2f}) {'ok' if c['success'] else 'no'}")
        n_try = sum(1 for t in r["tries"] if t["robot"]["status"] != 4)
        got = sum(1 for t in r["tries"] if t["robot"]["food_on_fork"])
        lines.append(f"| {r['policy']} | {r['plate']} | {r['exit']} | {n_try} | {got}/{r['items']} | {'; '.join(cells)} |")
    unknown = "_unknown" if doc.get("unknown_labels") else ""
    # The report beside the JSON: bench/PLATES.md + plates.png for the default JSON, FILE.md +
    # FILE.png for --out FILE.json (trial runs do not overwrite the committed report).
    if a.out is None:
        md, png = ROOT / "bench" / f"PLATES{unknown.upper()}.md", ROOT / "bench" / f"plates{unknown}.png"
    else:
        md, png = a.out.with_suffix(".md"), a.out.with_suffix(".png")
    lines += ["", f"![Per policy on the random plates: success per attempt, true rate of the action performed and best "
              f"rate, with 95 % intervals]({png.name})"]
    md.write_text("\n".join(lines) + "\n")
    first = next(iter(summaries.values()), None)
    if first:
        plot(first, png, next(iter(summaries)))
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=list(range(300001, 300021)))
    ap.add_argument("--first", choices=["random", "fixed"], default="random",
                    help="run the random plates first, or the demo and the paper's plates first")
    ap.add_argument("--policies", nargs="+", default=POLICIES, choices=ALL_POLICIES)
    ap.add_argument("--foods", default=RANDOM_FOODS,
                    help="the kinds random plates draw from (a kind named twice comes twice as often)")
    ap.add_argument("--epsilon", type=float, default=None, help="epsilon_greedy's exploration rate")
    ap.add_argument("--thompson-trials", type=float, default=None,
                    help="thompson: the trials SPANet's rate is worth (default: the node's)")
    ap.add_argument("--thompson-leader", type=float, default=None,
                    help="thompson: the chance of the leading action (default: the node's)")
    ap.add_argument("--spanet-model", default=None, help="SPANet ONNX for every plate (default: the node's)")
    ap.add_argument("--state-file", default=None,
                    help="the selector's state file, carried from session to session (run with --jobs 1)")
    ap.add_argument("--record", type=Path, default=None,
                    help="record each session to DIR/<session>.mcap and export it to DIR/dataset_<session>")
    ap.add_argument("--drop-bags", action="store_true",
                    help="with --record: delete each session's recording once its export succeeded (disk)")
    ap.add_argument("--no-demo", action="store_true")
    ap.add_argument("--no-paper", action="store_true")
    ap.add_argument("--unknown-labels", action="store_true",
                    help="every detector class name but lettuce becomes \"unknown\"")
    ap.add_argument("--paper-policies", nargs="+", default=["greedy", "oracle"], choices=ALL_POLICIES,
                    help="the policies run on the paper's plates")
    ap.add_argument("--camera-rate", type=float, default=2.0, help="simulated camera frames per simulated second")
    ap.add_argument("--camera-all-frames", dest="camera_when_still", action="store_false",
                    help="render camera frames while the arm moves too (by default the simulated camera renders "
                         "only while the arm is at rest: no decision reads the others, and rendering is most of "
                         "the simulator's time)")
    ap.add_argument("--settle-sim-s", type=float, default=2.5,
                    help="simulated seconds clear-plate waits after each try before it looks again")
    ap.add_argument("--out-of-class-model", default="models/spanet_out_of_class.onnx",
                    help="the SPANet of the paper's out-of-class plates (trained without their foods)")
    ap.add_argument("--real-time-factor", type=float, default=5.0,
                    help="simulated seconds per wall second asked of the bridge (it slows down when the machine "
                         "cannot keep up; the graph runs on the simulator's clock)")
    ap.add_argument("--jobs", type=int, default=2,
                    help="sessions run at once, each on its own ROS domain (the simulator is one thread)")
    ap.add_argument("--session-s", type=float, default=600.0, help="clear-plate's session limit (s)")
    ap.add_argument("--out", type=Path, default=None, help="results JSON (default bench/plates[_unknown].json)")
    ap.add_argument("--report-only", action="store_true", help="only the tables and the plot, from the JSON")
    ap.add_argument("--resume", action="store_true",
                    help="keep the sessions already in the JSON and run only the missing ones")
    a = ap.parse_args()
    out = a.out or ROOT / "bench" / f"plates{'_unknown' if a.unknown_labels else ''}.json"
    if a.report_only:
        return write(json.loads(out.read_text()), a)
    tmp = Path(tempfile.mkdtemp(prefix="plates-"))
    t0 = time.monotonic()
    runs = json.loads(out.read_text())["runs"] if a.resume and out.exists() else []
    done = {(r["policy"], r["plate"]) for r in runs}
    earlier_s = json.loads(out.read_text()).get("wall_s", 0.0) if a.resume and out.exists() else 0.0
    order = plates(a)
    if a.first == "fixed":
        order = [p for p in order if p["kind"] != "random"] + [p for p in order if p["kind"] == "random"]
    todo = [(plate, policy) for plate in order for policy in a.policies
            if not (plate["kind"].startswith("paper") and policy not in a.paper_policies)
            and (policy, plate["name"]) not in done]
    # Sessions run `--jobs` at a time, each graph on its own ROS domain (70, 71, ...): the
    # simulator is one Python thread, so one session leaves most of a second core idle.
    # Every node and clear-plate's settle run on the simulator's clock, so a simulator
    # slowed down by its neighbour changes no decision, only the wall time.
    lock = threading.Lock()
    free_domains = queue.Queue()
    for k in range(max(1, a.jobs)):
        free_domains.put(70 + k)

    def one(job):
        plate, policy = job
        domain = free_domains.get()
        try:
            rec = run(plate, policy, a, tmp, domain)
        finally:
            free_domains.put(domain)
        with lock:
            runs.append(rec)
            doc = {"when": f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC",
                   "command": "bench/plates.py " + " ".join(sys.argv[1:]), "jobs": a.jobs,
                   "wall_s": earlier_s + time.monotonic() - t0,
                   "unknown_labels": a.unknown_labels, "runs": runs}
            out.write_text(json.dumps(doc, indent=1))

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs), thread_name_prefix="session") as pool:
        for f in [pool.submit(one, job) for job in todo]:
            f.result()
    print(f"logs in {tmp}", file=sys.stderr)
    write(json.loads(out.read_text()), a)


if __name__ == "__main__":
    main()
