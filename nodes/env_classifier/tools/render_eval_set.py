"""Renders an evaluation set for the environment classifier from the MuJoCo bridge.

``python nodes/env_classifier/tools/render_eval_set.py OUT_DIR [--plates N] [--seed S] [--scene FILE]...``

For each of N random plates (``mujoco_bridge.scene.random_scene(seed + k)``), or each
``--scene`` file (the paper's plates on a lettuce base, say), the arm is put
in the bridge's home pose, the items settle for 200 steps, and the wrist camera renders
colour, depth and MuJoCo's segmentation. Per plate ``plate_XXX.json`` holds the camera
matrix K, the image size, and every item at least ``--min-visible`` visible (box from the
segmentation, ground-truth environment from ``Sim.environment``: 1 isolated, 2 wall,
3 stack); ``plate_XXX.rgb`` is the colour image (H*W*3 bytes, rgb8, row-major) and
``plate_XXX.depth`` the depth (H*W little-endian uint16, mm, 0 = no data). No PIL here, so
the images are raw bytes next to the JSON. ``index.json`` lists the plates.

Visibility = visible pixels / the pixels the item covers with the arm hidden (alpha 0 geoms
are not drawn), so items under the forque mount are left out as a detector would miss them.
"""

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "nodes" / "mujoco_bridge"))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mujoco_bridge import scene as scene_mod  # noqa: E402
from mujoco_bridge.__main__ import home_pose  # noqa: E402
from mujoco_bridge.sim import Sim, load_success_table  # noqa: E402

ENV_CODE = {"isolated": 1, "wall": 2, "stack": 3}


def segmentation(sim, renderer) -> np.ndarray:
    renderer.update_scene(sim.data, camera=sim.cam_id)
    seg = renderer.render()
    # Channel 0 is the object id, channel 1 its type (mjOBJ_GEOM = 5); -1 is background.
    ids = seg[:, :, 0].astype(np.int64)
    ids[seg[:, :, 1] != mujoco.mjtObj.mjOBJ_GEOM] = -1
    return ids


def wall_reason(sim, i: int) -> str:
    """Why the simulator calls item ``i`` WALL: "rim" (its surface within 1 cm of the rim,
    ``Sim.near_rim``) or "food" (it touches another item)."""
    return "rim" if sim.near_rim(i) else "food"


def render_plate(seed: int, table, urdf: Path, min_visible: float, sc=None, foods=None):
    if sc is None:
        sc = scene_mod.random_scene(seed, food_names=foods)
    sim = Sim(sc, urdf, table)
    q, ep, er = home_pose(sim, 0.26)
    sim.set_arm(q)
    sim.step(200)
    rgb, depth = sim.render()
    seg_r = mujoco.Renderer(sim.model, sim.intr.height, sim.intr.width)
    seg_r.enable_segmentation_rendering()
    seg = segmentation(sim, seg_r)
    # The same view with every non-item, non-plate/table geom (the arm, the forque) hidden.
    m = sim.model
    keep = set(sim.geom_item)
    for name in ("table", "plate_base"):
        keep.add(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name))
    plate_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "plate")
    saved = m.geom_rgba.copy()
    for g in range(m.ngeom):
        if g not in keep and m.geom_bodyid[g] != plate_body:
            m.geom_rgba[g, 3] = 0.0
    seg_free = segmentation(sim, seg_r)
    m.geom_rgba[:] = saved
    seg_r.close()
    geom_to_item = np.full(m.ngeom + 1, -1, dtype=np.int64)
    for g, i in sim.geom_item.items():
        geom_to_item[g] = i
    item_map = np.where(seg >= 0, geom_to_item[np.clip(seg, 0, m.ngeom)], -1)
    item_free = np.where(seg_free >= 0, geom_to_item[np.clip(seg_free, 0, m.ngeom)], -1)
    items = []
    for i, spec in enumerate(sc.items):
        vis = item_map == i
        n_vis, n_free = int(vis.sum()), int((item_free == i).sum())
        if n_free == 0 or n_vis < 0.5 * n_free or n_vis < min_visible * n_free or n_vis < 30:
            continue
        vs, us = np.nonzero(vis)
        env = sim.environment(i)
        items.append({
            "id": f"item_{i}",
            "food": spec.food,
            "placement": spec.placement,
            "environment": ENV_CODE[env],
            **({"wall_by": wall_reason(sim, i)} if env == "wall" else {}),
            "box": [int(us.min()), int(vs.min()), int(us.max() - us.min() + 1), int(vs.max() - vs.min() + 1)],
            "visible": round(n_vis / n_free, 3),
        })
    intr = sim.intr
    k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    meta = {"seed": seed, "width": intr.width, "height": intr.height, "k": k,
            "home_pose_error_m": float(ep), "items": items}
    return meta, np.ascontiguousarray(rgb, dtype=np.uint8), np.ascontiguousarray(depth, dtype="<u2")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("--plates", type=int, default=30)
    p.add_argument("--seed", type=int, default=1000, help="seed of the first plate")
    p.add_argument("--min-visible", type=float, default=0.5)
    p.add_argument("--urdf", type=Path, default=ROOT / "urdf" / "jaco_forque.urdf")
    p.add_argument("--success-table", type=Path, default=ROOT / "config" / "food_success_rates.yaml")
    p.add_argument("--scene", type=Path, action="append", default=[],
                   help="a scene file to render instead of the random plates (repeatable)")
    p.add_argument("--foods", default=None,
                   help="comma-separated foods the random plates draw from (repeat a name to weight it; "
                        "default: every kind)")
    a = p.parse_args(argv)
    table = load_success_table(a.success_table)
    a.out.mkdir(parents=True, exist_ok=True)
    index = []
    scenes = [scene_mod.load(f) for f in a.scene]
    for k in range(len(scenes) if scenes else a.plates):
        sc = scenes[k] if scenes else None
        seed = sc.seed if sc is not None else a.seed + k
        meta, rgb, depth = render_plate(seed, table, a.urdf, a.min_visible, sc,
                                        a.foods.split(",") if a.foods else None)
        stem = f"plate_{k:03d}"
        (a.out / f"{stem}.rgb").write_bytes(rgb.tobytes())
        (a.out / f"{stem}.depth").write_bytes(depth.tobytes())
        (a.out / f"{stem}.json").write_text(json.dumps(meta, indent=1))
        index.append(stem)
        envs = [it["environment"] for it in meta["items"]]
        print(f"{stem}: seed {seed}, {len(envs)} items, environments {envs}", file=sys.stderr)
    (a.out / "index.json").write_text(json.dumps({"plates": index}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
