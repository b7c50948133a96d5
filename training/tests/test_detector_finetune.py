"""training/detector_finetune.py: the detector fine-tuned from COCO files as `feeding
dataset export` writes them, after a person corrected the labels.

The frames are drawn here (orange ellipses on a plate), labelled "celery" as a person
would correct them, so the test does not depend on a session; the shipped detector,
trained on simulator renders only, finds few of them as celery before."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")

import detector_finetune  # noqa: E402
from common import MODELS  # noqa: E402

INIT = MODELS / "detector.onnx"


def write_coco(d, rng, frames, label="celery"):
    from PIL import Image, ImageDraw

    (d / "frames").mkdir(parents=True)
    images, anns = [], []
    for k in range(frames):
        img = Image.new("RGB", (640, 480), (60, 50, 45))
        draw = ImageDraw.Draw(img)
        draw.ellipse([120, 40, 520, 440], fill=(235, 235, 230))
        for _ in range(3):
            w, h = int(rng.integers(50, 90)), int(rng.integers(30, 60))
            x, y = int(rng.integers(190, 450 - w)), int(rng.integers(110, 370 - h))
            draw.ellipse([x, y, x + w, y + h], fill=(230, 110, 30))
            anns.append({"id": len(anns) + 1, "image_id": k + 1, "category_id": 1, "bbox": [x, y, w, h],
                         "area": w * h, "iscrowd": 0})
        name = f"frames/frame_{k + 1:05d}.png"
        img.save(d / name)
        images.append({"id": k + 1, "file_name": name, "width": 640, "height": 480})
    (d / "coco.json").write_text(json.dumps({"images": images, "annotations": anns,
                                             "categories": [{"id": 1, "name": label}], "info": {}}))
    return d


def test_corrected_labels_are_learnt_on_held_out_frames(tmp_path):
    rng = np.random.default_rng(0)
    dirs = [write_coco(tmp_path / f"session_{k}", rng, 6) for k in range(5)]
    out = tmp_path / "det.onnx"
    assert detector_finetune.main(["--init", str(INIT), "--coco", *map(str, dirs), "--epochs", "10",
                                   "--out", str(out)]) == 0
    info = json.loads(out.with_suffix(".train.json").read_text())
    c = info["comparison"]["held_out"]
    assert info["held_out_frames"] == 6 and info["train_frames"] == 24
    assert c["after"]["recall_class_aware"] >= c["before"]["recall_class_aware"] + 0.3, c
    assert c["after"]["recall_class_aware"] >= 0.5, c
    assert c["after"]["precision"] >= 0.5, c
    card = (tmp_path / "det.card.yaml").read_text()
    assert "fine-tuned from" in card and "class_names" in card


def test_a_label_the_detector_does_not_know_and_a_directory_without_coco_are_refused(tmp_path, capsys):
    rng = np.random.default_rng(1)
    bad = write_coco(tmp_path / "bad", rng, 2, label="dragon fruit")
    assert detector_finetune.main(["--init", str(INIT), "--coco", str(bad), "--out", str(tmp_path / "x.onnx")]) == 2
    assert "dragon fruit" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert detector_finetune.main(["--init", str(INIT), "--coco", str(empty), "--out", str(tmp_path / "x.onnx")]) == 2
    assert "coco.json" in capsys.readouterr().err
    assert not (tmp_path / "x.onnx").exists()
