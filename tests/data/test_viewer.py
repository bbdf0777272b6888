"""``viden show --rerun --save``: a demo's recording read back holds every frame, the window's labels and goal as the
training code cuts them, and the detections it was shown; the command's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from viden.cli import main
from viden.demofile.file import DemoFile
from viden.viewer import frame_counts

FRAMES = 60  # of every tiny demo (tests/conftest.py: make_tiny_demos)


def _rows(path, entity: str, column: str) -> dict[int, object]:
    """frame -> the value of one component column of ``entity`` (rows with the column only) in a saved recording."""
    from rerun.chunk import RrdReader

    rows = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.entity_path == entity and column in batch.schema.names:
            for frame, value in zip(batch.column("frame").to_pylist(), batch.column(column).to_pylist()):
                if value is not None:
                    rows[frame] = value
    return rows


def test_show_rerun_saves_every_frame_with_its_window(tiny_demo_file, tmp_path, capsys):
    rrd = tmp_path / "demo.rrd"
    assert main(["show", str(tiny_demo_file), "--demo", "1", "--rerun", "--save", str(rrd)]) == 0
    assert capsys.readouterr().out.startswith(f"{rrd}: demo 1 of {tiny_demo_file}, {FRAMES} frames")
    counts = frame_counts(rrd)
    body = ("", "/camera/depth", "/target", "/future", "/goal", "/memory", "/context")
    for entity in [f"world/body{e}" for e in body] + ["status/target_visible", "status/goal_masked"]:
        assert counts[f"/{entity}"] == FRAMES, entity
    assert counts["/world/walk"] == counts["/world/detections"] == counts["/world/body/camera"] == 0  # static
    with DemoFile(tiny_demo_file) as f:
        seen = f[f.demo_ids[1]].target_visible
    assert sorted(_rows(rrd, "/world/body/target", "Points3D:positions")) == list(np.flatnonzero(seen))
    # demo 1 walks straight at 0.8 m/s (10 Hz): the labels at frame 0 are 0.08 m steps along x, 32 of them
    (future,) = _rows(rrd, "/world/body/future", "LineStrips3D:strips")[0]
    np.testing.assert_allclose(np.array(future), np.c_[0.08 * np.arange(33), np.zeros((33, 2))], atol=1e-5)
    # within the last 8 frames fewer real label steps are left: the strip ends at the demo's last pose
    assert len(_rows(rrd, "/world/body/future", "LineStrips3D:strips")[FRAMES - 3][0]) == 3
    # the goal is placed along the way, at most lambda = 2.5 m ahead, while a detection lies ahead
    goals = _rows(rrd, "/world/body/goal", "Points3D:positions")
    assert np.linalg.norm(goals[0][0][:2]) == pytest.approx(2.5, abs=1e-4) and abs(goals[0][0][1]) < 1e-4


def test_an_explore_demo_has_no_goal_and_no_detections(tiny_demo_file, tmp_path):
    rrd = tmp_path / "explore.rrd"
    assert main(["show", str(tiny_demo_file), "--demo", "3", "--rerun", "--save", str(rrd)]) == 0  # task "explore"
    counts = frame_counts(rrd)
    assert counts["/world/body/goal"] == FRAMES and _rows(rrd, "/world/body/goal", "Points3D:positions") == {}
    assert "/world/detections" not in counts and _rows(rrd, "/world/body/target", "Points3D:positions") == {}


def test_show_rerun_refusals(tiny_demo_file, tmp_path, capsys):
    rrd = tmp_path / "demo.rrd"
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--save", str(rrd)]) == 2
    assert "--save writes a rerun recording: give --rerun with it" in capsys.readouterr().err
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--rerun", "--out", str(tmp_path / "d.png")]) == 2
    assert "give one of them" in capsys.readouterr().err
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--rerun", "--save", str(tmp_path / "demo.txt")]) == 2
    assert "a rerun recording is written to a file ending in .rrd" in capsys.readouterr().err
    assert main(["show", str(tiny_demo_file), "--demo", "9", "--rerun", "--save", str(rrd)]) == 2
    assert "no demo '9'" in capsys.readouterr().err
    assert not rrd.exists() and not (tmp_path / "demo.txt").exists()
