"""Perception over real DDS with the simulator: the MuJoCo bridge's camera stream goes
through feeding-camera and feeding-env-classifier; until the detector lands, an oracle
detector here publishes the simulator's ground-truth boxes for each RgbdFrame (same
stamp), and every item must come out classified, mostly as the simulator says."""

import json
import sys

import pytest

pytest.importorskip("mujoco")

from conftest import NAMES, REPO_ROOT, wait_until  # noqa: E402
from mujoco_bridge import ros2_types as rt  # noqa: E402

ENV = {"isolated": 1, "wall": 2, "stack": 3}
BRIDGE_ENV = {"PYTHONPATH": str(REPO_ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa"}


def test_simulated_plate_through_camera_and_env_classifier(participant, launch, bin_path):
    launch([bin_path("feeding-camera")], tag="camera")
    envc = launch([bin_path("feeding-env-classifier"), "--ros-args", "--params-file",
                   REPO_ROOT / "config" / "env_classifier.yaml"], tag="env_classifier")
    viewer = launch([bin_path("feeding-debug-image"), "--ros-args", "-r",
                     "/feeding/food_items/scored:=/feeding/food_items/classified"], tag="debug_image")
    launch([sys.executable, "-m", "mujoco_bridge", "--scene", str(REPO_ROOT / "config/scenes/demo_plate.yaml"),
            "--camera-rate", "5"], env=BRIDGE_ENV, tag="bridge")
    frames = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=5))
    truth = rt.reader(participant, "std_msgs/msg/String", "/sim/ground_truth", rt.qos(transient_local=True, depth=1))
    detected = rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_detected"], rt.qos(depth=10))
    classified = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_classified"],
                           rt.qos(depth=10))
    debug = rt.reader(participant, "sensor_msgs/msg/Image", NAMES["debug_image"], rt.qos(depth=2))
    state = {"truth": None, "out": [], "debug": []}

    def step():
        for s in rt.take_all(truth):
            state["truth"] = json.loads(s.data)
        for f in rt.take_all(frames):
            if state["truth"] is None:
                continue
            items = []
            for it in state["truth"]["items"]:
                if it["box_px"] is None:
                    continue
                x, y, w, h = it["box_px"]
                items.append(rt.FoodItem(id=it["id"], label=it["food"], detection_score=1.0,
                                         box=rt.RegionOfInterest(x_offset=x, y_offset=y, height=h, width=w,
                                                                 do_rectify=False)))
            detected.write(rt.FoodItemArray(header=f.header, items=items, plate=rt.Plate()))
        state["out"].extend(rt.take_all(classified))
        state["debug"].extend(rt.take_all(debug))
        assert envc.running(), envc.describe()
        assert viewer.running(), viewer.describe()
        return len(state["out"]) >= 3 and state["debug"]

    wait_until(step, timeout=90, what="three classified FoodItemArrays")
    last = state["out"][-1]
    assert last.plate.found, "no plate found in the simulated frame"
    want = {it["id"]: ENV[it["environment"]] for it in state["truth"]["items"]}
    got = {i.id: i.environment for i in last.items}
    assert set(got) == set(want), (got, want)
    assert all(e in (1, 2, 3) for e in got.values()), got
    right = sum(got[k] == want[k] for k in want)
    print(f"environment right for {right}/{len(want)} items: {got} vs truth {want}")
    assert right >= len(want) - 1

    # The debug image: the frame with boxes drawn in the environments' colours.
    img = state["debug"][-1]
    assert (img.width, img.height, img.encoding) == (640, 480, "rgb8")
    import numpy as np

    px = np.frombuffer(img.data, np.uint8).reshape(480, 640, 3)
    it = next(i for i in state["truth"]["items"] if i["environment"] == "stack")
    x, y, w, h = it["box_px"]
    edge = px[y + h // 2, max(x - 1, 0):x + 3]
    assert (edge == [220, 0, 220]).all(axis=1).any(), f"no STACK-coloured box edge at {it['box_px']}: {edge}"
    out = REPO_ROOT / "out"
    out.mkdir(exist_ok=True)
    sys.path.insert(0, str(REPO_ROOT / "scripts"))
    from print_rgbd import write_png

    write_png(out / "debug_image.png", px)
