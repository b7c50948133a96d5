"""The environment classifier (feeding-env-classifier) against the simulator's ground truth.

Renders 30 random plates from the MuJoCo bridge's home pose (nodes/env_classifier/tools/
render_eval_set.py; seeds 3000..3029, none of which were used to tune
config/env_classifier.yaml, which was tuned on seeds 1000..1029 and checked on 2000..2029),
classifies every item at least half visible with ``feeding-env-classifier-eval`` and the
node's parameter file, and requires at least 90 % of the items right (ISOLATED / WALL /
STACK against ``Sim.environment``). The confusion matrix is printed. The paper's own plates
(``config/scenes/paper_*.yaml``: every piece on a lettuce base that covers most of the plate's
floor) are checked the same way: there every piece is STACK.
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, in_ci

os.environ.setdefault("MUJOCO_GL", "osmesa")

PLATES = 30
FIRST_SEED = 3000
MIN_ACCURACY = 0.90


def _classify(bin_path, out, render_args):
    try:
        import mujoco  # noqa: F401
    except ImportError:
        msg = "mujoco is not installed (.venv: pip install -r tests/requirements.txt)"
        pytest.fail(msg) if in_ci() else pytest.skip(msg)
    binary = bin_path("feeding-env-classifier-eval")
    render = subprocess.run(
        [sys.executable, str(REPO_ROOT / "nodes" / "env_classifier" / "tools" / "render_eval_set.py"),
         str(out), *render_args],
        capture_output=True, text=True, timeout=900, cwd=REPO_ROOT)
    assert render.returncode == 0, f"rendering failed:\n{render.stderr[-4000:]}"
    run = subprocess.run(
        [str(binary), str(out), "--params-file", str(REPO_ROOT / "config" / "env_classifier.yaml")],
        capture_output=True, text=True, timeout=300, cwd=REPO_ROOT,
        env={**os.environ, "EVAL_SHOW_ERRORS": "1"})
    print(run.stdout)
    print(run.stderr[-8000:])
    assert run.returncode == 0, f"feeding-env-classifier-eval failed:\n{run.stderr[-4000:]}"
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_env_classifier_accuracy_on_simulated_plates(bin_path, tmp_path):
    summary = _classify(bin_path, tmp_path / "eval_set",
                        ["--plates", str(PLATES), "--seed", str(FIRST_SEED)])
    assert summary["plates"] == PLATES
    assert summary["items"] >= 3 * PLATES // 2, f"too few items to judge: {summary}"
    assert summary["no_plate"] == 0, f"plate not found on {summary['no_plate']} plates"
    assert summary["accuracy"] >= MIN_ACCURACY, (
        f"accuracy {summary['accuracy']:.3f} < {MIN_ACCURACY} over {summary['items']} items; "
        f"confusion (truth rows unknown/isolated/wall/stack, classifier columns): "
        f"{summary['confusion']}")


def test_pieces_on_the_papers_lettuce_base_are_stack(bin_path, tmp_path):
    scenes = sorted((REPO_ROOT / "config" / "scenes").glob("paper_*.yaml"))
    assert len(scenes) == 3, scenes
    args = [a for s in scenes for a in ("--scene", str(s))]
    summary = _classify(bin_path, tmp_path / "paper", args)
    assert summary["plates"] == 3 and summary["no_plate"] == 0, summary
    assert summary["items"] >= 20, f"too few items to judge: {summary}"
    stack = summary["confusion"][3]
    assert sum(stack) == summary["items"], f"the simulator calls every piece stack: {summary}"
    assert stack[3] >= 0.9 * summary["items"], (
        f"{stack[3]} of {summary['items']} pieces on lettuce classified STACK "
        f"(unknown/isolated/wall/stack: {stack})")
