"""The ViDEN authors' dataset folders: the two real turtlebot demos (early layout) and a made-up later layout."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.data.importers.viden_folder import FolderImportError, import_folder, read_folder
from viden.demofile.file import DemoFile

TURTLEBOT = "viden_turtlebot_2024-02-20"
DEMOS = {"turtlebot_bag-2024-02-20-14-31-46-data": 585, "turtlebot_bag-2024-02-20-14-36-29-data": 660}


@pytest.mark.realdata
def test_turtlebot_demos_import(realdata, tmp_path):
    root = realdata / TURTLEBOT
    with pytest.raises(FolderImportError, match=r"no depth frames .*allow_missing_depth"):
        import_folder(root, tmp_path / "x.h5")
    assert not (tmp_path / "x.h5").exists()
    out = tmp_path / "turtlebot.h5"
    assert import_folder(root, out, allow_missing_depth=True) == sum(DEMOS.values())
    with DemoFile(out) as f:
        assert f.rate_hz == 20.0 and f.camera == Intrinsics.zed_mini(427, 240)
        assert f.demo_ids == sorted(DEMOS)
        for name, T in DEMOS.items():
            traj = json.loads((root / name / "traj_data.json").read_text())["odom_frame"]
            a = f.arrays(name)
            assert f.meta(name)["length"] == T and f.meta(name)["depth_missing"] is True
            np.testing.assert_array_equal(a["pose"][:, :2], np.asarray(traj["position"]))
            np.testing.assert_array_equal(a["pose"][:, 2], np.asarray(traj["yaw"]))
            np.testing.assert_allclose(a["stamp"][[0, -1]], [0.0, (T - 1) / 20.0])
            assert not a["target_visible"].any() and f.meta(name)["task"] == "explore"


def write_later_layout(demo, W: int = 32, H: int = 24):
    """Writes a made-up 3-frame demo folder in the later layout (see test_later_layout); returns ``demo``."""
    T = 3
    (demo / "visual_data" / "rgb").mkdir(parents=True)
    (demo / "visual_data" / "depth").mkdir(parents=True)
    mm = np.full((H, W), 2000.0)
    mm[:, W // 2 :] = 6000.0
    for i in range(T):
        cv2.imwrite(str(demo / "visual_data" / "rgb" / f"{i}.jpg"), np.full((H * 2, W * 2, 3), 100, np.uint8))
        v = np.rint(255 * np.clip(mm, 0, 10000) / 10000).astype(np.uint8)
        cv2.imwrite(str(demo / "visual_data" / "depth" / f"{i}.jpg"), v, [cv2.IMWRITE_JPEG_QUALITY, 100])
    frames = {"position": [[0.1 * i, 0.0] for i in range(T)], "yaw": [0.0] * T}
    (demo / "traj_robot_data.json").write_text(json.dumps({k: frames for k in ("gt_frame", "odom_frame")}))
    targets = [
        {"position": [3.0, 0.5, 0.1], "bbox2d": [10, 4, 30, 40], "confidence": 0.8, "label": "person"},
        {"position": [0, 0, 0], "bbox2d": [0, 0, 0, 0], "confidence": 0.0, "label": ""},
        {"position": [2.8, 0.4, 0.1], "bbox2d": [12, 4, 32, 40], "confidence": 0.9, "label": "person"},
    ]
    (demo / "traj_target_data.json").write_text(json.dumps(targets))
    (demo / "metadata.json").write_text(json.dumps({"sync_rate": 10}))
    return demo


def test_later_layout(tmp_path):
    """A made-up folder in the later layout: 8-bit depth JPEGs, targets with zero rows meaning 'none'."""
    W, H = 32, 24
    demo = write_later_layout(tmp_path / "walk_1", W, H)
    cam, d = read_folder(demo)
    assert len(d) == 3
    assert cam == Intrinsics.zed_mini(W, H) and d.task == "target" and d.attrs["depth_missing"] is False
    # 2000 mm -> 51 -> 2000 mm; 6000 mm -> 153 -> 6000 mm (up to JPEG ringing at the edge)
    assert abs(int(d.depth[0, H // 2, 4]) - 2000) <= 40 and abs(int(d.depth[0, H // 2, W - 4]) - 6000) <= 40
    np.testing.assert_array_equal(d.target_visible, [True, False, True])
    np.testing.assert_allclose(d.target[0], [3.0, 0.5])
    assert np.isnan(d.target[1]).all()
    np.testing.assert_allclose(d.bbox[0], [5, 2, 15, 20])  # RGB (64x48) pixels scaled to the 32x24 depth
    np.testing.assert_allclose(d.stamp, [0.0, 0.1, 0.2])
    out = tmp_path / "later.h5"
    assert import_folder(tmp_path, out) == 3  # the parent folder of one demo folder
    with DemoFile(out) as f:
        assert f.demo_ids == ["walk_1"]


def test_an_import_that_fails_at_the_rename_leaves_no_temporary_file(tmp_path, monkeypatch):
    import os

    write_later_layout(tmp_path / "in" / "walk_1")
    out = tmp_path / "out" / "walk.h5"

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="No space left"):
        import_folder(tmp_path / "in", out)
    assert list(out.parent.iterdir()) == []  # no .walk.h5.*.tmp left behind, and no walk.h5
