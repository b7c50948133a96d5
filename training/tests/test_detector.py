"""The detector: anchors and box coding, target assignment, the node's post-processing,
and the ONNX export contract on a random model (the Rust node's output names and types)."""

import numpy as np
import onnx
import torch

import detector as D


def test_anchors_and_coding_round_trip():
    a = D.anchors()
    assert a.shape == (sum((D.H // s + (D.H % s > 0)) * (D.W // s + (D.W % s > 0)) for s in D.STRIDES) * 9, 4)
    rng = np.random.default_rng(0)
    boxes = np.sort(rng.uniform(0, 300, (len(a), 4)).reshape(len(a), 2, 2), axis=1).transpose(0, 2, 1).reshape(-1, 4)
    boxes = boxes[:, [0, 2, 1, 3]].astype(np.float32)
    boxes[:, 2:] += 2
    back = D.decode(torch.from_numpy(D.encode(boxes, a)), torch.from_numpy(a)).numpy()
    assert np.abs(back - boxes).max() < 1e-2


def test_assignment_gives_every_box_an_anchor_and_honours_ignore():
    a = D.anchors()
    gt = np.array([[10, 10, 30, 24], [100, 100, 160, 140], [200, 50, 203, 53]], np.float32)
    ig = np.array([[250, 150, 300, 200]], np.float32)
    lab, de = D.assign(a, gt, ig)
    for k in range(3):
        assert (lab == k).any(), k
    inside = D.ioa_matrix(a, ig)[:, 0] >= 0.5
    assert np.all(lab[inside] == -2)
    assert np.all(de[lab == -1] == 0)


def test_postprocess_matches_the_rust_test_case():
    # nodes/detection/src/postprocess.rs known_outputs_give_known_boxes, with its 0.5 NMS.
    boxes = np.array([[10, 10, 50, 50], [12, 10, 52, 50], [12, 10, 52, 50], [100, 100, 140, 130],
                      [200, 200, 240, 240], [300, 220, 400, 300], [np.nan, 0, 1, 1], [0, 0, 10, 10]], np.float32)
    scores = np.array([0.9, 0.8, 0.7, 0.6, 0.2, 0.5, 0.9, 0.9], np.float32)
    classes = np.array([0, 0, 1, 2, 0, 1, 0, 7])
    keep = [k for k in range(8) if classes[k] < 3]
    d = D.postprocess(boxes[keep], scores[keep], classes[keep], 0.3, 0.5, 100)
    got = [(list(map(float, b)), c) for b, _, c in d]
    assert got == [([20, 20, 100, 100], 0), ([24, 20, 104, 100], 1), ([200, 200, 280, 260], 2),
                   ([600, 440, 640, 480], 1)]


def test_match_counts_ignored_and_false_detections():
    dets = [(np.array([0, 0, 10, 10], np.float32), 0.9, 1), (np.array([50, 50, 60, 60], np.float32), 0.8, 0),
            (np.array([100, 100, 110, 110], np.float32), 0.7, 0)]
    gt = np.array([[0, 0, 10, 11]], np.float32)
    ig = np.array([[95, 95, 120, 120]], np.float32)
    tp, cls_ok, which, ign = D.match(dets, gt, np.array([1]), ig)
    assert list(tp) == [True, False, False] and list(cls_ok) == [True, False, False]
    assert list(ign) == [False, False, True] and list(which) == [0, -1, -1]


def test_export_matches_the_node_contract(tmp_path):
    torch.manual_seed(0)
    m = D.build_model(16)
    path = tmp_path / "det.onnx"
    D.export_onnx(m, path)
    D.check_onnx(m, path)
    g = onnx.load(str(path)).graph
    assert [i.name for i in g.input] == ["image"]
    assert [d.dim_value for d in g.input[0].type.tensor_type.shape.dim] == [1, 3, D.H, D.W]
    outs = {o.name: o for o in g.output}
    assert list(outs) == ["boxes", "scores", "class_ids"]
    assert outs["class_ids"].type.tensor_type.elem_type == onnx.TensorProto.INT64
    a = len(D.anchors())
    assert [d.dim_value for d in outs["boxes"].type.tensor_type.shape.dim] == [a, 4]


def test_downsample_is_the_letterbox_of_the_node():
    rgb = np.random.default_rng(1).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    x = D.downsample(rgb)
    assert x.shape == (240, 320, 3)
    # Bilinear at scale 0.5, sampled at input pixel centres: image (2x+0.5, 2y+0.5) - 0.5.
    assert abs(x[5, 7, 1] - rgb[10:12, 14:16, 1].astype(np.float32).mean()) < 1e-4


def test_training_window_shifts_clips_and_ignores_cut_boxes():
    gb = np.array([[10, 10, 30, 30], [0, 0, 20, 20], [200, 100, 220, 120]], np.float32)
    gc = np.array([1, 2, 3])
    ig = np.array([[50, 50, 60, 60]], np.float32)
    b, c, i = D.window_targets(gb, gc, ig, 2, 2, 100, 100)
    assert b.tolist() == [[8, 8, 28, 28], [0, 0, 18, 18]] and c.tolist() == [1, 2]
    assert i.tolist() == [[48, 48, 58, 58]]
    # A box mostly outside the window is ignored, not background.
    b, c, i = D.window_targets(gb, gc, ig, 15, 15, 100, 100)
    assert c.tolist() == [] and [0, 0, 15, 15] in i.tolist() and [0, 0, 5, 5] in i.tolist()


def test_in_graph_class_agnostic_nms_keeps_one_box_per_object(tmp_path):
    import onnxruntime as ort

    torch.manual_seed(0)
    m = D.build_model(16)
    with torch.no_grad():
        m.cls.bias.fill_(0.0)  # every anchor scores ~0.5: NMS has work to do
    D.export_onnx(m, tmp_path / "d.onnx")
    D.check_onnx(m, tmp_path / "d.onnx")
    s = ort.InferenceSession(str(tmp_path / "d.onnx"), providers=["CPUExecutionProvider"])
    b, sc, c = s.run(["boxes", "scores", "class_ids"], {"image": np.zeros((1, 3, D.H, D.W), np.float32)})
    kept = np.flatnonzero(sc > 0)
    assert 0 < len(kept) <= D.AGNOSTIC_NMS_MAX
    iou = D.iou_matrix(b[kept], b[kept])
    np.fill_diagonal(iou, 0)
    assert iou.max() <= D.AGNOSTIC_NMS_IOU + 1e-4
