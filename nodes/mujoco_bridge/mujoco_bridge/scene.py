"""Scene files (YAML under ``config/scenes/``) and the seeded random plate generator.

A scene is a plate (centre in the robot base frame on the table top, z = 0; inner radius)
and food items, each with a kind, a position relative to the plate centre, a yaw about the
vertical (its major axis), and a placement: ``isolated``, ``wall`` (against the rim or
another item) or ``stack`` (on a lettuce bed, which the bridge adds under it). Placement is
intent; the environment an item is actually in is measured from the geometry at run time.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import foods

PLACEMENTS = ("isolated", "wall", "stack")


class SceneError(ValueError):
    """A scene file that cannot be used; the message names the file and the entry."""


@dataclass
class ItemSpec:
    food: str
    x: float  # relative to the plate centre (m)
    y: float
    yaw_deg: float = 0.0
    placement: str = "isolated"


@dataclass
class Scene:
    plate_center: tuple = (0.45, 0.0)
    plate_radius: float = 0.11
    items: list = field(default_factory=list)
    seed: int = 0

    def to_yaml(self) -> str:
        lines = ["# Plate scene for the MuJoCo bridge (nodes/mujoco_bridge).",
                 "plate:",
                 f"  center: [{self.plate_center[0]:.4f}, {self.plate_center[1]:.4f}]",
                 f"  radius: {self.plate_radius:.4f}",
                 f"seed: {self.seed}",
                 "items:"]
        for it in self.items:
            lines += [f"  - food: {it.food}", f"    xy: [{it.x:.4f}, {it.y:.4f}]",
                      f"    yaw_deg: {it.yaw_deg:.1f}", f"    placement: {it.placement}"]
        return "\n".join(lines) + "\n"


def _number(v, what):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(f"{what} must be a finite number, got {v!r}")
    return float(v)


def parse(doc, source: str = "<scene>") -> Scene:
    """A Scene from a parsed YAML document; every problem names ``source`` and the entry."""
    if not isinstance(doc, dict):
        raise SceneError(f"{source}: expected a mapping with 'plate' and 'items'")
    plate = doc.get("plate", {}) or {}
    if not isinstance(plate, dict):
        raise SceneError(f"{source}: 'plate' must be a mapping")
    center = plate.get("center", [0.45, 0.0])
    if not (isinstance(center, list) and len(center) == 2):
        raise SceneError(f"{source}: plate.center must be [x, y]")
    scene = Scene(plate_center=(_number(center[0], f"{source}: plate.center[0]"),
                                _number(center[1], f"{source}: plate.center[1]")),
                  plate_radius=_number(plate.get("radius", 0.11), f"{source}: plate.radius"),
                  seed=int(_number(doc.get("seed", 0), f"{source}: seed")))
    if not 0.05 <= scene.plate_radius <= 0.2:
        raise SceneError(f"{source}: plate.radius {scene.plate_radius} m is not a plate (0.05..0.2)")
    items = doc.get("items", [])
    if not isinstance(items, list):
        raise SceneError(f"{source}: 'items' must be a list")
    for i, entry in enumerate(items):
        where = f"{source}: items[{i}]"
        if not isinstance(entry, dict):
            raise SceneError(f"{where} must be a mapping")
        try:
            k = foods.kind(entry.get("food", ""))
        except foods.UnknownFood as e:
            raise SceneError(f"{where}: {e}") from None
        xy = entry.get("xy", [0.0, 0.0])
        if not (isinstance(xy, list) and len(xy) == 2):
            raise SceneError(f"{where}: xy must be [x, y] (m, from the plate centre)")
        x, y = _number(xy[0], f"{where}.xy[0]"), _number(xy[1], f"{where}.xy[1]")
        if math.hypot(x, y) > scene.plate_radius:
            raise SceneError(f"{where}: ({x}, {y}) is outside the plate (radius {scene.plate_radius} m)")
        placement = entry.get("placement", "isolated")
        if placement not in PLACEMENTS:
            raise SceneError(f"{where}: placement {placement!r} is not one of {', '.join(PLACEMENTS)}")
        scene.items.append(ItemSpec(k.name, x, y, _number(entry.get("yaw_deg", 0.0), f"{where}.yaw_deg"), placement))
    return scene


def load(path) -> Scene:
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as e:
        raise SceneError(f"{path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise SceneError(f"{path}: not YAML: {e}") from None
    return parse(doc, str(path))


def random_scene(seed: int, n_items: int | None = None, plate_radius: float = 0.11,
                 food_names: list | None = None) -> Scene:
    """A random plate: 3..8 items of random kinds and placements that do not overlap."""
    rng = np.random.default_rng(seed)
    names = food_names or sorted(foods.KINDS)
    n = int(n_items if n_items is not None else rng.integers(3, 9))
    scene = Scene(plate_radius=plate_radius, seed=seed)
    placed: list[tuple[float, float, float]] = []  # x, y, footprint radius
    for _ in range(n):
        name = str(rng.choice(names))
        k = foods.kind(name)
        r = math.hypot(k.half_extents[0], k.half_extents[1]) * 1.12
        placement = str(rng.choice(PLACEMENTS, p=[0.45, 0.3, 0.25]))
        for _attempt in range(200):
            if placement == "wall" and (not placed or rng.random() < 0.7):
                # Against the rim.
                a = rng.uniform(0, 2 * math.pi)
                d = plate_radius - r * 0.75
            else:
                a = rng.uniform(0, 2 * math.pi)
                d = rng.uniform(0, max(plate_radius - r - 0.015, 0.0))
            x, y = d * math.cos(a), d * math.sin(a)
            if placement == "wall" and placed and math.hypot(x, y) < plate_radius - r:
                # Against another item: put it just beside one.
                ox, oy, orr = placed[int(rng.integers(len(placed)))]
                b = rng.uniform(0, 2 * math.pi)
                x, y = ox + (orr + r) * 0.95 * math.cos(b), oy + (orr + r) * 0.95 * math.sin(b)
                if math.hypot(x, y) > plate_radius - r * 0.6:
                    continue
            clear = all(math.hypot(x - px, y - py) > (r + pr) * (0.9 if placement == "wall" else 1.15)
                        for px, py, pr in placed)
            if clear:
                placed.append((x, y, r * (1.6 if placement == "stack" else 1.0)))
                scene.items.append(ItemSpec(name, x, y, float(rng.uniform(0, 180)), placement))
                break
    return scene
