"""`feeding analyze`: the paper's dataset analysis over trial records.

Checked against independent Python: on the published trials (../shared/data/
consolidated_successes.csv) every printed p-value is recomputed, 2x2 tables with
scipy.stats.fisher_exact (two-sided) and 3x2 tables by exhaustive enumeration of every table
with the observed margins (numpy, log space), and every count is recounted from the CSV by
this file's own parser. Then the bad inputs (malformed lines, an empty file, unknown foods, a
missing file, a binary file) and an MCAP bag of feeding_msgs/msg/AcquisitionTrial messages
written with Python's mcap + mcap-ros2-support, which must give the same report as the same
trials in CSV.

The published data is not in the repo: without ../shared/data the real-data tests skip, and
fail under CI (CI=true), where the folder is always there. No DDS is used.
"""

import csv
import io
import math
import os
import re
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from scipy.special import gammaln
from scipy.stats import fisher_exact

from conftest import in_ci

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_CSV = REPO_ROOT.parent / "shared" / "data" / "consolidated_successes.csv"
REL_TOL = 1e-7  # a table counts when p <= p_obs * (1 + REL_TOL), as in the Rust code

FOODS = ["apple", "banana", "bell_pepper", "broccoli", "cantaloupe", "carrot", "cauliflower",
         "celery", "cherry_tomato", "grape", "honeydew", "kale", "kiwi", "lettuce", "spinach",
         "strawberry"]
CSV_ALIASES = {"pepper": "bell_pepper", "tomato": "cherry_tomato", "red_grape": "grape"}
GROUPS = {
    "long": ["celery", "carrot", "apple", "bell_pepper"],
    "flat": ["cantaloupe", "honeydew"],
    "non_flat": ["strawberry", "cherry_tomato", "grape"],
    "leafy": ["lettuce", "spinach", "kale", "cauliflower", "broccoli"],
}
ENVS = {"isolated": "isolated", "wall": "wall", "lettuce": "stack"}
PITCHES = {"vertical_skewer": "VS", "tilted_vertical_skewer": "TV", "tilted_angled": "TA"}
LEVELS = {"environment": ["isolated", "wall", "stack"], "pitch": ["VS", "TV", "TA"],
          "roll": ["0", "90"]}
LINE = re.compile(r"^(tilted_vertical_skewer|vertical_skewer|tilted_angled)_(isolated|wall|lettuce)"
                  r"\+([a-z_]+)-angle-(0|90)-trial-(\d+)$")


def run(exe, *args, timeout=120):
    return subprocess.run([str(exe), "analyze", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture
def feeding(bin_path):
    return bin_path("feeding")


@pytest.fixture
def data_csv():
    if not DATA_CSV.is_file():
        msg = f"the published trials {DATA_CSV} are missing"
        if in_ci():
            pytest.fail(msg + " (CI=true, where ../shared/data is always there)")
        pytest.skip(msg)
    return DATA_CSV


# ---- independent reference -------------------------------------------------------------------

def read_trials(path):
    """(food, env, pitch, roll, success) per line, by this file's own parser."""
    trials = []
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        name, loss = line.rsplit(",", 1)
        m = LINE.match(name.strip())
        assert m, line
        action, env, food, angle, _ = m.groups()
        food = CSV_ALIASES.get(food, food)
        if food not in FOODS:
            continue  # pineapple
        trials.append((food, ENVS[env], PITCHES[action], angle, loss.strip() == "0"))
    return trials


def expected_counts(trials, foods, factor):
    """Per-level (successes, trials) as the analysis defines them (roll: foods tried with
    both rolls only)."""
    sel = [t for t in trials if t[0] in foods]
    if factor == "roll":
        both = {f for f in foods if {t[3] for t in sel if t[0] == f} == {"0", "90"}}
        sel = [t for t in sel if t[0] in both]
    idx = {"environment": 1, "pitch": 2, "roll": 3}[factor]
    out = {lv: [0, 0] for lv in LEVELS[factor]}
    for t in sel:
        out[t[idx]][1] += 1
        out[t[idx]][0] += int(t[4])
    return out


def log_choose(n, k):
    return gammaln(n + 1) - gammaln(k + 1) - gammaln(n - k + 1)


def exhaustive_rx2(rows):
    """Freeman-Halton p-value of an r x 2 table (r = 2 or 3) by enumerating every table with
    its margins: sum of P(table) over tables with P <= P(observed) * (1 + REL_TOL)."""
    rows = [r for r in rows if r[0] + r[1] > 0]
    sizes = [a + b for a, b in rows]
    c1 = sum(a for a, _ in rows)
    n = sum(sizes)
    if len(rows) < 2 or c1 in (0, n):
        return 1.0
    log_norm = log_choose(n, c1)
    lp_obs = sum(log_choose(s, a) for s, (a, _) in zip(sizes, rows)) - log_norm
    limit = lp_obs + math.log1p(REL_TOL)
    total = 0.0
    if len(rows) == 2:
        x = np.arange(max(0, c1 - sizes[1]), min(sizes[0], c1) + 1)
        lp = log_choose(sizes[0], x) + log_choose(sizes[1], c1 - x) - log_norm
        return float(min(1.0, np.exp(lp[lp <= limit]).sum()))
    assert len(rows) == 3
    for x1 in range(0, min(sizes[0], c1) + 1):
        rest = c1 - x1
        x2 = np.arange(max(0, rest - sizes[2]), min(sizes[1], rest) + 1)
        if x2.size == 0:
            continue
        lp = (log_choose(sizes[0], x1) + log_choose(sizes[1], x2)
              + log_choose(sizes[2], rest - x2) - log_norm)
        total += np.exp(lp[lp <= limit]).sum()
    return float(min(1.0, total))


def reference_p(rows):
    rows = [r for r in rows if r[0] + r[1] > 0]
    if len(rows) == 2:
        p = fisher_exact(rows).pvalue
        # The enumeration agrees with scipy on 2x2 (ties apart, which REL_TOL decides).
        assert math.isclose(p, exhaustive_rx2(rows), rel_tol=1e-9, abs_tol=1e-300)
        return float(p)
    return exhaustive_rx2(rows)


def parse_csv_report(text):
    rows = list(csv.DictReader(io.StringIO(text)))
    assert rows, text
    return rows


def check_report(rows, trials, subsets):
    """Every row's counts and p-value against the reference; the Bonferroni threshold."""
    assert [(r["subset"], r["factor"]) for r in rows] == [
        (s, f) for s in subsets for f in ("environment", "pitch", "roll")]
    tested = [r for r in rows if r["p_value"] != ""]
    for r in rows:
        assert int(r["tests"]) == len(tested)
        assert math.isclose(float(r["threshold"]), 0.05 / len(tested), rel_tol=1e-12)
        levels = r["levels"].split(";")
        assert levels == LEVELS[r["factor"]]
        succ = [int(x) for x in r["successes"].split(";")]
        n = [int(x) for x in r["trials"].split(";")]
        want = expected_counts(trials, subsets[r["subset"]], r["factor"])
        assert {lv: [s, k] for lv, s, k in zip(levels, succ, n)} == want, r
        if r["p_value"] == "":
            continue
        p = float(r["p_value"])
        ref = reference_p([[s, k - s] for s, k in zip(succ, n)])
        assert math.isclose(p, ref, rel_tol=1e-9, abs_tol=1e-300), (r, ref)
        assert r["significant"] == str(p < 0.05 / len(tested)).lower()


def default_subsets():
    return {"all": FOODS, **GROUPS}


# ---- the published data ----------------------------------------------------------------------

def test_real_csv_every_p_value_matches_scipy_and_exhaustive_enumeration(feeding, data_csv):
    res = run(feeding, data_csv, "--format", "csv")
    assert res.returncode == 0, res.stderr
    assert "panicked" not in res.stderr
    assert "2440 trials" in res.stderr and "50 pineapple" in res.stderr, res.stderr
    rows = parse_csv_report(res.stdout)
    check_report(rows, read_trials(data_csv), default_subsets())
    assert len(rows) == 15
    # The pitch effect is overwhelming in every subset.
    assert all(r["significant"] == "true" for r in rows if r["factor"] == "pitch")


def test_real_csv_table_prints_the_same_p_values(feeding, data_csv):
    res = run(feeding, data_csv)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "15 tests; Bonferroni threshold alpha/15 = 0.05/15 = 0.003333" in out, out
    csv_rows = parse_csv_report(run(feeding, data_csv, "--format", "csv").stdout)
    trials = read_trials(data_csv)
    table_rows = [ln for ln in out.splitlines()
                  if re.match(r"^(all|long|flat|non_flat|leafy)\s+\d+\s+(environment|pitch|roll)\s", ln)]
    assert len(table_rows) == 15, out
    for ln, row in zip(table_rows, csv_rows):
        cells = ln.split()
        assert (cells[0], cells[2]) == (row["subset"], row["factor"])
        printed = float(cells[-2])
        ref = reference_p([[s, k - s] for s, k in (
            v for v in expected_counts(trials, default_subsets()[row["subset"]],
                                       row["factor"]).values())])
        # Printed to four decimals (>= 0.001) or four significant digits.
        tol = 5e-5 if "e" not in cells[-2] else 5e-4 * ref
        assert abs(printed - ref) <= tol, (ln, ref)
        assert cells[-1] == ("yes" if row["significant"] == "true" else "no")


def test_real_csv_food_subset_and_group(feeding, data_csv):
    res = run(feeding, data_csv, "--foods", "Bell Pepper,tomato,kiwi", "--group", "leafy,flat",
              "--format", "csv")
    assert res.returncode == 0, res.stderr
    rows = parse_csv_report(res.stdout)
    subsets = {"all": FOODS, "leafy": GROUPS["leafy"], "flat": GROUPS["flat"],
               "bell_pepper+cherry_tomato+kiwi": ["bell_pepper", "cherry_tomato", "kiwi"]}
    check_report(rows, read_trials(data_csv), subsets)
    roll = [r for r in rows if r["subset"].startswith("bell_pepper") and r["factor"] == "roll"][0]
    assert "kiwi" in roll["note"]  # tried with one roll only


def test_real_csv_plots(feeding, data_csv, tmp_path):
    out = tmp_path / "plots"
    res = run(feeding, data_csv, "--plot-dir", out)
    assert res.returncode == 0, res.stderr
    names = ["success_by_food.png", "success_by_environment.png", "success_by_action.png",
             "success_food_environment.png", "success_food_action.png"]
    for name in names:
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), name
        assert len(data) > 5000, (name, len(data))
        assert f"wrote {out / name}" in res.stderr


# ---- bad input -------------------------------------------------------------------------------

GOOD = [
    "vertical_skewer_isolated+apple-angle-0-trial-0, 0",
    "vertical_skewer_wall+apple-angle-90-trial-0, 1",
    "tilted_angled_lettuce+pepper-angle-0-trial-0, 1",
    "tilted_vertical_skewer_isolated+banana-angle-0-trial-0, 0",
]


def test_malformed_lines_are_reported_with_numbers_and_the_rest_analysed(feeding, tmp_path):
    f = tmp_path / "trials.csv"
    f.write_text("\n".join([GOOD[0], "not a trial line", GOOD[1],
                            "vertical_skewer_isolated+apple-angle-45-trial-1, 0",
                            GOOD[2], "vertical_skewer_isolated+apple-angle-0-trial-2, 7", GOOD[3]])
                 + "\n")
    res = run(feeding, f, "--format", "csv")
    assert res.returncode == 0, res.stderr
    assert "panicked" not in res.stderr
    assert re.search(r"line 2: cannot parse \"not a trial line\"", res.stderr), res.stderr
    assert "line 4: fork roll angle \"45\" is not 0 or 90" in res.stderr, res.stderr
    assert "line 6: loss \"7\" is not 0 (success) or 1 (failure)" in res.stderr, res.stderr
    assert "4 trials; 3 unusable record(s) skipped" in res.stderr, res.stderr
    rows = parse_csv_report(res.stdout)
    env = rows[0]
    assert (env["subset"], env["factor"]) == ("all", "environment")
    assert env["trials"] == "2;1;1" and env["successes"] == "2;0;0"
    # --strict refuses instead.
    strict = run(feeding, f, "--strict")
    assert strict.returncode == 1 and "--strict" in strict.stderr
    assert strict.stdout == ""


def test_empty_file_is_an_error(feeding, tmp_path):
    for text in ["", "\n\n"]:
        f = tmp_path / "empty.csv"
        f.write_text(text)
        res = run(feeding, f)
        assert res.returncode == 1, res
        assert "empty" in res.stderr and "panicked" not in res.stderr, res.stderr
        assert res.stdout == ""


def test_unknown_food_is_named(feeding, tmp_path):
    f = tmp_path / "trials.csv"
    f.write_text("\n".join(GOOD + ["vertical_skewer_isolated+dragon_fruit-angle-0-trial-0, 0"]) + "\n")
    res = run(feeding, f)
    assert res.returncode == 0, res.stderr
    assert 'line 5: unknown food "dragon_fruit"' in res.stderr, res.stderr
    assert "known foods: apple, banana, bell_pepper" in res.stderr
    # In --foods it is a usage error that names it.
    res = run(feeding, f, "--foods", "apple,durian")
    assert res.returncode == 2, res
    assert 'unknown food "durian"' in res.stderr, res.stderr
    res = run(feeding, f, "--group", "round")
    assert res.returncode == 2 and 'unknown group "round"' in res.stderr


def test_only_unknown_foods_is_an_error(feeding, tmp_path):
    f = tmp_path / "trials.csv"
    f.write_text("vertical_skewer_isolated+durian-angle-0-trial-0, 0\n")
    res = run(feeding, f)
    assert res.returncode == 1
    assert 'unknown food "durian"' in res.stderr and "no usable trial" in res.stderr


def test_missing_and_binary_files(feeding, tmp_path):
    res = run(feeding, tmp_path / "nope.csv")
    assert res.returncode == 1 and "No such file" in res.stderr, res.stderr
    res = run(feeding, tmp_path)
    assert res.returncode == 1 and "directory" in res.stderr, res.stderr
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 40)
    res = run(feeding, junk)
    assert res.returncode == 1 and "no usable trial" in res.stderr, res.stderr
    assert "panicked" not in res.stderr
    fake = tmp_path / "fake.mcap"
    fake.write_text(GOOD[0] + "\n")
    res = run(feeding, fake)
    assert res.returncode == 1 and "not an MCAP file" in res.stderr, res.stderr


# ---- MCAP input ------------------------------------------------------------------------------

TRIAL_MSGDEF = """builtin_interfaces/Time stamp
string food
uint8 environment
uint8 action
bool success
float32 peak_force_n
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
ENV_CONST = {"isolated": 1, "wall": 2, "stack": 3}
CSV_ENV = {"isolated": "isolated", "wall": "wall", "stack": "lettuce"}
CSV_ACTION = {"VS": "vertical_skewer", "TV": "tilted_vertical_skewer", "TA": "tilted_angled"}


def synthetic_trials():
    """A few hundred trials with real effects, deterministic (no data needed)."""
    rng = np.random.default_rng(20190101)
    out = []
    for food in ["apple", "bell_pepper", "cherry_tomato", "kale", "honeydew"]:
        for env_i, env in enumerate(ENV_CONST):
            for p_i, pitch in enumerate(CSV_ACTION):
                for roll in (["0"] if food == "kale" else ["0", "90"]):
                    for k in range(6):
                        rate = 0.8 - 0.25 * p_i - 0.1 * env_i + (0.1 if roll == "90" else 0)
                        out.append((food, env, pitch, roll, k, bool(rng.random() < rate)))
    return out


def test_mcap_of_acquisition_trials_gives_the_csv_report(feeding, tmp_path):
    from mcap_ros2.writer import Writer

    trials = synthetic_trials()
    csv_path = tmp_path / "trials.csv"
    csv_path.write_text("".join(
        f"{CSV_ACTION[p]}_{CSV_ENV[e]}+{f}-angle-{r}-trial-{k}, {0 if ok else 1}\n"
        for f, e, p, r, k, ok in trials))
    bag = tmp_path / "trials.mcap"
    with open(bag, "wb") as fh:
        w = Writer(fh, chunk_size=2048)  # several chunks, so a cut leaves whole ones
        schema = w.register_msgdef("feeding_msgs/msg/AcquisitionTrial", TRIAL_MSGDEF)
        other = w.register_msgdef("std_msgs/msg/String", "string data\n")
        t0 = 1_700_000_000_000_000_000
        for i, (f, e, p, r, k, ok) in enumerate(trials):
            action = list(CSV_ACTION).index(p) * 2 + (1 if r == "90" else 0)
            msg = {"stamp": {"sec": 1_700_000_000 + i, "nanosec": 0},
                   "food": f.replace("_", " ") if i % 2 else f,  # both spellings
                   "environment": ENV_CONST[e], "action": action, "success": ok,
                   "peak_force_n": 10.0 + i % 7}
            w.write_message("/feeding/acquisition_trials", schema, msg, log_time=t0 + i * 1000,
                            publish_time=t0 + i * 1000, sequence=i)
        n = len(trials)
        w.write_message("/feeding/acquisition_trials", schema,
                        {"stamp": {"sec": 0, "nanosec": 0}, "food": "durian", "environment": 1,
                         "action": 0, "success": True, "peak_force_n": 1.0}, log_time=t0 + n * 1000)
        w.write_message("/feeding/acquisition_trials", schema,
                        {"stamp": {"sec": 0, "nanosec": 0}, "food": "apple", "environment": 0,
                         "action": 0, "success": True, "peak_force_n": 1.0}, log_time=t0 + n * 1000 + 1)
        w.write_message("/chatter", other, {"data": "hello"}, log_time=t0)
        w.finish()

    from_csv = run(feeding, csv_path, "--format", "csv")
    from_bag = run(feeding, bag, "--format", "csv")
    assert from_csv.returncode == 0, from_csv.stderr
    assert from_bag.returncode == 0, from_bag.stderr
    assert from_bag.stdout == from_csv.stdout
    assert f"(MCAP): {len(trials)} trials; 2 unusable record(s) skipped" in from_bag.stderr
    assert f'trial message {n + 1}: unknown food "durian"' in from_bag.stderr, from_bag.stderr
    assert f"trial message {n + 2}: environment constant 0" in from_bag.stderr
    assert "1 message(s) of other types ignored: /chatter (std_msgs/msg/String)" in from_bag.stderr
    # And the report itself is right.
    ref_trials = [(f, e, p, r, ok) for f, e, p, r, _, ok in trials]
    check_report(parse_csv_report(from_bag.stdout), ref_trials, default_subsets())

    # A bag without trial messages is an error that says what it holds.
    empty_bag = tmp_path / "other.mcap"
    with open(empty_bag, "wb") as fh:
        w = Writer(fh)
        other = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.write_message("/chatter", other, {"data": "hello"}, log_time=1)
        w.finish()
    res = run(feeding, empty_bag)
    assert res.returncode == 1
    assert "no feeding_msgs/msg/AcquisitionTrial messages" in res.stderr and "/chatter" in res.stderr

    # A bag cut short (a killed recorder): the complete messages are analysed.
    data = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    res = run(feeding, cut, "--format", "csv")
    assert "panicked" not in res.stderr
    if res.returncode == 0:
        assert "ends early" in res.stderr, res.stderr
    else:
        assert "no feeding_msgs/msg/AcquisitionTrial messages" in res.stderr or "corrupt" in res.stderr
