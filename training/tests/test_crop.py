"""The Python crop (training/crop.py) against crop.rs: the same window, the same mapping
both ways, and byte-identical pixels against a literal transcription of crop.rs's loop."""

import math

import numpy as np
import pytest

from crop import Crop, CropError


def rust_window(box, image_w, image_h, input_size, margin):
    """crop.rs Crop::new, line by line."""
    x, y, w, h = box
    x1 = min(float(x) + float(w), float(image_w))
    y1 = min(float(y) + float(h), float(image_h))
    bx, by = float(x), float(y)
    w, h = x1 - bx, y1 - by
    side = max(w, h) * (1.0 + 2.0 * margin)
    cx, cy = bx + w / 2.0, by + h / 2.0
    return cx - side / 2.0, cy - side / 2.0, side, input_size / side


def rust_sample(c: Crop, rgb, pad):
    """crop.rs sample_rgb_into, pixel by pixel (slow; small crops only): positions in f64,
    the interpolation in f32, node_shell's round_u8."""
    f32 = np.float32
    h, w = rgb.shape[:2]
    n = c.input_size
    out = np.zeros((n, n, 3), np.uint8)
    for yy in range(n):
        for xx in range(n):
            u, v = (xx + 0.5) / c.scale + c.x0, (yy + 0.5) / c.scale + c.y0
            u, v = u - 0.5, v - 0.5
            if u < -0.5 or v < -0.5 or u > w - 0.5 or v > h - 0.5:
                out[yy, xx] = pad
                continue
            u0 = min(max(math.floor(u), 0.0), w - 1.0)
            v0 = min(max(math.floor(v), 0.0), h - 1.0)
            u1, v1 = min(u0 + 1.0, w - 1.0), min(v0 + 1.0, h - 1.0)
            fu, fv = f32(min(max(u - u0, 0.0), 1.0)), f32(min(max(v - v0, 0.0), 1.0))
            for ch in range(3):
                at = lambda uu, vv: f32(rgb[int(vv), int(uu), ch])  # noqa: E731
                a, b, d, e = at(u0, v0), at(u1, v0), at(u0, v1), at(u1, v1)
                top = f32(a + f32((b - a) * fu))
                bottom = f32(d + f32((e - d) * fu))
                val = f32(top + f32((bottom - top) * fv))
                if val <= 0:
                    r = 0
                elif val >= 255.5:
                    r = 255
                else:
                    t = math.floor(val)
                    r = t + (1 if f32(val - f32(t)) >= 0.5 else 0)
                out[yy, xx, ch] = min(r, 255)
    return out


BOXES = [(100, 200, 120, 30), (300, 50, 25, 140), (0, 0, 60, 40), (600, 440, 40, 40), (620, 100, 60, 20)]


@pytest.mark.parametrize("box", BOXES)
def test_window_and_round_trip_match_crop_rs(box):
    c = Crop.new(box, 640, 480, 144, 0.1)
    x0, y0, side, scale = rust_window(box, 640, 480, 144, 0.1)
    assert (c.x0, c.y0, c.side, c.scale) == (x0, y0, side, scale)
    rng = np.random.default_rng(0)
    for u, v in [(box[0], box[1]), (box[0] + 5.5, box[1] + 3.25), *rng.uniform(-50, 700, (20, 2))]:
        x, y = c.to_input(u, v)
        u2, v2 = c.to_image(x, y)
        assert abs(u - u2) < 1e-9 and abs(v - v2) < 1e-9
        nx, ny = c.image_to_normalised(u, v)
        u3, v3 = c.normalised_to_image(nx, ny)
        assert abs(u - u3) < 1e-9 and abs(v - v3) < 1e-9
    # The clipped box's centre maps to the input's centre (crop.rs's own test).
    cx = box[0] + min(box[2], 640 - box[0]) / 2.0
    cy = box[1] + min(box[3], 480 - box[1]) / 2.0
    x, y = c.to_input(cx, cy)
    assert abs(x - 72.0) < 1e-9 and abs(y - 72.0) < 1e-9


def test_pixels_match_the_rust_loop_byte_for_byte():
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    for box, size, margin in [((10, 12, 30, 20), 24, 0.1), ((0, 0, 15, 25), 17, 0.3), ((70, 50, 10, 10), 20, 0.5),
                              ((33, 5, 7, 40), 31, 0.0)]:
        c = Crop.new(box, 80, 60, size, margin)
        assert np.array_equal(c.sample_rgb(rgb, (1, 2, 3)), rust_sample(c, rgb, (1, 2, 3))), box


def test_crop_rs_unit_test_cases():
    # crop.rs sampled_pixels_come_from_the_right_place.
    w, h = 200, 100
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = np.arange(w)[None, :]
    rgb[..., 1] = np.arange(h)[:, None]
    rgb[..., 2] = 7
    out = Crop.new((50, 20, 40, 40), w, h, 40, 0.0).sample_rgb(rgb, (0, 0, 0))
    assert list(out[5, 10]) == [60, 25, 7]
    out = Crop.new((0, 0, 20, 20), w, h, 40, 0.5).sample_rgb(rgb, (1, 2, 3))
    assert list(out[0, 0]) == [1, 2, 3]


def test_bad_boxes_are_errors():
    with pytest.raises(CropError, match="no area"):
        Crop.new((10, 10, 0, 5), 640, 480, 144, 0.1)
    with pytest.raises(CropError, match="outside"):
        Crop.new((700, 10, 5, 5), 640, 480, 144, 0.1)
    with pytest.raises(CropError, match="settings"):
        Crop.new((1, 1, 5, 5), 640, 480, 0, 0.1)
    with pytest.raises(CropError, match="settings"):
        Crop.new((1, 1, 5, 5), 640, 480, 9, float("nan"))
