"""The food detector, the project's own: a small RetinaNet-style single-stage detector
trained from scratch on simulator plates, its ONNX export and its model card.

Train (by hand, never in CI; ~35 min on this machine's 2 cores):
  .venv-train/bin/python training/detector.py train --out models/detector.onnx

The network: a 5-stage strided conv backbone with batch norm (strides 2..32), a feature
pyramid on strides 8 and 16 (top-down from stride 32), a head shared by both levels (one
3x3 conv, then 1x1 convs for class logits and box deltas), 9 anchors per location (3
sizes x 3 aspect ratios; 16..51 px across the two levels). Loss: focal loss (alpha 0.25,
gamma 2) on the class logits, smooth L1 on the box deltas of the positive anchors (IoU >=
0.5, plus the best anchor of every box); anchors on items that are mostly hidden (the
``ignore`` boxes of training/dataset.py) are neither positives nor negatives.

ONNX contract (nodes/detection, the card models/detector.card.yaml): input ``image``
float32 [1, 3, 240, 320] NCHW RGB, x = (pixel * scale - mean) / std after the node's
letterbox; outputs ``boxes`` [A, 4] (x1, y1, x2, y2 in input pixels, decoded in the
graph), ``scores`` [A] (max class probability), ``class_ids`` [A] int64. Score threshold
and per-class NMS are the node's (``postprocess`` here does the same for the evaluation).
"""

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from common import DATA, MODELS, ROOT, DatasetError, log  # noqa: E402

H, W = 240, 320
CLASS_NAMES = None  # filled from the simulator's food kinds (sorted), see class_names()
MEAN = [0.5, 0.5, 0.5]
STD = [0.25, 0.25, 0.25]
SCALE = 1.0 / 255.0
PAD_VALUE = 128
STRIDES = (8, 16)
BASE_SIZES = (16.0, 32.0)
SCALES = (1.0, 2 ** (1 / 3), 2 ** (2 / 3))
RATIOS = (0.5, 1.0, 2.0)  # height / width
DELTA_STD = (0.1, 0.1, 0.2, 0.2)
N_ANCHORS = len(SCALES) * len(RATIOS)


def class_names() -> list:
    return common.food_names()


def anchors(h: int = H, w: int = W) -> np.ndarray:
    """[A, 4] x1 y1 x2 y2 in input pixels, ordered level, row, column, anchor (as the head's
    outputs are flattened)."""
    out = []
    for stride, base in zip(STRIDES, BASE_SIZES):
        gh, gw = math.ceil(h / stride), math.ceil(w / stride)
        shapes = []
        for s in SCALES:
            for r in RATIOS:
                size = base * s
                aw, ah = size / math.sqrt(r), size * math.sqrt(r)
                shapes.append((aw, ah))
        ys, xs = np.meshgrid((np.arange(gh) + 0.5) * stride, (np.arange(gw) + 0.5) * stride, indexing="ij")
        for cy, cx in zip(ys.ravel(), xs.ravel()):
            for aw, ah in shapes:
                out.append([cx - aw / 2, cy - ah / 2, cx + aw / 2, cy + ah / 2])
    return np.asarray(out, np.float32)


def build_model(n_classes: int = 16, widths=(16, 32, 48, 96, 128), fpn: int = 64):
    import torch
    import torch.nn as nn
    import torch.nn.functional as F

    def cbr(i, o, s=1):
        return nn.Sequential(nn.Conv2d(i, o, 3, s, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    class Detector(nn.Module):
        def __init__(self):
            super().__init__()
            w1, w2, w3, w4, w5 = widths
            self.s1 = cbr(3, w1, 2)  # 1/2
            self.s2 = cbr(w1, w2, 2)  # 1/4
            self.s3 = nn.Sequential(cbr(w2, w3, 2), cbr(w3, w3))  # 1/8
            self.s4 = nn.Sequential(cbr(w3, w4, 2), cbr(w4, w4))  # 1/16
            self.s5 = nn.Sequential(cbr(w4, w5, 2), cbr(w5, w5))  # 1/32
            self.lat3 = nn.Conv2d(w3, fpn, 1)
            self.lat4 = nn.Conv2d(w4, fpn, 1)
            self.lat5 = nn.Conv2d(w5, fpn, 1)
            self.tower = cbr(fpn, fpn)
            self.cls = nn.Conv2d(fpn, N_ANCHORS * n_classes, 1)
            self.box = nn.Conv2d(fpn, N_ANCHORS * 4, 1)
            self.n_classes = n_classes
            nn.init.normal_(self.cls.weight, std=0.01)
            nn.init.constant_(self.cls.bias, -math.log((1 - 0.01) / 0.01))
            nn.init.normal_(self.box.weight, std=0.01)
            nn.init.zeros_(self.box.bias)
            self.register_buffer("anchors", torch.from_numpy(anchors()), persistent=False)
            self.export_mode = False

        def raw(self, x):
            """Class logits [N, A, K] and box deltas [N, A, 4]."""
            c3 = self.s3(self.s2(self.s1(x)))
            c4 = self.s4(c3)
            c5 = self.s5(c4)
            p5 = self.lat5(c5)
            p4 = self.lat4(c4) + F.interpolate(p5, size=c4.shape[-2:], mode="nearest")
            p3 = self.lat3(c3) + F.interpolate(p4, size=c3.shape[-2:], mode="nearest")
            logits, deltas = [], []
            n = x.shape[0]
            for p in (p3, p4):
                t = self.tower(p)
                logits.append(self.cls(t).permute(0, 2, 3, 1).reshape(n, -1, self.n_classes))
                deltas.append(self.box(t).permute(0, 2, 3, 1).reshape(n, -1, 4))
            return torch.cat(logits, 1), torch.cat(deltas, 1)

        def forward(self, x):
            logits, deltas = self.raw(x)
            if not self.export_mode:
                return logits, deltas
            boxes = decode(deltas[0], self.anchors)
            scores, class_ids = torch.sigmoid(logits[0]).max(1)
            return boxes, scores, class_ids

    return Detector()


def decode(deltas, anc):
    """Box deltas [A, 4] on anchors [A, 4] -> x1 y1 x2 y2 (torch)."""
    import torch

    aw = anc[:, 2] - anc[:, 0]
    ah = anc[:, 3] - anc[:, 1]
    ax = anc[:, 0] + 0.5 * aw
    ay = anc[:, 1] + 0.5 * ah
    clamp = math.log(1000.0 / 16)
    cx = ax + deltas[:, 0] * DELTA_STD[0] * aw
    cy = ay + deltas[:, 1] * DELTA_STD[1] * ah
    w = aw * torch.exp(torch.clamp(deltas[:, 2] * DELTA_STD[2], max=clamp))
    h = ah * torch.exp(torch.clamp(deltas[:, 3] * DELTA_STD[3], max=clamp))
    return torch.stack([cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h], 1)


def encode(boxes: np.ndarray, anc: np.ndarray) -> np.ndarray:
    aw = anc[:, 2] - anc[:, 0]
    ah = anc[:, 3] - anc[:, 1]
    ax = anc[:, 0] + 0.5 * aw
    ay = anc[:, 1] + 0.5 * ah
    bw = np.maximum(boxes[:, 2] - boxes[:, 0], 1e-3)
    bh = np.maximum(boxes[:, 3] - boxes[:, 1], 1e-3)
    bx = boxes[:, 0] + 0.5 * bw
    by = boxes[:, 1] + 0.5 * bh
    return np.stack([(bx - ax) / aw / DELTA_STD[0], (by - ay) / ah / DELTA_STD[1],
                     np.log(bw / aw) / DELTA_STD[2], np.log(bh / ah) / DELTA_STD[3]], 1).astype(np.float32)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of x1y1x2y2 boxes a [n, 4] x b [m, 4]."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), np.float32)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area = lambda r: np.prod(np.clip(r[:, 2:] - r[:, :2], 0, None), axis=1)  # noqa: E731
    return inter / np.maximum(area(a)[:, None] + area(b)[None, :] - inter, 1e-9)


def ioa_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection of a [n] with b [m] over the area of a."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), np.float32)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area = np.prod(np.clip(a[:, 2:] - a[:, :2], 0, None), axis=1)
    return inter / np.maximum(area[:, None], 1e-9)


def assign(anc: np.ndarray, gt: np.ndarray, ignore: np.ndarray):
    """Per anchor: label (-2 ignore, -1 background, k >= 0: index of its box) and deltas."""
    lab = np.full(len(anc), -1, np.int64)
    deltas = np.zeros((len(anc), 4), np.float32)
    if len(ignore):
        lab[ioa_matrix(anc, ignore).max(1) >= 0.5] = -2
    if len(gt) == 0:
        return lab, deltas
    iou = iou_matrix(anc, gt)
    best = iou.argmax(1)
    best_iou = iou.max(1)
    lab[(best_iou >= 0.4) & (best_iou < 0.5)] = -2
    pos = best_iou >= 0.5
    # Every box gets its best anchors (ties included), however low their IoU.
    for k in range(len(gt)):
        col = iou[:, k]
        top = np.flatnonzero(col >= col.max() - 1e-6)
        pos[top] = True
        best[top] = k
    lab[pos] = best[pos]
    deltas[pos] = encode(gt[best[pos]], anc[pos])
    return lab, deltas


# --- data -------------------------------------------------------------------------------------

def downsample(rgb: np.ndarray) -> np.ndarray:
    """640x480 -> 320x240 as the node's letterbox does it (bilinear at scale 0.5 = the mean
    of each 2x2 block), float32 0..255."""
    h, w = rgb.shape[:2]
    if (h, w) != (2 * H, 2 * W):
        raise DatasetError(f"image {w}x{h}: the detector data expect {2 * W}x{2 * H}")
    x = rgb.astype(np.float32)
    return 0.25 * (x[0::2, 0::2] + x[1::2, 0::2] + x[0::2, 1::2] + x[1::2, 1::2])


def plate_targets(meta: dict, names: list):
    """(boxes [n, 4] x1y1x2y2 in input px, classes [n], ignore [m, 4]) of a plate."""
    b, c = [], []
    for it in meta["items"]:
        x, y, w, h = it["box"]
        b.append([x / 2, y / 2, (x + w) / 2, (y + h) / 2])
        c.append(names.index(it["food"]))
    ig = [[x / 2, y / 2, (x + w) / 2, (y + h) / 2] for x, y, w, h in (i["box"] for i in meta["ignore"])]
    return (np.asarray(b, np.float32).reshape(-1, 4), np.asarray(c, np.int64),
            np.asarray(ig, np.float32).reshape(-1, 4))


def detector_set(directory: Path) -> dict:
    """Images (uint8 240x320) and targets of a split, cached under out/sim_data/cache."""
    directory = Path(directory)
    cache = DATA / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    n_files = len(list(directory.glob("plate_*.npz")))
    path = cache / f"det_{directory.name}_{n_files}.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    else:
        names = class_names()
        plates = common.load_split(directory)
        imgs = np.zeros((len(plates), H, W, 3), np.uint8)
        boxes, classes, ignores, seeds, envs, foods = [], [], [], [], [], []
        for k, (meta, rgb) in enumerate(plates):
            imgs[k] = np.clip(np.floor(downsample(rgb) + 0.5), 0, 255).astype(np.uint8)
            b, c, ig = plate_targets(meta, names)
            boxes.append(b)
            classes.append(c)
            ignores.append(ig)
            seeds.append(meta["seed"])
        counts = np.array([len(b) for b in boxes])
        icounts = np.array([len(i) for i in ignores])
        d = {"images": imgs, "boxes": np.concatenate(boxes), "classes": np.concatenate(classes),
             "counts": counts, "ignore": np.concatenate(ignores), "icounts": icounts, "seeds": np.array(seeds)}
        np.savez(path, **d)
    off = np.concatenate([[0], np.cumsum(d["counts"])])
    ioff = np.concatenate([[0], np.cumsum(d["icounts"])])
    d["gt"] = [(d["boxes"][off[i]:off[i + 1]], d["classes"][off[i]:off[i + 1]], d["ignore"][ioff[i]:ioff[i + 1]])
               for i in range(len(d["counts"]))]
    return d


def flip_targets(b: np.ndarray, lr: bool, ud: bool, w: int = W, h: int = H) -> np.ndarray:
    b = b.copy()
    if lr:
        b[:, [0, 2]] = w - b[:, [2, 0]]
    if ud:
        b[:, [1, 3]] = h - b[:, [3, 1]]
    return b


def window_targets(gb, gc, ig, x0, y0, w, h, keep: float = 0.6):
    """Boxes in a window of the input: shifted and clipped; a box with less than ``keep`` of
    its area left in the window becomes an ignore box."""
    off = np.array([x0, y0, x0, y0], np.float32)
    lim = np.array([w, h, w, h], np.float32)
    b = np.clip(gb - off, 0, lim)
    area = lambda r: np.clip(r[:, 2] - r[:, 0], 0, None) * np.clip(r[:, 3] - r[:, 1], 0, None)  # noqa: E731
    frac = area(b) / np.maximum(area(gb), 1e-6)
    ok = frac >= keep
    gone = (frac > 0) & ~ok
    ig2 = np.clip(ig - off, 0, lim)
    ig2 = ig2[area(ig2) > 0]
    return b[ok], gc[ok], np.concatenate([ig2, b[gone]]).reshape(-1, 4).astype(np.float32)


def focal_loss(logits, target_cls, valid, alpha: float = 0.25, gamma: float = 2.0):
    """Sum of the sigmoid focal loss over the valid anchors and all classes."""
    import torch
    import torch.nn.functional as F

    t = torch.zeros_like(logits)
    pos = target_cls >= 0
    t[pos, target_cls[pos]] = 1.0
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, t, reduction="none")
    pt = p * t + (1 - p) * (1 - t)
    a = alpha * t + (1 - alpha) * (1 - t)
    loss = a * (1 - pt) ** gamma * ce
    return (loss * valid[:, None]).sum()


# --- post-processing and evaluation as the node does it ------------------------------------

def postprocess(boxes, scores, class_ids, score_threshold=0.3, nms_threshold=0.5, max_detections=50,
                image_scale=2.0, image_w=640, image_h=480):
    """nodes/detection/src/postprocess.rs for a 640x480 image letterboxed to 320x240
    (scale 0.5, no padding): detections [(x1, y1, x2, y2) image px, score, class]."""
    keep = np.flatnonzero(np.isfinite(scores) & (scores >= score_threshold))
    cands = []
    for i in keep:
        b = boxes[i]
        if not np.all(np.isfinite(b)):
            continue
        x1, y1 = min(b[0], b[2]) * image_scale, min(b[1], b[3]) * image_scale
        x2, y2 = max(b[0], b[2]) * image_scale, max(b[1], b[3]) * image_scale
        bb = [min(max(x1, 0), image_w), min(max(y1, 0), image_h), min(max(x2, 0), image_w), min(max(y2, 0), image_h)]
        if bb[2] - bb[0] >= 1 and bb[3] - bb[1] >= 1:
            cands.append((np.array(bb, np.float32), float(scores[i]), int(class_ids[i])))
    cands.sort(key=lambda d: -d[1])
    kept = []
    for d in cands:
        if len(kept) >= max_detections:
            break
        if all(k[2] != d[2] or iou_matrix(k[0][None], d[0][None])[0, 0] <= nms_threshold for k in kept):
            kept.append(d)
    return kept


def match(dets, gt_boxes, gt_classes, ignore, iou_threshold=0.5):
    """Greedy matching, best score first. Returns (tp flags per detection, class-correct
    flags, matched gt index or -1, ignored flags)."""
    n = len(dets)
    tp = np.zeros(n, bool)
    cls_ok = np.zeros(n, bool)
    ign = np.zeros(n, bool)
    which = np.full(n, -1)
    used = np.zeros(len(gt_boxes), bool)
    if n == 0:
        return tp, cls_ok, which, ign
    db = np.stack([d[0] for d in dets])
    iou = iou_matrix(db, gt_boxes)
    for i in range(n):
        if len(gt_boxes):
            cand = np.where(used, -1.0, iou[i])
            j = int(cand.argmax())
            if cand[j] >= iou_threshold:
                used[j] = True
                tp[i] = True
                which[i] = j
                cls_ok[i] = dets[i][2] == gt_classes[j]
                continue
        if len(ignore) and ioa_matrix(db[i:i + 1], ignore).max() >= 0.5:
            ign[i] = True
    return tp, cls_ok, which, ign


def run_onnx(onnx_path: Path, plates) -> tuple:
    """Raw outputs of the exported detector on each plate (the node's letterbox and
    normalisation) and the run time per frame (onnxruntime, 1 thread)."""
    sess = common.onnx_runtime_session(onnx_path, threads=1)
    raw, times = [], []
    for meta, rgb in plates:
        x = (downsample(rgb) * SCALE - np.array(MEAN, np.float32)) / np.array(STD, np.float32)
        x = np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)
        t0 = time.perf_counter()
        raw.append(sess.run(["boxes", "scores", "class_ids"], {"image": x}))
        times.append(time.perf_counter() - t0)
    return raw, np.array(times[3:] if len(times) > 6 else times) * 1000


def score_outputs(raw, plates, score_threshold=0.3, nms_threshold=0.5, max_detections=50) -> dict:
    """Precision and recall at IoU 0.5 (image pixels, the node's post-processing), overall,
    per food and for the items on lettuce."""
    names = class_names()
    leafy = set(common.food_groups()["leafy"])
    n_tp = n_fp = n_gt = n_cls = 0
    per_food = {f: [0, 0] for f in names}  # found, total
    stack_leafy = [0, 0]
    stack_all = [0, 0]
    for (boxes, scores, cls), (meta, _) in zip(raw, plates):
        dets = postprocess(boxes, scores, cls, score_threshold, nms_threshold, max_detections)
        gb = np.array([[b[0], b[1], b[0] + b[2], b[1] + b[3]] for b in (i["box"] for i in meta["items"])],
                      np.float32).reshape(-1, 4)
        gc = np.array([names.index(i["food"]) for i in meta["items"]], np.int64)
        ig = np.array([[b[0], b[1], b[0] + b[2], b[1] + b[3]] for b in (i["box"] for i in meta["ignore"])],
                      np.float32).reshape(-1, 4)
        tp, cls_ok, which, ign = match(dets, gb, gc, ig)
        n_tp += int(tp.sum())
        n_cls += int(cls_ok.sum())
        n_fp += int((~tp & ~ign).sum())
        n_gt += len(gb)
        found = np.zeros(len(gb), bool)
        found[which[which >= 0]] = True
        for j, it in enumerate(meta["items"]):
            per_food[it["food"]][0] += int(found[j])
            per_food[it["food"]][1] += 1
            if it["env"] == "stack":
                stack_all[0] += int(found[j])
                stack_all[1] += 1
                if it["food"] in leafy:
                    stack_leafy[0] += int(found[j])
                    stack_leafy[1] += 1
    ratio = lambda a, b: float(a / b) if b else float("nan")  # noqa: E731
    p, r = ratio(n_tp, n_tp + n_fp), ratio(n_tp, n_gt)
    return {
        "plates": len(plates), "items": n_gt, "detections_counted": n_tp + n_fp,
        "precision": p, "recall": r, "f1": 2 * p * r / (p + r) if p + r > 0 else 0.0,
        "precision_class_aware": ratio(n_cls, n_tp + n_fp), "recall_class_aware": ratio(n_cls, n_gt),
        "recall_on_lettuce_leafy": ratio(*stack_leafy), "items_on_lettuce_leafy": stack_leafy[1],
        "recall_on_lettuce_all": ratio(*stack_all), "items_on_lettuce_all": stack_all[1],
        "recall_per_food": {f: ratio(a, b) for f, (a, b) in per_food.items()},
        "score_threshold": score_threshold, "nms_threshold": nms_threshold, "max_detections": max_detections,
        "iou_threshold": 0.5,
    }


def evaluate_onnx(onnx_path: Path, directory: Path, score_threshold=0.3, nms_threshold=0.5,
                  max_detections=50, limit: int | None = None) -> dict:
    """``score_outputs`` of the exported model on the plates of ``directory``, with the
    median run time per frame."""
    plates = common.load_split(directory, limit=limit)
    raw, times = run_onnx(onnx_path, plates)
    res = score_outputs(raw, plates, score_threshold, nms_threshold, max_detections)
    res["ms_per_frame_1_thread_median"] = float(np.median(times)) if len(times) else float("nan")
    # The fastest tenth: what the model costs when the shared cores are free.
    res["ms_per_frame_1_thread_p10"] = float(np.percentile(times, 10)) if len(times) else float("nan")
    return res


def choose_threshold(onnx_path: Path, directory: Path, nms_threshold=0.5,
                     candidates=(0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7)) -> tuple:
    """The score threshold with the best F1 on ``directory`` (the validation plates)."""
    plates = common.load_split(directory)
    raw, _ = run_onnx(onnx_path, plates)
    table = {t: score_outputs(raw, plates, t, nms_threshold) for t in candidates}
    best = max(candidates, key=lambda t: (table[t]["f1"], -abs(t - 0.3)))
    return best, {t: {k: table[t][k] for k in ("precision", "recall", "f1")} for t in candidates}


# --- training -----------------------------------------------------------------------------------

def train(args) -> int:
    import torch

    common.set_threads(args.threads)
    torch.manual_seed(args.seed)
    t_data = time.monotonic()
    names = class_names()
    tr = detector_set(args.train_dir)
    t_start = time.monotonic()  # the budget counts training only
    log(f"data ready in {t_start - t_data:.0f} s")
    n = len(tr["images"])
    model = build_model(len(names))
    prev = None
    if args.init:
        ck = torch.load(str(args.init), map_location="cpu", weights_only=True)
        model.load_state_dict(ck["state_dict"] if "state_dict" in ck else ck)
        info_path = Path(args.init_info) if args.init_info else None
        prev = json.loads(info_path.read_text()) if info_path and info_path.exists() else {"command": str(args.init)}
        log(f"continuing from {args.init} ({prev.get('training_minutes', '?')} min, {prev.get('epochs_run', '?')} epochs)")
    n_params = sum(p.numel() for p in model.parameters())
    anc = anchors()
    anc_crop = anchors(*args.crop)
    log(f"detector: {n_params} parameters, {len(anc)} anchors, {n} training plates "
        f"({int(tr['counts'].sum())} boxes), classes {len(names)}")
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    rng = np.random.default_rng(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    steps_per_epoch = n // args.batch
    planned = args.epochs
    step = 0
    budget = args.max_minutes * 60
    mean = torch.tensor(MEAN).view(1, 3, 1, 1)
    std = torch.tensor(STD).view(1, 3, 1, 1)
    history = []
    best, best_state, best_epoch = -1.0, None, -1
    epoch_time = None
    tmp_onnx = Path(args.out).with_suffix(".val.onnx")
    for epoch in range(args.epochs):
        if epoch >= planned:
            break
        if epoch_time is not None and time.monotonic() - t_start + epoch_time > budget:
            log(f"stopping before epoch {epoch}: the next epoch would pass the {args.max_minutes} min budget")
            break
        t0 = time.monotonic()
        model.train()
        order = rng.permutation(n)
        run = [0.0, 0.0]
        for b in range(steps_per_epoch):
            idx = order[b * args.batch:(b + 1) * args.batch]
            # One random window of the batch (the plate fills the middle of the view; the
            # window still shows table, rim and forque often enough to learn them as
            # background), cheaper than the whole frame.
            ch, cw = args.crop
            y0, x0 = int(rng.integers(0, H - ch + 1)), int(rng.integers(0, W - cw + 1))
            imgs = tr["images"][idx, y0:y0 + ch, x0:x0 + cw].copy()
            labs, dels = [], []
            for k, i in enumerate(idx):
                gb, gc, ig = tr["gt"][i]
                gb, gc, ig = window_targets(gb, gc, ig, x0, y0, cw, ch)
                lr_, ud = bool(rng.random() < 0.5), bool(rng.random() < 0.5)
                if lr_:
                    imgs[k] = imgs[k][:, ::-1]
                if ud:
                    imgs[k] = imgs[k][::-1]
                gb2, ig2 = flip_targets(gb, lr_, ud, cw, ch), flip_targets(ig, lr_, ud, cw, ch)
                lab, de = assign(anc_crop, gb2, ig2)
                labs.append(np.where(lab >= 0, gc[np.clip(lab, 0, None)] if len(gc) else 0, lab))
                dels.append(de)
            x = torch.from_numpy(imgs).permute(0, 3, 1, 2).float() * SCALE
            x = common.lab_augment(x, args.aug_p, gen)
            x = (x - mean) / std
            labs_t = torch.from_numpy(np.stack(labs))
            dels_t = torch.from_numpy(np.stack(dels))
            logits, deltas = model(x)
            valid = (labs_t >= -1).float()
            pos = labs_t >= 0
            n_pos = max(1.0, float(pos.sum()))
            l_cls = focal_loss(logits.reshape(-1, logits.shape[-1]), labs_t.reshape(-1), valid.reshape(-1)) / n_pos
            l_box = torch.nn.functional.smooth_l1_loss(deltas[pos], dels_t[pos], beta=1 / 9, reduction="sum") / n_pos
            loss = l_cls + l_box
            total = planned * steps_per_epoch
            warm = max(1, int(0.03 * total))
            frac = min(1.0, max(0.0, (step - warm) / max(1, total - warm)))
            lr = args.lr * (step + 1) / warm if step < warm else args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
            for g_ in opt.param_groups:
                g_["lr"] = lr
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            step += 1
            run[0] += float(l_cls)
            run[1] += float(l_box)
        epoch_time = time.monotonic() - t0
        if epoch == 0:
            fit = int((budget - (time.monotonic() - t_start)) // (epoch_time * 1.08)) + 1
            if fit < planned:
                log(f"the {args.max_minutes} min budget fits {fit} of {planned} epochs: schedule shortened")
                planned = max(2, fit)
        # Validation: P/R through the exported graph, as the node runs it.
        export_onnx(model, tmp_onnx, quiet=True)
        vr = evaluate_onnx(tmp_onnx, args.val_dir, limit=args.val_plates)
        f1 = 2 * vr["precision"] * vr["recall"] / max(1e-9, vr["precision"] + vr["recall"])
        history.append({"epoch": epoch, "cls_loss": run[0] / steps_per_epoch, "box_loss": run[1] / steps_per_epoch,
                        "val_precision": vr["precision"], "val_recall": vr["recall"], "val_f1": f1,
                        "val_recall_class_aware": vr["recall_class_aware"], "seconds": epoch_time})
        log(f"epoch {epoch}: focal {run[0] / steps_per_epoch:.4f} box {run[1] / steps_per_epoch:.4f} | val P "
            f"{vr['precision']:.3f} R {vr['recall']:.3f} (class-aware R {vr['recall_class_aware']:.3f}) "
            f"[{epoch_time:.0f} s, {vr['ms_per_frame_1_thread_median']:.1f} ms/frame]")
        score = f1 + 0.5 * vr["recall_class_aware"]
        score = score if math.isfinite(score) else 0.0
        if score > best:
            best, best_state, best_epoch = score, copy.deepcopy(model.state_dict()), epoch
    if tmp_onnx.exists():
        tmp_onnx.unlink()
    model.load_state_dict(best_state)
    train_s = time.monotonic() - t_start
    log(f"best epoch {best_epoch}; {train_s / 60:.1f} min")
    out = Path(args.out)
    torch.save({"state_dict": model.state_dict(), "history": history}, checkpoint_path(out))
    export_onnx(model, out)
    check_onnx(model, out)
    info = {"command": " ".join([".venv-train/bin/python", "training/detector.py"] + sys.argv[1:]),
            "seed": args.seed, "threads": args.threads, "date": common.today(), "git": common.git_rev(),
            "training_minutes": round(train_s / 60, 1), "epochs_run": len(history), "best_epoch": best_epoch,
            "train_plates": n, "train_boxes": int(tr["counts"].sum()), "parameters": int(n_params),
            "anchors": int(len(anc)), "history": history,
            "train_seeds": [int(tr["seeds"].min()), int(tr["seeds"].max())]}
    if prev is not None:
        info["previous"] = {k: prev.get(k) for k in ("command", "training_minutes", "epochs_run", "best_epoch", "date")}
    common.write_json(out.with_suffix(".train.json"), info)
    write_card(out, info, metrics=None)
    return 0


def checkpoint_path(onnx_path: Path) -> Path:
    """The torch checkpoint of a run: out/<name>.pt (kept out of models/, which holds what
    the nodes load)."""
    (ROOT / "out").mkdir(exist_ok=True)
    return ROOT / "out" / (Path(onnx_path).stem + ".pt")


AGNOSTIC_NMS_IOU = 0.5
AGNOSTIC_NMS_MIN_SCORE = 0.05
AGNOSTIC_NMS_MAX = 100


def add_agnostic_nms(m, iou: float = AGNOSTIC_NMS_IOU, min_score: float = AGNOSTIC_NMS_MIN_SCORE,
                     max_boxes: int = AGNOSTIC_NMS_MAX):
    """Adds a class-agnostic NMS inside the graph: anchors it suppresses get score 0; the
    outputs keep their names and shapes ([A, 4], [A], [A]). The node's NMS is per class, so
    without this two boxes of different classes on one item (a single-stage detector's
    neighbouring anchors often disagree on similar foods) both survive."""
    from onnx import helper, numpy_helper

    g = m.graph
    for node in g.node:
        node.output[:] = [("scores_raw" if o == "scores" else o) for o in node.output]
    consts = {
        "nms_max": np.array([max_boxes], np.int64), "nms_iou": np.array([iou], np.float32),
        "nms_min": np.array([min_score], np.float32), "ax0": np.array([0], np.int64),
        "ax01": np.array([0, 1], np.int64), "col2": np.array([2], np.int64), "one_f": np.array(1.0, np.float32),
    }
    for k, v in consts.items():
        g.initializer.append(numpy_helper.from_array(v, k))
    g.node.extend([
        helper.make_node("Unsqueeze", ["boxes", "ax0"], ["nms_boxes"]),
        helper.make_node("Unsqueeze", ["scores_raw", "ax01"], ["nms_scores"]),
        helper.make_node("NonMaxSuppression", ["nms_boxes", "nms_scores", "nms_max", "nms_iou", "nms_min"],
                         ["nms_sel"], center_point_box=0),
        helper.make_node("Gather", ["nms_sel", "col2"], ["nms_idx2"], axis=1),
        helper.make_node("Flatten", ["nms_idx2"], ["nms_idx_f"], axis=0),  # [1, K]
        helper.make_node("Squeeze", ["nms_idx_f", "ax0"], ["nms_idx"]),  # [K]
        helper.make_node("Shape", ["nms_idx"], ["nms_k"]),
        helper.make_node("Expand", ["one_f", "nms_k"], ["nms_ones"]),
        helper.make_node("Mul", ["scores_raw", "one_f"], ["nms_zero_like"]),
        helper.make_node("Sub", ["nms_zero_like", "nms_zero_like"], ["nms_zeros"]),
        helper.make_node("ScatterElements", ["nms_zeros", "nms_idx", "nms_ones"], ["nms_mask"], axis=0),
        helper.make_node("Mul", ["scores_raw", "nms_mask"], ["scores"]),
    ])
    return m


def export_onnx(model, path: Path, opset: int = 17, quiet: bool = False, agnostic_nms: bool = True) -> None:
    import onnx
    import torch

    model.eval()
    model.export_mode = True
    path = Path(path)
    tmp = path.with_suffix(".tmp.onnx")
    try:
        torch.onnx.export(model, (torch.zeros(1, 3, H, W),), str(tmp), input_names=["image"],
                          output_names=["boxes", "scores", "class_ids"], opset_version=opset, dynamo=False,
                          do_constant_folding=True)
    finally:
        model.export_mode = False
    m = onnx.load(str(tmp))
    if agnostic_nms:
        m = add_agnostic_nms(m)
    onnx.checker.check_model(m, full_check=True)
    m.producer_name = "feeding training/detector.py"
    onnx.save(m, str(path))
    tmp.unlink()
    if not quiet:
        log(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


def check_onnx(model, path: Path, tol: float = 1e-3) -> float:
    import torch

    sess = common.onnx_runtime_session(path)
    x = torch.randn(1, 3, H, W, generator=torch.Generator().manual_seed(2))
    model.eval()
    model.export_mode = True
    try:
        with torch.no_grad():
            b, s, c = model(x)
    finally:
        model.export_mode = False
    rb, rs, rc = sess.run(["boxes", "scores", "class_ids"], {"image": x.numpy()})
    if rc.dtype != np.int64 or rb.shape != (len(anchors()), 4):
        raise RuntimeError(f"{path}: outputs are {rb.shape} {rc.dtype}, expected [A, 4] and int64")
    ts = s.numpy()
    kept = rs > 0
    # Kept anchors have torch's score; the in-graph NMS sets the others to 0 (when the
    # graph has one), and every suppressed anchor above its score floor overlaps a kept one.
    worst = max(float(np.abs(rb - b.numpy()).max()) / 100.0, float(np.abs(rs[kept] - ts[kept]).max(initial=0.0)))
    with torch.no_grad():
        probs = torch.sigmoid(model.raw(x)[0][0]).numpy()
    # Class ids agree up to ties of the class probabilities.
    if not np.all(probs[np.arange(len(rc)), rc] >= probs.max(1) - 1e-5):
        worst = max(worst, 1.0)
    sup = np.flatnonzero(~kept & (ts >= AGNOSTIC_NMS_MIN_SCORE))
    if len(sup) and kept.sum() < AGNOSTIC_NMS_MAX:
        ov = iou_matrix(rb[sup], rb[kept]).max(1) if kept.any() else np.zeros(len(sup))
        if not np.all(ov > AGNOSTIC_NMS_IOU - 1e-4):
            worst = max(worst, 1.0)
    if worst >= tol:
        raise RuntimeError(f"{path}: onnxruntime differs from torch ({worst:.2e})")
    log(f"{path}: onnxruntime == torch ({int(kept.sum())} anchors kept by the in-graph NMS, "
        f"max abs diff {worst:.1e})")
    return worst


def write_card(onnx_path: Path, info: dict, metrics: dict | None) -> Path:
    import yaml

    p = Path(onnx_path)
    card_path = p.with_name(p.name[:-len(".onnx")] + ".card.yaml")
    old = yaml.safe_load(card_path.read_text()) if card_path.exists() else {}
    old = old or {}
    a = len(anchors())
    before = ""
    if info.get("previous"):
        pv = info["previous"]
        before = (f"first trained by `{pv['command']}` ({pv.get('training_minutes')} min, {pv.get('epochs_run')} "
                  f"epochs), then ")
    card = {
        "name": "detector",
        "provenance": (before + f"trained by `{info['command']}` (seed {info['seed']}, git {info['git']}, {info['date']}), "
                       f"{info['training_minutes']} min with {info.get('threads', 2)} torch thread(s) on this machine's 2 "
                       f"shared CPU cores, {info['epochs_run']} epochs "
                       f"(best {info['best_epoch']} on validation P/R); data: {info['train_plates']} simulated "
                       f"plates ({info['train_boxes']} boxes; training/dataset.py, MuJoCo bridge renders, seeds "
                       f"{info['train_seeds'][0]}..{info['train_seeds'][1]}, camera jitter), trained from scratch, no pretrained weights."),
        "description": (f"RetinaNet-style single-stage detector (training/detector.py): strided conv backbone "
                        f"with batch norm, feature pyramid on strides 8 and 16, shared head, {N_ANCHORS} anchors "
                        f"per location ({a} in all), focal loss; {info['parameters']} parameters. Boxes are "
                        f"decoded in the graph; scores = max class probability, set to 0 for the anchors that a "
                        f"class-agnostic NMS inside the graph suppresses (IoU {AGNOSTIC_NMS_IOU}, score floor "
                        f"{AGNOSTIC_NMS_MIN_SCORE}, at most {AGNOSTIC_NMS_MAX} kept): the node's NMS is per class, "
                        f"and neighbouring anchors on one item often disagree on similar foods. Score threshold and per-class NMS "
                        f"are the node's parameters (config/detection.yaml); metrics.score_threshold and "
                        f"metrics.nms_threshold are the values evaluated (the threshold chosen on validation "
                        f"plates)."),
        "model_file": p.name,
        "input": {"name": "image", "dtype": "float32", "layout": "NCHW", "shape": [1, 3, H, W], "color_order": "RGB",
                  "resize": "letterbox", "pad_value": PAD_VALUE, "scale": SCALE, "mean": MEAN, "std": STD},
        "outputs": {"boxes": {"name": "boxes", "shape": [a, 4],
                              "meaning": "x1, y1, x2, y2 in input (letterboxed) pixels, float32"},
                    "scores": {"name": "scores", "shape": [a], "meaning": "max class probability in [0, 1], float32; 0 where the class-agnostic NMS inside the graph "
                                          "suppressed the anchor"},
                    "class_ids": {"name": "class_ids", "shape": [a], "meaning": "index into class_names, int64"}},
        "class_names": class_names(),
        "metrics": common.round_floats(metrics if metrics is not None else old.get("metrics", {})),
    }
    card_path.write_text("# Model card of models/detector.onnx. Read by feeding-detection (nodes/detection).\n"
                         "# Written by training/detector.py and training/evaluate.py; do not edit by hand.\n"
                         + common.yaml_dump(card))
    log(f"wrote {card_path}")
    return card_path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--train-dir", type=Path, default=DATA / "train")
    t.add_argument("--val-dir", type=Path, default=DATA / "val")
    t.add_argument("--val-plates", type=int, default=100, help="validation plates per epoch")
    t.add_argument("--epochs", type=int, default=40)
    t.add_argument("--batch", type=int, default=8)
    t.add_argument("--crop", type=int, nargs=2, default=[192, 256], metavar=("H", "W"),
                   help="training window of the 240x320 input (multiples of 32)")
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--aug-p", type=float, default=0.5, help="probability of the lab's colour augmentation")
    t.add_argument("--max-minutes", type=float, default=35.0)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2,
                   help="torch threads (2 = the cores; 1 is faster while another job keeps a core busy)")
    t.add_argument("--out", type=Path, default=MODELS / "detector.onnx")
    t.add_argument("--init", type=Path, help="continue from this checkpoint (a .pt of an earlier run)")
    t.add_argument("--init-info", type=Path, help="that run's .train.json (for the provenance)")
    e = sub.add_parser("eval", help="precision/recall of an exported model on a split")
    e.add_argument("model", type=Path)
    e.add_argument("--dir", type=Path, default=DATA / "test")
    e.add_argument("--score-threshold", type=float, default=0.3)
    e.add_argument("--nms-threshold", type=float, default=0.5)
    c = sub.add_parser("card", help="rewrite <model>.card.yaml from <model>.train.json (keeps its metrics)")
    c.add_argument("model", type=Path)
    a = p.parse_args(argv)
    try:
        if a.cmd == "train":
            return train(a)
        import json

        if a.cmd == "card":
            write_card(a.model, json.loads(a.model.with_suffix(".train.json").read_text()), None)
            return 0

        print(json.dumps(evaluate_onnx(a.model, a.dir, a.score_threshold, a.nms_threshold), indent=1))
        return 0
    except DatasetError as e:
        print(f"detector: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
