"""The rendered labels: one real plate from the simulator (boxes, environments, axis end
points, success rates against the table), plus the seed/hold-out helpers."""

import numpy as np
import pytest

import common
import dataset


@pytest.fixture(scope="module")
def plate():
    r = dataset._Renderer(dataset.DEFAULT_URDF, dataset.DEFAULT_TABLE)
    meta, rgb = r.render(7, dataset.views(True)[3])
    return r, meta, rgb


def test_labels_are_sane(plate):
    r, meta, rgb = plate
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    assert meta["items"], "no visible item on the plate"
    assert dataset.check_labels(meta) == []
    for it in meta["items"]:
        assert it["env"] in dataset.ENVS
        assert it["rates"] == [r.table[it["food"]][it["env"]][a] for a in dataset.ACTIONS]


def test_axis_end_points_are_the_items_major_axis(plate):
    _, meta, _ = plate
    for it in meta["items"]:
        if it["round"] or it["visible"] < 0.95:
            continue
        x, y, w, h = it["box"]
        (u1, v1), (u2, v2) = it["axis"]
        # The axis runs through the box's middle region and spans most of its long extent.
        cu, cv = (u1 + u2) / 2, (v1 + v2) / 2
        assert x - 2 <= cu <= x + w + 2 and y - 2 <= cv <= y + h + 2
        assert max(abs(u2 - u1), abs(v2 - v1)) >= 0.5 * max(w, h), it


def test_views_and_seeds():
    vs = dataset.views(True)
    assert vs[0] == (dataset.HOME_HEIGHT, dataset.HOME_PIXEL) and len(vs) == dataset.N_VIEWS + 1
    assert dataset.views(True) == vs  # fixed
    assert {dataset.view_of_seed(s, False) for s in range(50)} == {0}
    assert dataset.parse_seeds("3:6") == [3, 4, 5] and dataset.parse_seeds("1,9") == [1, 9]
    with pytest.raises(dataset.DatasetError):
        dataset.parse_seeds("x")


def test_hold_out_folds_cover_every_food_once():
    foods = common.food_names()
    flat = [f for fold in common.FOLDS for f in fold]
    assert sorted(flat) == foods
    assert common.parse_hold_out("fold:1") == common.FOLDS[1]
    assert common.parse_hold_out("carrot, kiwi") == ["carrot", "kiwi"]
    with pytest.raises(common.DatasetError, match="unknown food"):
        common.parse_hold_out("pizza")
    groups = common.food_groups()
    for fold in common.FOLDS:
        for g, members in groups.items():
            # Some food of every group with more than one member stays in training.
            if len(members) > 1:
                assert set(members) - set(fold), (fold, g)


def test_crop_points_are_normalised_to_the_crop(plate, tmp_path):
    _, meta, rgb = plate
    np.savez_compressed(tmp_path / "plate_000007.npz", rgb=rgb, meta=np.array(__import__("json").dumps(meta)))
    d = common.build_crops(tmp_path, 48, 0.1, [0, 0, 0], 2)
    assert d["images"].shape == (len(meta["items"]), 2, 48, 48, 3)
    assert np.all((d["points"] >= 0) & (d["points"] <= 1))
    # Left end first.
    assert np.all(d["points"][:, :, 0] <= d["points"][:, :, 2] + 1e-6)
    assert list(d["food"]) == [it["food"] for it in meta["items"]]
