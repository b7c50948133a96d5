"""The environment classifier in Python (OpenCV + NumPy): the peer of the Rust node.

This is the algorithm of ``nodes/env_classifier`` (``classify_frame``: one frame, no
smoothing) written as a robotics lab writes it in Python, with ``cv2`` and vectorised NumPy:
decode the RGB-D frame, find the plate with a Hough circle (checking each candidate's depth),
refine the rim / outer edge from the radial depth profile, fit the table plane robustly
from a ring outside the plate, measure heights from the table or the plate's floor, segment
each detected item inside its box, grow its outline, split the grown ring into sectors and
label the item ISOLATED / WALL / STACK by the rim and near-food rules.

It exists so the benchmark can compare the Rust node against what a lab would otherwise run
(speed), and so ``tests/test_env_classifier_python_peer.py`` can show that both compute the
same thing on the same frames (faithfulness). Every figure is a field of :class:`Config`,
whose defaults are the Rust ``Config::default`` (the lab code's reference figures); a ROS 2
parameter file (``config/env_classifier.yaml``) overrides them as the node reads it.

``python bench/env_classifier_py.py EVAL_DIR [--params-file FILE]... [-p NAME:=VALUE]...
[--dump FILE] [--reps N] [--verbose]`` reads an evaluation set written by
``nodes/env_classifier/tools/render_eval_set.py`` exactly as ``feeding-env-classifier-eval``
does, prints the confusion matrix and accuracy against the simulator's ground truth (last
stdout line: a JSON summary), and with ``--dump`` writes the same per-plate JSON as the
Rust tool's ``--dump`` (``classifier: "python"``; ``classify_ms`` is the median over
``--reps`` runs of the classify call alone, file loading excluded).

Where the Rust code is exact about floating point (f32 heights, f32 grey weights, its
percentile rank rounding), this port does the same arithmetic; NumPy's pairwise sums in the
plane fit differ from Rust's sequential sums in the last bits only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import cv2
import numpy as np
import yaml

UNKNOWN, ISOLATED, WALL, STACK = 0, 1, 2, 3
NAMES = ["unknown", "isolated", "wall", "stack"]


# --------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------

@dataclass
class Config:
    """Every figure of the classifier; the defaults are the Rust ``Config::default``."""

    hough_dp: float = 1.5
    hough_min_dist: float = 100.0
    hough_param1: float = 100.0
    hough_param2: float = 70.0
    plate_min_radius_px: int = 100
    plate_max_radius_px: int = 150
    hough_blur_px: int = 5
    max_plate_candidates: int = 5
    plate_center_fraction: float = 0.5
    plate_depth_iqr_mm: float = 25.0
    rim_width_m: float = 0.0
    refine_edges: bool = False
    rim_rise_mm: float = 4.0
    table_step_mm: float = 4.0
    table_ring_px: float = 50.0
    table_outlier_sigma: float = 2.0
    table_fit_iterations: int = 5
    table_min_points: int = 200
    table_ring_stride: int = 2
    max_food_height_mm: float = 80.0
    segment_height_mm: float = 3.0
    segment_color_distance: float = 60.0
    min_item_pixels: int = 12
    grow_m: float = 0.015
    ring_gap_px: float = 0.0
    sectors: int = 15
    occupied_height_mm: float = 17.0
    occupied_pixel_fraction: float = 0.5
    height_reference: str = "table"  # "table" or "plate"
    plate_floor_quantile: float = 0.5
    plate_floor_disc: float = 0.9
    min_sector_pixels: int = 3
    near_rim_m: float = 0.01
    near_food_m: float = 0.06
    rim_stack_fraction: float = 0.3
    isolated_fraction: float = 0.15
    isolated_near_food_fraction: float = 0.1
    stack_fraction: float = 0.5
    smoothing_frames: int = 5
    forget_after_frames: int = 30

    def validate(self) -> None:
        """Raises ValueError naming the first figure that cannot work (as Config::validate)."""
        for name in ("hough_dp", "hough_min_dist", "hough_param1", "hough_param2",
                     "plate_center_fraction", "table_ring_px", "table_outlier_sigma",
                     "max_food_height_mm", "grow_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"env classifier parameter {name}: must be a positive number, got {v}")
        for name in ("plate_depth_iqr_mm", "rim_width_m", "rim_rise_mm", "table_step_mm",
                     "segment_height_mm", "segment_color_distance", "ring_gap_px",
                     "occupied_height_mm", "near_rim_m", "near_food_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"env classifier parameter {name}: must be a number >= 0, got {v}")
        for name in ("rim_stack_fraction", "isolated_fraction", "isolated_near_food_fraction",
                     "stack_fraction", "occupied_pixel_fraction", "plate_floor_quantile",
                     "plate_floor_disc"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"env classifier parameter {name}: must be a fraction in 0..1, got {v}")
        if self.plate_min_radius_px < 1 or self.plate_max_radius_px < self.plate_min_radius_px:
            raise ValueError("env classifier parameter plate_max_radius_px: radius range "
                             f"{self.plate_min_radius_px}..{self.plate_max_radius_px} px is empty")
        if self.hough_blur_px < 1 or self.hough_blur_px % 2 == 0:
            raise ValueError("env classifier parameter hough_blur_px: must be an odd number >= 1")
        if not 1 <= self.sectors <= 360:
            raise ValueError("env classifier parameter sectors: must be 1..360")
        if self.max_plate_candidates == 0:
            raise ValueError("env classifier parameter max_plate_candidates: must be >= 1")
        if self.table_ring_stride == 0:
            raise ValueError("env classifier parameter table_ring_stride: must be >= 1")
        if self.height_reference not in ("table", "plate"):
            raise ValueError(f"height_reference {self.height_reference!r} is not table or plate")
        if self.isolated_fraction >= self.stack_fraction:
            raise ValueError("env classifier parameter isolated_fraction: must be below "
                             "stack_fraction (otherwise no item is WALL)")


# Type and range of every parameter the node declares (nodes/env_classifier/src/params.rs),
# the node's own ones included: a parameter file for the node must load here too.
_PARAMS = {
    "hough_dp": (float, 0.1, 10.0), "hough_min_dist": (float, 1.0, 10000.0),
    "hough_param1": (float, 1.0, 1000.0), "hough_param2": (float, 1.0, 1000.0),
    "plate_min_radius_px": (int, 1, 10000), "plate_max_radius_px": (int, 1, 10000),
    "hough_blur_px": (int, 1, 31), "max_plate_candidates": (int, 1, 100),
    "plate_center_fraction": (float, 0.01, 1.0), "plate_depth_iqr_mm": (float, 0.0, 10000.0),
    "rim_width_m": (float, 0.0, 0.2), "refine_edges": (bool, None, None),
    "rim_rise_mm": (float, 0.0, 1000.0), "table_step_mm": (float, 0.0, 1000.0),
    "table_ring_px": (float, 1.0, 1000.0), "table_outlier_sigma": (float, 0.1, 10.0),
    "table_fit_iterations": (int, 0, 100), "table_min_points": (int, 3, 1e7),
    "table_ring_stride": (int, 1, 16), "max_food_height_mm": (float, 1.0, 10000.0),
    "segment_height_mm": (float, 0.0, 1000.0), "segment_color_distance": (float, 0.0, 442.0),
    "min_item_pixels": (int, 0, 1e7), "grow_m": (float, 0.0001, 1.0),
    "ring_gap_px": (float, 0.0, 100.0), "sectors": (int, 1, 360),
    "occupied_height_mm": (float, 0.0, 1000.0), "occupied_pixel_fraction": (float, 0.0, 1.0),
    "height_reference": (str, None, None), "min_sector_pixels": (int, 1, 1e6),
    "plate_floor_quantile": (float, 0.0, 1.0), "plate_floor_disc": (float, 0.1, 1.0),
    "near_rim_m": (float, 0.0, 1.0), "near_food_m": (float, 0.0, 1.0),
    "rim_stack_fraction": (float, 0.0, 1.0), "isolated_fraction": (float, 0.0, 1.0),
    "isolated_near_food_fraction": (float, 0.0, 1.0), "stack_fraction": (float, 0.0, 1.0),
    "smoothing_frames": (int, 1, 1000), "forget_after_frames": (int, 1, 1e6),
    # The node's own parameters (queues, QoS): accepted, not used here.
    "frame_queue": (int, 1, 100), "pending_detections": (int, 1, 100),
    "prepare_ahead": (bool, None, None), "input_qos": (str, None, None),
    "frames_qos": (str, None, None), "max_in_flight": (int, 0, 100),
    "in_flight_timeout_s": (float, 0.001, 60.0), "opencv_threads": (int, 0, 64),
}
_NODE = "env_classifier"


def _checked(name: str, value, origin: str):
    kind, lo, hi = _PARAMS[name]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)  # an integer is fine for a double, as in ROS 2
    ok = isinstance(value, kind) and (kind is bool or not isinstance(value, bool))
    if not ok:
        raise ValueError(f"parameter '{name}' ({origin}): expected {kind.__name__}, got {value!r}")
    if kind in (int, float) and not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"parameter '{name}' ({origin}): {value} is outside [{lo}, {hi}]")
    return value


def _flatten(prefix: str, m, out: list) -> None:
    if not isinstance(m, dict):
        raise ValueError("'ros__parameters' must be a mapping")
    for k, v in m.items():
        full = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            _flatten(full, v, out)
        else:
            out.append((full, v))


def load_config(files=(), overrides=()) -> Config:
    """The configuration of node ``env_classifier`` from ROS 2 parameter files (``/**``
    entries first, then the node's own, file by file) and ``(name, value-text)`` overrides,
    over the defaults; checked like the node checks it."""
    values = {f.name: getattr(Config(), f.name) for f in fields(Config)}
    for path in files:
        doc = yaml.safe_load(Path(path).read_text())
        if not isinstance(doc, dict):
            raise ValueError(f"parameter file {path}: expected a mapping of node names to `ros__parameters`")
        wildcard, own = [], []
        for key, entry in doc.items():
            mine = key in (f"/{_NODE}", _NODE, f"/**/{_NODE}")
            if not mine and key != "/**":
                continue
            if not isinstance(entry, dict) or "ros__parameters" not in entry:
                raise ValueError(f"parameter file {path}: entry '{key}' has no 'ros__parameters'")
            flat: list = []
            _flatten("", entry["ros__parameters"], flat)
            (own if mine else wildcard).extend((k, v, mine) for k, v in flat)
        for name, value, mine in wildcard + own:
            if name in _PARAMS:
                values[name] = _checked(name, value, str(path))
            elif mine:
                raise ValueError(f"parameter '{name}' ({path}) is not a parameter of this node")
    for name, text in overrides:
        if name not in _PARAMS:
            raise ValueError(f"parameter '{name}' (command line) is not a parameter of this node")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = text
        values[name] = _checked(name, value, "command line")
    ref = values["height_reference"].strip().lower()
    if ref not in ("table", "plate"):
        raise ValueError(f"parameter 'height_reference': {values['height_reference']!r} is not table or plate")
    values["height_reference"] = ref
    values["forget_after_frames"] = max(values["forget_after_frames"], 1)
    cfg = Config(**{f.name: values[f.name] for f in fields(Config)})
    cfg.validate()
    return cfg


# --------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------

@dataclass
class Image:
    """A sensor_msgs/Image: size, encoding, row step (bytes) and the bytes."""

    width: int
    height: int
    encoding: str
    step: int
    data: bytes
    is_bigendian: bool = False


@dataclass
class Frame:
    """An RgbdFrame: colour, depth aligned to colour, camera matrix K (row-major 3x3)."""

    color: Image
    depth: Image
    k: tuple


@dataclass
class Item:
    """A detected item: id and box (x, y, width, height) in pixels."""

    id: str
    box: tuple


class FrameError(ValueError):
    """The frame itself cannot be read (the Rust classify_frame's Err)."""


@dataclass
class View:
    """A decoded frame: grey (H, W) uint8, rgb (H, W, 3) uint8, depth (H, W) float32 mm
    with NaN where there is none, and the intrinsics."""

    gray: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def width(self) -> int:
        return self.gray.shape[1]

    @property
    def height(self) -> int:
        return self.gray.shape[0]


# Grey = 0.299 R + 0.587 G + 0.114 B in float32 (the Rust decoder's products, summed in the
# same order), then rounded half up.
_GREY_LUT = [np.float32(w) * np.arange(256, dtype=np.float32) for w in (0.299, 0.587, 0.114)]


def _pixels(img: Image, which: str, bpp: int, dtype, channels: int) -> np.ndarray:
    if img.width == 0 or img.height == 0:
        raise FrameError(f"{which} image is empty ({img.width}x{img.height})")
    min_step = img.width * bpp
    need = img.step * (img.height - 1) + min_step
    if img.step < min_step or len(img.data) < need:
        raise FrameError(f"{which} image: {img.width}x{img.height} needs step >= {min_step} and "
                         f"{need} bytes, has step {img.step} and {len(img.data)} bytes")
    item = bpp // channels
    shape = (img.height, img.width, channels) if channels > 1 else (img.height, img.width)
    strides = (img.step, bpp, item) if channels > 1 else (img.step, bpp)
    return np.ndarray(shape, dtype=dtype, buffer=img.data, strides=strides)


def decode(frame: Frame) -> View:
    """Decodes and checks a frame (rgb8/bgr8 colour; 16UC1/mono16 mm or 32FC1 m depth)."""
    c, d = frame.color, frame.depth
    if c.encoding not in ("rgb8", "bgr8"):
        raise FrameError(f"colour image: unsupported encoding {c.encoding!r} (colour rgb8 or bgr8; "
                         "depth 16UC1, mono16 or 32FC1)")
    rgb = _pixels(c, "colour", 3, np.uint8, 3)
    rgb = np.ascontiguousarray(rgb[:, :, ::-1] if c.encoding == "bgr8" else rgb)
    if d.encoding not in ("16UC1", "mono16", "32FC1"):
        raise FrameError(f"depth image: unsupported encoding {d.encoding!r} (colour rgb8 or bgr8; "
                         "depth 16UC1, mono16 or 32FC1)")
    float_depth = d.encoding == "32FC1"
    order = ">" if d.is_bigendian else "<"
    raw = _pixels(d, "depth", 4 if float_depth else 2, np.dtype(order + ("f4" if float_depth else "u2")), 1)
    if (c.width, c.height) != (d.width, d.height):
        raise FrameError(f"depth {d.width}x{d.height} is not the size of colour {c.width}x{c.height} "
                         "(depth must be aligned to colour)")
    k = frame.k
    fx, fy, cx, cy = float(k[0]), float(k[4]), float(k[2]), float(k[5])
    if not (math.isfinite(fx) and math.isfinite(fy) and fx > 0.0 and fy > 0.0):
        raise FrameError(f"camera_info: focal lengths fx {fx}, fy {fy} must be positive")
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise FrameError(f"camera_info: principal point ({cx}, {cy}) is not finite")
    g = _GREY_LUT[0][rgb[:, :, 0]] + _GREY_LUT[1][rgb[:, :, 1]] + _GREY_LUT[2][rgb[:, :, 2]]
    t = np.floor(g)
    gray = np.clip(t + ((g - t) >= 0.5), 0, 255).astype(np.uint8)
    if float_depth:
        with np.errstate(invalid="ignore", over="ignore"):
            depth = raw.astype(np.float32) * np.float32(1000.0)
            depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
    else:
        depth = raw.astype(np.float32)
        depth[raw == 0] = np.nan
    return View(gray, rgb, depth, fx, fy, cx, cy)


# --------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------

def _select(v: np.ndarray, q: float) -> float:
    """The Rust percentile: the element of rank round((n-1) q) (half away from zero)."""
    n = v.size
    if n == 0:
        return math.nan
    k = min(int(math.floor((n - 1) * q + 0.5)), n - 1)
    return float(np.partition(v, k)[k])


def _median(v: np.ndarray) -> float:
    return _select(v, 0.5)


def _disc(cu: float, cv: float, r: float, w: int, h: int, stride: int):
    """(u, v, squared distance) of the pixels of the disc inside the image, every
    ``stride``-th row and column from the bounding box's corner, row by row."""
    stride = max(stride, 1)
    v0 = int(max(math.floor(cv - r), 0.0))
    v1 = min(int(max(math.ceil(cv + r), 0.0)), h - 1)
    u0 = int(max(math.floor(cu - r), 0.0))
    u1 = min(int(max(math.ceil(cu + r), 0.0)), w - 1)
    if v0 > v1 or u0 > u1:
        e = np.empty(0, np.int64)
        return e, e, np.empty(0)
    us = np.arange(u0, u1 + 1, stride)
    vs = np.arange(v0, v1 + 1, stride)
    d2 = (us - cu)[None, :] ** 2 + (vs - cv)[:, None] ** 2
    iv, iu = np.nonzero(d2 <= r * r)
    return us[iu], vs[iv], d2[iv, iu]


def _heights32(view: View, plane, us, vs, d=None) -> np.ndarray:
    """Height above the table plane (mm, float32 as in the Rust code) at pixels (us, vs)
    (broadcastable index arrays); NaN where there is no depth."""
    a, b, c = plane
    if d is None:
        d = view.depth[vs, us]
    t = (a * us + b * vs + c) * 1000.0
    return (t - d.astype(np.float64)).astype(np.float32)


# --------------------------------------------------------------------------------------
# Plate and table
# --------------------------------------------------------------------------------------

class NoPlate(Exception):
    """Why no plate was found (the message is the Rust NoPlate's)."""


@dataclass
class PlateFound:
    u: float
    v: float
    radius_px: float
    rim_px: float
    depth_m: float
    plane: tuple  # (a, b, c): depth (m) = a u + b v + c
    inliers: int
    rms: float


def _fit(u, v, d):
    """Least squares depth = a u + b v + c on centred coordinates; None when degenerate."""
    n = u.size
    if n < 3:
        return None
    mu, mv, md = u.mean(), v.mean(), d.mean()
    cu, cv, cd = u - mu, v - mv, d - md
    suu, suv, svv = cu @ cu, cu @ cv, cv @ cv
    sud, svd = cu @ cd, cv @ cd
    det = suu * svv - suv * suv
    if not math.isfinite(det) or abs(det) <= 1e-9 * max(suu * svv, 1e-300):
        return None
    a = (sud * svv - svd * suv) / det
    b = (svd * suu - sud * suv) / det
    c = md - a * mu - b * mv
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return None
    return float(a), float(b), float(c)


def fit_plane_robust(u, v, d, sigma: float, iterations: int, min_points: int):
    """Fit, drop points beyond ``sigma`` standard deviations of the residuals, refit,
    ``iterations`` times; returns (plane, inliers, rms) or None."""
    min_points = max(min_points, 3)
    if u.size < min_points:
        return None
    keep = np.ones(u.size, bool)
    plane = _fit(u, v, d)
    if plane is None:
        return None
    for _ in range(iterations):
        a, b, c = plane
        res = d - (a * u + b * v + c)
        kept = res[keep]
        sd = math.sqrt(float(kept @ kept) / max(kept.size, 1))
        nxt = np.abs(res) <= max(sigma * sd, 1e-4)  # depth is quantised to 1 mm
        if np.array_equal(nxt, keep) or np.count_nonzero(nxt) < min_points:
            break
        keep = nxt
        plane = _fit(u[keep], v[keep], d[keep])
        if plane is None:
            return None
    a, b, c = plane
    r = (d - (a * u + b * v + c))[keep]
    return plane, int(keep.sum()), math.sqrt(float(r @ r) / max(r.size, 1))


# 180 directions of the radial profile (math.cos/sin: the C library's, as Rust's f64 uses).
_RING_COS = np.array([math.cos(k * math.tau / 180) for k in range(180)])
_RING_SIN = np.array([math.sin(k * math.tau / 180) for k in range(180)])


def _refine_edges(view: View, cfg: Config, cu: float, cv: float, r: float, floor_mm: float):
    """(rim radius, outer radius) px from the radial depth profile: medians of 180 samples
    on circles from r/2 to 1.6 r, 1 px apart."""
    radii = r * 0.5 + np.arange(int(r * 1.1) + 2)
    radii = radii[radii <= r * 1.6]
    us = cu + radii[:, None] * _RING_COS[None, :]
    vs = cv + radii[:, None] * _RING_SIN[None, :]
    inside = (us >= 0) & (vs >= 0) & (us < view.width) & (vs < view.height)
    d = np.full(us.shape, np.nan)
    d[inside] = view.depth[vs[inside].astype(np.intp), us[inside].astype(np.intp)]
    n = np.count_nonzero(np.isfinite(d), axis=1)
    d.sort(axis=1)  # NaN last
    k = np.floor(np.maximum(n - 1, 0) * 0.5 + 0.5).astype(np.intp)
    med = np.where(n >= 45, d[np.arange(len(radii)), k], np.nan)
    with np.errstate(invalid="ignore"):
        table = med > floor_mm + cfg.table_step_mm
        edge = (med < floor_mm - cfg.rim_rise_mm) | table
    outer, rim = r, None
    hits = np.flatnonzero(table)
    stop = hits[0] if hits.size else len(radii) - 1
    if hits.size:
        outer = float(radii[hits[0]])
    first = np.flatnonzero(edge[: stop + 1])
    if first.size:
        rim = float(radii[first[0]])
    return min(rim if rim is not None else outer, outer), outer


def find_plate(view: View, cfg: Config) -> PlateFound:
    """The plate circle and the table plane; raises NoPlate."""
    w, h = view.width, view.height
    try:
        src = cv2.medianBlur(view.gray, cfg.hough_blur_px) if cfg.hough_blur_px > 1 else view.gray
        circles = cv2.HoughCircles(src, cv2.HOUGH_GRADIENT, cfg.hough_dp, cfg.hough_min_dist,
                                   param1=cfg.hough_param1, param2=cfg.hough_param2,
                                   minRadius=cfg.plate_min_radius_px,
                                   maxRadius=cfg.plate_max_radius_px)
    except cv2.error as e:
        raise NoPlate(f"OpenCV: {e}") from e
    if circles is None or circles.size == 0:
        raise NoPlate(f"no circle of radius {cfg.plate_min_radius_px}..{cfg.plate_max_radius_px} "
                      "px in the colour image")
    circles = circles.reshape(-1, 3)
    best = None
    chosen = None
    for cu, cv, r in circles[: cfg.max_plate_candidates].astype(np.float64):
        cu, cv, r = float(cu), float(cv), float(r)
        us, vs, _ = _disc(cu, cv, r * cfg.plate_center_fraction, w, h, 2)
        depths = view.depth[vs, us]
        depths = depths[np.isfinite(depths)].astype(np.float64)
        valid = depths.size / max(us.size, 1)
        iqr = _select(depths, 0.75) - _select(depths, 0.25) if depths.size >= 8 else math.inf
        if best is None or iqr < best[0]:
            best = (iqr, valid * 100.0)
        if valid >= 0.3 and iqr <= cfg.plate_depth_iqr_mm:
            chosen = (cu, cv, r, _median(depths) / 1000.0)
            break
    if chosen is None:
        best_iqr, best_valid = best if best is not None else (math.inf, 0.0)
        raise NoPlate(f"{len(circles)} circle(s) found, none with consistent depth at the centre "
                      f"(best inter-quartile range {best_iqr:.1f} mm, {best_valid:.0f}% of pixels "
                      "with depth)")
    cu, cv, r, depth_m = chosen
    if cfg.refine_edges:
        rim_px, r = _refine_edges(view, cfg, cu, cv, r, depth_m * 1000.0)
    else:
        rim_px = max(r - cfg.rim_width_m * view.fx / max(depth_m, 1e-3), 1.0)
    # The table ring r .. r + table_ring_px outside the circle.
    stride = cfg.table_ring_stride
    us, vs, d2 = _disc(cu, cv, r + cfg.table_ring_px, w, h, stride)
    ring = d2 >= r * r
    us, vs = us[ring], vs[ring]
    d = view.depth[vs, us]
    ok = np.isfinite(d)
    us, vs, d = us[ok].astype(np.float64), vs[ok].astype(np.float64), d[ok].astype(np.float64) / 1000.0
    need = max(cfg.table_min_points // (stride * stride), 3)
    if us.size < need:
        raise NoPlate(f"table ring around the plate has {us.size} pixels with depth (need {need})")
    fit = fit_plane_robust(us, vs, d, cfg.table_outlier_sigma, cfg.table_fit_iterations, need)
    if fit is None:
        raise NoPlate("table plane fit failed")
    plane, inliers, rms = fit
    return PlateFound(cu, cv, r, rim_px, depth_m, plane, inliers, rms)


def _plate_floor(view: View, cfg: Config, plate: PlateFound, items) -> float:
    """Height (mm above the table) of the plate's floor: ``plate_floor_quantile`` of its
    surface outside every item box, within ``plate_floor_disc`` of the rim radius."""
    us, vs, _ = _disc(plate.u, plate.v, plate.rim_px * cfg.plate_floor_disc, view.width, view.height, 2)
    hs = _heights32(view, plate.plane, us, vs)
    free = np.ones(us.size, bool)
    for it in items:
        x, y, bw, bh = it.box
        free &= ~((us >= x) & (us < min(x + bw, 0xFFFFFFFF)) & (vs >= y) & (vs < min(y + bh, 0xFFFFFFFF)))
    sel = hs[free]
    sel = sel[np.isfinite(sel)]
    if sel.size < 50:  # the boxes cover the plate: the whole floor
        sel = hs[np.isfinite(hs)]
    m = _select(sel.astype(np.float64), cfg.plate_floor_quantile)
    return m if math.isfinite(m) else 0.0


# --------------------------------------------------------------------------------------
# Items
# --------------------------------------------------------------------------------------

_K3 = np.ones((3, 3), np.uint8)


def _largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component (ties: the one reached first row by row)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros_like(mask)
    areas = stats[1:, cv2.CC_STAT_AREA]
    ties = np.flatnonzero(areas == areas.max()) + 1
    if ties.size > 1:
        flat = labels.ravel()
        first = [np.argmax(flat == t) for t in ties]
        best = ties[int(np.argmin(first))]
    else:
        best = ties[0]
    return (labels == best).astype(np.uint8)


@dataclass
class Segment:
    x0: int
    y0: int
    mask: np.ndarray  # window (h, w), 1 = item
    heights: np.ndarray  # window, mm above the floor, NaN: none / occluder
    pixels: int
    centroid: tuple
    centre_m: tuple
    m_per_px: float
    grow_px: float


class _Ctx:
    def __init__(self, cfg: Config, view: View, plate: PlateFound, floor: float):
        self.cfg, self.view, self.plate, self.floor = cfg, view, plate, floor
        self.reference = floor if cfg.height_reference == "plate" else 0.0

    def heights(self, x0, x1, y0, y1) -> np.ndarray:
        """Height above the plate floor (mm, float64) over a window; NaN for no depth and
        above max_food_height_mm (an occluder)."""
        us = np.arange(x0, x1, dtype=np.float64)[None, :]
        vs = np.arange(y0, y1, dtype=np.float64)[:, None]
        h = _heights32(self.view, self.plate.plane, us, vs, self.view.depth[y0:y1, x0:x1])
        h = h.astype(np.float64) - self.floor
        with np.errstate(invalid="ignore"):
            h[~(np.isfinite(h) & (h <= self.cfg.max_food_height_mm))] = np.nan
        return h

    def rim_d2(self, x0, x1, y0, y1) -> np.ndarray:
        us = np.arange(x0, x1, dtype=np.float64)[None, :]
        vs = np.arange(y0, y1, dtype=np.float64)[:, None]
        return (us - self.plate.u) ** 2 + (vs - self.plate.v) ** 2

    def segment(self, it: Item) -> Segment:
        cfg, view = self.cfg, self.view
        w, h = view.width, view.height
        bx, by, bw, bh = it.box
        bx0, by0 = bx, by
        bx1, by1 = min(bx + bw, w), min(by + bh, h)
        if bx0 >= bx1 or by0 >= by1:
            raise ValueError(f"box ({bx}, {by}, {bw}x{bh}) is empty or outside the {w}x{h} image")
        # Depth at the item: the median of the box (the plate's if the box has none).
        ds = view.depth[by0:by1, bx0:bx1]
        z = _median(ds[np.isfinite(ds)].astype(np.float64))
        z = z / 1000.0 if math.isfinite(z) and z > 0.0 else self.plate.depth_m
        m_per_px = z / view.fx
        grow_px = cfg.grow_m / m_per_px
        pad = math.ceil(grow_px) + 2
        x0, y0 = max(bx0 - pad, 0), max(by0 - pad, 0)
        x1, y1 = min(bx1 + pad, w), min(by1 + pad, h)
        hw = self.heights(x0, x1, y0, y1)
        # The box border (2 px): its median height and colour are the item's surroundings.
        hb = hw[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0]
        cb = view.rgb[by0:by1, bx0:bx1].astype(np.float64)
        rows, cols = np.arange(by1 - by0), np.arange(bx1 - bx0)
        edge = ((rows < 2) | (rows + 2 >= by1 - by0))[:, None] | ((cols < 2) | (cols + 2 >= bx1 - bx0))[None, :]
        border_h = hb[edge]
        base = _median(border_h[np.isfinite(border_h)])
        base = base if math.isfinite(base) else 0.0
        bc = [_median(cb[:, :, k][edge]) for k in range(3)]
        dc = np.sqrt((cb[:, :, 0] - bc[0]) ** 2 + (cb[:, :, 1] - bc[1]) ** 2 + (cb[:, :, 2] - bc[2]) ** 2)
        with np.errstate(invalid="ignore"):
            item = (hb > base + cfg.segment_height_mm) | (dc > cfg.segment_color_distance)
        item &= self.rim_d2(bx0, bx1, by0, by1) < self.plate.rim_px * self.plate.rim_px
        mask = np.zeros(hw.shape, np.uint8)
        mask[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0] = item
        # 3x3 opening (pixels outside the window count as background); items thinner than
        # 3 px would vanish: keep the raw mask then.
        opened = cv2.dilate(cv2.erode(mask, _K3, borderType=cv2.BORDER_CONSTANT, borderValue=0),
                            _K3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        mask = _largest_component(opened if opened.any() else mask)
        pixels = int(np.count_nonzero(mask))
        if pixels < cfg.min_item_pixels:
            # The box's inscribed ellipse stands in for the item.
            cu, cv = (bx0 + bx1) / 2.0, (by0 + by1) / 2.0
            ru, rv = max((bx1 - bx0) / 2.0, 0.5), max((by1 - by0) / 2.0, 0.5)
            eu = ((np.arange(bx0, bx1) + 0.5 - cu) / ru) ** 2
            ev = ((np.arange(by0, by1) + 0.5 - cv) / rv) ** 2
            mask[:] = 0
            mask[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0] = eu[None, :] + ev[:, None] <= 1.0
            pixels = 0
        ys, xs = np.nonzero(mask)
        if xs.size == 0:
            raise ValueError("no item pixels in the box")
        centroid = ((x0 * xs.size + int(xs.sum())) / xs.size, (y0 * ys.size + int(ys.sum())) / ys.size)
        centre_m = ((centroid[0] - view.cx) * m_per_px, (centroid[1] - view.cy) * m_per_px)
        return Segment(x0, y0, mask, hw, pixels, centroid, centre_m, m_per_px, grow_px)

    def label(self, id_: str, seg: Segment, near_food: bool) -> dict:
        cfg, plate = self.cfg, self.plate
        n = cfg.sectors
        wh, ww = seg.mask.shape
        item = seg.mask != 0
        inv = np.where(item, 0, 255).astype(np.uint8)
        dist = cv2.distanceTransform(inv, cv2.DIST_L2, cv2.DIST_MASK_5).astype(np.float64)
        d2 = self.rim_d2(seg.x0, seg.x0 + ww, seg.y0, seg.y0 + wh)
        rim_m = (plate.rim_px - np.sqrt(d2[item])) * seg.m_per_px
        near_rim = bool(np.any(rim_m <= cfg.near_rim_m))
        ring = ~item & (dist > cfg.ring_gap_px) & (dist <= seg.grow_px)
        vs, us = np.nonzero(ring)
        ang = np.arctan2(vs + seg.y0 - seg.centroid[1], us + seg.x0 - seg.centroid[0])
        s = np.floor((ang + math.pi) / math.tau * n).astype(np.intp) % n
        inside = d2[vs, us] < plate.rim_px * plate.rim_px
        touches = np.zeros(n, bool)
        touches[s[~inside]] = True
        hh = seg.heights[vs[inside], us[inside]]
        s_in = s[inside]
        ok = np.isfinite(hh)
        vals, s_in = hh[ok] + self.floor - self.reference, s_in[ok]
        count = np.bincount(s_in, minlength=n)
        raised = np.bincount(s_in, weights=vals > cfg.occupied_height_mm, minlength=n)
        order = np.lexsort((vals, s_in))
        sorted_vals = vals[order]
        start = np.cumsum(count) - count
        k = start + np.floor(np.maximum(count - 1, 0) * 0.5 + 0.5).astype(np.intp)
        med = np.full(n, np.nan)
        med[count > 0] = sorted_vals[k[count > 0]]
        counted = touches | (count >= cfg.min_sector_pixels)
        occupied = touches | (counted & (raised >= cfg.occupied_pixel_fraction * count) & (raised > 0))
        sectors = [{"counted": bool(counted[j]), "touches_rim": bool(touches[j]),
                    "occupied": bool(occupied[j]), "median_height_mm": _num(med[j])}
                   for j in range(n)]
        n_counted = int(counted.sum())
        if n_counted == 0:
            r = _unknown(id_, "no depth around the item")
            r["sectors"] = sectors
            return r
        occ = int(occupied.sum()) / n_counted
        if near_rim:
            raw = STACK if occ >= cfg.rim_stack_fraction else WALL
        else:
            iso = cfg.isolated_near_food_fraction if near_food else cfg.isolated_fraction
            raw = ISOLATED if occ <= iso else STACK if occ >= cfg.stack_fraction else WALL
        return {"id": id_, "raw": raw, "near_rim": near_rim, "near_food": near_food,
                "occupied_fraction": occ, "item_pixels": seg.pixels, "unknown_reason": None,
                "sectors": sectors}


def _dist(p, q) -> float:
    dx, dy = p[0] - q[0], p[1] - q[1]
    return math.sqrt(dx * dx + dy * dy)  # not hypot: the Rust sum of squares, bit for bit


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _f32(x: float) -> float:
    """x rounded to float32, as the Rust Plate message's f32 fields hold it."""
    return float(np.float32(x))


def _unknown(id_: str, why: str) -> dict:
    return {"id": id_, "raw": UNKNOWN, "near_rim": False, "near_food": False,
            "occupied_fraction": None, "item_pixels": 0, "unknown_reason": why, "sectors": []}


def classify_frame(cfg: Config, frame: Frame, items: list) -> dict:
    """One frame, no smoothing: {"no_plate": reason or None, "plate": {...}, "items": [...]}
    (the items as the Rust ItemReport, NaN as None). Raises FrameError for an unreadable
    frame; a frame without a plate gives UNKNOWN items."""
    view = decode(frame)
    try:
        plate = find_plate(view, cfg)
    except NoPlate as e:
        return {"no_plate": str(e),
                "plate": {"found": False, "center_u": 0.0, "center_v": 0.0, "radius_px": 0.0,
                          "table_plane": [0.0, 0.0, 0.0]},
                "items": [_unknown(it.id, f"no plate: {e}") for it in items]}
    ctx = _Ctx(cfg, view, plate, _plate_floor(view, cfg, plate, items))
    segs = []  # every item first: near-food needs every centre
    for it in items:
        try:
            segs.append(ctx.segment(it))
        except ValueError as e:
            segs.append(str(e))
    reports = []
    for i, (it, seg) in enumerate(zip(items, segs)):
        if isinstance(seg, str):
            reports.append(_unknown(it.id, seg))
            continue
        near_food = any(_dist(o.centre_m, seg.centre_m) <= cfg.near_food_m
                        for j, o in enumerate(segs) if j != i and not isinstance(o, str))
        reports.append(ctx.label(it.id, seg, near_food))
    return {"no_plate": None,
            "plate": {"found": True, "center_u": _f32(plate.u), "center_v": _f32(plate.v),
                      "radius_px": _f32(plate.radius_px),
                      "table_plane": [_f32(x) for x in plate.plane]},
            "items": reports}


# --------------------------------------------------------------------------------------
# Evaluation CLI (as feeding-env-classifier-eval)
# --------------------------------------------------------------------------------------

def load_plate(directory: Path, stem: str):
    """(meta, frame, items) of one plate of an evaluation set."""
    meta = json.loads((directory / f"{stem}.json").read_text())
    w, h = meta["width"], meta["height"]
    frame = Frame(Image(w, h, "rgb8", w * 3, (directory / f"{stem}.rgb").read_bytes()),
                  Image(w, h, "16UC1", w * 2, (directory / f"{stem}.depth").read_bytes()),
                  tuple(meta["k"]))
    items = [Item(it["id"], tuple(it["box"])) for it in meta["items"]]
    return meta, frame, items


def _fmt0(x) -> str:
    return "NaN" if x is None else f"{x:.0f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("eval_dir", type=Path)
    p.add_argument("--params-file", action="append", default=[], type=Path)
    p.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME:=VALUE")
    p.add_argument("--dump", type=Path)
    p.add_argument("--reps", type=int, default=1)
    p.add_argument("--verbose", "-v", action="store_true")
    a = p.parse_args(argv)
    if a.reps < 1:
        p.error(f"--reps {a.reps}: not a count >= 1")
    overrides = []
    for kv in a.overrides:
        if ":=" not in kv:
            p.error("-p needs name:=value")
        overrides.append(tuple(kv.split(":=", 1)))
    cfg = load_config(a.params_file, overrides)
    index = json.loads((a.eval_dir / "index.json").read_text())
    show_errors = a.verbose or os.environ.get("EVAL_SHOW_ERRORS") is not None
    confusion = [[0] * 4 for _ in range(4)]  # [truth][predicted]
    no_plate = 0
    dumped = []
    t0 = time.perf_counter()
    for stem in index["plates"]:
        meta, frame, items = load_plate(a.eval_dir, stem)
        times = []
        for _ in range(a.reps):
            t = time.perf_counter()
            c = classify_frame(cfg, frame, items)
            times.append((time.perf_counter() - t) * 1000.0)
        times.sort()
        if a.dump:
            dumped.append({"stem": stem, "classify_ms": times[len(times) // 2], **c})
        if c["no_plate"] is not None:
            no_plate += 1
            print(f"{stem} (seed {meta['seed']}): no plate: {c['no_plate']}", file=sys.stderr)
        if a.verbose:
            pl = c["plate"]
            print(f"{stem}: plate found {str(pl['found']).lower()} at ({pl['center_u']:.1f}, "
                  f"{pl['center_v']:.1f}) r {pl['radius_px']:.1f} px, plane {pl['table_plane']}",
                  file=sys.stderr)
        for it, rep in zip(meta["items"], c["items"]):
            truth, pred = min(it["environment"], 3), min(rep["raw"], 3)
            confusion[truth][pred] += 1
            if a.verbose or (truth != pred and show_errors):
                marks = "".join("." if not s["counted"] else "R" if s["touches_rim"]
                                else "#" if s["occupied"] else "-" for s in rep["sectors"])
                heights = " ".join(_fmt0(s["median_height_mm"]) for s in rep["sectors"])
                occ = rep["occupied_fraction"]
                why = f" ({rep['unknown_reason']})" if rep["unknown_reason"] else ""
                print(f"{stem} {it['id']:>8} {it['food']:>13} truth {NAMES[truth]:>8} got "
                      f"{NAMES[pred]:>8} {'  ' if truth == pred else 'XX'} rim {int(rep['near_rim'])} "
                      f"food {int(rep['near_food'])} occ {'NaN' if occ is None else f'{occ:.2f}'} "
                      f"px {rep['item_pixels']} [{marks}] h [{heights}]{why}", file=sys.stderr)
    n_plates = len(index["plates"])
    total = sum(map(sum, confusion))
    right = sum(confusion[k][k] for k in range(4))
    accuracy = right / total if total else 0.0
    print(f"{n_plates} plates, {total} items, {no_plate} plates without a plate found, "
          f"{(time.perf_counter() - t0) * 1000.0 / max(n_plates, 1):.1f} ms per plate")
    print("confusion (rows: truth, columns: classifier)")
    print(f"{'':>10} {NAMES[0]:>8} {NAMES[1]:>8} {NAMES[2]:>8} {NAMES[3]:>8}")
    for t in range(1, 4):
        print(f"{NAMES[t]:>10} " + " ".join(f"{x:>8}" for x in confusion[t]))
    print(f"accuracy {accuracy:.3f} ({right}/{total})")
    print(json.dumps({"plates": n_plates, "items": total, "correct": right, "accuracy": accuracy,
                      "no_plate": no_plate, "confusion": confusion}, separators=(",", ":")))
    if a.dump:
        a.dump.write_text(json.dumps({"classifier": "python", "reps": a.reps, "plates": dumped},
                                     indent=2, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
