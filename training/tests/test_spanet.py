"""SPANet: size and layout, the env one-hot reaching the head for every environment, the
loss, the augmentations, and ONNX export parity on a random tiny model."""

import numpy as np
import onnx
import pytest
import torch

import common
import spanet


def tiny():
    return spanet.build_model(c1=8, c2=8, c3=8, c4=8, fc1=16, fc2=16, features=8)


def test_the_shipped_architecture_has_7_convs_and_about_1_1_M_parameters():
    m = spanet.build_model()
    n = spanet.count_params(m)
    print(f"SPANet parameters: {n}")
    assert 1.0e6 <= n <= 1.2e6
    convs = [x for x in m.modules() if isinstance(x, torch.nn.Conv2d)]
    linears = [x for x in m.modules() if isinstance(x, torch.nn.Linear)]
    assert len(convs) == 7 and len(linears) == 1
    assert sum(1 for x in m.modules() if isinstance(x, torch.nn.BatchNorm2d)) == 7


@pytest.mark.parametrize("size", [48, 144])
def test_output_layout(size):
    m = tiny().eval()
    out, feats = m(torch.randn(5, 3, size, size), spanet.env_onehot([0, 1, 2, 0, 1]))
    assert out.shape == (5, 10) and feats.shape == (5, m.n_features)
    assert torch.all((out > 0) & (out < 1))
    assert spanet.OUTPUT_LAYOUT == ["p1x", "p1y", "p2x", "p2y", "VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]


def test_env_one_hot_reaches_the_head_for_each_environment():
    assert common.ENVS == ["isolated", "wall", "stack"] and spanet.ENV_ORDER == ["ISOLATED", "WALL", "STACK"]
    torch.manual_seed(0)
    m = tiny().eval()
    seen = {}
    m.head.register_forward_hook(lambda mod, inp, out: seen.__setitem__("in", inp[0].detach().clone()))
    x = torch.randn(1, 3, 48, 48).repeat(3, 1, 1, 1)
    env = spanet.env_onehot([0, 1, 2])
    assert torch.equal(env, torch.eye(3))
    out, feats = m(x, env)
    head_in = seen["in"][:, :, 0, 0]
    assert head_in.shape[1] == m.n_image + 3
    # The last three entries the head sees are exactly the one-hot, per sample.
    assert torch.equal(head_in[:, -3:], torch.eye(3))
    # Same image: the image part is the same, and each env gives different outputs and features.
    assert torch.allclose(head_in[0, :-3], head_in[1, :-3]) and torch.allclose(head_in[0, :-3], head_in[2, :-3])
    for a, b in [(0, 1), (0, 2), (1, 2)]:
        assert (out[a] - out[b]).abs().max() > 1e-6, (a, b)
        assert (feats[a] - feats[b]).abs().max() > 1e-6, (a, b)


def test_loss_ignores_the_order_of_the_end_points():
    p = torch.rand(4, 10)
    t = torch.rand(4, 10)
    t_swapped = torch.cat([t[:, 2:4], t[:, 0:2], t[:, 4:]], 1)
    assert torch.allclose(spanet.spanet_loss(p, t), spanet.spanet_loss(p, t_swapped))
    assert float(spanet.spanet_loss(t, t)) == 0.0


def test_dihedral_moves_points_with_the_pixels():
    s = 20
    x = torch.zeros(16, 3, s, s)
    pts = torch.zeros(16, 4)
    rng = np.random.default_rng(0)
    for i in range(16):
        (r1, c1), (r2, c2) = rng.integers(0, s, (2, 2))
        x[i, 0, r1, c1] = 1
        x[i, 1, r2, c2] = 1
        pts[i] = torch.tensor([(c1 + 0.5) / s, (r1 + 0.5) / s, (c2 + 0.5) / s, (r2 + 0.5) / s])
    y, p = common.dihedral(x, pts, torch.Generator().manual_seed(3))
    for i in range(16):
        for ch, (px, py) in enumerate([(p[i, 0], p[i, 1]), (p[i, 2], p[i, 3])]):
            r, c = np.unravel_index(int(y[i, ch].argmax()), (s, s))
            assert abs((c + 0.5) / s - float(px)) < 1e-6 and abs((r + 0.5) / s - float(py)) < 1e-6


def test_lab_augment_keeps_range_and_shape():
    x = torch.rand(8, 3, 16, 16)
    y = common.lab_augment(x, 1.0, torch.Generator().manual_seed(0))
    assert y.shape == x.shape and float(y.min()) >= 0 and float(y.max()) <= 1
    assert not torch.allclose(x, y)
    assert torch.equal(common.lab_augment(x, 0.0), x)


def test_onnx_export_matches_torch_with_dynamic_batch(tmp_path):
    torch.manual_seed(1)
    m = tiny()
    # Non-trivial batch-norm statistics.
    for mod in m.modules():
        if isinstance(mod, (torch.nn.BatchNorm2d,)):
            mod.running_mean.uniform_(-0.5, 0.5)
            mod.running_var.uniform_(0.5, 2.0)
    path = tmp_path / "tiny.onnx"
    spanet.export_onnx(m, path, 48)
    worst = spanet.check_onnx(m, path, 48)
    assert worst < 1e-4
    g = onnx.load(str(path)).graph
    assert [i.name for i in g.input] == ["image", "env"]
    assert [o.name for o in g.output] == ["output", "features"]
    for v in list(g.input) + list(g.output):
        assert v.type.tensor_type.shape.dim[0].dim_param, f"{v.name}: batch axis not dynamic"
    assert sum(1 for n in g.node if n.op_type == "Conv") == 7


def test_card_is_written_in_the_contract_form(tmp_path):
    import yaml

    info = {"command": "x", "seed": 0, "date": "d", "git": "g", "training_minutes": 1.0, "epochs_run": 2,
            "best_epoch": 1, "val_crops": 3, "train_crops": 4, "box_variants": 3, "train_plates": 5, "held_out": [],
            "parameters": 10, "size": 48, "mean": [0.1, 0.2, 0.3], "std": [0.4, 0.5, 0.6],
            "train_seeds": [0, 1], "features": 8}
    path = spanet.write_card(tmp_path / "spanet.onnx", info, {"a": 1})
    c = yaml.safe_load(path.read_text())
    assert c["model_file"] == "spanet.onnx" and c["input"]["size"] == 48
    assert c["input"]["crop_margin"] == 0.1 and len(c["input"]["pad_value"]) == 3
    assert c["env_input"] == {"name": "env", "order": ["ISOLATED", "WALL", "STACK"]}
    assert c["outputs"]["rates"]["name"] == "output" and c["outputs"]["features"]["name"] == "features"
