"""The Python peer of the environment classifier (bench/env_classifier_py.py, OpenCV + NumPy)
computes what the Rust node computes, on the same frames.

Renders 12 plates from the MuJoCo bridge's home pose (seeds 4000..4011: not the accuracy
test's 3000..3029 nor the tuning seeds), classifies them with ``feeding-env-classifier-eval
--dump`` and with ``python bench/env_classifier_py.py --dump``, and compares the dumps plate
by plate: the same plates found (or not, for the same reason), the circle's centre and
radius, the table plane (as depth at the image corners and the plate centre), and per item
the label, the near-rim / near-food flags, the occupied fraction and the sectors. Once with
config/env_classifier.yaml (the tuned figures) and once with the built-in defaults (the
lab's reference figures, whose 100..150 px radius range does not fit the simulator's
~200 px plate: there both must agree that there is no plate, for the same reason).

The Rust node links Debian's OpenCV 4.6, the Python peer the pip wheel (4.14); the only
OpenCV calls are medianBlur, HoughCircles, erode/dilate, connectedComponents and
distanceTransform, whose results are expected to be the same on these frames, so the test
asks for every item to agree.
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, in_ci

os.environ.setdefault("MUJOCO_GL", "osmesa")

PLATES = 12
FIRST_SEED = 4000
PARAMS = REPO_ROOT / "config" / "env_classifier.yaml"
PEER = REPO_ROOT / "bench" / "env_classifier_py.py"
# The same arithmetic on the same pixels: a circle or plane that differs at all would come
# from a different OpenCV result, and these bounds are well below what would change a label.
MAX_CENTRE_PX = 0.5
MAX_RADIUS_PX = 0.5
MAX_PLANE_MM = 0.05
MAX_OCCUPIED_DIFF = 1e-9
# Every item must get the same label (see the module docstring).
MIN_LABEL_AGREEMENT = 1.0


def _need(module: str):
    try:
        __import__(module)
    except ImportError:
        msg = f"{module} is not installed (.venv: pip install -r tests/requirements.txt)"
        pytest.fail(msg) if in_ci() else pytest.skip(msg)


@pytest.fixture(scope="module")
def eval_set(tmp_path_factory):
    _need("mujoco")
    _need("cv2")
    out = tmp_path_factory.mktemp("peer") / "eval_set"
    render = subprocess.run(
        [sys.executable, str(REPO_ROOT / "nodes" / "env_classifier" / "tools" / "render_eval_set.py"),
         str(out), "--plates", str(PLATES), "--seed", str(FIRST_SEED)],
        capture_output=True, text=True, timeout=600, cwd=REPO_ROOT)
    assert render.returncode == 0, f"rendering failed:\n{render.stderr[-4000:]}"
    return out


def _run(args, what):
    run = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=300,
                         cwd=REPO_ROOT)
    assert run.returncode == 0, f"{what} failed ({run.returncode}):\n{run.stderr[-4000:]}"
    return json.loads(run.stdout.strip().splitlines()[-1])


def _dumps(binary, eval_set, tmp_path, params, extra=()):
    extra = (["--params-file", PARAMS] if params else []) + list(extra)
    rust_json, py_json = tmp_path / "rust.json", tmp_path / "py.json"
    rs = _run([binary, eval_set, *extra, "--dump", rust_json], "feeding-env-classifier-eval")
    ps = _run([sys.executable, PEER, eval_set, *extra, "--dump", py_json], "env_classifier_py.py")
    rust, py = json.loads(rust_json.read_text()), json.loads(py_json.read_text())
    assert rust["classifier"] == "rust" and py["classifier"] == "python"
    return rs, ps, rust, py


def _plane_mm(p, u, v):
    a, b, c = p["table_plane"]
    return (a * u + b * v + c) * 1000.0


def compare(rust, py):
    """Figures of agreement of two dumps and every disagreement, as text."""
    diffs = []
    stats = {"plates": 0, "found_both": 0, "items": 0, "labels_agree": 0, "max_centre_px": 0.0,
             "max_radius_px": 0.0, "max_plane_mm": 0.0, "max_occupied_diff": 0.0,
             "sector_diffs": 0}
    assert [p["stem"] for p in rust["plates"]] == [p["stem"] for p in py["plates"]]
    for rp, pp in zip(rust["plates"], py["plates"]):
        stem = rp["stem"]
        stats["plates"] += 1
        rf, pf = rp["plate"]["found"], pp["plate"]["found"]
        if rf != pf:
            diffs.append(f"{stem}: plate found rust {rf} ({rp['no_plate']}), python {pf} ({pp['no_plate']})")
        elif not rf:
            # Not found by either: for the same reason (the message names the cause and its figures).
            if rp["no_plate"] != pp["no_plate"]:
                diffs.append(f"{stem}: no plate, rust: {rp['no_plate']!r}; python: {pp['no_plate']!r}")
        else:
            stats["found_both"] += 1
            r, p = rp["plate"], pp["plate"]
            dc = max(abs(r["center_u"] - p["center_u"]), abs(r["center_v"] - p["center_v"]))
            dr = abs(r["radius_px"] - p["radius_px"])
            # The plane as depth at the image corners and the plate centre (640x480 frames).
            pts = [(0, 0), (639, 0), (0, 479), (639, 479), (r["center_u"], r["center_v"])]
            dp = max(abs(_plane_mm(r, u, v) - _plane_mm(p, u, v)) for u, v in pts)
            stats["max_centre_px"] = max(stats["max_centre_px"], dc)
            stats["max_radius_px"] = max(stats["max_radius_px"], dr)
            stats["max_plane_mm"] = max(stats["max_plane_mm"], dp)
            if dc > MAX_CENTRE_PX or dr > MAX_RADIUS_PX or dp > MAX_PLANE_MM:
                diffs.append(f"{stem}: plate rust ({r['center_u']}, {r['center_v']}) r {r['radius_px']} "
                             f"plane {r['table_plane']}; python ({p['center_u']}, {p['center_v']}) "
                             f"r {p['radius_px']} plane {p['table_plane']}")
        assert [i["id"] for i in rp["items"]] == [i["id"] for i in pp["items"]], stem
        for ri, pi in zip(rp["items"], pp["items"]):
            stats["items"] += 1
            tag = f"{stem} {ri['id']}"
            if ri["raw"] == pi["raw"]:
                stats["labels_agree"] += 1
            else:
                diffs.append(f"{tag}: label rust {ri['raw']} python {pi['raw']} "
                             f"(occupied {ri['occupied_fraction']} / {pi['occupied_fraction']})")
            for key in ("near_rim", "near_food", "item_pixels", "unknown_reason"):
                if ri[key] != pi[key]:
                    diffs.append(f"{tag}: {key} rust {ri[key]!r} python {pi[key]!r}")
            ro, po = ri["occupied_fraction"], pi["occupied_fraction"]
            if (ro is None) != (po is None):
                diffs.append(f"{tag}: occupied_fraction rust {ro} python {po}")
            elif ro is not None:
                stats["max_occupied_diff"] = max(stats["max_occupied_diff"], abs(ro - po))
                if abs(ro - po) > MAX_OCCUPIED_DIFF:
                    diffs.append(f"{tag}: occupied_fraction rust {ro} python {po}")
            if len(ri["sectors"]) != len(pi["sectors"]):
                diffs.append(f"{tag}: {len(ri['sectors'])} sectors in rust, {len(pi['sectors'])} in python")
                continue
            for k, (rs, ps) in enumerate(zip(ri["sectors"], pi["sectors"])):
                flags = ("counted", "touches_rim", "occupied")
                rh, ph = rs["median_height_mm"], ps["median_height_mm"]
                same_h = (rh is None and ph is None) or (
                    rh is not None and ph is not None and abs(rh - ph) <= 1e-6)
                if any(rs[f] != ps[f] for f in flags) or not same_h:
                    stats["sector_diffs"] += 1
                    diffs.append(f"{tag} sector {k}: rust {rs} python {ps}")
    return stats, diffs


def _report(title, rs, ps, stats, diffs):
    print(f"{title}: rust accuracy {rs['accuracy']:.3f} ({rs['correct']}/{rs['items']}, "
          f"no plate {rs['no_plate']}), python {ps['accuracy']:.3f} ({ps['correct']}/{ps['items']}, "
          f"no plate {ps['no_plate']})")
    print(f"{title}: {json.dumps(stats)}")
    for d in diffs:
        print(f"  {d}")


def test_python_peer_matches_rust_with_tuned_parameters(bin_path, eval_set, tmp_path):
    binary = bin_path("feeding-env-classifier-eval")
    rs, ps, rust, py = _dumps(binary, eval_set, tmp_path, params=True)
    stats, diffs = compare(rust, py)
    _report("tuned parameters", rs, ps, stats, diffs)
    assert stats["plates"] == PLATES
    # The tuned figures find the plate on every simulated plate (the accuracy test requires it).
    assert stats["found_both"] == PLATES, f"plate found on {stats['found_both']}/{PLATES} plates"
    assert stats["items"] >= PLATES, f"too few items to compare: {stats}"
    agreement = stats["labels_agree"] / stats["items"]
    assert agreement >= MIN_LABEL_AGREEMENT, (
        f"labels agree on {stats['labels_agree']}/{stats['items']} items:\n" + "\n".join(diffs))
    assert not diffs, "the dumps differ:\n" + "\n".join(diffs)
    # Same labels, so the same confusion matrix against the ground truth.
    assert rs["confusion"] == ps["confusion"]


def test_python_peer_matches_rust_with_default_parameters(bin_path, eval_set, tmp_path):
    binary = bin_path("feeding-env-classifier-eval")
    rs, ps, rust, py = _dumps(binary, eval_set, tmp_path, params=False)
    stats, diffs = compare(rust, py)
    _report("built-in defaults", rs, ps, stats, diffs)
    assert stats["plates"] == PLATES
    assert rs["no_plate"] == ps["no_plate"]
    assert not diffs, "the dumps differ:\n" + "\n".join(diffs)
    assert rs["confusion"] == ps["confusion"]


# Other figures on the same frames, for the branches the two runs above do not take: the
# reference figures with the simulator's radius range (circle = rim, no refine_edges,
# heights from the table, median occupancy, rim STACK at 0.3), the same with a rim width,
# the box-ellipse fallback for every item with no median blur and every ring pixel, and
# more sectors with a ring gap, sectors without enough data, a low occluder ceiling and no
# outlier rejection.
SIM_RADII = ["-p", "plate_min_radius_px:=150", "-p", "plate_max_radius_px:=260"]
VARIANTS = {
    "defaults_sim_radii": SIM_RADII,
    "defaults_rim_width": [*SIM_RADII, "-p", "rim_width_m:=0.01"],
    "box_fallback": ["--params-file", PARAMS, "-p", "min_item_pixels:=100000", "-p", "hough_blur_px:=1",
                     "-p", "table_ring_stride:=1"],
    "sectors_gap_occluder": ["--params-file", PARAMS, "-p", "sectors:=36", "-p", "ring_gap_px:=1.5",
                             "-p", "min_sector_pixels:=40", "-p", "max_food_height_mm:=12.0",
                             "-p", "table_fit_iterations:=0"],
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_python_peer_matches_rust_with_other_figures(bin_path, eval_set, tmp_path, variant):
    binary = bin_path("feeding-env-classifier-eval")
    rs, ps, rust, py = _dumps(binary, eval_set, tmp_path, params=False, extra=VARIANTS[variant])
    stats, diffs = compare(rust, py)
    _report(variant, rs, ps, stats, diffs)
    assert stats["found_both"] == PLATES, f"plate found on {stats['found_both']}/{PLATES} plates"
    if variant == "box_fallback":
        assert all(i["item_pixels"] == 0 for p in rust["plates"] for i in p["items"])
    assert not diffs, "the dumps differ:\n" + "\n".join(diffs)
    assert rs["confusion"] == ps["confusion"]


def _edge_case_set(src, dst, centre):
    """Plates made from rendered ones for the failure branches: no circle (a uniform colour
    image), circles without depth (no depth at all), no table (no depth beyond 150 px of the
    plate centre), and a plate with no depth around one item, a box outside the image and
    an empty box."""
    import numpy as np

    dst.mkdir()
    stems = []

    def write(stem, base, rgb=None, depth=None, extra_items=()):
        meta = json.loads((src / f"{base}.json").read_text())
        w, h = meta["width"], meta["height"]
        if rgb is None:
            rgb = np.frombuffer((src / f"{base}.rgb").read_bytes(), np.uint8).reshape(h, w, 3)
        if depth is None:
            depth = np.frombuffer((src / f"{base}.depth").read_bytes(), "<u2").reshape(h, w)
        meta["items"] = meta["items"] + list(extra_items)
        (dst / f"{stem}.rgb").write_bytes(np.ascontiguousarray(rgb, np.uint8).tobytes())
        (dst / f"{stem}.depth").write_bytes(np.ascontiguousarray(depth, "<u2").tobytes())
        (dst / f"{stem}.json").write_text(json.dumps(meta))
        stems.append(stem)
        return meta, w, h

    meta, w, h = write("uniform_colour", "plate_000", rgb=np.full((480, 640, 3), 128, np.uint8))
    write("no_depth", "plate_001", depth=np.zeros((h, w), "<u2"))
    vv, uu = np.mgrid[0:h, 0:w]
    far = (uu - centre[0]) ** 2 + (vv - centre[1]) ** 2 > 150 ** 2
    depth = np.frombuffer((src / "plate_002.depth").read_bytes(), "<u2").reshape(h, w).copy()
    depth[far] = 0
    write("no_table", "plate_002", depth=depth)
    meta = json.loads((src / "plate_003.json").read_text())
    depth = np.frombuffer((src / "plate_003.depth").read_bytes(), "<u2").reshape(h, w).copy()
    # No depth within 30 px of the first item's box (its grown ring is ~22 px wide).
    x, y, bw, bh = meta["items"][0]["box"]
    r = 0.5 * (bw * bw + bh * bh) ** 0.5 + 30
    depth[(uu - (x + bw / 2)) ** 2 + (vv - (y + bh / 2)) ** 2 <= r * r] = 0
    bad = [{"id": "outside", "food": "none", "environment": 1, "box": [700, 10, 20, 20]},
           {"id": "empty", "food": "none", "environment": 1, "box": [300, 200, 0, 15]}]
    write("holes", "plate_003", depth=depth, extra_items=bad)
    (dst / "index.json").write_text(json.dumps({"plates": stems}))


def test_python_peer_matches_rust_on_failure_branches(bin_path, eval_set, tmp_path):
    binary = bin_path("feeding-env-classifier-eval")
    _, _, rust, _ = _dumps(binary, eval_set, tmp_path, params=True)
    first = rust["plates"][2]["plate"]
    edge = tmp_path / "edge_cases"
    _edge_case_set(eval_set, edge, (first["center_u"], first["center_v"]))
    rs, ps, rust, py = _dumps(binary, edge, tmp_path, params=True)
    stats, diffs = compare(rust, py)
    _report("failure branches", rs, ps, stats, diffs)
    reasons = [p["no_plate"] or "" for p in rust["plates"]]
    assert reasons[0].startswith("no circle of radius"), reasons
    assert "none with consistent depth" in reasons[1], reasons
    assert reasons[2].startswith("table ring around the plate"), reasons
    holes = {i["id"]: i["unknown_reason"] or "" for i in rust["plates"][3]["items"]}
    assert "is empty or outside" in holes["outside"] and "is empty or outside" in holes["empty"], holes
    assert "no depth around the item" in holes.values(), holes
    assert not diffs, "the dumps differ:\n" + "\n".join(diffs)
