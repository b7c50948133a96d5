"""Offline regret of SPANet models on exported attempts, by the simulator's rate table
(issue 26's loop, outside CI): for every record of ``--foods`` in `feeding dataset export`
directories, the action the model would choose on that crop and environment (the argmax of
its six rates, as the greedy selector takes it) and the table's best rate for the food
there minus the chosen action's rate. The referee's numbers, so a fine-tune configuration
can be judged before a fresh-plate run; on a robot there is no table.

``--folds K --configs NAME=ARGS...`` cross-validates fine-tune configurations: the
directories are split into K folds by bag, each configuration is fine-tuned
(training/finetune.py) on K-1 and scored, with the starting model, on the fold left out
(the fine-tune's early stop holds out bags of its own K-1 folds, never the scored one).

    .venv-train/bin/python bench/offline_regret.py --records out/loop/explore/dataset_* \\
        --folds 4 --configs "outcome=" "vectors-head=--targets vectors --prior-trials 3 --train-layers head"
"""

import argparse
import shlex
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "training"))
import finetune  # noqa: E402
from spanet import ACTIONS, ENV_ORDER, predict  # noqa: E402

HELD_OUT = ("carrot", "celery", "bell_pepper")


def regret(model: Path, d: dict, table: dict, foods) -> dict:
    """Mean regret of the model's choices over the records of ``foods``, and per cell."""
    m, card = finetune.model_from_onnx(model)
    rates = predict(m, d["images"], d["env"], card["input"]["mean"], card["input"]["std"])[:, 4:]
    per = {}
    for i, label in enumerate(d["label"]):
        if label not in foods:
            continue
        env = ENV_ORDER[d["env"][i]].lower()
        row = table[str(label)][env]
        choice = ACTIONS[int(np.argmax(rates[i]))]
        per.setdefault((str(label), env), []).append((max(v["rate"] for v in row.values()) - row[choice]["rate"], choice))
    every = [r for v in per.values() for r, _ in v]
    return {"regret": float(np.mean(every)) if every else float("nan"), "records": len(every),
            "cells": {f"{k[0]}/{k[1]}": (len(v), float(np.mean([r for r, _ in v])), dict(Counter(c for _, c in v)))
                      for k, v in sorted(per.items())}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", nargs="+", required=True, help="`feeding dataset export` directories")
    ap.add_argument("--models", nargs="*", default=[], help="models to score on all the records")
    ap.add_argument("--init", type=Path, default=ROOT / "models" / "spanet_out_of_class.onnx")
    ap.add_argument("--folds", type=int, default=0)
    ap.add_argument("--configs", nargs="*", default=[], metavar="NAME=ARGS", help="finetune.py arguments per configuration")
    ap.add_argument("--foods", default=",".join(HELD_OUT))
    ap.add_argument("--table", type=Path, default=ROOT / "config" / "food_success_rates.yaml")
    a = ap.parse_args()
    table = yaml.safe_load(a.table.read_text())["foods"]
    foods = set(a.foods.split(","))
    dirs = sorted(a.records)
    try:
        if a.models:
            d = finetune.load_records(dirs)
            for m in a.models:
                r = regret(Path(m), d, table, foods)
                print(f"{m}: offline regret {r['regret']:.3f} over {r['records']} records")
                for cell, (n, mean, choices) in r["cells"].items():
                    print(f"  {cell}: {n} records, regret {mean:.2f}, chosen {choices}")
        if a.folds > 1:
            configs = dict(c.partition("=")[::2] for c in a.configs)
            totals = {name: [] for name in ["start", *configs]}
            with tempfile.TemporaryDirectory() as tmp:
                for k in range(a.folds):
                    val = [d for i, d in enumerate(dirs) if i % a.folds == k]
                    train = [d for i, d in enumerate(dirs) if i % a.folds != k]
                    dv = finetune.load_records(val)
                    models = {"start": a.init}
                    for name, args in configs.items():
                        out = Path(tmp) / f"{name}_{k}.onnx"
                        subprocess.run([sys.executable, ROOT / "training" / "finetune.py", "--init", a.init,
                                        "--records", *train, "--out", out, *shlex.split(args)],
                                       check=True, capture_output=True)
                        models[name] = out
                    for name, m in models.items():
                        r = regret(m, dv, table, foods)
                        totals[name].append(r["regret"])
                    print(f"fold {k + 1}/{a.folds} ({len(val)} bags): "
                          + ", ".join(f"{n} {v[-1]:.3f}" for n, v in totals.items()), flush=True)
            for name, v in totals.items():
                print(f"{name}: mean offline regret over {a.folds} folds {np.mean(v):.3f} "
                      f"(folds {', '.join(f'{x:.3f}' for x in v)})")
    except (finetune.DatasetError, subprocess.CalledProcessError) as e:
        print(f"offline_regret: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
