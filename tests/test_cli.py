"""The ``viden`` console script's data commands, called through ``viden.cli.main``."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from viden.cli import main


def test_info_json_and_text(tiny_demo_file, capsys):
    assert main(["info", str(tiny_demo_file), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    # the fixture: 4 demos x 60 frames at 10 Hz, the last one task-agnostic; 2x2 invalid pixels of 32x32
    assert s["demos"] == 4 and s["frames"] == 240 and s["minutes"] == pytest.approx(240 / 10 / 60)
    assert s["tasks"] == {"target": 3, "explore": 1} and s["environments"] == {"test": 4}
    assert s["depth_valid_fraction"] == pytest.approx(1 - 4 / 1024)
    assert 0.5 < s["target_visible_fraction"] < 0.75  # ~80 % of the 3 target demos' frames
    assert main(["info", str(tiny_demo_file)]) == 0
    out = capsys.readouterr().out
    assert "4 demos, 240 frames" in out and "explore 1, target 3" in out


def test_user_errors_are_one_line(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "missing.h5" in err and "Traceback" not in err
    bad = tmp_path / "bad.h5"
    with h5py.File(bad, "w") as f:
        f.attrs["format_version"] = 1
    assert main(["info", str(bad)]) == 2
    assert "root attribute 'rate_hz' missing" in capsys.readouterr().err
    assert main(["import-folder", str(tmp_path), "--out", str(tmp_path / "o.h5")]) == 2
    assert "neither a ViDEN demo folder" in capsys.readouterr().err


@pytest.mark.realdata
def test_import_commands(realdata, tmp_path, capsys):
    out = tmp_path / "husky.h5"
    bag = realdata / "husky_odometry_bag" / "test1.bag"
    args = ["import-bag", str(bag), "--out", str(out), "--odom-topic", "/husky_velocity_controller/odom"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "depth topic '/zedm/zed_node/depth/depth_registered' not in the bag" in err and "/imu/data" in err
    assert main([*args, "--allow-missing-depth", "--rate", "5"]) == 0
    assert "wrote 1977 frames" in capsys.readouterr().out  # 395.3 s of odometry at 5 Hz
    assert main(["info", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["demos"] == 1 and s["depth_valid_fraction"] == 0.0 and s["rate_hz"] == 5.0
    folder = tmp_path / "tb.h5"
    demo = realdata / "viden_turtlebot_2024-02-20" / "turtlebot_bag-2024-02-20-14-31-46-data"
    assert main(["import-folder", str(demo), "--out", str(folder), "--allow-missing-depth"]) == 0
    capsys.readouterr()
    assert main(["info", str(folder), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["frames"] == 585 and np.isclose(s["minutes"], 585 / 20 / 60)
