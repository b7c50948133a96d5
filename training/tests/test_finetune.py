"""training/finetune.py: SPANet fine-tuned from exported attempt records.

The records are written here in `feeding dataset export`'s format (attempts.jsonl and PNG
crops); the crops are plain colour fields, so the test does not depend on a session."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")

import finetune  # noqa: E402
from common import MODELS, DatasetError  # noqa: E402

INIT = MODELS / "spanet_out_of_class.onnx"
TA0 = 4


def write_export(d, rng, n, action, success, env_code=2, label="carrot", colour=(200, 90, 30)):
    from PIL import Image

    (d / "crops").mkdir(parents=True)
    lines = []
    for k in range(n):
        img = np.clip(np.array(colour)[None, None, :] + rng.integers(-25, 25, (144, 144, 3)), 0, 255)
        name = f"crops/attempt_{k:05d}.png"
        Image.fromarray(img.astype(np.uint8)).save(d / name)
        lines.append(json.dumps({"attempt": k + 1, "bag": f"{d.name}.mcap", "label": label,
                                 "environment_code": env_code, "action_code": action,
                                 "success": bool(success), "decided_by": "force check", "crop": name}))
    (d / "attempts.jsonl").write_text("\n".join(lines) + "\n")
    return d


def test_the_torch_copy_of_a_shipped_model_is_that_model():
    from spanet import check_onnx

    model, card = finetune.model_from_onnx(INIT)
    assert check_onnx(model, INIT, card["input"]["size"]) < 1e-4


def test_outcomes_of_one_action_move_that_action_and_little_else(tmp_path):
    """Every TA0 on these crops failed: the fine-tuned TA0 rate falls on held-out crops like
    them, the held-out Brier score of the performed action falls, and the rates of the
    actions never tried move far less."""
    rng = np.random.default_rng(0)
    dirs = [write_export(tmp_path / f"s{k}", rng, 12, TA0, False) for k in range(5)]
    held = write_export(tmp_path / "held", rng, 12, TA0, False)
    out = tmp_path / "ft.onnx"
    assert finetune.main(["--init", str(INIT), "--records", *map(str, dirs), "--val", str(held),
                          "--epochs", "40", "--out", str(out)]) == 0
    info = json.loads(out.with_suffix(".train.json").read_text())
    c = info["comparison"]["held_out"]
    assert c["after"]["brier"] < c["before"]["brier"] - 0.05, c
    assert c["after"]["mean_predicted"] < c["before"]["mean_predicted"], c
    d = finetune.load_records([held])
    m0, card = finetune.model_from_onnx(INIT)
    m1, _ = finetune.model_from_onnx(out)
    mean, std = card["input"]["mean"], card["input"]["std"]
    p0 = finetune.predict(m0, d["images"], d["env"], mean, std)[:, 4:]
    p1 = finetune.predict(m1, d["images"], d["env"], mean, std)[:, 4:]
    moved = np.abs(p1 - p0).mean(0)
    others = np.delete(moved, TA0)
    assert moved[TA0] > 2 * others.max(), moved
    assert (p1[:, TA0] < p0[:, TA0]).mean() > 0.9
    card_text = out.with_name("ft.card.yaml").read_text()
    assert "fine-tuned by" in card_text and "spanet_out_of_class.onnx" in card_text


def test_the_papers_way_learns_each_groups_success_vector(tmp_path):
    rng = np.random.default_rng(1)
    dirs = []
    for k in range(4):
        d = tmp_path / f"s{k}"
        write_export(d, rng, 6, TA0, k % 2 == 0)  # TA0: half of the trials succeed
        dirs.append(d)
    rec = finetune.load_records(dirs)
    target, seen = finetune.group_vectors(rec)
    assert seen[:, TA0].all() and not np.delete(seen, TA0, axis=1).any()
    assert np.allclose(target[:, TA0], 0.5)
    out = tmp_path / "ft.onnx"
    assert finetune.main(["--init", str(INIT), "--records", *map(str, dirs), "--val-fraction", "0",
                          "--targets", "vectors", "--epochs", "60", "--out", str(out)]) == 0
    m1, card = finetune.model_from_onnx(out)
    p1 = finetune.predict(m1, rec["images"], rec["env"], card["input"]["mean"], card["input"]["std"])
    assert abs(p1[:, 4 + TA0].mean() - 0.5) < 0.1


def test_bad_records_give_a_clear_error(tmp_path, capsys):
    assert finetune.main(["--init", str(INIT), "--records", str(tmp_path / "none"), "--out",
                          str(tmp_path / "x.onnx")]) == 2
    assert "no attempts.jsonl" in capsys.readouterr().err
    d = tmp_path / "bad"
    d.mkdir()
    (d / "attempts.jsonl").write_text('{"attempt": 1, "crop": "crops/a.png"}\n')
    with pytest.raises(DatasetError, match=r"attempts.jsonl:1: not an attempt record"):
        finetune.load_records([d])
    rng = np.random.default_rng(2)
    few = write_export(tmp_path / "few", rng, 3, TA0, False)
    assert finetune.main(["--init", str(INIT), "--records", str(few), "--out", str(tmp_path / "y.onnx")]) == 2
    assert "too few" in capsys.readouterr().err
