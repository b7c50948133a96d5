"""Evaluates the shipped models on held-out simulator plates and writes the report.

  .venv-train/bin/python training/evaluate.py

Reads models/spanet.onnx (+ card), the leave-out models out/spanet_fold<K>.onnx (one per
fold of training/common.py FOLDS; missing folds are reported as missing), models/
detector.onnx (+ card) and the test plates out/sim_data/test (seeds 200000.., never used
for training or model selection). Everything runs through ONNX Runtime with the cards'
settings, and the crops are training/crop.py's (= the Rust node's).

SPANet, as in the paper: the expected success of an action = its ground-truth success
rate for that food and environment (config/food_success_rates.yaml); per food, the
expected success of SPANet's proposed action (argmax of its 6 rates, given the true
environment), of the best action and of a random action (mean of the 6), for in-class
items (the shipped model; the food was in its training set, the plates were not) and
out-of-class items (the fold model that had that food held out). Also: SPANet on the
detector's boxes (crop from the detection matched to each item) and the axis end-point
error. Detector: precision / recall at IoU 0.5 with the node's post-processing.

Writes training/EVALUATION.md, training/evaluation.json, training/evaluation.png and
the ``metrics`` of models/spanet.card.yaml and models/detector.card.yaml.
"""

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from common import DATA, ENVS, FOLDS, MODELS, ROOT, TRAINING, DatasetError, log  # noqa: E402
from crop import Crop  # noqa: E402


def load_card(onnx_path: Path) -> dict:
    import yaml

    p = Path(onnx_path)
    cp = p.with_name(p.name[:-5] + ".card.yaml")
    if not cp.exists():
        raise DatasetError(f"{p}: no model card {cp}")
    return yaml.safe_load(cp.read_text())


class SpanetRunner:
    """A SPANet ONNX model with its card: crops -> 10-vectors."""

    def __init__(self, onnx_path: Path):
        self.path = Path(onnx_path)
        self.card = load_card(onnx_path)
        i = self.card["input"]
        self.size, self.margin, self.pad = int(i["size"]), float(i["crop_margin"]), list(i["pad_value"])
        self.scale, self.mean, self.std = float(i["scale"]), np.array(i["mean"], np.float32), np.array(i["std"], np.float32)
        self.sess = common.onnx_runtime_session(onnx_path)

    def crop(self, rgb, box):
        h, w = rgb.shape[:2]
        return Crop.new(box, w, h, self.size, self.margin)

    def run(self, crops_u8: np.ndarray, env_idx: np.ndarray, batch: int = 64) -> np.ndarray:
        out = []
        for k in range(0, len(crops_u8), batch):
            x = (crops_u8[k:k + batch].astype(np.float32) * self.scale - self.mean) / self.std
            x = np.ascontiguousarray(x.transpose(0, 3, 1, 2))
            e = np.eye(3, dtype=np.float32)[env_idx[k:k + batch]]
            out.append(self.sess.run(["output"], {"image": x, "env": e})[0])
        return np.concatenate(out) if out else np.zeros((0, 10), np.float32)


def items_of(plates):
    out = []
    for pi, (meta, _) in enumerate(plates):
        for it in meta["items"]:
            out.append((pi, it))
    return out


def spanet_predictions(runner: SpanetRunner, plates, items, boxes=None):
    """Predicted 10-vectors of the items (from their true boxes, or from ``boxes``)."""
    crops, envs = [], []
    for k, (pi, it) in enumerate(items):
        rgb = plates[pi][1]
        box = it["box"] if boxes is None else boxes[k]
        crops.append(runner.crop(rgb, box).sample_rgb(rgb, runner.pad))
        envs.append(ENVS.index(it["env"]))
    if not crops:
        return np.zeros((0, 10), np.float32)
    return runner.run(np.stack(crops), np.array(envs))


def per_food(items, pred, foods):
    """{food: {proposed, best, random, n}} and the totals, from predictions."""
    res = {}
    rates = np.array([it["rates"] for _, it in items], np.float32).reshape(-1, 6)
    names = np.array([it["food"] for _, it in items])
    for f in foods:
        m = names == f
        if m.any():
            chosen = rates[m][np.arange(m.sum()), pred[m, 4:].argmax(1)]
            res[f] = {"proposed": float(chosen.mean()), "best": float(rates[m].max(1).mean()),
                      "random": float(rates[m].mean(1).mean()), "n": int(m.sum())}
    return res


def total(res: dict) -> dict:
    n = sum(r["n"] for r in res.values())
    if n == 0:
        return {"proposed": math.nan, "best": math.nan, "random": math.nan, "n": 0}
    agg = {k: sum(r[k] * r["n"] for r in res.values()) / n for k in ("proposed", "best", "random")}
    agg["n"] = n
    agg["loss_vs_best_pp"] = 100 * (agg["best"] - agg["proposed"])
    agg["gain_vs_random_pp"] = 100 * (agg["proposed"] - agg["random"])
    return agg


def axis_error_px(runner, plates, items, pred):
    errs = []
    for k, (pi, it) in enumerate(items):
        rgb = plates[pi][1]
        c = runner.crop(rgb, it["box"])
        a = np.array(c.normalised_to_image(pred[k, 0], pred[k, 1]))
        b = np.array(c.normalised_to_image(pred[k, 2], pred[k, 3]))
        (u1, v1), (u2, v2) = it["axis"]
        t1, t2 = np.array([u1, v1]), np.array([u2, v2])
        e = min(np.linalg.norm(a - t1) + np.linalg.norm(b - t2), np.linalg.norm(a - t2) + np.linalg.norm(b - t1)) / 2
        errs.append((e, it["round"]))
    e = np.array([x for x, _ in errs])
    r = np.array([y for _, y in errs])
    return {"mean_end_point_error_px_elongated": float(e[~r].mean()) if (~r).any() else math.nan,
            "mean_end_point_error_px_round": float(e[r].mean()) if r.any() else math.nan}


def detector_boxes_for_items(det_path: Path, plates, items, score_threshold: float):
    """For each item, the box of the detection matched to it (IoU >= 0.5, as the node
    would report it: x1y1x2y2 rounded outward to whole pixels), or None."""
    import detector as D

    sess = common.onnx_runtime_session(det_path)
    card = load_card(det_path)
    mean = np.array(card["input"]["mean"], np.float32)
    std = np.array(card["input"]["std"], np.float32)
    scale = float(card["input"]["scale"])
    by_plate = {}
    for k, (pi, it) in enumerate(items):
        by_plate.setdefault(pi, []).append(k)
    out = [None] * len(items)
    for pi, ks in by_plate.items():
        meta, rgb = plates[pi]
        x = (D.downsample(rgb) * scale - mean) / std
        x = np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)
        b, s, c = sess.run(["boxes", "scores", "class_ids"], {"image": x})
        dets = D.postprocess(b, s, c, score_threshold)
        gb = np.array([[it["box"][0], it["box"][1], it["box"][0] + it["box"][2], it["box"][1] + it["box"][3]]
                       for it in (items[k][1] for k in ks)], np.float32)
        tp, _, which, _ = D.match(dets, gb, np.zeros(len(gb), np.int64), np.zeros((0, 4), np.float32))
        for d, j in zip(dets, which):
            if j >= 0:
                x1, y1, x2, y2 = d[0]
                x1, y1 = int(math.floor(max(x1, 0))), int(math.floor(max(y1, 0)))
                x2, y2 = int(math.ceil(x2)), int(math.ceil(y2))
                out[ks[j]] = [x1, y1, x2 - x1, y2 - y1]
    return out


def plot(path: Path, foods, inc: dict, ooc: dict):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(13, 4.8))
    xs = np.arange(len(foods))
    get = lambda d, f, k: d.get(f, {}).get(k, np.nan)  # noqa: E731
    w = 0.2
    ax.bar(xs - 1.5 * w, [get(inc, f, "best") for f in foods], w, label="best action", color="#4c72b0")
    ax.bar(xs - 0.5 * w, [get(inc, f, "proposed") for f in foods], w, label="SPANet, in-class", color="#55a868")
    ax.bar(xs + 0.5 * w, [get(ooc, f, "proposed") for f in foods], w, label="SPANet, out-of-class", color="#dd8452")
    ax.bar(xs + 1.5 * w, [get(inc, f, "random") for f in foods], w, label="random action", color="#999999")
    ax.set_xticks(xs)
    ax.set_xticklabels([f.replace("_", " ") for f in foods], rotation=40, ha="right")
    ax.set_ylabel("expected success")
    ax.set_ylim(0, 1)
    ax.set_title("Expected success of the proposed action on held-out simulated plates")
    ax.legend(ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.32), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fmt(x, pct=True):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{100 * x:.1f}" if pct else f"{x:.1f}"


def write_report(path: Path, ev: dict) -> None:
    s = ev["spanet"]
    d = ev["detector"]
    foods = ev["foods"]
    L = ["# Evaluation of the trained models", "",
         "Generated by `.venv-train/bin/python training/evaluate.py` on " + ev["date"] + " (git " + ev["git"] + "); "
         "do not edit by hand. Held-out simulator plates: `out/sim_data/test`, seeds "
         f"{ev['test_seeds'][0]}..{ev['test_seeds'][1] - 1} ({ev['test_plates']} plates, {s['in_class_total']['n']} "
         "items at least half visible), rendered at the bridge's home pose; no plate of these seeds was used for "
         "training or model selection.", "",
         "## SPANet", "",
         f"Model `{ev['spanet_model']}` ({s['size']}x{s['size']} crops). Expected success of an action = its "
         "ground-truth success rate for that food and environment (`config/food_success_rates.yaml`, the robot "
         "trials of the paper); the environment given to SPANet is the true one. *In-class*: the shipped model "
         "(every food in its training set, these plates not). *Out-of-class*: the leave-out model that had "
         "the food held out of training (folds: " + "; ".join(f"fold {k}: {', '.join(f)}" for k, f in
                                                               enumerate(FOLDS)) + ").", "",
         "| food | n | best | SPANet in-class | random | n (out) | SPANet out-of-class | fold |",
         "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for f in foods:
        a = s["in_class"].get(f, {})
        b = s["out_of_class"].get(f, {})
        L.append(f"| {f} | {a.get('n', 0)} | {fmt(a.get('best'))} | {fmt(a.get('proposed'))} | {fmt(a.get('random'))} "
                 f"| {b.get('n', 0)} | {fmt(b.get('proposed'))} | {b.get('fold', '-')} |")
    ti, to = s["in_class_total"], s["out_of_class_total"]
    L.append(f"| **all** | {ti['n']} | {fmt(ti['best'])} | **{fmt(ti['proposed'])}** | {fmt(ti['random'])} | "
             f"{to['n']} | **{fmt(to['proposed'])}** | |")
    L += ["", "(percent; best and random of the out-of-class items are the same foods' as in-class: "
          f"out-of-class best {fmt(to['best'])}, random {fmt(to['random'])}.)", "",
          f"- In-class: SPANet's action loses **{ti['loss_vs_best_pp']:.1f} pp** against the best action "
          f"(target <= 5 pp) and gains {ti['gain_vs_random_pp']:.1f} pp over a random action.",
          f"- Out-of-class: {to['loss_vs_best_pp']:.1f} pp below the best action, **{to['gain_vs_random_pp']:.1f} pp "
          f"above random** (target: clearly above random). Folds evaluated: {', '.join(map(str, s['folds_done'])) or 'none'}"
          + (f"; missing: {', '.join(map(str, s['folds_missing']))}" if s["folds_missing"] else "") + ".",
          f"- On the detector's boxes (the crop made from the detection matched to each item, as the node "
          f"does): {fmt(s['on_detector_boxes']['proposed'])} expected success over "
          f"{s['on_detector_boxes']['n']} detected items (the same items from their true boxes: "
          f"{fmt(s['on_detector_boxes']['proposed_true_boxes'])}).",
          f"- Skewering axis: mean end-point error {fmt(s['axis']['mean_end_point_error_px_elongated'], False)} px "
          f"for elongated items, {fmt(s['axis']['mean_end_point_error_px_round'], False)} px for round ones "
          "(whose axis is arbitrary), in 640x480 image pixels.",
          "", "By environment (in-class, percent):", "", "| environment | n | best | SPANet | random |",
          "|---|---:|---:|---:|---:|"]
    for e in ENVS:
        r = s["in_class_by_env"].get(e)
        if r:
            L.append(f"| {e} | {r['n']} | {fmt(r['best'])} | {fmt(r['proposed'])} | {fmt(r['random'])} |")
    L += ["", "![Expected success per food](evaluation.png)", "",
          "## Detector", "",
          f"Model `{ev['detector_model']}`, the node's pre- and post-processing (letterbox to 320x240, score "
          f"threshold {d['score_threshold']}, per-class NMS at IoU {d['nms_threshold']}, at most "
          f"{d['max_detections']} detections); a detection is correct when it overlaps an item's box (from the "
          "segmentation: the visible part) at IoU >= 0.5; detections on items that are mostly hidden under the "
          "forque mount (not in the ground truth) are not counted either way.", "",
          "| | value | target |", "|---|---:|---:|",
          f"| precision | {fmt(d['precision'])} | >= 90 |",
          f"| recall | {fmt(d['recall'])} | >= 95 |",
          f"| recall, leafy items on lettuce ({d['items_on_lettuce_leafy']} items) | {fmt(d['recall_on_lettuce_leafy'])} | >= 95 |",
          f"| recall, all items on lettuce ({d['items_on_lettuce_all']} items) | {fmt(d['recall_on_lettuce_all'])} | |",
          f"| precision, class also right | {fmt(d['precision_class_aware'])} | |",
          f"| recall, class also right | {fmt(d['recall_class_aware'])} | |",
          f"| run time per frame (onnxruntime, 1 thread, median; fastest tenth) | {d['ms_per_frame_1_thread_median']:.1f} ms; "
          f"{d['ms_per_frame_1_thread_p10']:.1f} ms | < ~15 ms |",
          "", f"The score threshold {d['score_threshold']} was chosen on the validation plates (best F1; "
          + ", ".join(f"{t}: P {fmt(v['precision'])} R {fmt(v['recall'])}" for t, v in d["threshold_choice"]["table"].items())
          + f"). At the node's current default 0.3 the test figures are P {fmt(d['at_score_threshold_0.3']['precision'])}, "
          f"R {fmt(d['at_score_threshold_0.3']['recall'])}, leafy-on-lettuce R "
          f"{fmt(d['at_score_threshold_0.3']['recall_on_lettuce_leafy'])}. The run time was measured while the "
          "machine's 2 cores were shared with other jobs.",
          "", "Recall per food (percent): " + ", ".join(f"{f} {fmt(r)}" for f, r in d["recall_per_food"].items()) + ".",
          ""]
    path.write_text("\n".join(L))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--test-dir", type=Path, default=DATA / "test")
    p.add_argument("--val-dir", type=Path, default=DATA / "val", help="where the detector's score threshold is chosen")
    p.add_argument("--spanet", type=Path, default=MODELS / "spanet.onnx")
    p.add_argument("--folds", type=Path, default=ROOT / "out", help="directory of spanet_fold<K>.onnx")
    p.add_argument("--detector", type=Path, default=MODELS / "detector.onnx")
    p.add_argument("--no-cards", dest="cards", action="store_false", help="do not update the cards' metrics")
    a = p.parse_args(argv)
    try:
        return run(a)
    except DatasetError as e:
        print(f"evaluate: {e}", file=sys.stderr)
        return 2


def run(a) -> int:
    import detector as D
    import spanet as S
    import yaml

    common.set_threads()
    foods = common.food_names()
    plates = common.load_split(a.test_dir)
    seeds = [m["seed"] for m, _ in plates]
    items = items_of(plates)
    log(f"{len(plates)} test plates, {len(items)} items")
    runner = SpanetRunner(a.spanet)
    pred = spanet_predictions(runner, plates, items)
    inc = per_food(items, pred, foods)
    by_env = {}
    for e in ENVS:
        sel = [k for k, (_, it) in enumerate(items) if it["env"] == e]
        by_env[e] = total(per_food([items[k] for k in sel], pred[sel], foods)) if sel else None
    # Out-of-class: each fold model on the foods it did not see.
    ooc, done, missing = {}, [], []
    for k, fold in enumerate(FOLDS):
        path = Path(a.folds) / f"spanet_fold{k}.onnx"
        if not path.exists():
            missing.append(k)
            continue
        fr = SpanetRunner(path)
        held = set(fr.card.get("held_out", fold))
        sel = [j for j, (_, it) in enumerate(items) if it["food"] in held]
        fp = spanet_predictions(fr, plates, [items[j] for j in sel])
        for f, r in per_food([items[j] for j in sel], fp, sorted(held)).items():
            ooc[f] = {**r, "fold": k}
        done.append(k)
    # SPANet on the detector's boxes.
    # The detector's score threshold is chosen on the validation plates (best F1), then
    # measured on the test plates.
    thr, thr_table = D.choose_threshold(a.detector, a.val_dir)
    log(f"detector: score threshold {thr} chosen on {a.val_dir} (F1 per threshold: "
        + ", ".join(f"{t}: {v['f1']:.3f}" for t, v in thr_table.items()) + ")")
    det = D.evaluate_onnx(a.detector, a.test_dir, score_threshold=thr)
    det["threshold_choice"] = {"on": os.path.relpath(a.val_dir, ROOT), "table": {str(t): v for t, v in thr_table.items()}}
    det_at_default = D.evaluate_onnx(a.detector, a.test_dir, score_threshold=0.3)
    det["at_score_threshold_0.3"] = {k: det_at_default[k] for k in ("precision", "recall", "recall_on_lettuce_leafy")}
    dboxes = detector_boxes_for_items(a.detector, plates, items, thr)
    sel = [k for k, b in enumerate(dboxes) if b is not None]
    dpred = spanet_predictions(runner, plates, [items[k] for k in sel], [dboxes[k] for k in sel])
    on_det = total(per_food([items[k] for k in sel], dpred, foods))
    on_det["proposed_true_boxes"] = total(per_food([items[k] for k in sel], pred[sel], foods))["proposed"]
    ev = {
        "date": common.today(), "git": common.git_rev(), "test_dir": os.path.relpath(a.test_dir, ROOT),
        "test_seeds": [min(seeds), max(seeds) + 1], "test_plates": len(plates), "foods": foods,
        "spanet_model": str(Path(a.spanet).name), "detector_model": str(Path(a.detector).name),
        "spanet": {"size": runner.size, "in_class": inc, "in_class_total": total(inc), "in_class_by_env": by_env,
                   "out_of_class": ooc, "out_of_class_total": total({f: r for f, r in ooc.items()}),
                   "folds_done": done, "folds_missing": missing, "on_detector_boxes": on_det,
                   "axis": axis_error_px(runner, plates, items, pred)},
        "detector": det,
    }
    ev = common.round_floats(ev, 5)
    common.write_json(TRAINING / "evaluation.json", ev)
    plot(TRAINING / "evaluation.png", foods, inc, ooc)
    write_report(TRAINING / "EVALUATION.md", ev)
    log("wrote training/EVALUATION.md, training/evaluation.json, training/evaluation.png")
    if a.cards:
        sm = spanet_metrics(ev)
        dm = detector_metrics(ev)
        for path, metrics in ((a.spanet, sm), (a.detector, dm)):
            cp = Path(path).with_name(Path(path).name[:-5] + ".card.yaml")
            text = cp.read_text()
            head = "".join(line + "\n" for line in text.splitlines() if line.startswith("#"))
            card = yaml.safe_load(text)
            card["metrics"] = common.round_floats(metrics)
            cp.write_text(head + common.yaml_dump(card))
            log(f"updated the metrics of {cp}")
    ti, to = ev["spanet"]["in_class_total"], ev["spanet"]["out_of_class_total"]
    print(json.dumps({"spanet_in_class": ti, "spanet_out_of_class": to, "detector_precision": det["precision"],
                      "detector_recall": det["recall"], "detector_recall_lettuce_leafy": det["recall_on_lettuce_leafy"]},
                     indent=1))
    return 0


def spanet_metrics(ev: dict) -> dict:
    s = ev["spanet"]
    ti, to = s["in_class_total"], s["out_of_class_total"]
    return {
        "source": "training/evaluation.json (training/evaluate.py)",
        "test_plates": ev["test_plates"], "test_seeds": ev["test_seeds"],
        "in_class": {"items": ti["n"], "expected_success": ti["proposed"], "best_action": ti["best"],
                     "random_action": ti["random"], "loss_vs_best_pp": ti["loss_vs_best_pp"]},
        "out_of_class": {"items": to["n"], "expected_success": to["proposed"], "best_action": to["best"],
                         "random_action": to["random"], "loss_vs_best_pp": to["loss_vs_best_pp"],
                         "folds": s["folds_done"]},
        "axis_end_point_error_px_elongated": s["axis"]["mean_end_point_error_px_elongated"],
    }


def detector_metrics(ev: dict) -> dict:
    d = ev["detector"]
    return {
        "source": "training/evaluation.json (training/evaluate.py)",
        "test_plates": ev["test_plates"], "test_seeds": ev["test_seeds"], "items": d["items"],
        "iou_threshold": d["iou_threshold"], "score_threshold": d["score_threshold"],
        "nms_threshold": d["nms_threshold"], "precision": d["precision"], "recall": d["recall"],
        "recall_on_lettuce_leafy": d["recall_on_lettuce_leafy"], "precision_class_aware": d["precision_class_aware"],
        "recall_class_aware": d["recall_class_aware"], "ms_per_frame_1_thread": d["ms_per_frame_1_thread_median"],
        "ms_per_frame_1_thread_p10": d["ms_per_frame_1_thread_p10"],
        "recommended_node_parameters": {"score_threshold": d["score_threshold"], "nms_threshold": d["nms_threshold"]},
        "at_score_threshold_0.3": d["at_score_threshold_0.3"],
    }


if __name__ == "__main__":
    sys.exit(main())
