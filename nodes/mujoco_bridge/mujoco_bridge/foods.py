"""The 16 food kinds of the SPANet study as MuJoCo shapes.

Each kind has the size, shape and colour of its real counterpart and belongs to one of the
paper's visual groups (long, flat, non-flat, leafy), so a network trained on rendered crops
learns the same distinctions. ``make_item`` adds a little per-item variation (size, colour,
shape) from a seeded generator. The item's local x axis is its major ("skewering") axis.
Skewering forces (N) are the lab code's per-food figures (DESIGN.md).
"""

from dataclasses import dataclass, field

import numpy as np

GROUPS = {
    "long": ["celery", "carrot", "apple", "bell_pepper"],
    "flat": ["cantaloupe", "honeydew"],
    "non_flat": ["strawberry", "cherry_tomato", "grape"],
    "leafy": ["lettuce", "spinach", "kale", "cauliflower", "broccoli"],
    "other": ["banana", "kiwi"],
}


@dataclass(frozen=True)
class Part:
    """One MuJoCo geom of a food: type, size (MuJoCo half-sizes), offset, colour."""

    kind: str  # box | capsule | ellipsoid | cylinder | sphere
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = (1.0, 1.0, 1.0, 1.0)
    euler: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FoodKind:
    name: str
    group: str
    skewer_force_n: float
    # True for items with no distinct axis (one roll in the robot data).
    round: bool
    # Base colour (RGB 0..1) and the parts as a function of the item's size factors.
    rgb: tuple
    half_extents: tuple  # x (major axis), y, z half-extents of the nominal item (m)
    shape: str  # how make_item builds the parts
    density: float = 1000.0


KINDS: dict[str, FoodKind] = {k.name: k for k in [
    FoodKind("apple", "long", 10, False, (0.96, 0.93, 0.75), (0.030, 0.012, 0.010), "wedge"),
    FoodKind("banana", "other", 10, True, (0.97, 0.93, 0.70), (0.016, 0.016, 0.008), "disk"),
    FoodKind("bell_pepper", "long", 10, False, (0.85, 0.10, 0.08), (0.032, 0.009, 0.004), "strip"),
    FoodKind("broccoli", "leafy", 10, True, (0.20, 0.50, 0.15), (0.020, 0.020, 0.022), "floret"),
    FoodKind("cantaloupe", "flat", 15, False, (0.98, 0.62, 0.30), (0.024, 0.016, 0.010), "block"),
    FoodKind("carrot", "long", 22, False, (0.95, 0.50, 0.08), (0.030, 0.007, 0.007), "stick"),
    FoodKind("cauliflower", "leafy", 7, True, (0.95, 0.94, 0.86), (0.020, 0.020, 0.020), "floret"),
    FoodKind("celery", "long", 22, False, (0.55, 0.78, 0.35), (0.035, 0.008, 0.005), "stick"),
    FoodKind("cherry_tomato", "non_flat", 7, True, (0.86, 0.12, 0.10), (0.013, 0.013, 0.012), "ball"),
    FoodKind("grape", "non_flat", 10, True, (0.55, 0.75, 0.30), (0.012, 0.010, 0.010), "ball"),
    FoodKind("honeydew", "flat", 7, False, (0.80, 0.90, 0.60), (0.024, 0.016, 0.010), "block"),
    FoodKind("kale", "leafy", 7, False, (0.15, 0.35, 0.18), (0.030, 0.020, 0.003), "leaf"),
    FoodKind("kiwi", "other", 7, True, (0.45, 0.70, 0.20), (0.018, 0.018, 0.006), "disk"),
    FoodKind("lettuce", "leafy", 7, False, (0.50, 0.80, 0.35), (0.035, 0.025, 0.002), "leaf"),
    FoodKind("spinach", "leafy", 7, False, (0.12, 0.40, 0.12), (0.025, 0.018, 0.0015), "leaf"),
    FoodKind("strawberry", "non_flat", 15, True, (0.80, 0.08, 0.12), (0.015, 0.013, 0.014), "berry"),
]}


class UnknownFood(ValueError):
    """A scene names a food kind that does not exist."""

    def __init__(self, name: str):
        super().__init__(f"unknown food {name!r}; known foods: {', '.join(sorted(KINDS))}")
        self.name = name


def kind(name: str) -> FoodKind:
    key = str(name).strip().lower().replace(" ", "_").replace("-", "_")
    if key not in KINDS:
        raise UnknownFood(str(name))
    return KINDS[key]


@dataclass
class Item:
    """One food item instance: its kind, its parts, its half-extents and mass."""

    kind: FoodKind
    parts: list = field(default_factory=list)
    half_extents: tuple = (0.0, 0.0, 0.0)
    mass: float = 0.0


def _jitter_rgb(rgb, rng, amount=0.06):
    c = np.clip(np.asarray(rgb) + rng.normal(0, amount, 3), 0, 1)
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def make_item(name: str, rng: np.random.Generator) -> Item:
    """An item of kind ``name`` with per-item variation in size (+-12 %) and colour."""
    k = kind(name)
    s = rng.uniform(0.88, 1.12, 3)
    hx, hy, hz = (k.half_extents[0] * s[0], k.half_extents[1] * s[1], k.half_extents[2] * s[2])
    rgba = _jitter_rgb(k.rgb, rng)
    parts: list[Part] = []
    if k.shape == "stick":
        parts.append(Part("capsule", (min(hy, hz), hx - min(hy, hz)), rgba=rgba, euler=(0, 90, 0)))
    elif k.shape == "strip":
        parts.append(Part("box", (hx, hy, hz), rgba=rgba))
        parts.append(Part("box", (hx * 0.98, hy * 0.3, hz * 1.05), pos=(0, hy * 0.75, 0),
                          rgba=_jitter_rgb((0.95, 0.85, 0.8), rng, 0.02)))
    elif k.shape == "wedge":
        parts.append(Part("box", (hx, hy, hz), rgba=rgba))
        skin = _jitter_rgb((0.75, 0.12, 0.10), rng, 0.05)
        parts.append(Part("box", (hx * 0.98, hy * 0.18, hz * 1.02), pos=(0, hy * 0.85, 0), rgba=skin))
    elif k.shape == "block":
        parts.append(Part("box", (hx, hy, hz), rgba=rgba))
        rind = _jitter_rgb((0.85, 0.85, 0.55) if k.name == "cantaloupe" else (0.6, 0.75, 0.4), rng, 0.03)
        parts.append(Part("box", (hx * 0.98, hy * 0.15, hz * 1.02), pos=(0, -hy * 0.88, 0), rgba=rind))
    elif k.shape == "disk":
        r = max(hx, hy)
        hx = hy = r
        parts.append(Part("cylinder", (r, hz), rgba=rgba))
        if k.name == "kiwi":
            parts.append(Part("cylinder", (r * 0.35, hz * 1.05), rgba=(0.93, 0.93, 0.80, 1.0)))
            parts.append(Part("cylinder", (r * 1.03, hz * 0.9), rgba=(0.45, 0.33, 0.18, 1.0)))
        else:
            parts.append(Part("cylinder", (r * 0.3, hz * 1.03), rgba=_jitter_rgb((0.90, 0.85, 0.60), rng, 0.02)))
    elif k.shape == "ball":
        parts.append(Part("ellipsoid", (hx, hy, hz), rgba=rgba))
        parts.append(Part("sphere", (min(hx, hy) * 0.18,), pos=(0, 0, hz * 0.95), rgba=(0.2, 0.4, 0.1, 1)))
    elif k.shape == "berry":
        parts.append(Part("ellipsoid", (hx, hy, hz), rgba=rgba))
        parts.append(Part("cylinder", (hx * 0.6, hz * 0.12), pos=(-hx * 0.75, 0, 0), rgba=(0.2, 0.55, 0.15, 1),
                          euler=(0, 90, 0)))
    elif k.shape == "floret":
        stem = _jitter_rgb((0.55, 0.7, 0.35) if k.name == "broccoli" else (0.9, 0.92, 0.8), rng, 0.03)
        parts.append(Part("cylinder", (hx * 0.3, hz * 0.5), pos=(-hx * 0.4, 0, -hz * 0.4), rgba=stem,
                          euler=(0, 90, 0)))
        for j in range(5):
            a = 2 * np.pi * j / 5 + rng.uniform(-0.3, 0.3)
            r = hx * 0.45
            parts.append(Part("sphere", (hx * 0.45,), pos=(hx * 0.2 + r * 0.5 * np.cos(a), r * np.sin(a), hz * 0.2),
                              rgba=_jitter_rgb(k.rgb, rng, 0.04)))
        parts.append(Part("sphere", (hx * 0.5,), pos=(hx * 0.2, 0, hz * 0.4), rgba=rgba))
    elif k.shape == "leaf":
        parts.append(Part("ellipsoid", (hx, hy, hz), rgba=rgba))
        parts.append(Part("box", (hx * 0.9, hy * 0.06, hz * 1.2), rgba=_jitter_rgb((0.8, 0.9, 0.7), rng, 0.03)))
        if k.name == "kale":
            for j in range(4):
                parts.append(Part("ellipsoid", (hx * 0.3, hy * 0.35, hz * 1.5),
                                  pos=(hx * (-0.6 + 0.4 * j), hy * 0.5 * (-1) ** j, hz * 0.3),
                                  rgba=_jitter_rgb(k.rgb, rng, 0.03)))
    else:  # pragma: no cover - every kind above names a known shape
        raise AssertionError(k.shape)
    volume = 8 * hx * hy * hz * 0.6
    return Item(kind=k, parts=parts, half_extents=(hx, hy, hz), mass=max(volume * k.density, 0.002))
