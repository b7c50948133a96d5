"""SPANet, the project's own: the network, its training on simulator crops, ONNX export and
the model card.

Train (by hand, never in CI; ~25 min on this machine's 2 cores):
  .venv-train/bin/python training/spanet.py train --size 144 --out models/spanet.onnx
Leave-out models for the evaluation (one per fold of training/common.py FOLDS):
  .venv-train/bin/python training/spanet.py train --size 144 --hold-out fold:0 --out out/spanet_fold0.onnx

The network (Feng et al. 2019, Sec. IV): an AlexNet-style convolution base with batch norm
(11x11/4, 5x5, 3x3, 3x3, two max pools) turns the RGB crop into a feature vector (the last map
pooled to 3x3, so the vector keeps where things are in the crop); the environment one-hot
[ISOLATED, WALL, STACK] is concatenated to it; three fully convolutional layers (1x1 convs
on the vector, the FC layers of a fully convolutional net) and one linear layer give 10
outputs through a sigmoid: [p1x, p1y, p2x, p2y, VS0, VS90, TV0, TV90, TA0, TA90] (axis end
points normalised to the crop, x across, y down; then the six success rates). 7 conv layers,
about 1.1 M parameters. ``features`` is the vector that feeds the linear layer (for a
LinUCB bandit). Loss: smooth L1 against the ground-truth 10-vector (the end points in
either order, as an axis has no direction); early stopping on a validation split.

ONNX contract (nodes/spanet loads it): inputs ``image`` float32 [N, 3, S, S] (NCHW RGB,
x = (pixel * scale - mean[c]) / std[c]) and ``env`` float32 [N, 3]; outputs ``output``
float32 [N, 10] (after the sigmoid) and ``features`` float32 [N, F]; N dynamic.
"""

import argparse
import copy
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from common import ACTIONS, DATA, ENVS, MODELS, ROOT, DatasetError, log  # noqa: E402

OUTPUT_LAYOUT = ["p1x", "p1y", "p2x", "p2y"] + ACTIONS
ENV_ORDER = ["ISOLATED", "WALL", "STACK"]
MARGIN = 0.1
PAD = [0, 0, 0]
SCALE = 1.0 / 255.0


def _torch():
    import torch

    return torch


def build_model(width: int = 1, **kw):
    """The SPANet module (imports torch lazily so the helpers stay importable)."""
    torch = _torch()
    nn = torch.nn

    class SPANet(nn.Module):
        def __init__(self, c1=48, c2=128, c3=192, c4=128, grid=3, fc1=320, fc2=256, features=128,
                     n_env=3, n_out=10):
            super().__init__()

            def conv(i, o, k, s=1):
                return [nn.Conv2d(i, o, k, s, k // 2, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)]

            self.base = nn.Sequential(
                *conv(3, c1, 11, 4), nn.MaxPool2d(3, 2, 1),
                *conv(c1, c2, 5), nn.MaxPool2d(3, 2, 1),
                *conv(c2, c3, 3),
                *conv(c3, c4, 3),
                # S / 16 (a multiple of 3 for S = 144 or 288) average-pooled to 3x3.
                nn.AdaptiveAvgPool2d(grid),
            )
            self.n_env = n_env
            self.n_image = c4 * grid * grid

            def fconv(i, o):
                return [nn.Conv2d(i, o, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)]

            self.head = nn.Sequential(*fconv(self.n_image + n_env, fc1), *fconv(fc1, fc2), *fconv(fc2, features))
            self.linear = nn.Linear(features, n_out)
            self.n_features = features

        def image_features(self, image):
            return torch.flatten(self.base(image), 1)

        def head_input(self, image, env):
            """The image feature vector with the env one-hot appended (what the head sees)."""
            return torch.cat([self.image_features(image), env], 1)

        def forward(self, image, env):
            h = self.head_input(image, env)
            f = torch.flatten(self.head(h[:, :, None, None]), 1)
            return torch.sigmoid(self.linear(f)), f

    return SPANet(**kw)


def count_params(model) -> int:
    return int(sum(p.numel() for p in model.parameters()))


def env_onehot(idx):
    torch = _torch()
    return torch.nn.functional.one_hot(torch.as_tensor(idx, dtype=torch.long), 3).float()


def spanet_loss(pred, target, rate_weight: float = 2.0, beta: float = 0.05):
    """Smooth L1 over the 10-vector; the two end points may come in either order."""
    torch = _torch()
    F = torch.nn.functional
    p, t = pred[:, :4], target[:, :4]
    t_swap = torch.cat([t[:, 2:4], t[:, 0:2]], 1)
    lp = torch.minimum(F.smooth_l1_loss(p, t, reduction="none", beta=beta).mean(1),
                       F.smooth_l1_loss(p, t_swap, reduction="none", beta=beta).mean(1))
    lr = F.smooth_l1_loss(pred[:, 4:], target[:, 4:], reduction="none", beta=beta).mean(1)
    return ((4 * lp + rate_weight * 6 * lr) / (4 + rate_weight * 6)).mean()


def normalise(images_u8, mean, std):
    """uint8 [N, S, S, 3] (numpy or torch) -> float [N, 3, S, S] as the card says."""
    torch = _torch()
    x = torch.as_tensor(images_u8).permute(0, 3, 1, 2).float() * SCALE
    m = torch.tensor(mean).view(1, 3, 1, 1)
    s = torch.tensor(std).view(1, 3, 1, 1)
    return (x - m) / s


def predict(model, images_u8, env_idx, mean, std, batch: int = 128) -> np.ndarray:
    torch = _torch()
    model.eval()
    outs = []
    with torch.no_grad():
        for i in range(0, len(images_u8), batch):
            x = normalise(images_u8[i:i + batch], mean, std)
            e = env_onehot(env_idx[i:i + batch])
            outs.append(model(x, e)[0].numpy())
    return np.concatenate(outs) if outs else np.zeros((0, 10), np.float32)


def expected_success(pred_rates: np.ndarray, true_rates: np.ndarray) -> dict:
    """Mean expected success of the proposed action (argmax of the predicted rates), of the
    best action and of a random action, over the items given."""
    chosen = true_rates[np.arange(len(true_rates)), pred_rates.argmax(1)]
    return {"proposed": float(chosen.mean()), "best": float(true_rates.max(1).mean()),
            "random": float(true_rates.mean(1).mean()), "n": int(len(true_rates))}


def subset(d: dict, mask) -> dict:
    return {k: (v[mask] if isinstance(v, np.ndarray) and v.ndim and len(v) == len(d["rates"]) else v)
            for k, v in d.items()}


def evaluate_set(model, d: dict, mean, std) -> dict:
    pred = predict(model, d["images"][:, 0], d["env"], mean, std)
    t_pts = d["points"][:, 0]
    e1 = np.abs(pred[:, :4] - t_pts).mean(1)
    e2 = np.abs(pred[:, :4] - np.concatenate([t_pts[:, 2:], t_pts[:, :2]], 1)).mean(1)
    res = expected_success(pred[:, 4:], d["rates"])
    res["rate_mae"] = float(np.abs(pred[:, 4:] - d["rates"]).mean())
    res["point_mae"] = float(np.minimum(e1, e2).mean())
    return res


def train(args) -> int:
    torch = _torch()
    common.set_threads(args.threads)
    torch.manual_seed(args.seed)
    t_data = time.monotonic()
    hold = common.parse_hold_out(args.hold_out)
    tr = common.crop_set(args.train_dir, args.size, MARGIN, PAD, args.variants)
    va = common.crop_set(args.val_dir, args.size, MARGIN, PAD, 1)
    # The budget counts training only (the crops are built once and cached).
    t_start = time.monotonic()
    log(f"data ready in {t_start - t_data:.0f} s")
    keep_tr = ~np.isin(tr["food"], hold)
    keep_va = ~np.isin(va["food"], hold)
    tr, va = subset(tr, keep_tr), subset(va, keep_va)
    n = len(tr["rates"])
    if n < 64:
        raise DatasetError(f"only {n} training crops in {args.train_dir} after holding out {hold}")
    # Normalisation from the training crops.
    sample = tr["images"][:: max(1, n // 2000), 0].reshape(-1, 3).astype(np.float64) / 255.0
    mean = [round(float(v), 4) for v in sample.mean(0)]
    std = [round(float(v), 4) for v in sample.std(0)]
    model = build_model()
    n_params = count_params(model)
    log(f"SPANet: {n_params} parameters ({n_params / 1e6:.2f} M), input {args.size}x{args.size}, "
        f"{n} training crops x {args.variants} box variants from {int(tr['plates'])} plates, "
        f"{len(va['rates'])} validation crops; held out: {hold or 'none'}; mean {mean} std {std}")
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps_per_epoch = n // args.batch
    # Warm-up then cosine decay over the planned epochs; the plan is cut after the first
    # epoch to what fits the wall-time budget, so the schedule always ends.
    planned = args.epochs
    step = 0
    gen = torch.Generator().manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    target_all = np.concatenate([tr["points"], np.repeat(tr["rates"][:, None], args.variants, 1)], 2)
    best, best_state, best_epoch, bad_epochs = math.inf, None, -1, 0
    history = []
    budget = args.max_minutes * 60
    epoch_time = None
    for epoch in range(args.epochs):
        if epoch >= planned:
            break
        if epoch_time is not None and time.monotonic() - t_start + epoch_time > budget:
            log(f"stopping before epoch {epoch}: the next epoch would pass the {args.max_minutes} min budget")
            break
        t0 = time.monotonic()
        model.train()
        order = rng.permutation(n)
        run = 0.0
        for b in range(steps_per_epoch):
            idx = order[b * args.batch:(b + 1) * args.batch]
            var = rng.integers(0, args.variants, len(idx))
            x = torch.from_numpy(tr["images"][idx, var]).permute(0, 3, 1, 2).float() * SCALE
            y = torch.from_numpy(target_all[idx, var])
            x, pts = common.dihedral(x, y[:, :4], gen)
            y = torch.cat([pts, y[:, 4:]], 1)
            x = common.lab_augment(x, 0.5, gen)
            x = (x - torch.tensor(mean).view(1, 3, 1, 1)) / torch.tensor(std).view(1, 3, 1, 1)
            e = env_onehot(tr["env"][idx])
            out, _ = model(x, e)
            loss = spanet_loss(out, y)
            total = planned * steps_per_epoch
            warm = max(1, int(0.05 * total))
            frac = min(1.0, max(0.0, (step - warm) / max(1, total - warm)))
            lr = args.lr * (step + 1) / warm if step < warm else args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
            for g_ in opt.param_groups:
                g_["lr"] = lr
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
            run += float(loss)
        model.eval()
        vr = evaluate_set(model, va, mean, std)
        with torch.no_grad():
            vl = float(spanet_loss(torch.from_numpy(predict(model, va["images"][:, 0], va["env"], mean, std)),
                                   torch.from_numpy(np.concatenate([va["points"][:, 0], va["rates"]], 1))))
        epoch_time = time.monotonic() - t0
        if epoch == 0:
            fit = int((budget - (time.monotonic() - t_start)) // (epoch_time * 1.03)) + 1
            if fit < planned:
                log(f"the {args.max_minutes} min budget fits {fit} of {planned} epochs: schedule shortened")
                planned = max(2, fit)
        history.append({"epoch": epoch, "train_loss": run / steps_per_epoch, "val_loss": vl, **vr})
        log(f"epoch {epoch}: train {run / steps_per_epoch:.4f} val {vl:.4f} rate MAE {vr['rate_mae']:.3f} "
            f"point MAE {vr['point_mae']:.3f} expected success {vr['proposed']:.3f} (best {vr['best']:.3f}, "
            f"random {vr['random']:.3f}) [{epoch_time:.0f} s]")
        if vl < best - 1e-5:
            best, best_state, best_epoch, bad_epochs = vl, copy.deepcopy(model.state_dict()), epoch, 0
        else:
            bad_epochs += 1
            if bad_epochs >= args.patience:
                log(f"early stop: no validation improvement for {args.patience} epochs")
                break
    model.load_state_dict(best_state)
    train_s = time.monotonic() - t_start
    log(f"best epoch {best_epoch} (val loss {best:.4f}); {train_s / 60:.1f} min")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": model.state_dict(), "mean": mean, "std": std, "size": args.size,
                "hold_out": hold, "history": history}, checkpoint_path(out))
    export_onnx(model, out, args.size)
    check_onnx(model, out, args.size)
    info = {
        "command": " ".join([".venv-train/bin/python", "training/spanet.py"] + sys.argv[1:]),
        "seed": args.seed, "threads": args.threads, "date": common.today(), "git": common.git_rev(),
        "training_minutes": round(train_s / 60, 1), "epochs_run": len(history), "best_epoch": best_epoch,
        "train_plates": int(tr["plates"]), "train_crops": n, "box_variants": args.variants,
        "val_crops": int(len(va["rates"])), "held_out": hold, "parameters": n_params,
        "features": int(model.n_features),
        "train_seeds": [int(tr["seed"].min()), int(tr["seed"].max())],
        "mean": mean, "std": std, "size": args.size, "val": history[best_epoch] if history else {},
    }
    common.write_json(out.with_suffix(".train.json"), info)
    if args.card:
        write_card(out, info, metrics=None)
    return 0


def checkpoint_path(onnx_path: Path) -> Path:
    """The torch checkpoint of a run: out/<name>.pt (kept out of models/, which holds what
    the nodes load)."""
    (ROOT / "out").mkdir(exist_ok=True)
    return ROOT / "out" / (Path(onnx_path).stem + ".pt")


def export_onnx(model, path: Path, size: int, opset: int = 17) -> None:
    """Writes the ONNX contract: inputs image [N,3,S,S], env [N,3]; outputs output [N,10],
    features [N,F]; batch axis dynamic."""
    torch = _torch()
    model = model.eval()
    x = torch.zeros(2, 3, size, size)
    e = torch.zeros(2, 3)
    e[:, 0] = 1
    path = Path(path)
    tmp = path.with_suffix(".tmp.onnx")
    torch.onnx.export(model, (x, e), str(tmp), input_names=["image", "env"], output_names=["output", "features"],
                      dynamic_axes={"image": {0: "N"}, "env": {0: "N"}, "output": {0: "N"}, "features": {0: "N"}},
                      opset_version=opset, dynamo=False, do_constant_folding=True)
    import onnx

    m = onnx.load(str(tmp))
    onnx.checker.check_model(m)
    m.producer_name = "feeding training/spanet.py"
    onnx.save(m, str(path))
    tmp.unlink()
    log(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


def check_onnx(model, path: Path, size: int, tol: float = 1e-4) -> float:
    """onnxruntime against torch at batch 1 and 7 (all three environments): max abs diff."""
    torch = _torch()
    sess = common.onnx_runtime_session(path)
    worst = 0.0
    g = torch.Generator().manual_seed(1)
    for n in (1, 7):
        x = torch.randn(n, 3, size, size, generator=g)
        e = env_onehot([k % 3 for k in range(n)])
        with torch.no_grad():
            o, f = model.eval()(x, e)
        ro, rf = sess.run(["output", "features"], {"image": x.numpy(), "env": e.numpy()})
        worst = max(worst, float(np.abs(ro - o.numpy()).max()), float(np.abs(rf - f.numpy()).max()))
    if worst >= tol:
        raise RuntimeError(f"{path}: onnxruntime differs from torch by {worst:.2e} (>= {tol})")
    log(f"{path}: onnxruntime == torch at batch 1 and 7 (max abs diff {worst:.1e})")
    return worst


def card_path_of(onnx_path) -> Path:
    """models/x.onnx -> models/x.card.yaml (the name the nodes look for)."""
    p = Path(onnx_path)
    return p.with_name(p.name[:-len(".onnx")] + ".card.yaml" if p.name.endswith(".onnx") else p.name + ".card.yaml")


def write_card(onnx_path: Path, info: dict, metrics: dict | None) -> Path:
    """models/spanet.card.yaml (``metrics`` from evaluate.py; None keeps what is there)."""
    import yaml

    card_path = card_path_of(onnx_path)
    old = {}
    if card_path.exists():
        old = yaml.safe_load(card_path.read_text()) or {}
    prov = (f"trained by `{info['command']}` (seed {info['seed']}, git {info['git']}, {info['date']}), "
            f"{info['training_minutes']} min with {info.get('threads', 2)} torch thread(s) on this machine's 2 "
            f"shared CPU cores, {info['epochs_run']} epochs "
            f"(best {info['best_epoch']}, early stopping on {info['val_crops']} validation crops); data: "
            f"{info['train_crops']} crops (x{info['box_variants']} box variants) from {info['train_plates']} "
            f"simulated plates (training/dataset.py, MuJoCo bridge renders, seeds "
            f"{info['train_seeds'][0]}..{info['train_seeds'][1]}, camera jitter); "
            f"held-out kinds: {', '.join(info['held_out']) or 'none'}. No pretrained weights.")
    card = {
        "name": "spanet",
        "model_file": Path(onnx_path).name,
        "provenance": prov,
        "description": (f"The project's own SPANet (training/spanet.py): AlexNet-style conv base with batch "
                        f"norm, env one-hot concatenated to the image feature vector, three fully "
                        f"convolutional (1x1) layers and a linear layer; 7 conv layers, {info['parameters']} "
                        f"parameters. Trained at {info['size']}x{info['size']} (the paper used 288; 144 is "
                        f"the lab's later size and fits this machine's time budget) on simulator renders only."),
        "parameters": info["parameters"],
        "held_out": info["held_out"],
        "input": {"name": "image", "dtype": "float32", "layout": "NCHW", "size": info["size"], "color_order": "RGB",
                  "scale": SCALE, "mean": info["mean"], "std": info["std"], "crop_margin": MARGIN,
                  "pad_value": PAD},
        "env_input": {"name": "env", "order": ENV_ORDER},
        "outputs": {"rates": {"name": "output", "layout": OUTPUT_LAYOUT},
                    "features": {"name": "features", "size": info.get("features", 128)}},
        "metrics": common.round_floats(metrics if metrics is not None else old.get("metrics", {})),
    }
    card_path.write_text(f"# Model card of models/{card['model_file']} (written by training/spanet.py and\n"
                         "# training/evaluate.py; do not edit by hand).\n" + common.yaml_dump(card))
    log(f"wrote {card_path}")
    return card_path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--train-dir", type=Path, default=DATA / "train")
    t.add_argument("--val-dir", type=Path, default=DATA / "val")
    t.add_argument("--size", type=int, default=288, help="crop side (the paper: 288; the lab's later code: 144)")
    t.add_argument("--variants", type=int, default=3, help="box variants per item (1 exact + jittered)")
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch", type=int, default=32)
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--patience", type=int, default=5)
    t.add_argument("--max-minutes", type=float, default=25.0, help="wall-time budget of the run")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2,
                   help="torch threads (2 = the cores; 1 is faster while another job keeps a core busy)")
    t.add_argument("--hold-out", default="", help="foods to leave out of training: fold:K or a,b,c")
    t.add_argument("--out", type=Path, default=MODELS / "spanet.onnx")
    t.add_argument("--no-card", dest="card", action="store_false", help="do not write <out>.card.yaml")
    c = sub.add_parser("card", help="rewrite <model>.card.yaml from <model>.train.json (keeps its metrics)")
    c.add_argument("model", type=Path)
    a = p.parse_args(argv)
    try:
        if a.cmd == "card":
            import json

            write_card(a.model, json.loads(a.model.with_suffix(".train.json").read_text()), None)
            return 0
        return train(a)
    except DatasetError as e:
        print(f"spanet: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
