"""The learning loop, measured on the simulator (issue 26, outside CI).

Starts from the SPANet trained without carrot, celery and bell pepper (the paper's
out-of-class setting, models/spanet_out_of_class.onnx) and:

1. explores: ``--explore-seeds`` seeded plates rich in those three foods (``--explore-foods``),
   cleared with epsilon-greedy (``--epsilon``; a second round ``--more-explore-seeds`` at
   ``--more-epsilon``; a third, ``--rich-explore-seeds``, of plates of the three foods alone,
   ``--rich-explore-foods`` at ``--rich-epsilon``), each session's generator seeded by its
   plate, each session recorded and exported (`feeding dataset export`);
2. clears ``--fresh`` new plates (other seeds, same mix) greedily with the starting model,
   recorded and exported: the held-out plates the fine-tune's card scores both models on;
3. has the person correct the tried items' labels in each exploration export's coco.json
   (bench/person_labels.py, the simulator playing the person) and fine-tunes SPANet on
   those records (training/finetune.py with ``--finetune-args``; by default the paper's
   per-food, per-environment success vectors with the starting model's ranking of the
   actions, at each group's level of success, as a prior worth one trial, the whole head,
   30 epochs without an early stop: the configuration that did best when cross-validated
   by bench/offline_regret.py), then clears the fresh plates with the fine-tuned model;
4. runs LinUCB with its state kept in one file over the same sequence (the exploration
   plates, then the fresh ones), as a robot that learns online would;
   ``--earlier-records``: exploration exports of earlier work directories that the fine-tune
   reads beside this one's (recordings a lab keeps across software versions; their labels
   already corrected);
5. clears ``--confirm-seeds`` more fresh plates with both models once the fine-tune is
   fixed (step ``confirm``): whether the ratio holds on plates nobody had looked at;
6. step ``round2`` goes round the loop again, as a lab would: ``--round2-seeds`` more plates
   of the three foods cleared with the first fine-tune and ``--round2-policy`` (default
   ``thompson``, the selector's top-two Thompson sampling, ``--thompson-trials``,
   ``--thompson-leader``: the action the model ranks a close second tried about as often as
   the first, which telling 0.9 from 1.0 in a cell needs; epsilon-greedy spreads its draws
   over all six), then a second fine-tune from the starting model on both rounds' exports,
   and the fresh and confirm plates cleared with it (the starting model's sessions there
   are the first round's).

Every session is a real graph over DDS with the MuJoCo bridge (bench/plates.py). The
figures are the simulator's own record of each contact: regret is the best rate for the
item's food in its environment minus the true rate of the action performed, over all
contacts and over the contacts on the three held-out foods; success per attempt is the
robot's. Writes bench/LOOP.md, bench/loop.json and bench/loop.png. Each step is skipped
when its output exists in ``--work`` (delete it to run the step again).

    launch_scripts/netns_run.sh .venv/bin/python bench/loop.py
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
import plates  # noqa: E402

HELD_OUT = ("carrot", "celery", "bell_pepper")
# Each held-out food three times among eight others: 9 of 17 draws, about half the items.
FOODS = ",".join([*HELD_OUT, *HELD_OUT, *HELD_OUT, "apple", "banana", "broccoli", "cantaloupe", "cherry_tomato", "grape",
                  "kiwi", "strawberry"])
# Exploration plates richer still (each held-out food five times among the eight: about
# two thirds of the items): the trials are what the fine-tune learns the three foods from.
EXPLORE_FOODS = ",".join([*HELD_OUT * 5, "apple", "banana", "broccoli", "cantaloupe", "cherry_tomato", "grape", "kiwi",
                          "strawberry"])
# The third round's plates: the three foods alone. On the mixed plates a held-out food got
# about 3.5 contacts a plate; the trials per (food, environment, action) decide whether the
# fine-tune can tell an action at 1.0 from VS90 at 0.9 (bench/LOOP.md).
RICH_FOODS = ",".join(HELD_OUT)
START_MODEL = ROOT / "models" / "spanet_out_of_class.onnx"


def sh(cmd, log):
    print("$ " + " ".join(map(str, cmd)), file=sys.stderr, flush=True)
    with open(log, "a") as f:
        r = subprocess.run(list(map(str, cmd)), cwd=ROOT, stderr=f, stdout=f)
    if r.returncode != 0:
        sys.exit(f"loop: {cmd[1] if len(cmd) > 1 else cmd[0]} failed (exit {r.returncode}); see {log}")


def run_plates(a, name, policy, seeds, model, extra=(), foods=None):
    out = a.work / f"{name}.json"
    tmp = out.with_suffix(".tmp.json")
    if out.exists():
        doc = json.loads(out.read_text())
        missing = sorted(set(seeds) - {r["seed"] for r in doc["runs"]})
        if not missing:
            print(f"loop: {out} exists, kept", file=sys.stderr)
            return doc
        # More seeds asked of a finished step (a longer round): its sessions are kept and
        # only the new seeds run.
        print(f"loop: {out} lacks {len(missing)} of the {len(seeds)} seeds: running them", file=sys.stderr)
        out.rename(tmp)
    t0 = time.monotonic()
    # An interrupted step keeps the sessions it finished (plates.py writes its JSON after
    # each) and runs only the rest when started again.
    resume = ["--resume"] if tmp.exists() else []
    sh([sys.executable, ROOT / "bench" / "plates.py", "--first", "fixed", "--no-demo", "--no-paper",
        "--policies", policy, "--seeds", *seeds, "--foods", foods or a.foods, "--spanet-model", model,
        "--out", tmp, *resume, *extra], a.work / "loop.log")
    doc = json.loads(tmp.read_text())
    # plates.py's wall time adds up the resumed runs.
    doc["loop_wall_s"] = doc.get("wall_s", time.monotonic() - t0)
    out.write_text(json.dumps(doc, indent=1))
    tmp.unlink()
    return doc


def contacts(runs, foods=None):
    """(sim contact, robot try) of every try that touched food, optionally only of ``foods``."""
    return [c for r in runs for t in r["tries"] if t["robot"]["status"] != 4 for c in t["sim"]
            if foods is None or c["food"] in foods]


def figures(runs):
    tries = [t for r in runs for t in r["tries"] if t["robot"]["status"] != 4]
    k = sum(1 for t in tries if t["robot"]["food_on_fork"])
    reg = [c["best_rate"] - c["rate"] for c in contacts(runs)]
    reg_out = held_out_regrets(runs)
    return {"sessions": len(runs), "tries": len(tries), "acquired": k,
            "success": k / len(tries) if tries else math.nan, "success_ci": plates.wilson(k, len(tries)),
            "contacts": len(reg), "regret": plates.mean_ci(reg),
            "held_out_contacts": len(reg_out), "held_out_regret": plates.mean_ci(reg_out),
            "faults": sum(1 for r in runs if r["exit"] == 4),
            "no_contact": sum(1 for t in tries if not t["sim"])}


def held_out_regrets(runs):
    """Best rate minus performed rate of every contact of ``runs`` on the held-out foods."""
    return [c["best_rate"] - c["rate"] for c in contacts(runs, HELD_OUT)]


def regret_ratio(new, old) -> float:
    """mean(new) / mean(old) of two lists of regrets (nan when either is empty or old is 0)."""
    return (sum(new) / len(new)) / (sum(old) / len(old)) if old and new and sum(old) > 0 else math.nan


def bootstrap_ratio(new, old, n=4000, seed=0):
    """95 % interval of mean(new) / mean(old), resampling the contacts of each."""
    import random

    rng = random.Random(seed)
    out = []
    for _ in range(n):
        a = [rng.choice(new) for _ in new]
        b = [rng.choice(old) for _ in old]
        mb = sum(b) / len(b)
        if mb > 0:
            out.append(sum(a) / len(a) / mb)
    out.sort()
    return (out[int(0.025 * len(out))], out[int(0.975 * len(out)) - 1]) if out else (math.nan, math.nan)


def short_command(cmd: str) -> str:
    """finetune.py's command with its list of export directories abbreviated."""
    words, out, k = cmd.split(), [], 0
    while k < len(words):
        out.append(words[k])
        if words[k] in ("--records", "--val"):
            dirs = []
            while k + 1 < len(words) and not words[k + 1].startswith("--"):
                k += 1
                dirs.append(words[k])
            parents = {}
            for d in dirs:
                parents[str(Path(d).parent)] = parents.get(str(Path(d).parent), 0) + 1
            out.append("<" + " and ".join(f"{n} export directories in {p}" for p, n in parents.items()) + ">"
                       if dirs else "")
        k += 1
    return " ".join(out)


def one_action_floor(runs, action="VS90"):
    """Mean regret over the held-out contacts of ``runs`` had ``action`` been performed on
    each (the simulator's table): what a policy that never tells these foods apart gets."""
    import yaml

    table = yaml.safe_load((ROOT / "config" / "food_success_rates.yaml").read_text())["foods"]
    reg = [c["best_rate"] - table[c["food"]][c["environment"]][action]["rate"] for c in contacts(runs, HELD_OUT)]
    return sum(reg) / len(reg) if reg else math.nan


def per_cell(runs):
    """Per held-out (food, environment): contacts, mean regret and the actions performed."""
    from collections import Counter

    out = {}
    for c in contacts(runs, HELD_OUT):
        out.setdefault((c["food"], c["environment"]), []).append(c)
    return {k: (len(v), sum(c["best_rate"] - c["rate"] for c in v) / len(v), Counter(c["action"] for c in v))
            for k, v in sorted(out.items())}


def agreement(runs):
    """How often the robot and the simulator agree on the first contact of each try: the
    environment the robot's classifier gave the item against the one the simulator drew
    the outcome in, and the action the robot performed against the one the simulator
    judged from the fork's tilt and roll. Returns (tries, environment agreed, robot
    isolated where the simulator says wall, action agreed)."""
    pairs = [(t["robot"], t["sim"][0]) for r in runs for t in r["tries"] if t["robot"]["status"] != 4 and t["sim"]]
    return (len(pairs), sum(1 for rb, sm in pairs if rb["environment"] == sm["environment"]),
            sum(1 for rb, sm in pairs if rb["environment"] == "isolated" and sm["environment"] == "wall"),
            sum(1 for rb, sm in pairs if rb["action"] == sm["action"]))


def agreement_lines(named_runs):
    """Markdown: the robot against the simulator (the referee), per run."""
    lines = ["| run | tries that touched food | environment agreed | robot isolated, simulator wall | "
             "action agreed |", "|---|---|---|---|---|"]
    for name, runs in named_runs.items():
        n, env, iso_wall, act = agreement(runs)
        if n:
            lines.append(f"| {name} | {n} | {env / n:.3f} | {iso_wall} | {act / n:.3f} |")
    return lines


def cell_table(named_runs):
    """Markdown: the held-out contacts of each run, per (food, environment)."""
    cells = {name: per_cell(runs) for name, runs in named_runs.items()}
    keys = sorted({k for c in cells.values() for k in c})
    lines = ["| food, environment (simulator) | " + " | ".join(cells) + " |", "|---" * (len(cells) + 1) + "|"]
    for k in keys:
        row = []
        for c in cells.values():
            if k in c:
                n, r, acts = c[k]
                row.append(f"{n}: regret {r:.2f}; " + ", ".join(f"{a} {m}" for a, m in acts.most_common()))
            else:
                row.append("")
        lines.append(f"| {k[0]}, {k[1]} | " + " | ".join(row) + " |")
    return lines


def ratio_lines(pairs, judged=True) -> list:
    """One line per (label, starting model's held-out regrets, new model's) with the ratio and
    its bootstrap interval; the pooled line (label starting "all") in bold, named the figure
    to judge the loop by when ``judged`` (the last round's)."""
    f2, lines = plates.f2, []
    for label, o, n in pairs:
        if o and n and sum(o) > 0:
            lo, hi = bootstrap_ratio(n, o)
            bold = "**" if label.startswith("all") else ""
            lines.append(f"- {bold}On {label} ({len(o)} and {len(n)} held-out contacts): ratio "
                         f"{f2(regret_ratio(n, o))}{bold} (bootstrap 95 % [{f2(lo)}, {f2(hi)}]"
                         + ("; the figure to judge the loop by" if bold and judged else "") + ").")
    return lines


def report(a, docs, ft, ft2=None):
    f2 = plates.f2
    rows = {f"exploration (epsilon-greedy {a.epsilon}, starting model)": docs["explore"]["runs"]}
    if "explore_more" in docs:
        rows[f"more exploration (epsilon-greedy {a.more_epsilon}, starting model)"] = docs["explore_more"]["runs"]
    if "explore_rich" in docs:
        rows[f"exploration, plates of the three foods alone (epsilon-greedy {a.rich_epsilon}, starting model)"] = \
            docs["explore_rich"]["runs"]
    rows |= {
            "fresh plates, greedy, starting model": docs["fresh_old"]["runs"],
            "fresh plates, greedy, fine-tuned model": docs["fresh_new"]["runs"]}
    confirm = "confirm_old" in docs and "confirm_new" in docs
    if confirm:
        rows |= {"more fresh plates, greedy, starting model": docs["confirm_old"]["runs"],
                 "more fresh plates, greedy, fine-tuned model": docs["confirm_new"]["runs"]}
    round2 = "explore2" in docs and "fresh_new2" in docs and ft2 is not None
    if round2:
        how = (f"top-two Thompson sampling, k {a.thompson_trials}, leader {a.thompson_leader}"
               if a.round2_policy == "thompson" else f"epsilon-greedy {a.rich_epsilon}")
        rows[f"round 2: exploration, plates of the three foods alone ({how}, first fine-tune)"] = \
            docs["explore2"]["runs"]
        rows["fresh plates, greedy, second fine-tune"] = docs["fresh_new2"]["runs"]
        if "confirm_new2" in docs:
            rows["more fresh plates, greedy, second fine-tune"] = docs["confirm_new2"]["runs"]
    for spec in a.also:
        label, _, path = spec.partition("=")
        rows[label] = json.loads(Path(path).read_text())["runs"]
    n_ex = len(a.explore_seeds)
    lin_explore = docs.get("linucb_explore", {}).get("runs", []) + docs.get("linucb_explore_rich", {}).get("runs", [])
    # The plates LinUCB's state goes over before the fresh ones.
    n_seq = n_ex + len(a.more_explore_seeds) + (0 if a.linucb_mixed_only else len(a.rich_explore_seeds))
    partial = any(d.get("partial") for k, d in docs.items() if k.startswith("linucb"))
    lin_fresh = docs.get("linucb_fresh", {}).get("runs", [])
    if lin_explore or lin_fresh:
        rows["LinUCB, state kept, on the exploration plates" + (f" (stopped: {len(lin_explore)} of {n_seq})" if partial
                                                                else " (the mixed ones)" if a.linucb_mixed_only
                                                                else f" (the first {len(lin_explore)})"
                                                                if len(lin_explore) < n_seq else "")] = lin_explore
        rows["LinUCB, state kept, then on the fresh plates" + (f" ({len(lin_fresh)} of {len(a.fresh_seeds)})"
                                                               if partial else "")] = lin_fresh
    figs = {k: figures(v) for k, v in rows.items()}
    old, new = held_out_regrets(docs["fresh_old"]["runs"]), held_out_regrets(docs["fresh_new"]["runs"])
    ratio = regret_ratio(new, old)
    ratio_ci = bootstrap_ratio(new, old) if old and new else (math.nan, math.nan)
    confirm_lines = []
    if confirm:
        c_old, c_new = held_out_regrets(docs["confirm_old"]["runs"]), held_out_regrets(docs["confirm_new"]["runs"])
        confirm_lines = ratio_lines([("the more fresh plates", c_old, c_new), ("all the fresh plates", old + c_old,
                                                                              new + c_new)],
                                    judged="fresh_new2" not in docs)
    two_p = plates.two_proportion_p(figs["fresh plates, greedy, fine-tuned model"]["acquired"],
                                    figs["fresh plates, greedy, fine-tuned model"]["tries"],
                                    figs["fresh plates, greedy, starting model"]["acquired"],
                                    figs["fresh plates, greedy, starting model"]["tries"])
    wall = sum(d.get("loop_wall_s", 0) for d in docs.values()) + ft.get("minutes", 0) * 60
    lines = [
        "# The learning loop on the simulator",
        "",
        f"Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {os.cpu_count()} cores, Linux {platform.release()}, "
        f"{wall / 60:.0f} min of running. Command: `bench/loop.py {' '.join(sys.argv[1:])}` (report at commit {plates.COMMIT}; the sessions ran at "
        f"{', '.join(sorted({r.get('commit', '?') for d in docs.values() for r in d['runs']}))}). "
        f"Start: `{START_MODEL.relative_to(ROOT)}`, trained without {', '.join(HELD_OUT)}. Plates: random, "
        f"drawn from {a.foods} on the fresh plates (each held-out food three times: about half the items) "
        f"and {a.explore_foods} on the exploration plates. Exploration seeds "
        f"{a.explore_seeds[0]}..{a.explore_seeds[-1]} ({n_ex} plates, epsilon-greedy, epsilon {a.epsilon})"
        + (f" and {a.more_explore_seeds[0]}..{a.more_explore_seeds[-1]} ({len(a.more_explore_seeds)} plates, "
           f"epsilon {a.more_epsilon})" if a.more_explore_seeds else "")
        + (f" and {a.rich_explore_seeds[0]}..{a.rich_explore_seeds[-1]} ({len(a.rich_explore_seeds)} plates of "
           f"{a.rich_explore_foods} alone, epsilon {a.rich_epsilon})" if a.rich_explore_seeds else "") + "; "
        f"fresh seeds {a.fresh_seeds[0]}..{a.fresh_seeds[-1]} ({len(a.fresh_seeds)} plates). "
        "Rates are the simulator's (config/food_success_rates.yaml, from the paper's trials) for the item's "
        "food in the environment it was in before the fork touched it; regret is best rate minus the true rate "
        "of the action performed, per contact; *held-out* counts only the contacts on carrot, celery and bell pepper.",
        "",
        "| run | sessions | tries | success per attempt [95 % Wilson] | regret, all contacts [95 %] | "
        "held-out contacts | held-out regret [95 %] | no contact | fault ends |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, s in figs.items():
        lo, hi = s["success_ci"]
        r, h = s["regret"], s["held_out_regret"]
        lines.append(f"| {k} | {s['sessions']} | {s['tries']} | {f2(s['success'])} [{f2(lo)}, {f2(hi)}] | "
                     f"{f2(r[0])} [{f2(r[1])}, {f2(r[2])}] | {s['held_out_contacts']} | "
                     f"{f2(h[0])} [{f2(h[1])}, {f2(h[2])}] | {s['no_contact']} | {s['faults']} |")
    c = ft["comparison"]
    lines += [
        "",
        f"- {'' if confirm_lines else '**'}Held-out regret on the first {len(a.fresh_seeds)} fresh plates, fine-tuned "
        f"over starting model: {f2(ratio)}{'' if confirm_lines else '**'} "
        f"(bootstrap 95 % [{f2(ratio_ci[0])}, {f2(ratio_ci[1])}]; the issue asks for at most 0.5).",
        *confirm_lines,
        *(round2_lines(a, docs, ft2) if round2 else []),
        f"- Success per attempt on the fresh plates, fine-tuned against starting model: two-proportion p = {two_p:.3f}.",
        f"- The floor under the starting model: VS90 performed on every held-out contact of its fresh plates would "
        f"have had a regret of {f2(one_action_floor(docs['fresh_old']['runs']))} (its own: "
        f"{f2(figs['fresh plates, greedy, starting model']['held_out_regret'][0])}). Halving it needs the actions "
        "that beat VS90 by 0.1 (TV0 on bell pepper at the rim, VS0 or TV90 on celery at the rim, TV0 on celery on "
        "lettuce) told apart from binary outcomes.",
        f"- Fine-tuning (`{short_command(ft['command'])}`): {ft['train_attempts']} attempts from {ft['train_bags']} sessions, "
        f"{ft['held_out_attempts']} from {ft['held_out_bags']} held out"
        + (" (the starting model's fresh sessions, scored, not trained on)" if " --val " in ft["command"] else "")
        + f"; {ft['minutes']} min. On the held-out attempts the performed action's predicted rate against its "
        "outcome: Brier "
        f"{c['held_out']['before']['brier']:.3f} -> {c['held_out']['after']['brier']:.3f}, log loss "
        f"{c['held_out']['before']['log_loss']:.3f} -> {c['held_out']['after']['log_loss']:.3f}."
        if c.get("held_out") else "- Fine-tuning: no held-out attempts.",
        *([f"- LinUCB's state went over the first {len(lin_explore)} of the {n_seq} exploration plates, then the fresh "
           "ones: the exploration plates after those were run once its sequence had ended."]
          if lin_explore and len(lin_explore) < n_seq and not partial else []),
        *([f"- LinUCB's state went over the {len(lin_explore)} mixed exploration plates (not the "
           f"{len(a.rich_explore_seeds)} of the three foods alone: `--linucb-mixed-only`), then the fresh ones."]
          if lin_explore and a.linucb_mixed_only else []),
        *(["- LinUCB was not run in this work directory (step `linucb`)."] if not (lin_explore or lin_fresh) else []),
        "",
        "The robot against the simulator, the referee, on the first contact of each try (the environment the "
        "outcome was drawn in, and the action judged from the fork's tilt and roll when the simulator decided):",
        "",
        *agreement_lines({k: v for k, v in rows.items() if not k.startswith("LinUCB")}),
        "",
        "The held-out contacts of the fresh plates, per food and environment as the simulator judged them "
        "(contacts: mean regret; the actions the simulator saw performed):",
        "",
        *cell_table({"starting model": docs["fresh_old"]["runs"], "fine-tuned": docs["fresh_new"]["runs"],
                     **({"LinUCB, state kept": lin_fresh} if lin_fresh else {}),
                     **({"more fresh plates, starting model": docs["confirm_old"]["runs"],
                         "more fresh plates, fine-tuned": docs["confirm_new"]["runs"]} if confirm else {}),
                     **({"second fine-tune": docs["fresh_new2"]["runs"]} if round2 else {}),
                     **({"more fresh plates, second fine-tune": docs["confirm_new2"]["runs"]}
                        if round2 and "confirm_new2" in docs and confirm else {})}),
        "",
        "![Success per attempt and regret per run, with 95 % intervals](loop.png)",
        "",
    ]
    out = a.report_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "LOOP.md").write_text("\n".join(lines))
    (out / "loop.json").write_text(json.dumps({"figures": figs, "held_out_regret_ratio": ratio,
                                               **({"round2": round2_figures(docs, ft2)} if round2 else {}),
                                               "held_out_regret_ratio_ci": ratio_ci, "success_p": two_p,
                                               "finetune": ft, "command": "bench/loop.py " + " ".join(sys.argv[1:]),
                                               "commit": plates.COMMIT}, indent=1))
    plot(figs, out / "loop.png")
    print("\n".join(lines))


def round2_pairs(docs):
    """(label, starting model's held-out regrets, second fine-tune's) on the fresh plates, the
    more fresh plates and both."""
    old, new = held_out_regrets(docs["fresh_old"]["runs"]), held_out_regrets(docs["fresh_new2"]["runs"])
    pairs = [("the first fresh plates", old, new)]
    if "confirm_new2" in docs and "confirm_old" in docs:
        c_old, c_new = held_out_regrets(docs["confirm_old"]["runs"]), held_out_regrets(docs["confirm_new2"]["runs"])
        pairs += [("the more fresh plates", c_old, c_new), ("all the fresh plates", old + c_old, new + c_new)]
    return pairs


def round2_figures(docs, ft2) -> dict:
    """The second fine-tune's ratios (loop.json)."""
    return {"ratios": {label: {"ratio": regret_ratio(n, o), "ci": bootstrap_ratio(n, o) if o and n else None}
                       for label, o, n in round2_pairs(docs)},
            "finetune": ft2}


def round2_lines(a, docs, ft2) -> list:
    """The report's lines on the second round."""
    c = ft2["comparison"].get("held_out")
    n2 = len(docs["explore2"]["runs"])
    return [f"- Round 2 ({n2} more plates of the three foods alone, seeds {a.round2_seeds[0]}..{a.round2_seeds[-1]}, "
            f"cleared with the first fine-tune and `{a.round2_policy}`; the second fine-tune reads both rounds, "
            f"{ft2['train_attempts']} attempts from {ft2['train_bags']} sessions"
            + (f"; held-out Brier {c['before']['brier']:.3f} -> {c['after']['brier']:.3f}" if c else "")
            + "). Second fine-tune over starting model:",
            *["  " + line for line in ratio_lines(round2_pairs(docs))],
            *["  " + line for line in round2_success_lines(docs)]]


def round2_success_lines(docs) -> list:
    """Success per attempt of the second fine-tune against the starting model, per plate set."""
    lines = []
    for label, old_k, new_k in (("first fresh plates", "fresh_old", "fresh_new2"),
                                ("more fresh plates", "confirm_old", "confirm_new2")):
        if old_k in docs and new_k in docs:
            o, n = figures(docs[old_k]["runs"]), figures(docs[new_k]["runs"])
            p = plates.two_proportion_p(n["acquired"], n["tries"], o["acquired"], o["tries"])
            lines.append(f"- Success per attempt on the {label}: {plates.f2(n['success'])} against "
                         f"{plates.f2(o['success'])} (two-proportion p = {p:.3f}).")
    return lines


def plot(figs, path):
    from plotting import grouped_bars

    grouped_bars(path, [(textwrap.wrap(name, 15)[:7],
                         [(s["success"], s["success_ci"]), (s["regret"][0], s["regret"][1:]),
                          (s["held_out_regret"][0], s["held_out_regret"][1:])]) for name, s in figs.items()],
                 ["success per attempt", "regret (all contacts)", "regret (held-out foods)"],
                 "The learning loop: fresh plates before and after fine-tuning; LinUCB with its state kept",
                 width=max(1000, 125 * len(figs)), height=500, bottom=140, font_size=11)


def finetune(a, rounds, result_names, out):
    """Has the person correct the tried items' labels of the exports in ``rounds`` (the
    sessions of ``result_names``) and fine-tunes the starting model on them into ``out``."""
    records = sorted(d for r in rounds for d in r.glob("dataset_*"))
    earlier = sorted(d for e in a.earlier_records for d in e.glob("dataset_*"))
    if a.earlier_records and not earlier:
        sys.exit(f"loop: --earlier-records: no dataset_* export in {', '.join(map(str, a.earlier_records))}")
    if a.person_labels:
        # The person's corrections of the tried items' labels in each coco.json
        # (the detector calls a third of the celery and bell pepper carrot), which
        # the per-food vectors group by.
        for r in rounds:
            sh([sys.executable, ROOT / "bench" / "person_labels.py", "--records", r,
                "--results", *[a.work / f"{k}.json" for k in result_names if (a.work / f"{k}.json").exists()]],
               a.work / "loop.log")
    py = ROOT / ".venv-train" / "bin" / "python"
    if not py.exists():
        sys.exit("loop: .venv-train is missing (training/setup.sh)")
    held = sorted((a.work / "fresh").glob("dataset_*"))
    # The foods the starting model was trained on (the fresh plates' others), for
    # --known-prior-trials.
    known = ",".join(sorted(set(a.foods.split(",")) - set(HELD_OUT)))
    sh([py, ROOT / "training" / "finetune.py", "--init", START_MODEL, "--records", *records, *earlier,
        *(["--val", *held] if held else []), "--out", out, "--known-foods", known,
        *a.finetune_args.split()], a.work / "loop.log")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--explore-seeds", type=int, nargs="+", default=list(range(420001, 420031)))
    ap.add_argument("--fresh-seeds", type=int, nargs="+", default=list(range(410001, 410016)))
    ap.add_argument("--foods", default=FOODS, help="the fresh plates' foods (and LinUCB's)")
    ap.add_argument("--explore-foods", default=EXPLORE_FOODS, help="the exploration plates' foods")
    ap.add_argument("--epsilon", type=float, default=0.8)
    ap.add_argument("--more-explore-seeds", type=int, nargs="*", default=list(range(420031, 420046)),
                    help="a second exploration round (its sessions are fine-tuned on too)")
    ap.add_argument("--more-epsilon", type=float, default=1.0)
    ap.add_argument("--rich-explore-seeds", type=int, nargs="*", default=list(range(420046, 420446)),
                    help="a third exploration round, on plates of --rich-explore-foods alone")
    ap.add_argument("--rich-explore-foods", default=RICH_FOODS)
    ap.add_argument("--rich-epsilon", type=float, default=0.8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "loop")
    ap.add_argument("--finetune-args", default="--targets vectors --prior-trials 1 --calibrate-prior --train-layers head "
                                               "--vector-loss bce --stop-on none --epochs 30",
                    help="arguments of training/finetune.py")
    ap.add_argument("--no-person-labels", dest="person_labels", action="store_false",
                    help="fine-tune on the detector's labels (default: the person corrects the tried items' "
                         "labels first, bench/person_labels.py)")
    ap.add_argument("--report-dir", type=Path, default=ROOT / "bench", help="where LOOP.md, loop.json, loop.png go")
    ap.add_argument("--confirm-seeds", type=int, nargs="*", default=list(range(410016, 410076)),
                    help="more fresh plates, cleared by both models once the fine-tune is done (step confirm)")
    ap.add_argument("--steps", default="linucb,explore,finetune,fresh,confirm",
                    help="the steps to run (linucb alone may run beside the others: it is sequential; round2 "
                         "goes round the loop again from the first fine-tune)")
    ap.add_argument("--round2-seeds", type=int, nargs="*", default=list(range(420176, 420326)),
                    help="step round2: plates of --rich-explore-foods cleared with the first fine-tune and "
                         "--round2-policy, then a second fine-tune (from the starting model, on both rounds)")
    ap.add_argument("--round2-policy", default="thompson", choices=["thompson", "epsilon_greedy"])
    ap.add_argument("--thompson-trials", type=float, default=10.0, help="round2, thompson: the rate's weight")
    ap.add_argument("--thompson-leader", type=float, default=0.5, help="round2, thompson: the leader's chance")
    ap.add_argument("--also", nargs="*", default=[], metavar="LABEL=JSON",
                    help="more runs for the table (bench/plates.py results, e.g. an earlier fine-tune's)")
    ap.add_argument("--earlier-records", type=Path, nargs="*", default=[], metavar="DIR",
                    help="directories of exploration exports (dataset_*) from earlier work directories, "
                         "fine-tuned on beside this one's (e.g. out/loop4/explore)")
    ap.add_argument("--drop-bags", action="store_true",
                    help="drop every exploration recording once exported (the third round always does)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--partial-linucb", action="store_true",
                    help="report LinUCB's finished sessions when its sequence has not run to the end")
    ap.add_argument("--linucb-mixed-only", action="store_true",
                    help="LinUCB's sequence is the mixed exploration plates and then the fresh ones, without "
                         "the plates of the three foods alone (a shorter sequential run)")
    ap.add_argument("--without-linucb", action="store_true",
                    help="report without LinUCB (its sequential sessions were not run in --work)")
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    model = a.work / "spanet_loop.onnx"
    docs = {}
    steps = set(a.steps.split(","))
    unknown = steps - {"linucb", "explore", "finetune", "fresh", "confirm", "round2"}
    if unknown:
        sys.exit(f"loop: --steps: unknown {', '.join(sorted(unknown))} "
                 "(linucb, explore, finetune, fresh, confirm, round2)")
    model2 = a.work / "spanet_loop2.onnx"
    if not a.report_only:
        jobs = ["--jobs", str(a.jobs)]
        # The first two rounds keep their recordings (about 200 MB a session) unless told not to.
        drop = ["--drop-bags"] if a.drop_bags else []
        if "linucb" in steps:
            state = a.work / "linucb.state"
            if not (a.work / "linucb_explore.json").exists():
                state.unlink(missing_ok=True)
            # One session at a time, in order: each starts from the state the last one left,
            # over the exploration plates (their foods) and then the fresh ones.
            keep = ["--jobs", "1", "--state-file", state]
            lin_rich_seeds = [] if a.linucb_mixed_only else a.rich_explore_seeds
            lin_done = {r["seed"] for k in ("linucb_explore", "linucb_explore_rich")
                        if (a.work / f"{k}.json").exists() for r in json.loads((a.work / f"{k}.json").read_text())["runs"]}
            if (a.work / "linucb_fresh.json").exists() and \
                    not set(a.explore_seeds + a.more_explore_seeds + lin_rich_seeds) <= lin_done:
                # The state file has seen the fresh plates: more exploration plates now
                # would not be the sequence the fine-tune saw.
                sys.exit(f"loop: LinUCB's state in {state} is past the fresh plates; delete it and "
                         f"{a.work}/linucb_*.json to run its sequence over the longer exploration again")
            docs["linucb_explore"] = run_plates(a, "linucb_explore", "linucb", a.explore_seeds + a.more_explore_seeds,
                                                START_MODEL, keep, a.explore_foods)
            if lin_rich_seeds:
                docs["linucb_explore_rich"] = run_plates(a, "linucb_explore_rich", "linucb", lin_rich_seeds,
                                                         START_MODEL, keep, a.rich_explore_foods)
            docs["linucb_fresh"] = run_plates(a, "linucb_fresh", "linucb", a.fresh_seeds, START_MODEL, keep)
        if "explore" in steps:
            docs["explore"] = run_plates(a, "explore", "epsilon_greedy", a.explore_seeds, START_MODEL,
                                         [*jobs, "--epsilon", str(a.epsilon), "--record", a.work / "explore", *drop],
                                         a.explore_foods)
            if a.more_explore_seeds:
                # More exploration, more often off the greedy choice: trials of the actions
                # the starting model ranks second (one round beside the greedy choice
                # seldom tries them).
                docs["explore_more"] = run_plates(a, "explore_more", "epsilon_greedy", a.more_explore_seeds,
                                                  START_MODEL, [*jobs, "--epsilon", str(a.more_epsilon),
                                                                "--record", a.work / "explore", *drop],
                                                  a.explore_foods)
            if a.rich_explore_seeds:
                # 400 recordings would not fit on the disk; the exports are what the fine-tune reads.
                docs["explore_rich"] = run_plates(a, "explore_rich", "epsilon_greedy", a.rich_explore_seeds,
                                                  START_MODEL, [*jobs, "--epsilon", str(a.rich_epsilon),
                                                                "--record", a.work / "explore", "--drop-bags"],
                                                  a.rich_explore_foods)
        if "fresh" in steps:
            # The starting model's fresh sessions are recorded: their attempts are the
            # held-out plates the fine-tune's card scores both models on.
            docs["fresh_old"] = run_plates(a, "fresh_old", "greedy", a.fresh_seeds, START_MODEL,
                                           [*jobs, "--record", a.work / "fresh", "--drop-bags"])
        if "finetune" in steps and not model.exists():
            finetune(a, [a.work / "explore"], ("explore", "explore_more", "explore_rich"), model)
        if "fresh" in steps:
            docs["fresh_new"] = run_plates(a, "fresh_new", "greedy", a.fresh_seeds, model, jobs)
        if "confirm" in steps and a.confirm_seeds:
            # More fresh plates, after the fine-tune was fixed: whether its ratio holds on
            # plates nobody had looked at.
            docs["confirm_old"] = run_plates(a, "confirm_old", "greedy", a.confirm_seeds, START_MODEL, jobs)
            docs["confirm_new"] = run_plates(a, "confirm_new", "greedy", a.confirm_seeds, model, jobs)
        if "round2" in steps:
            # Round the loop again, as a lab would: the first fine-tune clears more plates of
            # the three foods with exploration aimed at the actions it ranks close (top-two
            # Thompson sampling by default), and a second fine-tune reads both rounds.
            if not model.exists():
                sys.exit(f"loop: step round2 needs the first fine-tune ({model}): run step finetune first")
            explore2 = ["--epsilon", str(a.rich_epsilon)] if a.round2_policy == "epsilon_greedy" else \
                ["--thompson-trials", str(a.thompson_trials), "--thompson-leader", str(a.thompson_leader)]
            docs["explore2"] = run_plates(a, "explore2", a.round2_policy, a.round2_seeds, model,
                                          [*jobs, *explore2, "--record", a.work / "explore2", "--drop-bags"],
                                          a.rich_explore_foods)
            if not model2.exists():
                finetune(a, [a.work / "explore", a.work / "explore2"],
                         ("explore", "explore_more", "explore_rich", "explore2"), model2)
            docs["fresh_new2"] = run_plates(a, "fresh_new2", "greedy", a.fresh_seeds, model2, jobs)
            if a.confirm_seeds:
                docs["confirm_new2"] = run_plates(a, "confirm_new2", "greedy", a.confirm_seeds, model2, jobs)
    for k in (("explore", "fresh_old", "fresh_new", "linucb_explore", "linucb_fresh")
              + (("explore_more",) if a.more_explore_seeds else ())
              + (("explore_rich", "linucb_explore_rich") if a.rich_explore_seeds else ())):
        if k not in docs:
            path = a.work / f"{k}.json"
            if k.startswith("linucb") and a.without_linucb:
                continue
            if k == "linucb_explore_rich" and a.linucb_mixed_only:
                continue
            if not path.exists() and k.startswith("linucb") and a.partial_linucb:
                # LinUCB's sessions run one at a time: report the ones it has finished.
                tmp = path.with_suffix(".tmp.json")
                docs[k] = json.loads(tmp.read_text()) if tmp.exists() else {"runs": []}
                docs[k]["partial"] = True
                continue
            if not path.exists():
                # A step run on its own (linucb beside the others): the report comes once
                # every step has run.
                print(f"loop: no report yet: {path} is missing", file=sys.stderr)
                return
            docs[k] = json.loads(path.read_text())
    for k in ("confirm_old", "confirm_new", "explore2", "fresh_new2", "confirm_new2"):
        if k not in docs and (a.work / f"{k}.json").exists():
            docs[k] = json.loads((a.work / f"{k}.json").read_text())
    if not model.with_suffix(".train.json").exists():
        print(f"loop: no report yet: {model} is not fine-tuned", file=sys.stderr)
        return
    ft = json.loads(model.with_suffix(".train.json").read_text())
    ft2_path = model2.with_suffix(".train.json")
    report(a, docs, ft, json.loads(ft2_path.read_text()) if ft2_path.exists() else None)


if __name__ == "__main__":
    main()
