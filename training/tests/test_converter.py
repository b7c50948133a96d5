"""The lab checkpoint converter on randomly initialised models of the lab's layout:
onnxruntime's outputs equal torch's, the card is written, bad checkpoints are refused."""

import numpy as np
import pytest
import torch

import convert_lab_checkpoint as conv


def random_lab(tmp_path, wrap=None, **kw):
    torch.manual_seed(0)
    m = conv.build_lab_model(**kw)
    for mod in m.modules():
        if isinstance(mod, (torch.nn.BatchNorm2d, torch.nn.BatchNorm1d)):
            mod.running_mean.uniform_(-0.2, 0.2)
            mod.running_var.uniform_(0.5, 2.0)
            mod.weight.data.uniform_(0.5, 1.5)
    sd = m.state_dict()
    path = tmp_path / "lab.pth"
    torch.save({wrap: sd} if wrap else sd, path)
    return m.eval(), path


@pytest.mark.parametrize("wrap", [None, "net"])
def test_small_linear_sizes_convert_and_match(tmp_path, wrap):
    lab, path = random_lab(tmp_path, wrap, n_linear=64, n_features=32)
    res = conv.convert(path, tmp_path / "lab.onnx")
    assert res["layout"] == {"n_env": 3, "n_linear": 64, "n_features": 32, "n_out": 10}
    assert res["max_abs_diff"] < 1e-4
    import onnxruntime as ort

    s = ort.InferenceSession(str(tmp_path / "lab.onnx"), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).random((3, 3, 144, 144), dtype=np.float32)
    env = np.eye(3, dtype=np.float32)
    o, f = s.run(["output", "features"], {"image": x, "env": env})
    with torch.no_grad():
        to, tf = lab(torch.from_numpy(x), torch.from_numpy(env))
    assert np.abs(o - to.numpy()).max() < 1e-4 and f.shape == (3, 32)
    assert (tmp_path / "lab.card.yaml").exists()


def test_the_lab_default_layout_2048_converts(tmp_path):
    lab, path = random_lab(tmp_path)
    n = sum(p.numel() for p in lab.parameters())
    assert n > 40e6  # 9*9*256+3 -> 2048 -> 2048 -> 10 plus the conv base
    res = conv.convert(path, tmp_path / "lab.onnx")
    assert res["layout"]["n_linear"] == 2048 and res["max_abs_diff"] < 1e-4


def test_a_model_without_env_still_has_the_env_input(tmp_path):
    _, path = random_lab(tmp_path, n_env=0, n_linear=16, n_features=16)
    conv.convert(path, tmp_path / "noenv.onnx")
    import onnx

    assert [i.name for i in onnx.load(str(tmp_path / "noenv.onnx")).graph.input] == ["image", "env"]


def test_bad_checkpoints_are_refused(tmp_path):
    torch.save({"foo.weight": torch.zeros(3)}, tmp_path / "bad.pth")
    with pytest.raises(conv.ConvertError, match="not the lab's SPANet layout"):
        conv.convert(tmp_path / "bad.pth", tmp_path / "x.onnx")
    with pytest.raises(conv.ConvertError, match="no such file"):
        conv.convert(tmp_path / "missing.pth", tmp_path / "x.onnx")
    _, path = random_lab(tmp_path, n_env=2, n_linear=8, n_features=8)
    with pytest.raises(conv.ConvertError, match="env vector of 3"):
        conv.convert(path, tmp_path / "x.onnx")
