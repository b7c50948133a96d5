"""SPANet from the robot's own trials (issue 26): fine-tunes a shipped SPANet on the
records `feeding dataset export` writes (``attempts.jsonl`` and ``crops/``: the crop of the
chosen item exactly as feeding-spanet fed it to the model, the environment, the action
performed and its outcome, with the person's verdict where there was one).

Two ways to learn, as the issue asks:

- ``--targets outcome`` (the robot's own case): each attempt says only whether the one
  action performed worked. The loss is binary cross-entropy on that action's output alone;
  the other five rates and the two end points are held near the starting model's (a
  small anchor), since nothing was learnt about them.
- ``--targets vectors`` (the paper's way): attempts are grouped by (label, environment)
  and each group's success rate per action, from its labelled trials, is the target of
  every crop in the group, on the actions the group has trials of (a person can correct
  the labels in the exported COCO JSON first).

The start is a shipped ONNX model (its card gives the input contract). Its convolutions
come with batch norm folded in, so the conv base is loaded as it is and kept fixed; by
default only the last linear layer is fine-tuned (``--train-layers head`` adds the fully
convolutional head: with a few hundred attempts it learns them by heart). Records are
split by bag: ``--val-fraction`` of the bags (or the bags of ``--val``) are held out; the
epoch with the best held-out figure is kept (none: the starting weights; the figure is the
performed action's log loss, or with vectors the squared error against the training groups'
vectors, ``--stop-on``), and the run
reports, on them, the starting and the fine-tuned model's Brier score and log loss of the
performed action's predicted rate against its outcome. Each run writes the ONNX, its card
(data, seed, metrics, the comparison) and ``<out>.train.json``.

    .venv-train/bin/python training/finetune.py --init models/spanet_out_of_class.onnx \\
        --records out/loop/dataset_* --targets outcome --out out/loop/spanet_finetuned.onnx
"""

import argparse
import copy
import json
import math
import sys
import time
import zlib
from pathlib import Path

import numpy as np

import common
from common import DatasetError, log
from spanet import (ACTIONS, ENV_ORDER, OUTPUT_LAYOUT, build_model, card_path_of, check_onnx, env_onehot,
                    export_onnx, normalise, predict)

# FoodItem's environment constants (msgs/msg/FoodItem.msg) -> SPANet's env one-hot index.
ENV_INDEX = {1: 0, 2: 1, 3: 2}


def over_box(boxes, box) -> int | None:
    """Which of ``boxes`` (COCO [x, y, w, h]) is the item at ``box``: the one that overlaps
    it most, if by IoU at least 0.5 (a corrected box may have moved a little); None if none."""
    from detector import iou_matrix

    def xyxy(r):
        b = np.asarray(r, np.float64).reshape(-1, 4)
        return np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], 1)

    if len(boxes) == 0:
        return None
    m = iou_matrix(xyxy(box), xyxy(boxes))[0]
    k = int(np.argmax(m))
    return k if m[k] >= 0.5 else None


def coco_boxes(d: Path) -> dict:
    """The export's ``coco.json`` as image id -> [(box [x, y, w, h], category name)]: where
    a person corrects the labels (in a labelling tool, or by hand) for the detector and for
    the paper's per-food vectors alike. {} when the directory has no COCO file."""
    path = d / "coco.json"
    if not path.is_file():
        return {}
    out: dict = {}
    try:
        doc = json.loads(path.read_text())
        cats = {int(c["id"]): str(c["name"]) for c in doc["categories"]}
        for a in doc["annotations"]:
            box = [float(v) for v in a["bbox"]]
            if len(box) != 4:
                raise ValueError(f"annotation {a.get('id', '?')}: bbox of {len(box)} numbers")
            out.setdefault(int(a["image_id"]), []).append((box, cats[int(a["category_id"])]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise DatasetError(f"{path}: not a COCO file of `feeding dataset export` ({e})") from None
    return out


def coco_label(boxes: dict, image_id, box) -> str | None:
    """The COCO label of an attempt's item: the annotation of its frame that overlaps its
    box most (IoU at least 0.5: a corrected box may have moved a little); None if none."""
    try:
        anns = boxes.get(int(image_id), [])
        b = [float(v) for v in box]
    except (ValueError, TypeError):
        return None
    k = over_box([a[0] for a in anns], b) if len(b) == 4 else None
    return anns[k][1] if k is not None else None


def load_records(dirs) -> dict:
    """Every record of the export directories: crops (uint8 [N, S, S, 3]), env index,
    action index, success, label, bag, decided_by. Records of an UNKNOWN environment
    (SPANet has no input for it) are counted and left out, never silently.

    A record's label is its item's label in the directory's ``coco.json`` (the annotation
    of the attempt's frame over the item's box), so the labels a person corrected there
    are the ones the per-food vectors group by; the detector's label in ``attempts.jsonl``
    where the COCO file has no such annotation. How many labels the COCO file changed is
    logged and returned (``relabelled``)."""
    from PIL import Image

    images, env, action, success, label, bag, decided = [], [], [], [], [], [], []
    skipped = relabelled = 0
    for d in map(Path, dirs):
        path = d / "attempts.jsonl"
        if not path.is_file():
            raise DatasetError(f"{d}: no attempts.jsonl (not a `feeding dataset export` directory)")
        boxes = coco_boxes(d)
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
                env_code, act, ok, crop = int(r["environment_code"]), int(r["action_code"]), r["success"], r["crop"]
            except (ValueError, KeyError, TypeError) as e:
                raise DatasetError(f"{path}:{n}: not an attempt record ({e})") from None
            if not 0 <= act < len(ACTIONS) or not isinstance(ok, bool):
                raise DatasetError(f"{path}:{n}: action_code {act} or success {ok!r} out of range")
            if env_code not in ENV_INDEX:
                skipped += 1
                continue
            try:
                img = np.asarray(Image.open(d / crop).convert("RGB"))
            except (OSError, ValueError) as e:
                raise DatasetError(f"{path}:{n}: crop {crop}: {e}") from None
            images.append(img)
            env.append(ENV_INDEX[env_code])
            action.append(act)
            success.append(1.0 if ok else 0.0)
            detected = str(r.get("label", ""))
            corrected = coco_label(boxes, r.get("coco_image_id"), r.get("box")) if boxes else None
            relabelled += corrected is not None and corrected != detected
            label.append(corrected if corrected is not None else detected)
            bag.append(Path(str(r.get("bag") or d)).name)
            decided.append(str(r.get("decided_by", "force check")))
    if not images:
        raise DatasetError(f"no usable attempt records in {', '.join(map(str, dirs))}"
                           + (f" ({skipped} with an unknown environment)" if skipped else ""))
    sizes = {im.shape for im in images}
    if len(sizes) != 1:
        raise DatasetError(f"crops of different sizes {sorted(sizes)}: export with one model")
    if skipped:
        log(f"left out {skipped} records whose environment is UNKNOWN (SPANet has no input for it)")
    if relabelled:
        log(f"{relabelled} of {len(images)} records take a corrected label from coco.json")
    return {"images": np.stack(images), "env": np.array(env), "action": np.array(action),
            "success": np.array(success, np.float32), "label": np.array(label), "bag": np.array(bag),
            "decided_by": np.array(decided), "skipped_unknown_env": skipped, "relabelled": relabelled}


def subset(d: dict, mask) -> dict:
    return {k: (v[mask] if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def read_card(onnx_path: Path) -> dict:
    import yaml

    p = card_path_of(onnx_path)
    if not p.is_file():
        raise DatasetError(f"{onnx_path}: no model card {p.name} beside it (its input contract)")
    return yaml.safe_load(p.read_text())


def model_from_onnx(path: Path):
    """The torch SPANet holding an exported model's weights (batch norm folded into each
    convolution: the norm becomes the identity plus the conv's bias), and its card."""
    import onnx
    import torch
    from onnx import numpy_helper

    card = read_card(path)
    m = onnx.load(str(path))
    init = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    convs = [n for n in m.graph.node if n.op_type == "Conv"]
    model = build_model()
    pairs = []
    for seq in (model.base, model.head):
        mods = list(seq)
        pairs += [(c, b) for c, b in zip(mods, mods[1:]) if isinstance(c, torch.nn.Conv2d)]
    if len(convs) != len(pairs):
        raise DatasetError(f"{path}: {len(convs)} convolutions, the SPANet here has {len(pairs)}")
    with torch.no_grad():
        for node, (conv, bn) in zip(convs, pairs):
            w, b = init[node.input[1]], init[node.input[2]]
            if tuple(w.shape) != tuple(conv.weight.shape):
                raise DatasetError(f"{path}: conv weight {w.shape}, expected {tuple(conv.weight.shape)}")
            conv.weight.copy_(torch.from_numpy(w.copy()))
            bn.weight.fill_(1.0)
            bn.bias.copy_(torch.from_numpy(b.copy()))
            bn.running_mean.zero_()
            bn.running_var.fill_(1.0 - bn.eps)
        model.linear.weight.copy_(torch.from_numpy(init["linear.weight"].copy()))
        model.linear.bias.copy_(torch.from_numpy(init["linear.bias"].copy()))
    model.eval()
    return model, card


def calibrated(p0: np.ndarray, trials: np.ndarray, successes: float) -> np.ndarray:
    """``p0`` shifted by one constant in log-odds so that, over the actions performed
    (``trials`` of each), it expects as many successes as there were: the starting model's
    ranking of the actions kept, its level set by the group's own trials (a model that
    never saw a food is often sure of it: 0.98 for VS90 on carrot at the rim, true 0.4)."""
    logit = np.log(np.clip(p0, 1e-4, 1 - 1e-4) / np.clip(1 - p0, 1e-4, 1))
    if trials.sum() == 0:
        return p0
    target = min(max(successes, 0.5), trials.sum() - 0.5)  # a finite shift when all or none worked
    lo, hi = -12.0, 12.0
    for _ in range(60):
        mid = (lo + hi) / 2
        if (trials / (1 + np.exp(-(logit + mid)))).sum() < target:
            lo = mid
        else:
            hi = mid
    return 1 / (1 + np.exp(-(logit + (lo + hi) / 2)))


def group_vectors(d: dict, prior=None, prior_trials: float = 0.0, calibrate: bool = False,
                  known=(), known_trials: float = 0.0):
    """The paper's targets: per (label, environment), the success rate of each action over
    its trials, and which actions have any.

    With ``prior`` (the starting model's rates per crop) and ``prior_trials`` k > 0, each
    rate is (k * p0 + successes) / (k + trials), p0 the starting model's mean rate over the
    group's crops: a Beta prior worth k trials centred on what the model believed. Every
    action then has a target (an untried one keeps the model's belief), and two lucky
    tries do not make an action certain. With ``calibrate``, p0 is first moved to the
    group's level of success (``calibrated``), so the prior says which action the starting
    model ranks first without its confidence.

    Groups of a food in ``known`` (foods the starting model was trained on) take a prior
    worth ``known_trials`` trials instead, not calibrated: a few exploration trials of a
    food it knew should not overwrite what it learnt from many (the paper had ten per
    action and environment)."""
    n = len(d["action"])
    target = np.zeros((n, len(ACTIONS)), np.float32)
    seen = np.zeros((n, len(ACTIONS)), bool)
    keys = list(zip(d["label"], d["env"]))
    shrink = prior is not None and prior_trials > 0
    for key in set(keys):
        idx = np.array([k == key for k in keys])
        is_known = prior is not None and known_trials > 0 and str(key[0]) in known
        k_trials = known_trials if is_known else prior_trials
        if shrink or is_known:
            p0s = prior[idx].mean(0)
            if calibrate and not is_known:
                trials = np.array([(idx & (d["action"] == a)).sum() for a in range(len(ACTIONS))], float)
                p0s = calibrated(p0s, trials, float(d["success"][idx].sum()))
        for a in range(len(ACTIONS)):
            m = idx & (d["action"] == a)
            if shrink or is_known:
                p0 = float(p0s[a])
                target[idx, a] = (k_trials * p0 + d["success"][m].sum()) / (k_trials + m.sum())
                seen[idx, a] = True
            elif m.any():
                target[idx, a] = d["success"][m].mean()
                seen[idx, a] = True
    return target, seen


def held_out_targets(tr: dict, target: np.ndarray, seen: np.ndarray, va: dict):
    """The training groups' vectors for the held-out attempts: each takes its (label,
    environment) group's target and mask; a group the training trials lack has none."""
    by_key = {}
    for i, key in enumerate(zip(tr["label"], tr["env"])):
        by_key.setdefault(key, i)
    t = np.zeros((len(va["action"]), len(ACTIONS)), np.float32)
    m = np.zeros((len(va["action"]), len(ACTIONS)), bool)
    for j, key in enumerate(zip(va["label"], va["env"])):
        if key in by_key:
            t[j], m[j] = target[by_key[key]], seen[by_key[key]]
    return t, m


def scores(pred: np.ndarray, d: dict) -> dict:
    """How well the performed action's predicted rate matches its outcome."""
    p = np.clip(pred[np.arange(len(d["action"])), 4 + d["action"]], 1e-4, 1 - 1e-4)
    y = d["success"]
    return {"attempts": int(len(y)), "success": float(y.mean()),
            "mean_predicted": float(p.mean()),
            "brier": float(((p - y) ** 2).mean()),
            "log_loss": float(-(y * np.log(p) + (1 - y) * np.log(1 - p)).mean())}


def split_by_bag(d: dict, val_fraction: float, seed: int):
    """A deterministic split of whole bags (a plate's attempts stay together)."""
    bags = sorted(set(d["bag"]))
    if len(bags) < 2 or val_fraction <= 0:
        return np.ones(len(d["bag"]), bool), np.zeros(len(d["bag"]), bool)
    order = sorted(bags, key=lambda b: zlib.crc32(f"{seed}:{b}".encode()))
    n_val = max(1, round(len(bags) * val_fraction))
    val = set(order[:n_val])
    v = np.array([b in val for b in d["bag"]])
    return ~v, v


def train(a) -> dict:
    import torch

    common.set_threads(a.threads)
    torch.manual_seed(a.seed)
    t0 = time.monotonic()
    model, card = model_from_onnx(a.init)
    size = int(card["input"]["size"])
    mean, std = card["input"]["mean"], card["input"]["std"]
    check_onnx(model, a.init, size)  # the torch copy is the shipped model
    d = load_records(a.records)
    if d["images"].shape[1] != size:
        raise DatasetError(f"crops are {d['images'].shape[1]} px, {a.init} takes {size}: export with that model")
    if a.val:
        v = load_records(a.val)
        tr, va = d, v
    else:
        keep, held = split_by_bag(d, a.val_fraction, a.seed)
        tr, va = subset(d, keep), subset(d, held)
    if len(tr["action"]) < 8:
        raise DatasetError(f"only {len(tr['action'])} training attempts: too few to fine-tune")
    before_tr = predict(model, tr["images"], tr["env"], mean, std)
    before_va = predict(model, va["images"], va["env"], mean, std) if len(va["action"]) else None
    for p in model.parameters():
        p.requires_grad_(False)
    trained = [model.linear] if a.train_layers == "linear" else [model.head, model.linear]
    for mod in trained:
        for p in mod.parameters():
            p.requires_grad_(True)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=a.lr)
    anchor = torch.from_numpy(before_tr)
    n = len(tr["action"])
    x_all = normalise(tr["images"], mean, std)
    e_all = env_onehot(tr["env"])
    act = torch.as_tensor(tr["action"])
    y = torch.as_tensor(tr["success"])
    if a.targets == "vectors":
        known = {f.strip() for f in a.known_foods.split(",") if f.strip()}
        vt_np, vs_np = group_vectors(tr, before_tr[:, 4:], a.prior_trials, a.calibrate_prior, known,
                                     a.known_prior_trials)
        vt, vs = torch.from_numpy(vt_np), torch.from_numpy(vs_np)
    stop_on = a.stop_on if a.stop_on != "auto" else a.targets
    if stop_on == "vectors" and a.targets != "vectors":
        raise DatasetError("--stop-on vectors needs --targets vectors")
    # Held-out bags pick the epoch, unless there are none or they are only scored.
    early_stop = bool(len(va["action"])) and stop_on != "none"
    if stop_on == "vectors" and len(va["action"]):
        va_t, va_m = held_out_targets(tr, vt_np, vs_np, va)
        va_t, va_m = torch.from_numpy(va_t), torch.from_numpy(va_m)
    # The image features do not change (the base is fixed): computed once.
    with torch.no_grad():
        feats = model.image_features(x_all)
        if len(va["action"]):
            va_h = torch.cat([model.image_features(normalise(va["images"], mean, std)),
                              env_onehot(va["env"])], 1)
    va_act, va_y = torch.as_tensor(va["action"]), torch.as_tensor(va["success"])

    def val_loss():
        """The early stop's figure on the held-out attempts: the log loss of the performed
        action's outcome, or (``--stop-on vectors``) the squared error against the vectors
        their (label, environment) groups have in the training trials: whether the fit
        carries to crops it did not see, without one outcome's noise per attempt."""
        with torch.no_grad():
            f = torch.flatten(model.head(va_h[:, :, None, None]), 1)
            rates = torch.sigmoid(model.linear(f))[:, 4:]
            if stop_on == "vectors":
                return float(((rates - va_t) ** 2 * va_m).sum() / va_m.sum().clamp(min=1))
            r = rates[torch.arange(len(va_act)), va_act].clamp(1e-5, 1 - 1e-5)
            return float(torch.nn.functional.binary_cross_entropy(r, va_y))

    best = (val_loss() if early_stop else math.inf, -1, copy.deepcopy(model.state_dict()))
    val_history = []
    rng = np.random.default_rng(a.seed)
    history = []
    for epoch in range(a.epochs):
        order = rng.permutation(n)
        total = 0.0
        for b in range(0, n, a.batch):
            idx = torch.as_tensor(order[b:b + a.batch])
            h = torch.cat([feats[idx], e_all[idx]], 1)
            f = torch.flatten(model.head(h[:, :, None, None]), 1)
            out = torch.sigmoid(model.linear(f))
            rates = out[:, 4:]
            keep = anchor[idx, 4:]
            if a.targets == "outcome":
                rows = torch.arange(len(idx))
                performed = rates[rows, act[idx]].clamp(1e-5, 1 - 1e-5)
                fit = torch.nn.functional.binary_cross_entropy(performed, y[idx])
                free = torch.ones_like(rates, dtype=torch.bool)
                free[rows, act[idx]] = False
            else:
                m = vs[idx]
                if a.vector_loss == "bce":
                    # Each rate against its group's: a soft-target cross-entropy, whose
                    # pull does not fade near 0 and 1 where these foods' rates sit.
                    err = torch.nn.functional.binary_cross_entropy(rates.clamp(1e-5, 1 - 1e-5), vt[idx],
                                                                   reduction="none")
                else:
                    err = (rates - vt[idx]) ** 2
                fit = (err * m).sum() / m.sum().clamp(min=1)
                free = ~m
            keep_rates = ((rates - keep) ** 2 * free).sum() / free.sum().clamp(min=1)
            keep_points = ((out[:, :4] - anchor[idx, :4]) ** 2).mean()
            loss = fit + a.anchor * (keep_rates + keep_points)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        history.append(total / n)
        if early_stop:
            v = val_loss()
            val_history.append(v)
            if v < best[0] - 1e-6:
                best = (v, epoch, copy.deepcopy(model.state_dict()))
            elif epoch - best[1] >= a.patience:
                log(f"early stop after epoch {epoch}: held-out {stop_on} figure best at epoch {best[1]} ({best[0]:.4f})")
                break
    if early_stop:
        # The epoch with the best held-out figure (-1: none beat the starting model).
        model.load_state_dict(best[2])
    model.eval()
    after_va = predict(model, va["images"], va["env"], mean, std) if len(va["action"]) else None
    after_tr = predict(model, tr["images"], tr["env"], mean, std)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(model, out, size)
    check_onnx(model, out, size)
    comparison = {
        "train": {"before": scores(before_tr, tr), "after": scores(after_tr, tr)},
        "held_out": ({"before": scores(before_va, va), "after": scores(after_va, va)}
                     if after_va is not None else None),
    }
    info = {
        "command": " ".join([".venv-train/bin/python", "training/finetune.py"] + sys.argv[1:]),
        "init": str(a.init), "targets": a.targets, "seed": a.seed, "epochs": a.epochs, "lr": a.lr,
        "anchor": a.anchor, "stop_on": stop_on, "vector_loss": a.vector_loss, "prior_trials": a.prior_trials, "calibrate_prior": a.calibrate_prior,
        "known_foods": a.known_foods, "known_prior_trials": a.known_prior_trials, "date": common.today(), "git": common.git_rev(),
        "minutes": round((time.monotonic() - t0) / 60, 2),
        "train_attempts": int(n), "train_bags": len(set(tr["bag"])),
        "held_out_attempts": int(len(va["action"])), "held_out_bags": len(set(va["bag"])),
        "decided_by_person": int((d["decided_by"] == "person").sum()),
        "skipped_unknown_env": int(d["skipped_unknown_env"]),
        "relabelled_from_coco": int(d["relabelled"]),
        "train_layers": a.train_layers,
        "best_epoch": best[1] if early_stop else len(history) - 1,
        "loss_history": [round(v, 5) for v in history], "val_history": [round(v, 5) for v in val_history],
        "comparison": comparison,
    }
    common.write_json(out.with_suffix(".train.json"), info)
    write_card(out, card, info)
    for part, c in comparison.items():
        if c:
            log(f"{part}: Brier {c['before']['brier']:.4f} -> {c['after']['brier']:.4f}, log loss "
                f"{c['before']['log_loss']:.4f} -> {c['after']['log_loss']:.4f} over {c['after']['attempts']} attempts")
    return info


def write_card(out: Path, init_card: dict, info: dict) -> Path:
    card = dict(init_card)
    card["model_file"] = out.name
    card["provenance"] = (
        f"fine-tuned by `{info['command']}` (seed {info['seed']}, git {info['git']}, {info['date']}) from "
        f"{info['init']} on {info['train_attempts']} of the robot's attempts from {info['train_bags']} "
        f"recorded sessions (`feeding dataset export`; targets: {info['targets']}; "
        f"{info['decided_by_person']} outcomes decided by the person), {info['epochs']} epochs, "
        f"{info['minutes']} min; only its {info['train_layers']} layer(s) trained, the rest as in "
        f"{Path(info['init']).name}; "
        + (f"all {info['best_epoch'] + 1} epochs kept (no early stop)" if info["stop_on"] == "none"
           else f"best held-out epoch {info['best_epoch']} ({info['stop_on']})")
        + ". Its "
        f"start: {init_card.get('provenance', '?')}")
    card["outputs"] = {"rates": {"name": "output", "layout": OUTPUT_LAYOUT}, **{
        k: v for k, v in init_card.get("outputs", {}).items() if k != "rates"}}
    card["env_input"] = {"name": "env", "order": ENV_ORDER}
    card["metrics"] = common.round_floats({"fine_tune": info["comparison"]})
    p = card_path_of(out)
    p.write_text(f"# Model card of {out.name} (written by training/finetune.py; do not edit by hand).\n"
                 + common.yaml_dump(card))
    log(f"wrote {p}")
    return p


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--init", type=Path, required=True, help="the SPANet ONNX to start from (its card beside it)")
    p.add_argument("--records", nargs="+", required=True, help="`feeding dataset export` directories")
    p.add_argument("--val", nargs="*", default=None, help="held-out export directories (default: a split by bag)")
    p.add_argument("--val-fraction", type=float, default=0.2, help="bags held out when --val is not given")
    p.add_argument("--targets", choices=["outcome", "vectors"], default="outcome")
    p.add_argument("--prior-trials", type=float, default=0.0,
                   help="vectors: the starting model's rates count as this many trials of each action "
                        "in each (label, environment) (0: the trials alone, untried actions anchored)")
    p.add_argument("--calibrate-prior", action="store_true",
                   help="vectors: the prior keeps the starting model's ranking of the actions at the level of "
                        "success of each group's trials (one shift in log-odds per group)")
    p.add_argument("--known-foods", default="",
                   help="with --targets vectors: labels of foods the starting model was trained on (comma list)")
    p.add_argument("--known-prior-trials", type=float, default=0.0,
                   help="their groups' prior worth this many trials of the starting model's rates (0: as the rest)")
    p.add_argument("--epochs", type=int, default=200)
    p.add_argument("--patience", type=int, default=8, help="epochs without a better held-out figure")
    p.add_argument("--stop-on", choices=["auto", "outcome", "vectors", "none"], default="auto",
                   help="the early stop's held-out figure: the performed action's log loss (outcome) or the "
                        "squared error against the training groups' vectors (vectors); auto: as --targets; "
                        "none: all --epochs, the held-out bags only scored")
    p.add_argument("--vector-loss", choices=["mse", "bce"], default="mse",
                   help="with --targets vectors: squared error or soft-target cross-entropy per rate")
    p.add_argument("--train-layers", choices=["linear", "head"], default="linear",
                   help="what is fine-tuned: the last linear layer (default: a few hundred attempts "
                        "cannot fit more without learning them by heart) or the whole head")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--anchor", type=float, default=0.5,
                   help="weight that holds what the trials say nothing about near the starting model")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    if not a.init.is_file():
        print(f"finetune: {a.init}: no such model", file=sys.stderr)
        return 2
    try:
        train(a)
    except DatasetError as e:
        print(f"finetune: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
