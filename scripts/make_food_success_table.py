#!/usr/bin/env python3
"""Builds the simulator's food success table, config/food_success_rates.yaml, from the SPANet
robot trials in ../shared/data/consolidated_successes.csv (relative to the repo root), and
prints it per food.

Each CSV line is `<action>_<env>+<food>-angle-<0|90>-trial-<n>, <loss>` with loss 1 = failure.
Actions vertical_skewer, tilted_vertical_skewer, tilted_angled are VS, TV, TA; the angle is the
fork's roll (0: tines along the item's skewering axis); env lettuce is STACK (on a lettuce bed).
The CSV's food names are mapped to the project's 16 foods (pepper -> bell_pepper, tomato ->
cherry_tomato, grape + red_grape -> grape); pineapple, not one of the 16, is left out.

Cells without trials are marked `missing: true` and filled (FILL_RULES below says how).

Usage: python3 scripts/make_food_success_table.py [--csv PATH] [--out PATH] [--quiet]
Stdlib only: the YAML is written by hand.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CSV = REPO_ROOT.parent / "shared" / "data" / "consolidated_successes.csv"
DEFAULT_OUT = REPO_ROOT / "config" / "food_success_rates.yaml"

# (table key, CSV action, CSV angle), in SPANet's output order.
ACTIONS = [
    ("VS0", "vertical_skewer", "0"),
    ("VS90", "vertical_skewer", "90"),
    ("TV0", "tilted_vertical_skewer", "0"),
    ("TV90", "tilted_vertical_skewer", "90"),
    ("TA0", "tilted_angled", "0"),
    ("TA90", "tilted_angled", "90"),
]
# (table key, CSV env)
ENVS = [("isolated", "isolated"), ("wall", "wall"), ("stack", "lettuce")]
FOODS = [
    "apple", "banana", "bell_pepper", "broccoli", "cantaloupe", "carrot", "cauliflower",
    "celery", "cherry_tomato", "grape", "honeydew", "kale", "kiwi", "lettuce", "spinach",
    "strawberry",
]
# The CSV's names for each food (a food not listed here is spelt as in FOODS).
CSV_NAMES = {
    "bell_pepper": ["pepper"],
    "cherry_tomato": ["tomato"],
    "grape": ["grape", "red_grape"],
}
# In the CSV but not one of the 16 foods.
IGNORED_FOODS = {"pineapple"}

FILL_RULES = [
    "1. the other roll of the same action in the same environment (for the foods tried",
    "   with one roll only, round or leafy items whose roll hardly matters);",
    "2. else the same action and roll pooled over the food's other environments;",
    "3. else the food's pooled rate over all its measured cells (0.5 if it has none).",
]

LINE_RE = re.compile(
    r"^(vertical_skewer|tilted_vertical_skewer|tilted_angled)_(isolated|wall|lettuce)"
    r"\+([a-z_]+)-angle-(0|90)-trial-(\d+)$"
)


class DataError(Exception):
    """The CSV holds a line this script does not understand."""


@dataclass
class Cell:
    """One (food, environment, action) cell."""

    successes: int
    n: int
    rate: float
    missing: bool = False
    filled_from: str | None = None


def csv_to_food() -> dict[str, str]:
    """CSV food name -> project food name."""
    out = {}
    for food in FOODS:
        for name in CSV_NAMES.get(food, [food]):
            out[name] = food
    return out


def read_trials(csv_path: Path) -> tuple[dict, dict]:
    """Reads the CSV. Returns ({(food, env_key, action_key): [success 0/1, ...]},
    {"ignored": {food: count}, "lines": total})."""
    names = csv_to_food()
    action_key = {(a, ang): key for key, a, ang in ACTIONS}
    env_key = {csv_env: key for key, csv_env in ENVS}
    trials: dict[tuple[str, str, str], list[int]] = {}
    seen: set[str] = set()
    ignored: dict[str, int] = {}
    lines = 0
    with open(csv_path, encoding="utf-8") as f:
        for lineno, raw in enumerate(f, 1):
            line = raw.strip()
            if not line:
                continue
            lines += 1
            key, sep, loss = line.rpartition(",")
            m = LINE_RE.match(key.strip())
            if not sep or not m or loss.strip() not in ("0", "1"):
                raise DataError(f"{csv_path}:{lineno}: cannot read {line!r}")
            if key.strip() in seen:
                raise DataError(f"{csv_path}:{lineno}: trial {key.strip()!r} appears twice")
            seen.add(key.strip())
            action, env, csv_food, angle, _trial = m.groups()
            if csv_food in IGNORED_FOODS:
                ignored[csv_food] = ignored.get(csv_food, 0) + 1
                continue
            if csv_food not in names:
                raise DataError(f"{csv_path}:{lineno}: unknown food {csv_food!r}")
            cell = (names[csv_food], env_key[env], action_key[(action, angle)])
            trials.setdefault(cell, []).append(1 - int(loss))  # loss 1 = failure
    return trials, {"ignored": ignored, "lines": lines}


def other_roll(action: str) -> str:
    return action[:-2] + "0" if action.endswith("90") else action[:-1] + "90"


def build_table(trials: dict) -> dict[str, dict[str, dict[str, Cell]]]:
    """food -> env -> action -> Cell, measured cells first, then the fill rules."""
    table: dict[str, dict[str, dict[str, Cell]]] = {}
    for food in FOODS:
        table[food] = {}
        for env, _ in ENVS:
            table[food][env] = {}
            for action, _, _ in ACTIONS:
                t = trials.get((food, env, action), [])
                rate = sum(t) / len(t) if t else float("nan")
                table[food][env][action] = Cell(sum(t), len(t), rate)
    for food in FOODS:
        measured = [c for e in table[food].values() for c in e.values() if c.n]
        food_rate = (sum(c.successes for c in measured) / sum(c.n for c in measured)
                     if measured else 0.5)
        for env, _ in ENVS:
            for action, _, _ in ACTIONS:
                cell = table[food][env][action]
                if cell.n:
                    continue
                cell.missing = True
                twin = table[food][env][other_roll(action)]
                others = [table[food][e][action] for e, _ in ENVS
                          if e != env and table[food][e][action].n]
                if twin.n:
                    cell.rate, cell.filled_from = twin.rate, other_roll(action)
                elif others:
                    cell.rate = sum(c.successes for c in others) / sum(c.n for c in others)
                    cell.filled_from = "other environments"
                else:
                    cell.rate, cell.filled_from = food_rate, "food mean"
    return table


def fmt_rate(x: float) -> str:
    return repr(round(x, 4))


def render_yaml(table: dict, info: dict, csv_label: str) -> str:
    total = sum(c.n for f in table.values() for e in f.values() for c in e.values())
    per_env = {env: sum(c.n for f in table.values() for c in f[env].values())
               for env, _ in ENVS}
    ignored = ", ".join(f"{k} ({v} trials)" for k, v in sorted(info["ignored"].items()))
    out = [
        "# Food success table for the MuJoCo bridge: the measured success rate of each of the",
        "# six skewering actions for each food in each environment.",
        "#",
        "# Generated by scripts/make_food_success_table.py from",
        f"# {csv_label}: the robot trials of the SPANet paper",
        "# (Feng et al., \"Robot-Assisted Feeding: Generalizing Skewering Strategies across Food",
        "# Items on a Plate\", ISRR 2019), one line per trial, loss 1 = failure.",
        "# Do not edit by hand; regenerate from the repo root with",
        "#   python3 scripts/make_food_success_table.py",
        "# (the CSV itself is published data and is not kept in this repository).",
        "#",
        "# rate = successes / n over the cell's trials. Actions: VS vertical skewer, TV",
        "# tilted-vertical, TA tilted-angled, each with fork roll 0 or 90 deg against the item's",
        "# skewering axis. Environments: isolated, wall (near the rim or another item), stack (on",
        "# lettuce). CSV food names: pepper = bell_pepper, tomato = cherry_tomato, grape and",
        f"# red_grape pooled as grape; left out (not one of the 16 foods): {ignored or 'none'}.",
        "#",
        "# Cells with no trials have n: 0, missing: true, and a rate filled by the first rule",
        "# that applies (filled_from names it):",
    ]
    out += [f"#   {rule}" for rule in FILL_RULES]
    one_roll = [food for food in FOODS
                if any(c.filled_from in ("VS0", "TV0", "TA0", "VS90", "TV90", "TA90")
                       for e in table[food].values() for c in e.values())]
    out.append(f"# Rule 1 fills: {', '.join(one_roll) or 'none'}; rules 2 and 3 fill: "
               + (", ".join(sorted({f for f in FOODS for e in table[f].values()
                                    for c in e.values()
                                    if c.missing and c.filled_from in
                                    ("other environments", "food mean")})) or "none") + ".")
    out += [
        "",
        f"source: {csv_label}",
        f"trials_total: {total}",
        "trials_by_environment: {" + ", ".join(f"{k}: {v}" for k, v in per_env.items()) + "}",
        "actions: [" + ", ".join(a for a, _, _ in ACTIONS) + "]",
        "environments: [" + ", ".join(e for e, _ in ENVS) + "]",
        "csv_names:",
    ]
    out += [f"  {food}: [{', '.join(CSV_NAMES.get(food, [food]))}]" for food in FOODS]
    out += ["foods:"]
    for food in FOODS:
        out.append(f"  {food}:")
        for env, _ in ENVS:
            out.append(f"    {env}:")
            for action, _, _ in ACTIONS:
                c = table[food][env][action]
                fields = [f"rate: {fmt_rate(c.rate)}", f"successes: {c.successes}", f"n: {c.n}"]
                if c.missing:
                    fields += ["missing: true", f"filled_from: {c.filled_from}"]
                out.append(f"      {action}: {{{', '.join(fields)}}}")
    return "\n".join(out) + "\n"


def format_table(table: dict) -> str:
    """A plain-text table: one row per food and environment, '*' after filled cells."""
    head = f"{'food':<14}{'env':<9}" + "".join(f"{a:>11}" for a, _, _ in ACTIONS)
    lines = [head, "-" * len(head)]
    for food in FOODS:
        for env, _ in ENVS:
            cells = []
            for action, _, _ in ACTIONS:
                c = table[food][env][action]
                cells.append(f"{c.rate:5.2f} ({c.n:2d})" + ("*" if c.missing else " "))
            lines.append(f"{food:<14}{env:<9}" + "".join(f"{s:>11}" for s in cells))
    lines.append("rate (n trials); * = no trials, filled")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--csv", type=Path, default=DEFAULT_CSV)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--quiet", action="store_true", help="do not print the table")
    args = parser.parse_args(argv)
    if not args.csv.is_file():
        print(f"error: {args.csv} not found (the published SPANet trials, kept in "
              "../shared/data beside the repo)", file=sys.stderr)
        return 2
    try:
        trials, info = read_trials(args.csv)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    table = build_table(trials)
    text = render_yaml(table, info, "../shared/data/consolidated_successes.csv")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    if not args.quiet:
        print(format_table(table))
        total = sum(c.n for f in table.values() for e in f.values() for c in e.values())
        print(f"{total} trials of {len(FOODS)} foods ({info['lines']} lines in the CSV; "
              f"left out: {info['ignored']}); wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
