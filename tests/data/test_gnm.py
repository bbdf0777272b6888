"""GNM / ViNT trajectory folders: a tiny demo file exported and imported back, trajectories from elsewhere."""

from __future__ import annotations

import json
import pickle

import cv2
import numpy as np
import pytest

from tests.data.test_lerobot import T, assert_same_demos, write_demo_file
from viden.cli import main
from viden.data.exporters.gnm import export_gnm
from viden.data.imagefiles import depth_to_8bit, read_depth_png
from viden.data.importers.gnm import GnmImportError, read_trajectory
from viden.demofile.file import DemoFile, depth_to_mm


def test_round_trip_gives_the_same_demos(tmp_path, capsys):
    src = write_demo_file(tmp_path / "demos.h5")
    out = tmp_path / "gnm"
    assert main(["export", str(src), "--format", "gnm", "--out", str(out)]) == 0
    # demo_000 walks an arc of 0.08 m steps, demo_001 straight ones: the mean step is 0.08 m
    assert "wrote 2 trajectories, 12 frames (GNM / ViNT)" in (printed := capsys.readouterr().out)
    assert "metric_waypoint_spacing 0.080 m" in printed
    assert sorted(p.name for p in out.iterdir()) == ["demo_000", "demo_001"]
    traj = out / "demo_001"
    with open(traj / "traj_data.pkl", "rb") as fh:
        data = pickle.load(fh)
    with DemoFile(src) as f:
        demo = f["demo_001"]
    np.testing.assert_array_equal(data["position"], demo.pose[:, :2])
    np.testing.assert_array_equal(data["yaw"], demo.pose[:, 2])
    assert data["position"].shape == (T, 2) and data["yaw"].shape == (T,)
    assert sorted(p.name for p in traj.glob("*.jpg")) == [f"{i}.jpg" for i in range(T)]
    mm = depth_to_mm(demo.depth, 10.0)
    np.testing.assert_array_equal(read_depth_png(traj / "depth" / "2.png"), mm[2])
    grey = cv2.imread(str(traj / "2.jpg"))
    assert np.abs(grey.astype(int) - depth_to_8bit(mm[2])[..., None]).max() <= 10  # depth as a picture (JPEG)
    side = json.loads((traj / "viden.json").read_text())
    assert side["images"] == "depth" and side["rate_hz"] == 10.0 and side["bbox"] is None

    back = tmp_path / "back.h5"
    assert main(["import-folder", str(out), "--out", str(back)]) == 0
    assert "wrote 12 frames" in capsys.readouterr().out
    assert_same_demos(src, back)


def write_foreign_trajectory(folder, protocol: int = 4, depth: bool = False):
    """A 3-frame trajectory as GNM's scripts write it: odometry starting at (2, 1) facing +y, 12x10 JPEGs."""
    folder.mkdir(parents=True)
    position = np.array([[2.0, 1.0], [2.0, 2.0], [2.0, 3.0]])
    yaw = np.full(3, np.pi / 2)
    with open(folder / "traj_data.pkl", "wb") as fh:
        pickle.dump({"position": position, "yaw": yaw}, fh, protocol=protocol)
    for i in range(3):
        cv2.imwrite(str(folder / f"{i}.jpg"), np.full((10, 12, 3), 40 * i, np.uint8))
    if depth:
        (folder / "depth").mkdir()
        for i in range(3):
            cv2.imwrite(str(folder / "depth" / f"{i}.png"), np.full((10, 12), 1000 * (i + 1), np.uint16))
    return folder


@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_a_trajectory_from_elsewhere_needs_its_rate_and_depth_or_leave_to_go_without(tmp_path, capsys, protocol):
    traj = write_foreign_trajectory(tmp_path / "recon" / "run_0", protocol)
    out = tmp_path / "run.h5"
    assert main(["import-folder", str(tmp_path / "recon"), "--out", str(out), "--allow-missing-depth"]) == 2
    err = capsys.readouterr().err
    assert f"{traj}: frame rate None: the GNM layout stores none and there is no viden.json" in err
    assert main(["import-folder", str(tmp_path / "recon"), "--out", str(out), "--rate", "4"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{traj}: no depth frames: no depth/ folder" in err and "--allow-missing-depth" in err
    assert err.count("\n") == 0 and not out.exists()
    args = ["import-folder", str(tmp_path / "recon"), "--out", str(out), "--rate", "4", "--allow-missing-depth"]
    assert main(args) == 0
    with DemoFile(out) as f:
        d = f["run_0"]
        assert f.rate_hz == 4.0 and (f.camera.width, f.camera.height) == (12, 10)
    # (2, 1) -> (2, 3) facing +y is 0, 1, 2 m straight ahead of the first pose
    np.testing.assert_allclose(d.pose, [[0, 0, 0], [1, 0, 0], [2, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(d.stamp, [0.0, 0.25, 0.5])
    assert not d.depth.any() and d.attrs["depth_missing"] is True and d.task == "explore"
    assert not d.target_visible.any() and np.isnan(d.target).all()


def test_depth_beside_the_images_is_read_as_millimetres(tmp_path):
    traj = write_foreign_trajectory(tmp_path / "run_0", depth=True)
    cam, demo, rate = read_trajectory(traj, rate_hz=5.0, rgb=True)
    assert rate == 5.0 and (cam.width, cam.height) == (12, 10) and demo.attrs == {"depth_missing": False}
    np.testing.assert_array_equal(demo.depth[:, 0, 0], [1000, 2000, 3000])  # uint16 mm, as importers give
    assert demo.rgb.shape == (3, 10, 12, 3) and abs(int(demo.rgb[2, 5, 5, 0]) - 80) <= 2


def test_a_pickle_that_would_build_anything_but_arrays_is_refused(tmp_path):
    traj = write_foreign_trajectory(tmp_path / "run_0")
    with open(traj / "traj_data.pkl", "wb") as fh:
        pickle.dump({"position": np.zeros((3, 2)), "yaw": np.zeros(3), "note": tmp_path}, fh)
    with pytest.raises(GnmImportError, match=r"traj_data.pkl: cannot read the pickle \(global pathlib\.\w+ is not"):
        read_trajectory(traj, rate_hz=4.0, allow_missing_depth=True)


def test_a_position_of_the_wrong_shape_names_file_field_and_shape(tmp_path):
    traj = write_foreign_trajectory(tmp_path / "run_0")
    with open(traj / "traj_data.pkl", "wb") as fh:
        pickle.dump({"position": np.zeros((3, 3)), "yaw": np.zeros(3)}, fh)
    with pytest.raises(GnmImportError, match=r"traj_data.pkl: field 'position' has shape \(3, 3\), expected \(3, 2\)"):
        read_trajectory(traj, rate_hz=4.0, allow_missing_depth=True)


def test_export_refuses_an_existing_folder_without_force_and_any_other_folder_with_it(tmp_path, capsys):
    src = write_demo_file(tmp_path / "demos.h5")
    out = tmp_path / "gnm"
    assert export_gnm(src, out)[:2] == (2, 2 * T)
    assert main(["export", str(src), "--format", "gnm", "--out", str(out)]) == 2
    assert "exists already and would be replaced; refused (pass --force" in capsys.readouterr().err
    assert main(["export", str(src), "--format", "gnm", "--out", str(out), "--force"]) == 0
    (out / "README.txt").write_text("mine\n")
    assert main(["export", str(src), "--format", "gnm", "--out", str(out), "--force"]) == 2
    assert "is not a GNM dataset; refused even with --force" in capsys.readouterr().err
    assert (out / "README.txt").is_file() and (out / "demo_000" / "depth" / f"{T - 1}.png").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.h5", "gnm"]  # no temporary folder left


def test_export_refuses_an_out_folder_that_holds_its_own_input_even_with_force(tmp_path, capsys):
    ds = tmp_path / "gnm"
    export_gnm(write_demo_file(tmp_path / "demos.h5"), ds)
    src = write_demo_file(ds / "demo_000" / "back.h5")  # inside a trajectory: ds still looks like a GNM dataset
    before = src.read_bytes()
    assert main(["export", str(src), "--format", "gnm", "--out", str(ds), "--force"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"viden export: error: {ds}: holds the demo file being exported ({src})") and "\n" not in err
    assert src.read_bytes() == before
