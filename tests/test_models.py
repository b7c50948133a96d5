"""The trained models under models/ against their cards and the contract the Rust nodes
load (nodes/spanet, nodes/detection), with onnxruntime only (no torch in CI).

- models/spanet.onnx: inputs ``image`` [N, 3, S, S] and ``env`` [N, 3], outputs ``output``
  [N, 10] and ``features`` [N, F], batch axis dynamic (run at 1 and 7), the environment
  changes the outputs for each of the 3 environments, ~1.1 M parameters in the
  initializers, the card's fields;
- models/detector.onnx: the card's input shape and output names, int64 class ids, boxes
  [A, 4], the 16 food classes;
- the metrics in both cards are the ones training/evaluate.py wrote to
  training/evaluation.json (and EVALUATION.md exists beside it).
The models are produced by training/ (run by hand, see training/README.md).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO_ROOT, in_ci

MODELS = REPO_ROOT / "models"
EVAL = REPO_ROOT / "training" / "evaluation.json"
FOODS = sorted(["apple", "banana", "bell_pepper", "broccoli", "cantaloupe", "carrot", "cauliflower", "celery",
                "cherry_tomato", "grape", "honeydew", "kale", "kiwi", "lettuce", "spinach", "strawberry"])
LAYOUT = ["p1x", "p1y", "p2x", "p2y", "VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]


def need(path: Path) -> Path:
    if not path.exists():
        msg = f"{path} is missing (train it: training/README.md)"
        pytest.fail(msg) if in_ci() else pytest.skip(msg)
    return path


def card(name: str) -> dict:
    import yaml

    return yaml.safe_load(need(MODELS / f"{name}.card.yaml").read_text())


def session(path: Path):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    return ort.InferenceSession(str(need(path)), so, providers=["CPUExecutionProvider"])


def dims(value_info):
    return [d.dim_param or d.dim_value for d in value_info.type.tensor_type.shape.dim]


@pytest.fixture(scope="module")
def spanet():
    c = card("spanet")
    return c, session(MODELS / c["model_file"])


def test_spanet_card_has_the_contract_fields(spanet):
    c, _ = spanet
    assert c["name"] == "spanet" and c["model_file"] == "spanet.onnx"
    i = c["input"]
    assert (i["name"], i["dtype"], i["layout"], i["color_order"]) == ("image", "float32", "NCHW", "RGB")
    assert isinstance(i["size"], int) and i["size"] > 0
    assert abs(i["scale"] - 1 / 255) < 1e-12
    assert len(i["mean"]) == 3 and len(i["std"]) == 3 and all(s > 0 for s in i["std"])
    assert 0 <= i["crop_margin"] < 1 and len(i["pad_value"]) == 3 and all(0 <= v <= 255 for v in i["pad_value"])
    assert c["env_input"]["name"] == "env" and c["env_input"]["order"] == ["ISOLATED", "WALL", "STACK"]
    assert c["outputs"]["rates"] == {"name": "output", "layout": LAYOUT}
    assert c["outputs"]["features"]["name"] == "features" and c["outputs"]["features"]["size"] > 0
    assert "training/spanet.py" in c["provenance"], "the provenance names the training command"


def test_spanet_graph_matches_the_card(spanet):
    import onnx

    c, _ = spanet
    g = onnx.load(str(MODELS / c["model_file"])).graph
    s, f = c["input"]["size"], c["outputs"]["features"]["size"]
    ins = {v.name: v for v in g.input}
    outs = {v.name: v for v in g.output}
    assert list(ins) == ["image", "env"] and sorted(outs) == ["features", "output"]
    assert dims(ins["image"])[1:] == [3, s, s] and isinstance(dims(ins["image"])[0], str)
    assert dims(ins["env"])[1:] == [3] and isinstance(dims(ins["env"])[0], str)
    assert dims(outs["output"])[1:] == [10] and isinstance(dims(outs["output"])[0], str)
    assert dims(outs["features"])[1:] == [f]
    n_params = sum(int(np.prod(t.dims)) for t in g.initializer)
    assert 1.0e6 <= n_params <= 1.2e6, f"{n_params} parameters in the initializers (about 1.1 M expected)"
    assert sum(1 for n in g.node if n.op_type == "Conv") == 7
    assert (MODELS / c["model_file"]).stat().st_size < 10e6


def test_spanet_runs_at_batch_1_and_7_and_the_environment_matters(spanet):
    c, sess = spanet
    s = c["input"]["size"]
    f = c["outputs"]["features"]["size"]
    rng = np.random.default_rng(0)
    for n in (1, 7):
        x = rng.normal(0, 1, (n, 3, s, s)).astype(np.float32)
        env = np.eye(3, dtype=np.float32)[np.arange(n) % 3]
        out, feats = sess.run(["output", "features"], {"image": x, "env": env})
        assert out.shape == (n, 10) and feats.shape == (n, f)
        assert np.all(np.isfinite(out)) and np.all((out >= 0) & (out <= 1))
    # One plausible crop (a plate-coloured square with a coloured blob), all three environments.
    img = np.full((s, s, 3), 240, np.float32)
    img[s // 3: 2 * s // 3, s // 4: 3 * s // 4] = [220, 40, 40]
    i = c["input"]
    x = (img * i["scale"] - np.array(i["mean"], np.float32)) / np.array(i["std"], np.float32)
    x = np.repeat(x.transpose(2, 0, 1)[None], 3, 0).astype(np.float32)
    out, feats = sess.run(["output", "features"], {"image": x, "env": np.eye(3, dtype=np.float32)})
    for a, b in [(0, 1), (0, 2), (1, 2)]:
        assert np.abs(out[a, 4:] - out[b, 4:]).max() > 1e-4, f"environments {a} and {b} give the same rates"
        assert np.abs(feats[a] - feats[b]).max() > 1e-5


@pytest.fixture(scope="module")
def detector():
    c = card("detector")
    return c, session(MODELS / c["model_file"])


def test_detector_card_and_graph_match_the_node_contract(detector):
    import onnx

    c, sess = detector
    i = c["input"]
    assert c["model_file"] == "detector.onnx"
    assert (i["name"], i["dtype"], i["layout"], i["color_order"]) == ("image", "float32", "NCHW", "RGB")
    assert i["resize"] in ("letterbox", "stretch") and i["shape"][:2] == [1, 3]
    assert c["class_names"] == FOODS
    g = onnx.load(str(MODELS / c["model_file"])).graph
    assert [v.name for v in g.input] == [i["name"]] and dims(g.input[0]) == i["shape"]
    outs = {v.name: v for v in g.output}
    names = {k: c["outputs"][k]["name"] for k in ("boxes", "scores", "class_ids")}
    assert set(names.values()) <= set(outs)
    assert outs[names["class_ids"]].type.tensor_type.elem_type == onnx.TensorProto.INT64
    a = c["outputs"]["scores"]["shape"][0]
    assert dims(outs[names["boxes"]]) == [a, 4] == c["outputs"]["boxes"]["shape"]
    x = np.zeros(i["shape"], np.float32)
    b, s, k = sess.run([names["boxes"], names["scores"], names["class_ids"]], {i["name"]: x})
    assert b.shape == (a, 4) and s.shape == (a,) and k.shape == (a,) and k.dtype == np.int64
    assert np.all(np.isfinite(b)) and np.all((s >= 0) & (s <= 1)) and k.min() >= 0 and k.max() < len(FOODS)


def test_the_cards_metrics_are_the_evaluation_results(spanet, detector):
    ev = json.loads(need(EVAL).read_text())
    assert (EVAL.parent / "EVALUATION.md").exists()
    sm = spanet[0]["metrics"]
    ti, to = ev["spanet"]["in_class_total"], ev["spanet"]["out_of_class_total"]
    close = lambda a, b: abs(a - b) < 1e-3  # noqa: E731 (the card rounds to 4 places)
    assert sm["in_class"]["items"] == ti["n"] and close(sm["in_class"]["expected_success"], ti["proposed"])
    assert close(sm["in_class"]["best_action"], ti["best"]) and close(sm["in_class"]["random_action"], ti["random"])
    assert sm["out_of_class"]["items"] == to["n"] and close(sm["out_of_class"]["expected_success"], to["proposed"])
    assert sm["test_seeds"] == ev["test_seeds"]
    dm, d = detector[0]["metrics"], ev["detector"]
    assert dm["items"] == d["items"]
    for k in ("precision", "recall", "recall_on_lettuce_leafy"):
        assert close(dm[k], d[k]), k
