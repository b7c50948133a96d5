"""The SPANet crop, exactly as the Rust node makes it (nodes/spanet/src/crop.rs), in numpy.

A square window centred on the item's box (the box clipped to the image first), side =
the box's long side * (1 + 2 * margin), scaled to the model input; bilinear sampling at
the input's pixel centres; outside the image the crop is padded with the card's pad colour.
Coordinates are continuous image pixels with pixel centres at .5 (pixel k spans [k, k+1]),
as in crop.rs. Training, evaluation and the tests use this, so the network sees what the
node feeds it. Pure numpy (no torch), so it can be used anywhere.
"""

import math
from dataclasses import dataclass

import numpy as np


def round_u8(x: np.ndarray) -> np.ndarray:
    """node_shell::pixels::round_u8 on float32 values: 0 at or below 0 (and NaN), 255 from
    255.5, else the integer part plus one when the fraction is at least 0.5."""
    x = np.asarray(x, dtype=np.float32)
    t = np.floor(np.clip(np.nan_to_num(x, nan=0.0), 0.0, 255.0))
    up = (x - t) >= np.float32(0.5)
    r = t + up
    r = np.where(np.isnan(x) | (x <= 0), 0, r)
    r = np.where(x >= 255.5, 255, r)
    return np.clip(r, 0, 255).astype(np.uint8)


class CropError(ValueError):
    """A box or setting that cannot give a crop (the message says which)."""


@dataclass(frozen=True)
class Crop:
    """One item's crop: window left/top (image px, may be negative), side, scale
    (input px per image px) and the model input side."""

    x0: float
    y0: float
    side: float
    scale: float
    input_size: int

    @classmethod
    def new(cls, box, image_w: int, image_h: int, input_size: int, margin: float) -> "Crop":
        """``box`` = (x, y, width, height) in whole pixels, as a sensor_msgs RegionOfInterest."""
        if input_size <= 0 or not math.isfinite(margin) or margin < 0:
            raise CropError(f"bad crop settings: input_size {input_size} margin {margin}")
        bx, by, bw, bh = (int(v) for v in box)
        if bw <= 0 or bh <= 0:
            raise CropError(f"box {bw}x{bh} at ({bx}, {by}) has no area")
        if bx < 0 or by < 0:
            raise CropError(f"box at ({bx}, {by}): negative offsets (RegionOfInterest is unsigned)")
        if bx >= image_w or by >= image_h:
            raise CropError(f"box at ({bx}, {by}) lies outside the {image_w}x{image_h} image")
        x1 = min(float(bx) + float(bw), float(image_w))
        y1 = min(float(by) + float(bh), float(image_h))
        w, h = x1 - float(bx), y1 - float(by)
        side = max(w, h) * (1.0 + 2.0 * margin)
        cx, cy = float(bx) + w / 2.0, float(by) + h / 2.0
        return cls(cx - side / 2.0, cy - side / 2.0, side, input_size / side, int(input_size))

    def to_input(self, u, v):
        """Image pixel -> model-input pixel (continuous)."""
        return (u - self.x0) * self.scale, (v - self.y0) * self.scale

    def to_image(self, x, y):
        """Model-input pixel -> image pixel (continuous)."""
        return x / self.scale + self.x0, y / self.scale + self.y0

    def normalised_to_image(self, nx, ny):
        """A point normalised to the crop ([0, 1] across the input, SPANet's axis end
        points) -> image pixel."""
        return self.to_image(nx * self.input_size, ny * self.input_size)

    def image_to_normalised(self, u, v):
        """Image pixel -> point normalised to the crop (the inverse of the above)."""
        x, y = self.to_input(u, v)
        return x / self.input_size, y / self.input_size

    def sample_rgb(self, rgb: np.ndarray, pad=(0, 0, 0)) -> np.ndarray:
        """The crop (input_size x input_size x 3 uint8) of an H x W x 3 uint8 image,
        computed as crop.rs ``sample_rgb_into`` does: sample positions and tap indices in
        float64, the interpolation ``a + (b - a) * f`` in float32 (columns, then rows), and
        node_shell's ``round_u8`` (half up, clamped to 0..255)."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise CropError(f"expected an H x W x 3 image, got shape {rgb.shape}")
        h, w = rgb.shape[:2]
        n = self.input_size
        idx = np.arange(n, dtype=np.float64) + 0.5
        u, _ = self.to_image(idx, idx)
        _, v = self.to_image(idx, idx)
        u = u - 0.5
        v = v - 0.5
        uu, vv = np.meshgrid(u, v)  # [y, x]
        outside = (uu < -0.5) | (vv < -0.5) | (uu > w - 0.5) | (vv > h - 0.5)
        u0 = np.clip(np.floor(uu), 0.0, w - 1.0)
        v0 = np.clip(np.floor(vv), 0.0, h - 1.0)
        u1 = np.minimum(u0 + 1.0, w - 1.0)
        v1 = np.minimum(v0 + 1.0, h - 1.0)
        fu = np.clip(uu - u0, 0.0, 1.0).astype(np.float32)[..., None]
        fv = np.clip(vv - v0, 0.0, 1.0).astype(np.float32)[..., None]
        iu0, iu1, iv0, iv1 = (a.astype(np.int64) for a in (u0, u1, v0, v1))
        img = rgb.astype(np.float32)
        a, b = img[iv0, iu0], img[iv0, iu1]
        d, e = img[iv1, iu0], img[iv1, iu1]
        top = a + (b - a) * fu
        bottom = d + (e - d) * fu
        val = top + (bottom - top) * fv
        out = round_u8(val)
        out[outside] = np.asarray(pad, dtype=np.uint8)
        return out
