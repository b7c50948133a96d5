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


def write_coco(d, labels, moved=0):
    """A coco.json over write_export's records: attempt k's item in frame k at the record's
    box (``moved`` px off, as a person's redrawn box), labelled ``labels[k]``."""
    lines = (d / "attempts.jsonl").read_text().splitlines()
    recs = [json.loads(line) for line in lines]
    names = sorted(set(labels))
    anns = []
    for k, r in enumerate(recs):
        r["coco_image_id"], r["box"] = k + 1, [100, 80, 40, 60]
        # Another item in the same frame, labelled otherwise, that the attempt's box misses.
        anns.append({"id": 2 * k + 1, "image_id": k + 1, "bbox": [300, 300, 30, 30], "category_id": 1, "iscrowd": 0})
        anns.append({"id": 2 * k + 2, "image_id": k + 1, "bbox": [100 + moved, 80, 40, 60],
                     "category_id": names.index(labels[k]) + 1, "iscrowd": 0})
    (d / "attempts.jsonl").write_text("\n".join(json.dumps(r) for r in recs) + "\n")
    (d / "coco.json").write_text(json.dumps({
        "images": [{"id": k + 1, "file_name": f"frames/frame_{k + 1:05d}.png", "width": 640, "height": 480}
                   for k in range(len(recs))],
        "annotations": anns, "categories": [{"id": i + 1, "name": n} for i, n in enumerate(names)]}))


def test_labels_a_person_corrected_in_the_coco_file_group_the_vectors(tmp_path):
    """The detector called every item carrot; in coco.json a person made half of them
    celery (one box redrawn 4 px off). The records take the corrected labels, the paper's
    vectors are per corrected label, and the count of changed labels is reported."""
    rng = np.random.default_rng(3)
    d = write_export(tmp_path / "s0", rng, 8, TA0, True, label="carrot")
    fixed = ["celery" if k % 2 else "carrot" for k in range(8)]
    write_coco(d, fixed, moved=4)
    rec = finetune.load_records([d])
    assert list(rec["label"]) == fixed
    assert rec["relabelled"] == 4
    # No COCO file: the detector's labels.
    plain = write_export(tmp_path / "s1", rng, 3, TA0, False, label="carrot")
    assert list(finetune.load_records([plain])["label"]) == ["carrot"] * 3
    # A box the person moved too far from the item's no longer names it: the detector's label.
    far = write_export(tmp_path / "s2", rng, 2, TA0, False, label="carrot")
    write_coco(far, ["celery", "celery"], moved=30)
    assert list(finetune.load_records([far])["label"]) == ["carrot", "carrot"]


def test_a_broken_coco_file_is_refused_by_name(tmp_path):
    rng = np.random.default_rng(4)
    d = write_export(tmp_path / "s0", rng, 2, TA0, True)
    (d / "coco.json").write_text('{"images": [], "annotations": [{"image_id": 1}], "categories": []}')
    with pytest.raises(DatasetError, match=r"s0/coco.json: not a COCO file"):
        finetune.load_records([d])


def test_a_calibrated_prior_keeps_the_ranking_at_the_groups_level():
    """The starting model is sure of a food it never saw (0.98 for the action it ranks
    first); 24 of 119 trials worked. The calibrated prior keeps its order of the six
    actions and expects those 24 successes over the actions as performed."""
    p0 = np.array([0.18, 0.98, 0.15, 0.25, 0.51, 0.92])
    n = np.array([16, 36, 18, 14, 17, 18.0])
    c = finetune.calibrated(p0, n, 24.0)
    assert list(np.argsort(c)) == list(np.argsort(p0))
    assert abs((c * n).sum() - 24.0) < 1e-3
    assert c[1] < 0.7
    # All trials worked: a finite shift, still below certainty.
    assert (finetune.calibrated(p0, n, n.sum()) < 1).all()


def test_the_early_stop_on_vectors_scores_held_out_crops_against_their_training_group(tmp_path, capsys):
    """Held-out crops take the vector their (label, environment) group has in the training
    trials; a group the training trials lack is not scored; stopping on vectors learnt from
    single outcomes is refused by name."""
    rng = np.random.default_rng(3)
    train = [write_export(tmp_path / f"s{k}", rng, 6, TA0, k % 2 == 0) for k in range(4)]
    held = [write_export(tmp_path / "h0", rng, 4, TA0, True),
            write_export(tmp_path / "h1", rng, 3, TA0, True, label="celery")]
    tr, va = finetune.load_records(train), finetune.load_records(held)
    target, seen = finetune.group_vectors(tr)
    t, m = finetune.held_out_targets(tr, target, seen, va)
    carrot = va["label"] == "carrot"
    assert np.allclose(t[carrot, TA0], 0.5) and m[carrot, TA0].all()
    assert not m[carrot][:, np.arange(6) != TA0].any()
    assert not m[~carrot].any()
    out = tmp_path / "ft.onnx"
    assert finetune.main(["--init", str(INIT), "--records", *map(str, train), "--val", *map(str, held),
                          "--targets", "vectors", "--stop-on", "vectors", "--epochs", "30", "--out", str(out)]) == 0
    info = json.loads(out.with_suffix(".train.json").read_text())
    assert info["stop_on"] == "vectors" and info["best_epoch"] >= 0, info
    assert finetune.main(["--init", str(INIT), "--records", *map(str, train), "--targets", "outcome",
                          "--stop-on", "vectors", "--out", str(tmp_path / "x.onnx")]) == 2
    assert "--stop-on vectors needs --targets vectors" in capsys.readouterr().err


def test_without_an_early_stop_every_epoch_is_kept_and_the_held_out_bags_only_scored(tmp_path):
    """--stop-on none trains all --epochs (the soft-target cross-entropy learns the group's
    0.5), and the held-out bags appear in the comparison, not in the choice of epoch."""
    rng = np.random.default_rng(4)
    dirs = [write_export(tmp_path / f"s{k}", rng, 6, TA0, k % 2 == 0) for k in range(4)]
    held = write_export(tmp_path / "held", rng, 6, TA0, True)
    out = tmp_path / "ft.onnx"
    assert finetune.main(["--init", str(INIT), "--records", *map(str, dirs), "--val", str(held),
                          "--targets", "vectors", "--vector-loss", "bce", "--stop-on", "none",
                          "--epochs", "40", "--out", str(out)]) == 0
    info = json.loads(out.with_suffix(".train.json").read_text())
    assert info["best_epoch"] == 39 and info["val_history"] == [] and info["held_out_attempts"] == 6, info
    import yaml
    assert "all 40 epochs kept" in yaml.safe_load(out.with_name("ft.card.yaml").read_text())["provenance"]
    rec = finetune.load_records(dirs)
    m1, card = finetune.model_from_onnx(out)
    p1 = finetune.predict(m1, rec["images"], rec["env"], card["input"]["mean"], card["input"]["std"])
    assert abs(p1[:, 4 + TA0].mean() - 0.5) < 0.1


def test_a_food_the_starting_model_knew_keeps_its_rates_against_a_few_trials():
    """Two failed TA0 trials of a known food move its TA0 target a little (a prior worth ten
    trials); of a new food, to near zero (a prior worth one)."""
    d = {"label": np.array(["apple", "apple", "carrot", "carrot"]), "env": np.zeros(4, int),
         "action": np.array([TA0, TA0, TA0, TA0]), "success": np.zeros(4, np.float32)}
    prior = np.full((4, 6), 0.9)
    t, seen = finetune.group_vectors(d, prior, 1.0, False, known={"apple"}, known_trials=10.0)
    assert seen.all()
    assert np.allclose(t[:2, TA0], 9.0 / 12.0) and np.allclose(t[2:, TA0], 0.9 / 3.0)
    assert np.allclose(t[:, 0], 0.9)  # untried actions keep the model's rate
