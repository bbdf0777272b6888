"""``viden synth`` and ``viden show`` end to end, on a tiny dataset."""

from __future__ import annotations

import imageio.v3 as iio

from viden.cli import main
from viden.demofile.file import DemoFile
from viden.demos.show import show_demo


def test_synth_then_show(tmp_path, capsys):
    out = tmp_path / "d.h5"
    assert main(["synth", "--out", str(out), "--demos", "2", "--size", "32", "--explore-fraction", "0.5"]) == 0
    assert "2 demos (explore 1, target 1)" in capsys.readouterr().out
    with DemoFile(out) as f:
        assert len(f) == 2 and f.camera.width == 32
        target_id = next(d for d in f.demo_ids if f.meta(d)["task"] == "target")
    png = tmp_path / "d.png"
    assert main(["show", str(out), "--demo", target_id, "--out", str(png)]) == 0
    assert iio.imread(png).ndim == 3
    gif = show_demo(out, "0", tmp_path / "d.gif", gif_frames=3)
    assert iio.imread(gif, index=None).shape[0] == 3


def test_user_errors_exit_2(tmp_path, capsys):
    out = tmp_path / "d.h5"
    assert main(["synth", "--out", str(out), "--demos", "1", "--explore-fraction", "1.5"]) == 2
    assert "--explore-fraction" in capsys.readouterr().err
    assert main(["synth", "--out", str(out), "--demos", "1", "--size", "32", "--explore-fraction", "1"]) == 0
    assert main(["show", str(out), "--demo", "nope"]) == 2
    assert "no demo 'nope'" in capsys.readouterr().err
