"""The food success table (config/food_success_rates.yaml) is what
scripts/make_food_success_table.py makes from ../shared/data/consolidated_successes.csv, holds
about 2,450 trials with rates in [0, 1], and agrees with ../shared/data/identity_map.json
where the two should agree.

How identity_map.json was computed (found by recomputing it from the CSV; it is the success
rate map SPANet's training code loads as ground truth): for each of the 16 foods and each
environment (`success_rates_isolated`, `_wall`, `_lettuce`), the success rate of each action
in the order vertical_0, vertical_90, tilted-vertical_0, tilted-vertical_90, tilted-angled_0,
tilted-angled_90 = successes / trials of that cell, rounded to 2 decimals, with the CSV's
`pepper` as bell_pepper, `tomato` as cherry_tomato, `grape` and `red_grape` pooled as grape,
and no pineapple; for the foods tried with one roll only (banana, kale, kiwi, lettuce,
spinach) the 90-deg entry repeats the 0-deg one (the same rule as the table's fill rule 1).
`success_rates` (environment unknown) is the mean of the three environment vectors.

Where they differ: in 14 (food, environment, action) pairs the split of trials between roll
0 and roll 90 differs from the CSV's (a swap, or some trials on the other side); in 13 of them
the pair's pooled success count is the same, and in cherry_tomato/wall/TA the CSV has 1
success in 20 trials where the map has 0. 27 of the 288 cells differ, the other 261 (216
measured, 45 filled) agree to 2 decimals. The table follows the CSV, the per-trial record; the
test pins these pairs so a change in either file shows up.

The data is published and not in the repo: without ../shared/data the tests skip, and fail
under CI (CI=true), where the folder is always there.
"""

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = REPO_ROOT.parent / "shared" / "data"
CSV = DATA_DIR / "consolidated_successes.csv"
IDENTITY_MAP = DATA_DIR / "identity_map.json"
TABLE = REPO_ROOT / "config" / "food_success_rates.yaml"
SCRIPT = REPO_ROOT / "scripts" / "make_food_success_table.py"

ID_ENV_KEYS = {
    "isolated": "success_rates_isolated",
    "wall": "success_rates_wall",
    "stack": "success_rates_lettuce",
}
ONE_ROLL_FOODS = {"banana", "kale", "kiwi", "lettuce", "spinach"}
# (food, env, action family) whose 0/90 split differs between the CSV and identity_map.json.
ROLL_SPLIT_DIFFERS = {
    ("bell_pepper", "wall", "TA"),
    ("bell_pepper", "stack", "TA"),
    ("broccoli", "isolated", "TV"),
    ("broccoli", "stack", "TA"),
    ("cantaloupe", "isolated", "TV"),
    ("cauliflower", "isolated", "TV"),
    ("cauliflower", "stack", "TA"),
    ("celery", "isolated", "TV"),
    ("celery", "wall", "VS"),
    ("celery", "stack", "VS"),
    ("celery", "stack", "TV"),
    ("cherry_tomato", "wall", "TA"),
    ("cherry_tomato", "stack", "VS"),
    ("grape", "stack", "TA"),
}
# The one pair whose pooled count differs: (successes in the CSV, in identity_map) of 20.
POOLED_DIFFERS = {("cherry_tomato", "wall", "TA"): (1, 0)}


def _require_data():
    missing = [p for p in (CSV, IDENTITY_MAP) if not p.is_file()]
    if missing:
        msg = f"published SPANet data not found: {', '.join(map(str, missing))}"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def _load_script():
    spec = importlib.util.spec_from_file_location("make_food_success_table", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def gen():
    _require_data()
    return _load_script()


@pytest.fixture(scope="module")
def table(gen):
    trials, _ = gen.read_trials(CSV)
    return gen.build_table(trials)


@pytest.fixture(scope="module")
def identity_map():
    _require_data()
    return json.loads(IDENTITY_MAP.read_text())


def test_committed_table_is_regenerated_exactly(gen, tmp_path):
    out = tmp_path / "food_success_rates.yaml"
    assert gen.main(["--csv", str(CSV), "--out", str(out), "--quiet"]) == 0
    assert TABLE.is_file(), f"{TABLE} is missing; run python3 scripts/make_food_success_table.py"
    assert out.read_text() == TABLE.read_text(), (
        "config/food_success_rates.yaml is stale; run python3 scripts/make_food_success_table.py")


def test_counts_and_rates(gen, table):
    assert list(table) == gen.FOODS and len(table) == 16
    total = 0
    for food, envs in table.items():
        assert list(envs) == ["isolated", "wall", "stack"]
        for env, cells in envs.items():
            assert list(cells) == ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]
            for action, c in cells.items():
                where = f"{food}/{env}/{action}"
                assert 0.0 <= c.rate <= 1.0, where
                assert 0 <= c.successes <= c.n, where
                total += c.n
                if c.missing:
                    assert c.n == 0 and c.filled_from, where
                else:
                    assert c.n >= 5 and abs(c.rate - c.successes / c.n) < 1e-12, where
    # DESIGN: about 2,450 trials (16 foods x 6 actions x 3 environments, ~10 each, round items
    # with one roll only). The CSV has 2,490 lines, 50 of them pineapple, not one of the 16.
    assert total == 2440
    trials, info = gen.read_trials(CSV)
    assert info == {"ignored": {"pineapple": 50}, "lines": 2490}
    assert sum(len(t) for t in trials.values()) == total


def test_missing_cells_are_the_one_roll_foods(table):
    missing = {(f, e, a) for f, envs in table.items() for e, cells in envs.items()
               for a, c in cells.items() if c.missing}
    expected = {(f, e, a) for f in ONE_ROLL_FOODS for e in ("isolated", "wall", "stack")
                for a in ("VS90", "TV90", "TA90")}
    assert missing == expected
    for f, e, a in missing:
        twin = table[f][e][a[:-2] + "0"]
        assert table[f][e][a].filled_from == a[:-2] + "0"
        assert table[f][e][a].rate == twin.rate and twin.n == 10


def test_agrees_with_identity_map(gen, table, identity_map):
    actions = [a for a, _, _ in gen.ACTIONS]
    assert identity_map["action_keys"] == [
        "vertical_0", "vertical_90", "tilted-vertical_0", "tilted-vertical_90",
        "tilted-angled_0", "tilted-angled_90"]
    assert sorted(identity_map["success_rates"]) == sorted(gen.FOODS)
    cells = agree = 0
    split_differs = set()
    for food in gen.FOODS:
        for env, key in ID_ENV_KEYS.items():
            theirs = identity_map[key][food]
            for family in range(3):
                a0, a90 = actions[2 * family], actions[2 * family + 1]
                c0, c90 = table[food][env][a0], table[food][env][a90]
                t0, t90 = theirs[2 * family], theirs[2 * family + 1]
                cells += 2
                same = [abs(c0.rate - t0) < 0.006, abs(c90.rate - t90) < 0.006]
                agree += sum(same)
                if not all(same):
                    split_differs.add((food, env, a0[:2]))
                if c0.missing or c90.missing:
                    # Filled cells: identity_map repeats the measured roll too.
                    assert all(same), (food, env, a0)
                    continue
                # The pooled count of the two rolls agrees (identity_map has 2 decimals).
                ours = c0.successes + c90.successes
                mapped = t0 * c0.n + t90 * c90.n
                expected = POOLED_DIFFERS.get((food, env, a0[:2]), (ours, ours))
                assert (ours, round(mapped)) == expected, (food, env, a0[:2], ours, mapped)
    print(f"\nidentity_map.json: {agree} of {cells} cells agree with the table to 2 decimals; "
          f"roll split differs in {len(split_differs)} (food, env, action) pairs")
    assert split_differs == ROLL_SPLIT_DIFFERS
    assert agree == cells - 27


def test_identity_map_overall_is_the_mean_of_environments(gen, identity_map):
    for food in gen.FOODS:
        for i, overall in enumerate(identity_map["success_rates"][food]):
            mean = sum(identity_map[k][food][i] for k in ID_ENV_KEYS.values()) / 3
            assert abs(mean - overall) < 0.006, (food, i, mean, overall)


def test_yaml_parses_to_the_same_table(table):
    """Only where PyYAML happens to be installed: the hand-written YAML is valid YAML."""
    _require_data()
    yaml = pytest.importorskip("yaml")
    doc = yaml.safe_load(TABLE.read_text())
    assert doc["actions"] == ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]
    assert doc["environments"] == ["isolated", "wall", "stack"]
    assert doc["trials_total"] == 2440
    for food, envs in table.items():
        for env, cells in envs.items():
            for action, c in cells.items():
                got = doc["foods"][food][env][action]
                assert got["n"] == c.n and got["successes"] == c.successes
                assert abs(got["rate"] - c.rate) < 1e-4
                assert got.get("missing", False) == c.missing
