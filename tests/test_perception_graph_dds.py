"""The whole perception graph over real DDS with the simulator: the MuJoCo bridge's camera
stream goes through feeding-camera, feeding-detection (the trained detector in models/),
feeding-env-classifier and feeding-spanet (the trained SPANet), and a debug-image viewer.
Every item must come out with an environment and six success rates; detected boxes are
matched to the simulator's ground-truth boxes (IoU >= 0.5), and the environment labels
are compared with the simulator's."""

import json
import sys

import pytest

pytest.importorskip("mujoco")

from conftest import NAMES, REPO_ROOT, wait_until  # noqa: E402
from mujoco_bridge import ros2_types as rt  # noqa: E402

ENV = {"isolated": 1, "wall": 2, "stack": 3}
BRIDGE_ENV = {"PYTHONPATH": str(REPO_ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa"}


def iou(a, b):
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    ix = max(0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0, min(ay + ah, by + bh) - max(ay, by))
    inter = ix * iy
    return inter / float(aw * ah + bw * bh - inter) if inter else 0.0


def test_simulated_plate_through_the_whole_perception_graph(participant, launch, bin_path):
    cfg = REPO_ROOT / "config"
    launch([bin_path("feeding-camera"), "--ros-args", "--params-file", cfg / "camera.yaml"], tag="camera")
    nodes = [
        launch([bin_path("feeding-detection"), "--ros-args", "--params-file", cfg / "detection.yaml"],
               tag="detection"),
        launch([bin_path("feeding-env-classifier"), "--ros-args", "--params-file", cfg / "env_classifier.yaml"],
               tag="env_classifier"),
        launch([bin_path("feeding-spanet"), "--ros-args", "--params-file", cfg / "spanet.yaml"],
               tag="spanet"),
        launch([bin_path("feeding-debug-image")], tag="debug_image"),
    ]
    launch([sys.executable, "-m", "mujoco_bridge", "--scene", str(cfg / "scenes/demo_plate.yaml"),
            "--camera-rate", "5"], env=BRIDGE_ENV, tag="bridge")
    truth = rt.reader(participant, "std_msgs/msg/String", "/sim/ground_truth", rt.qos(transient_local=True, depth=1))
    scored = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"], rt.qos(depth=10))
    debug = rt.reader(participant, "sensor_msgs/msg/Image", NAMES["debug_image"], rt.qos(depth=2))
    state = {"truth": None, "out": [], "debug": []}

    def step():
        for s in rt.take_all(truth):
            state["truth"] = json.loads(s.data)
        state["out"].extend(rt.take_all(scored))
        state["debug"].extend(rt.take_all(debug))
        for n in nodes:
            assert n.running(), n.describe()
        return len(state["out"]) >= 4 and state["debug"] and state["truth"]

    wait_until(step, timeout=120, what="four scored FoodItemArrays and a debug image")
    last = state["out"][-1]
    assert last.plate.found, "no plate found in the simulated frame"
    assert last.items, "no items detected"
    for i in last.items:
        assert i.environment in (1, 2, 3), (i.id, i.environment)
        assert len(i.success_rates) == 6 and all(0.0 <= r <= 1.0 for r in i.success_rates), (i.id, i.success_rates)
        assert len(i.skewer_axis_px) == 2, i.id
        assert i.pose.position.z > 0.1, (i.id, i.pose.position)
    visible = [t for t in state["truth"]["items"] if t["box_px"] is not None]
    matched, env_right = 0, 0
    for t in visible:
        best = max(last.items, key=lambda i: iou((i.box.x_offset, i.box.y_offset, i.box.width, i.box.height),
                                                 t["box_px"]))
        box = (best.box.x_offset, best.box.y_offset, best.box.width, best.box.height)
        if iou(box, t["box_px"]) >= 0.5:
            matched += 1
            env_right += best.environment == ENV[t["environment"]]
    print(f"{matched}/{len(visible)} ground-truth items detected at IoU >= 0.5, "
          f"environment right for {env_right}/{matched}; {len(last.items)} items published")
    assert matched >= len(visible) - 1, (matched, len(visible))
    assert env_right >= matched - 1, (env_right, matched)
    img = state["debug"][-1]
    assert (img.width, img.height, img.encoding) == (640, 480, "rgb8")
