"""Labelled training data rendered from the MuJoCo bridge: random plates at the home pose.

``python training/dataset.py render OUT_DIR --seeds A:B [--workers 2] [--jitter]``

Each plate is ``mujoco_bridge.scene.random_scene(seed)``, rendered by
``nodes/env_classifier/tools/render_eval_set.py``'s ``render_plate`` (the arm at the bridge's
home pose, items settled for 200 steps, boxes from MuJoCo's segmentation, items under the
forque mount left out); that function is called as it is, with two things wrapped around
it: the home pose is cached (it is the same IK for every plate) and, with ``--jitter``,
moved a little (fork height 0.22..0.30 m instead of 0.26, plate centre within ~30 px of
where the home pose puts it) so the models see more than one view; and the ``Sim`` it
builds is kept, to read the ground truth below. Per item:

- ``box`` [x, y, w, h] (segmentation, whole pixels), ``food``, ``env`` (``Sim.environment``:
  isolated / wall / stack), ``placement`` and ``visible`` (fraction not hidden by the arm);
- ``axis``: the skewering axis end points in image pixels (continuous, pixel centres at .5):
  the item's body x axis (``r_item[:, 0]`` in ``Sim.classify``) at +-its half length, on
  top of the item, projected with the wrist camera's intrinsics;
- ``rates``: the 6 success rates of that food in that environment from
  ``config/food_success_rates.yaml`` (``sim.load_success_table``), action order
  VS0, VS90, TV0, TV90, TA0, TA90.
Per plate, ``ignore``: the projected boxes of the items that were left out (mostly hidden):
the detector neither learns them as background nor counts them as false positives.

Output: ``OUT_DIR/plate_<seed>.npz`` (``rgb`` 480x640x3 uint8, ``meta`` JSON text), one per
plate; rendering can be stopped and resumed (existing plates are kept). ``load_split``
reads a directory back. The loader's splits are by seed (train, val and test use disjoint
seed ranges) and food kinds can be held out at training time (``spanet.py --hold-out``).
"""

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path
from unittest import mock

os.environ.setdefault("MUJOCO_GL", "osmesa")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))
sys.path.insert(0, str(ROOT / "nodes" / "env_classifier" / "tools"))

import numpy as np  # noqa: E402

ACTIONS = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]
ENVS = ["isolated", "wall", "stack"]  # SPANet's env one-hot order: ISOLATED, WALL, STACK
HOME_HEIGHT = 0.26
HOME_PIXEL = (300.0, 200.0)
N_VIEWS = 12  # jittered views besides the home view
DEFAULT_URDF = ROOT / "urdf" / "jaco_forque.urdf"
DEFAULT_TABLE = ROOT / "config" / "food_success_rates.yaml"


class DatasetError(RuntimeError):
    """Data that cannot be rendered or read (the message says which file or seed)."""


def food_names() -> list:
    from mujoco_bridge import foods

    return sorted(foods.KINDS)


def food_groups() -> dict:
    from mujoco_bridge import foods

    return {g: list(v) for g, v in foods.GROUPS.items()}


def views(jitter: bool) -> list:
    """Camera views: (fork height above the plate m, plate centre pixel). View 0 is the
    bridge's home pose; with jitter, N_VIEWS more from a fixed generator."""
    out = [(HOME_HEIGHT, HOME_PIXEL)]
    if jitter:
        rng = np.random.default_rng(20190101)
        for _ in range(N_VIEWS):
            out.append((HOME_HEIGHT + float(rng.uniform(-0.04, 0.04)),
                        (HOME_PIXEL[0] + float(rng.uniform(-30, 30)), HOME_PIXEL[1] + float(rng.uniform(-25, 25)))))
    return out


def view_of_seed(seed: int, jitter: bool) -> int:
    """Which view a plate uses: the home view for a third of the jittered plates."""
    if not jitter:
        return 0
    k = seed % (N_VIEWS + 6)
    return 0 if k >= N_VIEWS else k + 1


class _Renderer:
    """Renders plates in one process (one per worker): keeps the success table, the
    cached home poses and the render_eval_set module."""

    def __init__(self, urdf: Path, table_path: Path, min_visible: float = 0.5):
        import render_eval_set
        from mujoco_bridge.__main__ import home_pose
        from mujoco_bridge.sim import Sim, load_success_table

        self.R = render_eval_set
        self.home_pose = home_pose
        self.Sim = Sim
        self.urdf = Path(urdf)
        self.table = load_success_table(table_path)
        self.min_visible = min_visible
        self.pose_cache = {}

    def render(self, seed: int, view: tuple) -> tuple:
        height, pixel = view
        holder = {}
        base_sim = self.Sim
        cache = self.pose_cache
        home_pose = self.home_pose

        class KeptSim(base_sim):
            def __init__(self, *a, **k):
                super().__init__(*a, **k)
                holder["sim"] = self

        def pose(sim, _height):
            # The home pose's IK depends only on the arm and the plate centre (the same on
            # every random plate), so it is computed once per view.
            key = (tuple(sim.scene.plate_center), round(height, 6), round(pixel[0], 3), round(pixel[1], 3))
            if key not in cache:
                cache[key] = home_pose(sim, height, plate_pixel=pixel)
            return cache[key]

        with mock.patch.object(self.R, "Sim", KeptSim), mock.patch.object(self.R, "home_pose", pose):
            meta, rgb, _depth = self.R.render_plate(seed, self.table, self.urdf, self.min_visible)
        sim = holder["sim"]
        try:
            meta = self._labels(sim, meta)
        finally:
            for r in (sim._renderer, sim._depth_renderer):
                if r is not None:
                    r.close()
        meta["view"] = {"height_m": height, "plate_pixel": list(pixel)}
        return meta, rgb

    def _labels(self, sim, meta: dict) -> dict:
        from mujoco_bridge.sim import ACTIONS as SIM_ACTIONS

        if list(SIM_ACTIONS) != ACTIONS:
            raise DatasetError(f"the simulator's action order {SIM_ACTIONS} is not {ACTIONS}")
        cam_p, cam_r = sim.camera_pose()
        intr = sim.intr

        def project(p):
            pc = (np.asarray(p) - cam_p) @ cam_r
            # Intrinsics are in pixel-index coordinates (cx = (W-1)/2); +0.5 gives the
            # continuous coordinates (pixel centres at .5) of crop.rs.
            return [float(intr.fx * pc[0] / pc[2] + intr.cx + 0.5), float(intr.fy * pc[1] / pc[2] + intr.cy + 0.5)]

        items = []
        listed = set()
        env_names = {1: "isolated", 2: "wall", 3: "stack"}
        for it in meta["items"]:
            i = int(it["id"].split("_")[1])
            listed.add(i)
            p, r = sim.body_pose(sim.item_body[i])
            hx, _hy, hz = sim.items[i].half_extents
            ends = [project(p + r @ np.array([s * hx, 0.0, hz])) for s in (-1.0, 1.0)]
            env = env_names[it["environment"]]
            if env != sim.environment(i):
                raise DatasetError(f"seed {meta['seed']} item {i}: environment codes disagree")
            items.append({
                "item": i, "food": it["food"], "placement": it["placement"], "env": env,
                "box": it["box"], "visible": it["visible"], "axis": ends,
                "round": bool(sim.items[i].kind.round),
                "rates": [float(sim.table[it["food"]][env][a]) for a in ACTIONS],
            })
        ignore = []
        for i in range(len(sim.items)):
            if i in listed:
                continue
            b = sim.item_box_px(i)
            if b is not None:
                ignore.append({"item": i, "food": sim.items[i].kind.name, "box": b})
        return {"seed": meta["seed"], "width": meta["width"], "height": meta["height"], "k": meta["k"],
                "home_pose_error_m": meta["home_pose_error_m"], "items": items, "ignore": ignore}


_worker = None


def _render_job(args):
    global _worker
    seed, view, out, urdf, table_path, min_visible = args
    if _worker is None:
        _worker = _Renderer(urdf, table_path, min_visible)
    t0 = time.monotonic()
    meta, rgb = _worker.render(seed, view)
    path = Path(out) / f"plate_{seed:06d}.npz"
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, rgb=rgb, meta=np.array(json.dumps(meta)))
    os.replace(tmp, path)
    return seed, len(meta["items"]), time.monotonic() - t0


def parse_seeds(text: str) -> list:
    """'A:B' (A inclusive, B exclusive) or 'A,B,C'."""
    try:
        if ":" in text:
            a, b = text.split(":")
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise DatasetError(f"--seeds {text!r}: expected A:B or a comma-separated list of integers") from None
    if not seeds:
        raise DatasetError(f"--seeds {text!r} names no seeds")
    return seeds


def render_dir(out: Path, seeds: list, jitter: bool, workers: int = 1, urdf: Path = DEFAULT_URDF,
               table_path: Path = DEFAULT_TABLE, min_visible: float = 0.5, log=print) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    vs = views(jitter)
    todo = [s for s in seeds if not (out / f"plate_{s:06d}.npz").exists()]
    log(f"{out}: {len(seeds)} plates, {len(seeds) - len(todo)} already there, rendering {len(todo)} "
        f"with {workers} worker(s), camera jitter {'on' if jitter else 'off'}")
    jobs = [(s, vs[view_of_seed(s, jitter)], str(out), str(urdf), str(table_path), min_visible) for s in todo]
    t0 = time.monotonic()
    done = 0
    if workers <= 1:
        results = map(_render_job, jobs)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(workers)
        results = pool.imap_unordered(_render_job, jobs, chunksize=4)
    try:
        for seed, n, dt in results:
            done += 1
            if done % 50 == 0 or done == len(jobs):
                el = time.monotonic() - t0
                log(f"  {done}/{len(jobs)} plates ({el:.0f} s, {el / done:.2f} s/plate); seed {seed}: {n} items")
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    (out / "info.json").write_text(json.dumps({
        "seeds": [min(seeds), max(seeds) + 1] if seeds == list(range(min(seeds), max(seeds) + 1)) else seeds,
        "jitter": jitter, "views": vs, "urdf": str(urdf), "success_table": str(table_path),
        "min_visible": min_visible}, indent=1))


# --- reading back -------------------------------------------------------------------------

def load_split(directory, with_images: bool = True, limit: int | None = None) -> list:
    """[(meta dict, rgb HxWx3 uint8 or None)] for every plate in ``directory`` (the first
    ``limit`` ones), by seed."""
    directory = Path(directory)
    files = sorted(directory.glob("plate_*.npz"))
    files = [f for f in files if not f.name.endswith(".tmp.npz")][:limit]
    if not files:
        raise DatasetError(f"{directory}: no plate_*.npz files (render them with "
                           f"`python training/dataset.py render {directory} --seeds A:B`)")
    out = []
    for f in files:
        try:
            with np.load(f) as z:
                meta = json.loads(str(z["meta"]))
                rgb = z["rgb"] if with_images else None
        except (OSError, ValueError, KeyError) as e:
            raise DatasetError(f"{f}: not a plate file ({e})") from None
        out.append((meta, rgb))
    return out


def check_labels(meta: dict) -> list:
    """Problems with one plate's labels (empty when sane); the tests use this."""
    bad = []
    w, h = meta["width"], meta["height"]
    for it in meta["items"]:
        x, y, bw, bh = it["box"]
        where = f"seed {meta['seed']} item {it['item']} ({it['food']})"
        if not (0 <= x < w and 0 <= y < h and bw > 0 and bh > 0 and x + bw <= w and y + bh <= h):
            bad.append(f"{where}: box {it['box']} outside the image")
        if it["env"] not in ENVS:
            bad.append(f"{where}: environment {it['env']!r}")
        if len(it["rates"]) != 6 or not all(0.0 <= r <= 1.0 for r in it["rates"]):
            bad.append(f"{where}: rates {it['rates']}")
        (u1, v1), (u2, v2) = it["axis"]
        # The axis end points lie near the box (the box is the visible part only).
        m = 0.35 * max(bw, bh) + 4
        for u, v in ((u1, v1), (u2, v2)):
            if not (x - m <= u <= x + bw + m and y - m <= v <= y + bh + m):
                bad.append(f"{where}: axis end ({u:.1f}, {v:.1f}) far from box {it['box']}")
        if it["visible"] > 0.9 and not it["round"]:
            length = math.hypot(u2 - u1, v2 - v1)
            if not 0.3 * max(bw, bh) <= length <= 1.5 * math.hypot(bw, bh):
                bad.append(f"{where}: axis length {length:.1f} px for box {it['box']}")
    return bad


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render", help="render plates into a directory")
    r.add_argument("out", type=Path)
    r.add_argument("--seeds", required=True, help="A:B (B exclusive) or a list A,B,C")
    r.add_argument("--jitter", action="store_true", help="vary the camera view around the home pose")
    r.add_argument("--workers", type=int, default=1)
    r.add_argument("--min-visible", type=float, default=0.5)
    r.add_argument("--urdf", type=Path, default=DEFAULT_URDF)
    r.add_argument("--success-table", type=Path, default=DEFAULT_TABLE)
    s = sub.add_parser("summary", help="count plates, items, foods and environments in a directory")
    s.add_argument("dir", type=Path)
    a = p.parse_args(argv)
    try:
        if a.cmd == "render":
            render_dir(a.out, parse_seeds(a.seeds), a.jitter, a.workers, a.urdf, a.success_table, a.min_visible,
                       log=lambda m: print(m, file=sys.stderr, flush=True))
        else:
            plates = load_split(a.dir, with_images=False)
            from collections import Counter

            foods_c, envs_c = Counter(), Counter()
            bad = []
            for meta, _ in plates:
                bad += check_labels(meta)
                for it in meta["items"]:
                    foods_c[it["food"]] += 1
                    envs_c[it["env"]] += 1
            print(json.dumps({"plates": len(plates), "items": sum(foods_c.values()), "foods": dict(sorted(foods_c.items())),
                              "envs": dict(envs_c), "label_problems": len(bad)}, indent=1))
            for b in bad[:20]:
                print(b, file=sys.stderr)
    except DatasetError as e:
        print(f"dataset: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
