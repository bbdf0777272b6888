"""The HDF5 demo file: round trips, atomic writes and appends, validation messages."""

from __future__ import annotations

import pickle

import h5py
import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile, DemoFileError, DemoWriter, depth_to_mm, write_demos

CAM = Intrinsics.zed_mini(16, 12, max_depth=10.0)


def _demo(demo_id: str = "d0", T: int = 5, seed: int = 0) -> Demo:
    rng = np.random.default_rng(seed)
    mm = rng.integers(1, 10000, size=(T, CAM.height, CAM.width), dtype=np.uint16)
    mm[:, 0, 0] = 0
    target = rng.normal(size=(T, 2)).astype(np.float32)
    visible = np.arange(T) % 2 == 0
    target[~visible] = np.nan
    return Demo(
        demo_id,
        depth=mm.astype(np.float32) / 1000.0,
        pose=rng.normal(size=(T, 3)),
        target=target,
        target_visible=visible,
        stamp=np.arange(T) / 10.0 + 3.0,
        task="target",
        environment="corridor",
        source="unit",
        bbox=np.full((T, 4), np.nan, np.float32),
        attrs={"depth_missing": False},
    )


def test_round_trip_bit_exact(tmp_path):
    demo = _demo()
    path = tmp_path / "a.h5"
    assert write_demos(path, [demo], CAM, 10.0, "unit") == 1
    with DemoFile(path) as f:
        assert f.demo_ids == ["d0"] and len(f) == 1 and f.camera == CAM and f.rate_hz == 10.0 and f.source == "unit"
        with h5py.File(path) as h:
            stored = h["d0/depth"][()]
            assert h["d0/depth"].chunks == (1, CAM.height, CAM.width) and h["d0/depth"].compression
        np.testing.assert_array_equal(stored, np.rint(demo.depth * 1000).astype(np.uint16))
        back = f["d0"]
        np.testing.assert_array_equal(np.rint(back.depth * 1000).astype(np.uint16), stored)
        np.testing.assert_array_equal(back.depth, demo.depth)  # mm / 1000 in float32 both ways
        np.testing.assert_array_equal(back.pose, demo.pose)
        np.testing.assert_array_equal(back.target, demo.target)  # NaN where unseen, preserved
        assert np.isnan(back.target[1]).all() and np.isfinite(back.target[0]).all()
        np.testing.assert_array_equal(back.target_visible, demo.target_visible)
        np.testing.assert_array_equal(back.stamp, demo.stamp)
        assert back.task == "target" and back.environment == "corridor" and back.attrs == {"depth_missing": False}
        assert f.meta("d0") == {
            "task": "target",
            "environment": "corridor",
            "source": "unit",
            "length": 5,
            "depth_missing": False,
        }
        np.testing.assert_array_equal(f.depth_frames("d0", np.array([4, 0, 4])), demo.depth[[4, 0, 4]])
        assert set(f.arrays("d0")) == {"pose", "target", "target_visible", "stamp"}


def test_depth_conversion_rules():
    d = np.array([[[0.0, np.nan, np.inf, -np.inf, -1.0, 0.0004, 0.0006, 2.3456, 10.0, 12.5]]], np.float32)
    mm = depth_to_mm(d, max_depth=10.0)
    # invalid -> 0; sub-mm rounds; beyond max_depth clipped to max_depth (far stays "far", not "hole")
    assert mm.tolist() == [[[0, 0, 0, 0, 0, 0, 1, 2346, 10000, 10000]]]
    assert depth_to_mm(np.array([[[70.0]]]), max_depth=80.0).item() == 65535  # uint16 range
    assert depth_to_mm(np.array([[[12000, 5]]], np.uint16), max_depth=10.0).tolist() == [[[10000, 5]]]


def test_append_and_duplicate(tmp_path):
    path = tmp_path / "a.h5"
    write_demos(path, [_demo("d0", T=5)], CAM, 10.0, "unit")
    write_demos(path, [_demo("d1", T=7)], CAM, 10.0, "unit", append=True)
    with DemoFile(path) as f:
        assert f.demo_ids == ["d0", "d1"] and [f.meta(d)["length"] for d in f.demo_ids] == [5, 7]
    with pytest.raises(DemoFileError, match=r"'d1'.*exists already"):
        write_demos(path, [_demo("d1")], CAM, 10.0, "unit", append=True)
    with pytest.raises(DemoFileError, match="camera"):
        write_demos(path, [_demo("d2")], Intrinsics.zed_mini(16, 12, max_depth=5.0), 10.0, "unit", append=True)
    with DemoFile(path) as f:
        assert f.demo_ids == ["d0", "d1"]


def test_exception_mid_write_leaves_old_file(tmp_path):
    path = tmp_path / "a.h5"
    write_demos(path, [_demo("d0", T=5)], CAM, 10.0, "unit")
    with pytest.raises(RuntimeError, match="boom"), DemoWriter(path, CAM, 10.0, "unit", append=True) as w:
        w.add(_demo("d1", T=7))
        raise RuntimeError("boom")
    with DemoFile(path) as f:
        assert f.demo_ids == ["d0"] and sum(f.meta(d)["length"] for d in f.demo_ids) == 5
    with pytest.raises(RuntimeError), DemoWriter(path, CAM, 10.0, "unit") as w:  # overwrite, interrupted
        raise RuntimeError("boom")
    with DemoFile(path) as f:
        assert f.demo_ids == ["d0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.h5"]  # no temporary file left behind


def test_truncated_file_names_file(tmp_path):
    path = tmp_path / "a.h5"
    write_demos(path, [_demo("d0", T=20)], CAM, 10.0, "unit")
    data = path.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(DemoFileError, match=r"cut\.h5"):
        f = DemoFile(cut)
        f["d0"]


def _rewrite(path, demo_id, field, data):
    with h5py.File(path, "a") as h:
        del h[f"{demo_id}/{field}"]
        h[f"{demo_id}/{field}"] = data


def test_wrong_dtype_and_length_name_demo_and_field(tmp_path):
    path = tmp_path / "a.h5"
    write_demos(path, [_demo("d0", T=5), _demo("d1", T=5)], CAM, 10.0, "unit")
    _rewrite(path, "d1", "pose", np.zeros((5, 3), np.float32))
    with pytest.raises(DemoFileError, match=r"a\.h5: demo 'd1', field 'pose': dtype float32, expected float64"):
        DemoFile(path)
    _rewrite(path, "d1", "pose", np.zeros((5, 3)))
    _rewrite(path, "d1", "target_visible", np.zeros(4, bool))
    with pytest.raises(DemoFileError, match=r"demo 'd1', field 'target_visible': shape \(4,\), expected \(5,\)"):
        DemoFile(path)
    _rewrite(path, "d1", "target_visible", np.zeros(5, bool))
    _rewrite(path, "d1", "stamp", np.array([0.0, 0.1, 0.1, 0.3, 0.4]))
    with pytest.raises(DemoFileError, match=r"demo 'd1', field 'stamp': stamp\[2\] = 0.1 .*strictly increasing"):
        DemoFile(path)
    with h5py.File(path, "a") as h:
        h["d1/stamp"][2] = 0.2
        h["d0"].attrs["task"] = "wander"
    with pytest.raises(DemoFileError, match=r"demo 'd0', field 'task': got 'wander'"):
        DemoFile(path)


def test_invalid_demo_id_and_depth_shape_refused(tmp_path):
    path = tmp_path / "a.h5"
    with pytest.raises(DemoFileError, match=r"demo id 'a/b' is not a valid group name"):
        write_demos(path, [_demo("a/b")], CAM, 10.0, "unit")
    assert not path.exists()
    with pytest.raises(DemoFileError, match=r"field 'depth': shape \(5, 12, 16\), expected \(5, 24, 32\)"):
        write_demos(path, [_demo("d0")], CAM.scaled(32, 24), 10.0, "unit")


def test_pickle_reopens(tmp_path):
    path = tmp_path / "a.h5"
    write_demos(path, [_demo("d0")], CAM, 10.0, "unit")
    f = DemoFile(path)
    f.depth_frames("d0", np.array([1]))
    g = pickle.loads(pickle.dumps(f))
    assert g._file is None and g.demo_ids == ["d0"]
    np.testing.assert_array_equal(g.depth_frames("d0", np.array([1, 2])), f.depth_frames("d0", np.array([1, 2])))
    f.close()
    g.close()


def test_a_killed_writer_leaves_a_temporary_file_that_the_next_writer_removes(tmp_path):
    import subprocess
    import sys

    from tests.conftest import make_tiny_demos
    from viden.demofile.file import DemoFile, write_demos

    out = tmp_path / "d.h5"
    code = (
        "import os, signal, sys; from viden.camera import Intrinsics; from viden.demofile.file import DemoWriter; "
        "w = DemoWriter(sys.argv[1], Intrinsics.zed_mini(32, 32), 10.0, 'test'); w.open(); "
        "os.kill(os.getpid(), signal.SIGKILL)"
    )
    killed = subprocess.run([sys.executable, "-c", code, str(out)])
    assert killed.returncode == -9 and len(sorted(p.name for p in tmp_path.glob(".*.tmp"))) == 1 and not out.exists()
    camera, demos = make_tiny_demos(n=1, frames=5)
    write_demos(out, demos, camera, 10.0, "test")
    assert sorted(p.name for p in tmp_path.glob(".*.tmp")) == [] and len(DemoFile(out)) == 1
