"""Shared helpers of the training scripts: repository paths, the CPU thread limit, the
SPANet crop data set (crops made with training/crop.py, exactly as the Rust node makes
them, cached under out/), the lab's augmentation, and model-card writing.
"""

import datetime
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TRAINING = ROOT / "training"
MODELS = ROOT / "models"
DATA = ROOT / "out" / "sim_data"
sys.path.insert(0, str(TRAINING))

from crop import Crop  # noqa: E402
from dataset import ACTIONS, ENVS, DatasetError, food_groups, food_names, load_split  # noqa: E402,F401

THREADS = 2  # the machine has 2 cores, shared: never more


def set_threads(n: int = THREADS):
    """torch's intra-op threads: at most 2 (the machine's 2 cores are shared)."""
    import torch

    if not 1 <= n <= THREADS:
        raise DatasetError(f"--threads {n}: 1 or 2 (this machine has 2 cores, shared)")
    torch.set_num_threads(n)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass  # already set in this process


def git_rev() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def today() -> str:
    return datetime.date.today().isoformat()


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# --- hold-out folds (the leave-out study) --------------------------------------------------

# Every food is held out in exactly one fold; each fold holds out at most one food of a
# visual group where it can (leafy has 5 foods for 4 folds: fold 3 holds out spinach, a
# leaf, and cauliflower, a floret, so lettuce/kale and broccoli stay in its training set).
FOLDS = [
    ["celery", "cantaloupe", "strawberry", "lettuce"],
    ["carrot", "honeydew", "cherry_tomato", "broccoli"],
    ["apple", "grape", "kale", "banana"],
    ["bell_pepper", "spinach", "cauliflower", "kiwi"],
]


def parse_hold_out(text: str) -> list:
    """'fold:K' or a comma-separated list of foods (names checked)."""
    if not text:
        return []
    if text.startswith("fold:"):
        try:
            return list(FOLDS[int(text[5:])])
        except (ValueError, IndexError):
            raise DatasetError(f"--hold-out {text!r}: folds are fold:0 .. fold:{len(FOLDS) - 1}") from None
    names = [t.strip() for t in text.split(",") if t.strip()]
    known = set(food_names())
    bad = [n for n in names if n not in known]
    if bad:
        raise DatasetError(f"--hold-out: unknown food(s) {bad}; known: {', '.join(sorted(known))}")
    return names


# --- the SPANet crop set ---------------------------------------------------------------------

def canonical_points(p):
    """Axis end points [x1, y1, x2, y2] with the left one first (the lab's order)."""
    x1, y1, x2, y2 = p
    if (x1, y1) > (x2, y2):
        x1, y1, x2, y2 = x2, y2, x1, y1
    return [x1, y1, x2, y2]


def jitter_box(box, rng, amount, image_w, image_h):
    """A detector-like error on a box: each edge moved by up to ``amount`` of the side."""
    x, y, w, h = box
    dx0, dx1, dy0, dy1 = rng.uniform(-amount, amount, 4)
    x0, x1 = x + dx0 * w, x + w + dx1 * w
    y0, y1 = y + dy0 * h, y + h + dy1 * h
    x0, y0 = max(0, int(round(x0))), max(0, int(round(y0)))
    x1, y1 = min(image_w, int(round(x1))), min(image_h, int(round(y1)))
    if x1 - x0 < 4 or y1 - y0 < 4:
        return list(box)
    return [x0, y0, x1 - x0, y1 - y0]


def build_crops(directory: Path, size: int, margin: float, pad, variants: int, seed: int = 0):
    """Crops of every item of every plate in ``directory``: ``variants`` crops per item
    (variant 0 from the exact box, the others from boxes with +-8 % edge noise). Returns a
    dict of arrays: images [N, V, S, S, 3] uint8, points [N, V, 4] (normalised to each
    crop, left end first), rates [N, 6], env [N] (index into ENVS), food [N] (names),
    seed [N], item [N]."""
    plates = load_split(directory)
    rng = np.random.default_rng(seed)
    n = sum(len(m["items"]) for m, _ in plates)
    images = np.zeros((n, variants, size, size, 3), np.uint8)
    points = np.zeros((n, variants, 4), np.float32)
    rates = np.zeros((n, 6), np.float32)
    env = np.zeros(n, np.int64)
    food, seeds, items = [], np.zeros(n, np.int64), np.zeros(n, np.int64)
    k = 0
    for meta, rgb in plates:
        h, w = rgb.shape[:2]
        for it in meta["items"]:
            for v in range(variants):
                box = it["box"] if v == 0 else jitter_box(it["box"], rng, 0.08, w, h)
                c = Crop.new(box, w, h, size, margin)
                images[k, v] = c.sample_rgb(rgb, pad)
                (u1, v1), (u2, v2) = it["axis"]
                a = c.image_to_normalised(u1, v1)
                b = c.image_to_normalised(u2, v2)
                points[k, v] = np.clip(canonical_points([a[0], a[1], b[0], b[1]]), 0.0, 1.0)
            rates[k] = it["rates"]
            env[k] = ENVS.index(it["env"])
            food.append(it["food"])
            seeds[k], items[k] = meta["seed"], it["item"]
            k += 1
    return {"images": images, "points": points, "rates": rates, "env": env, "food": np.array(food),
            "seed": seeds, "item": items, "plates": np.int64(len(plates))}


def crop_set(directory: Path, size: int, margin: float, pad, variants: int) -> dict:
    """``build_crops`` cached in ``out/sim_data/cache`` (keyed by the directory and settings)."""
    directory = Path(directory)
    cache_dir = DATA / "cache"
    cache_dir.mkdir(parents=True, exist_ok=True)
    plates = sorted(directory.glob("plate_*.npz"))
    key = f"{directory.name}_{len(plates)}_{size}_{margin}_{'-'.join(map(str, pad))}_{variants}"
    path = cache_dir / f"crops_{key}.npz"
    if path.exists():
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    t0 = time.monotonic()
    d = build_crops(directory, size, margin, pad, variants)
    log(f"built {len(d['rates'])} x {variants} crops of {directory} in {time.monotonic() - t0:.0f} s")
    np.savez(path, **d)
    return d


# --- augmentation (the lab's: colour, brightness, contrast, sharpness) ------------------------

def lab_augment(x, p: float = 0.5, gen=None):
    """PIL ImageEnhance's four enhancements as the lab's SPANet data set applies them
    (with probability p, all four in sequence: Color 0..1, Brightness 0.4..2.5, Contrast
    0.4..2.0, Sharpness 0.4..1.5), on a float batch [N, 3, H, W] in 0..1, clipped after
    each step as PIL clips to 8 bits."""
    import torch
    import torch.nn.functional as F

    n = x.shape[0]
    dev = x.device

    def u(lo, hi):
        return (torch.rand(n, 1, 1, 1, generator=gen, device=dev) * (hi - lo) + lo)

    on = (torch.rand(n, 1, 1, 1, generator=gen, device=dev) < p).float()
    wts = torch.tensor([0.299, 0.587, 0.114], device=dev).view(1, 3, 1, 1)
    # Color: blend with the grey image.
    grey = (x * wts).sum(1, keepdim=True)
    f = u(0.0, 1.0)
    y = (grey + f * (x - grey)).clamp(0, 1)
    # Brightness: blend with black.
    y = (y * u(0.4, 2.5)).clamp(0, 1)
    # Contrast: blend with the mean grey level.
    mean = (y * wts).sum(1, keepdim=True).mean((2, 3), keepdim=True)
    y = (mean + u(0.4, 2.0) * (y - mean)).clamp(0, 1)
    # Sharpness: blend with PIL's SMOOTH filter (edges kept as they are).
    k = torch.tensor([[1.0, 1.0, 1.0], [1.0, 5.0, 1.0], [1.0, 1.0, 1.0]], device=dev) / 13.0
    blur = F.conv2d(F.pad(y, (1, 1, 1, 1), mode="replicate"), k.view(1, 1, 3, 3).repeat(3, 1, 1, 1), groups=3)
    y = (blur + u(0.4, 1.5) * (y - blur)).clamp(0, 1)
    return on * y + (1 - on) * x


def dihedral(x, pts, gen=None):
    """Random flips and quarter turns of crops [N, 3, S, S] with their axis points
    [N, 4] (normalised; the actions are relative to the axis, so the rates do not change)."""
    import torch

    n = x.shape[0]
    k = torch.randint(0, 8, (n,), generator=gen)
    out = x.clone()
    p = pts.clone()
    for t in range(8):
        m = k == t
        if not m.any():
            continue
        xi = x[m]
        pi = pts[m].view(-1, 2, 2)
        if t & 4:  # transpose (x <-> y)
            xi = xi.transpose(2, 3)
            pi = pi.flip(-1)
        if t & 1:  # flip left-right
            xi = xi.flip(3)
            pi = torch.stack([1 - pi[..., 0], pi[..., 1]], -1)
        if t & 2:  # flip up-down
            xi = xi.flip(2)
            pi = torch.stack([pi[..., 0], 1 - pi[..., 1]], -1)
        out[m] = xi
        p[m] = pi.reshape(-1, 4)
    return out, p


# --- model cards ------------------------------------------------------------------------------

def yaml_dump(doc: dict) -> str:
    import yaml

    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100, allow_unicode=True)


def round_floats(x, nd=4):
    if isinstance(x, float):
        return round(x, nd) if math.isfinite(x) else x
    if isinstance(x, dict):
        return {k: round_floats(v, nd) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [round_floats(v, nd) for v in x]
    return x


def write_json(path: Path, doc) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=1))


def onnx_runtime_session(path, threads: int = THREADS):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


os.environ.setdefault("MUJOCO_GL", "osmesa")
