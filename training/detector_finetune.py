"""The detector from labels a person corrected (issue 26): fine-tunes a shipped detector on
the COCO JSON that `feeding dataset export` writes (``coco.json`` and ``frames/``: each
frame before an attempt with the boxes the robot saw), after a person corrected its boxes
and labels in a labelling tool (CVAT, Label Studio and the like read and write COCO).

The start is a shipped ONNX model (its card gives the classes and the input contract). Its
convolutions come with batch norm folded in: each is loaded by its weight's shape (every
shape is one layer's) and the torch copy is checked against onnxruntime before anything is
trained. The backbone stays fixed; the pyramid and the head are fine-tuned with the
training loss (focal loss and smooth L1 on the anchors), on whole frames flipped at random.
Frames are split by export directory (one session's frames stay together); the epoch with
the best held-out class-aware recall plus F1 is kept (none: the starting weights). Each run
writes the ONNX, its card and ``<out>.train.json`` with the starting and the fine-tuned
model's precision and recall at IoU 0.5 on the held-out frames, through the exported graph
and the node's post-processing.

    .venv-train/bin/python training/detector_finetune.py --init models/detector.onnx \\
        --coco out/loop/explore/dataset_* --out out/detector_corrected.onnx
"""

import argparse
import copy
import json
import sys
import time
import zlib
from pathlib import Path

import numpy as np

import common
from common import DatasetError, log
from detector import (MEAN, SCALE, STD, anchors, assign, build_model, check_onnx, downsample, export_onnx,
                      flip_targets, focal_loss, match, postprocess, run_onnx)


def read_card(onnx_path: Path) -> dict:
    import yaml

    p = Path(onnx_path)
    card = p.with_name(p.name[:-len(".onnx")] + ".card.yaml")
    if not card.is_file():
        raise DatasetError(f"{onnx_path}: no model card {card.name} beside it (its classes)")
    return yaml.safe_load(card.read_text())


def load_coco(dirs, names: list) -> dict:
    """Frames (uint8 240x320, as the node letterboxes 640x480), boxes (x1y1x2y2 in input
    px), classes and the directory of each, from the COCO files of export directories."""
    from PIL import Image

    images, gt, source = [], [], []
    for d in map(Path, dirs):
        path = d / "coco.json"
        try:
            doc = json.loads(path.read_text())
            cats = {int(c["id"]): str(c["name"]) for c in doc["categories"]}
            frames = doc["images"]
            anns = doc["annotations"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DatasetError(f"{path}: not a COCO file of `feeding dataset export` ({e})") from None
        unknown = sorted(set(cats.values()) - set(names))
        if unknown:
            raise DatasetError(f"{path}: categories {unknown} are not classes of the detector ({', '.join(names)})")
        by_image = {}
        for a in anns:
            try:
                x, y, w, h = (float(v) for v in a["bbox"])
                by_image.setdefault(int(a["image_id"]), []).append(([x, y, x + w, y + h], names.index(cats[int(a["category_id"])])))
            except (ValueError, KeyError, TypeError) as e:
                raise DatasetError(f"{path}: annotation {a.get('id', '?')}: {e}") from None
        for im in frames:
            try:
                rgb = np.asarray(Image.open(d / im["file_name"]).convert("RGB"))
            except (OSError, KeyError) as e:
                raise DatasetError(f"{path}: frame {im.get('file_name', '?')}: {e}") from None
            small = np.clip(np.floor(downsample(rgb) + 0.5), 0, 255).astype(np.uint8)
            items = by_image.get(int(im["id"]), [])
            b = np.array([[v / 2 for v in box] for box, _ in items], np.float32).reshape(-1, 4)
            c = np.array([k for _, k in items], np.int64)
            images.append(small)
            gt.append((b, c))
            source.append(d.name)
    if not images:
        raise DatasetError(f"no frames in {', '.join(map(str, dirs))}")
    return {"images": np.stack(images), "gt": gt, "source": np.array(source)}


def model_from_onnx(path: Path, n_classes: int):
    """The torch detector holding an exported model's weights, each convolution found by
    its weight's shape (batch norm folded: the norm becomes the identity plus the bias)."""
    import onnx
    import torch
    from onnx import numpy_helper

    m = onnx.load(str(path))
    init = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    for node in m.graph.node:  # constants and aliases the exporter made of shared weights
        if node.op_type == "Constant":
            init[node.output[0]] = numpy_helper.to_array(node.attribute[0].t)
        elif node.op_type == "Identity" and node.input[0] in init:
            init[node.output[0]] = init[node.input[0]]
    by_shape = {}
    for node in m.graph.node:
        if node.op_type == "Conv":
            w = init[node.input[1]]
            b = init[node.input[2]] if len(node.input) > 2 else np.zeros(w.shape[0], np.float32)
            by_shape.setdefault(tuple(w.shape), (w, b))
    model = build_model(n_classes)
    mods = [mod for mod in model.modules()]
    with torch.no_grad():
        for k, mod in enumerate(mods):
            if not isinstance(mod, torch.nn.Conv2d):
                continue
            shape = tuple(mod.weight.shape)
            if shape not in by_shape:
                raise DatasetError(f"{path}: no convolution of shape {shape} (not this detector)")
            w, b = by_shape[shape]
            mod.weight.copy_(torch.from_numpy(w.copy()))
            bn = mods[k + 1] if k + 1 < len(mods) and isinstance(mods[k + 1], torch.nn.BatchNorm2d) else None
            if bn is not None:
                bn.weight.fill_(1.0)
                bn.bias.copy_(torch.from_numpy(b.copy()))
                bn.running_mean.zero_()
                bn.running_var.fill_(1.0 - bn.eps)
            else:
                mod.bias.copy_(torch.from_numpy(b.copy()))
    model.eval()
    return model


def split_by_source(d: dict, val_fraction: float, seed: int):
    names = sorted(set(d["source"]))
    order = sorted(names, key=lambda b: zlib.crc32(f"{seed}:{b}".encode()))
    n_val = max(1, round(len(names) * val_fraction)) if len(names) > 1 else 0
    val = set(order[:n_val])
    v = np.array([s in val for s in d["source"]])
    return ~v, v


def scores(onnx_path: Path, d: dict, mask, score_threshold: float) -> dict:
    """Precision and recall (box and class-aware) at IoU 0.5 on the masked frames, through
    the exported graph and the node's post-processing."""
    idx = np.flatnonzero(mask)
    plates = [(None, np.repeat(np.repeat(d["images"][i], 2, 0), 2, 1)) for i in idx]
    raw, _ = run_onnx(onnx_path, plates)
    n_tp = n_fp = n_gt = n_cls = 0
    for (boxes, sc, cls), i in zip(raw, idx):
        dets = postprocess(boxes, sc, cls, score_threshold)
        gb, gc = d["gt"][i]
        tp, cls_ok, _, ign = match(dets, gb * 2, gc, np.zeros((0, 4), np.float32))
        n_tp, n_cls, n_fp, n_gt = n_tp + int(tp.sum()), n_cls + int(cls_ok.sum()), n_fp + int((~tp & ~ign).sum()), n_gt + len(gb)
    r = lambda a, b: float(a / b) if b else float("nan")  # noqa: E731
    p, rc = r(n_tp, n_tp + n_fp), r(n_tp, n_gt)
    return {"frames": int(len(idx)), "boxes": n_gt, "precision": p, "recall": rc,
            "f1": 2 * p * rc / (p + rc) if p + rc > 0 else 0.0, "recall_class_aware": r(n_cls, n_gt),
            "precision_class_aware": r(n_cls, n_tp + n_fp)}


def train(a) -> dict:
    import torch

    common.set_threads(a.threads)
    torch.manual_seed(a.seed)
    t0 = time.monotonic()
    card = read_card(a.init)
    names = list(card["class_names"])
    threshold = float(card.get("metrics", {}).get("score_threshold", 0.3))
    model = model_from_onnx(a.init, len(names))
    check_onnx(model, a.init)  # the torch copy is the shipped model
    d = load_coco(a.coco, names)
    keep, held = split_by_source(d, a.val_fraction, a.seed)
    if keep.sum() < 4:
        raise DatasetError(f"only {int(keep.sum())} training frames: too few to fine-tune")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".val.onnx")
    before = scores(a.init, d, held, threshold) if held.any() else None
    for p in model.parameters():
        p.requires_grad_(False)
    trained = [model.lat3, model.lat4, model.lat5, model.tower, model.cls, model.box]
    params = [p for mod in trained for p in mod.parameters()]
    for p in params:
        p.requires_grad_(True)
    opt = torch.optim.Adam(params, lr=a.lr)
    anc = anchors()
    mean = torch.tensor(MEAN).view(1, 3, 1, 1)
    std = torch.tensor(STD).view(1, 3, 1, 1)
    rng = np.random.default_rng(a.seed)
    tr = np.flatnonzero(keep)

    def score_of(s):
        return (s["f1"] + 0.5 * s["recall_class_aware"]) if s else -1.0

    best = (score_of(before), -1, copy.deepcopy(model.state_dict()))
    history = []
    for epoch in range(a.epochs):
        model.eval()  # batch norm stays as folded: a few frames are no statistics
        order = rng.permutation(tr)
        total = 0.0
        for b in range(0, len(order), a.batch):
            idx = order[b:b + a.batch]
            imgs = d["images"][idx].copy()
            labs, dels = [], []
            for k, i in enumerate(idx):
                gb, gc = d["gt"][i]
                lr_, ud = bool(rng.random() < 0.5), bool(rng.random() < 0.5)
                if lr_:
                    imgs[k] = imgs[k][:, ::-1]
                if ud:
                    imgs[k] = imgs[k][::-1]
                gb2 = flip_targets(gb, lr_, ud)
                lab, de = assign(anc, gb2, np.zeros((0, 4), np.float32))
                labs.append(np.where(lab >= 0, gc[np.clip(lab, 0, None)] if len(gc) else 0, lab))
                dels.append(de)
            x = (torch.from_numpy(np.ascontiguousarray(imgs)).permute(0, 3, 1, 2).float() * SCALE - mean) / std
            labs_t, dels_t = torch.from_numpy(np.stack(labs)), torch.from_numpy(np.stack(dels))
            logits, deltas = model(x)
            valid = (labs_t >= -1).float()
            pos = labs_t >= 0
            n_pos = max(1.0, float(pos.sum()))
            loss = (focal_loss(logits.reshape(-1, logits.shape[-1]), labs_t.reshape(-1), valid.reshape(-1)) / n_pos
                    + torch.nn.functional.smooth_l1_loss(deltas[pos], dels_t[pos], beta=1 / 9, reduction="sum") / n_pos)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        entry = {"epoch": epoch, "loss": total / len(tr)}
        if held.any():
            export_onnx(model, tmp, quiet=True)
            s = scores(tmp, d, held, threshold)
            entry |= {k: s[k] for k in ("precision", "recall", "recall_class_aware")}
            if score_of(s) > best[0] + 1e-9:
                best = (score_of(s), epoch, copy.deepcopy(model.state_dict()))
        history.append(entry)
        log(f"epoch {epoch}: " + ", ".join(f"{k} {v:.3f}" for k, v in entry.items() if k != "epoch"))
    tmp.unlink(missing_ok=True)
    if held.any():
        model.load_state_dict(best[2])
    export_onnx(model, out)
    check_onnx(model, out)
    after = scores(out, d, held, threshold) if held.any() else None
    info = {"command": " ".join([".venv-train/bin/python", "training/detector_finetune.py"] + sys.argv[1:]),
            "init": str(a.init), "seed": a.seed, "epochs": a.epochs, "lr": a.lr, "date": common.today(),
            "git": common.git_rev(), "minutes": round((time.monotonic() - t0) / 60, 2),
            "train_frames": int(keep.sum()), "held_out_frames": int(held.sum()),
            "sources": len(set(d["source"])), "best_epoch": best[1] if held.any() else len(history) - 1,
            "score_threshold": threshold, "history": history,
            "comparison": {"held_out": {"before": before, "after": after}} if held.any() else None}
    common.write_json(out.with_suffix(".train.json"), info)
    write_card(out, card, info)
    if before and after:
        log(f"held out ({after['frames']} frames, {after['boxes']} boxes): recall {before['recall']:.3f} -> "
            f"{after['recall']:.3f}, class-aware recall {before['recall_class_aware']:.3f} -> "
            f"{after['recall_class_aware']:.3f}, precision {before['precision']:.3f} -> {after['precision']:.3f}")
    return info


def write_card(out: Path, init_card: dict, info: dict) -> Path:
    import yaml

    card = dict(init_card)
    card["model_file"] = out.name
    card["name"] = out.name[:-len(".onnx")]
    card["provenance"] = (f"fine-tuned from {info['init']} by `{info['command']}` (git {info['git']}, {info['date']}): "
                          f"{info['train_frames']} frames from {info['sources']} exported sessions' COCO files "
                          f"({info['held_out_frames']} held out), pyramid and head only, best epoch "
                          f"{info['best_epoch']}. Before that: {init_card.get('provenance', '?')}")
    card["finetune"] = {"held_out": info["comparison"]["held_out"] if info["comparison"] else None}
    path = out.with_name(out.name[:-len(".onnx")] + ".card.yaml")
    path.write_text("# Model card written by training/detector_finetune.py; do not edit by hand.\n"
                    + yaml.safe_dump(card, sort_keys=False, width=110))
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--init", type=Path, required=True, help="the detector ONNX to start from (its card beside it)")
    p.add_argument("--coco", nargs="+", required=True, help="`feeding dataset export` directories (coco.json, frames/)")
    p.add_argument("--val-fraction", type=float, default=0.2)
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    if not a.init.is_file():
        print(f"detector_finetune: {a.init}: no such model", file=sys.stderr)
        return 2
    try:
        train(a)
    except DatasetError as e:
        print(f"detector_finetune: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
