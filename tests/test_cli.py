"""The ``viden`` console script's data commands, called through ``viden.cli.main``."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from viden.cli import main
from viden.sim.suites import PASSAGE_PREFIX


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


def _tmp_files(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("command", ["import-folder", "import-bag"])
def test_imports_never_replace_an_existing_file_without_force(command, tmp_path, capsys):
    from tests.data.test_viden_folder import write_later_layout

    source = write_later_layout(tmp_path / "walk_1") if command == "import-folder" else tmp_path / "run.bag"
    out = tmp_path / "notes.txt"
    out.write_text("my notes, not a demo file\n")
    before = out.read_bytes()
    assert main([command, str(source), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: exists already and would be replaced; refused (pass --append" in err and "--force" in err
    assert main([command, str(source), "--out", str(out), "--append"]) == 2  # appending needs a demo file
    assert "not a readable HDF5 demo file" in capsys.readouterr().err
    assert out.read_bytes() == before and _tmp_files(tmp_path) == []
    if command == "import-folder":
        assert main([command, str(source), "--out", str(out), "--force"]) == 0
        with h5py.File(out, "r") as f:
            assert list(f) == ["walk_1"]


@pytest.mark.parametrize("command", ["import-folder", "synth"])
def test_an_out_folder_is_refused_and_leaves_no_temporary_file(command, tmp_path, capsys):
    from tests.data.test_viden_folder import write_later_layout

    out = tmp_path / "outdir"
    out.mkdir()
    args = [str(write_later_layout(tmp_path / "walk_1"))] if command == "import-folder" else ["--demos", "1"]
    assert main([command, *args, "--out", str(out), "--force"]) == 2
    assert f"{out}: is a folder, expected the path of a demo file (.h5) to write" in capsys.readouterr().err
    assert list(out.iterdir()) == [] and _tmp_files(tmp_path) == []


def test_synth_refuses_an_existing_file_and_a_size_it_cannot_hold(tiny_demo_file, capsys):
    before = tiny_demo_file.read_bytes()
    assert main(["synth", "--out", str(tiny_demo_file), "--demos", "1", "--size", "8"]) == 2
    assert f"{tiny_demo_file}: exists already and would be replaced; refused (pass --force" in capsys.readouterr().err
    assert main(["synth", "--out", str(tiny_demo_file.with_name("new.h5")), "--demos", "1", "--size", "100000"]) == 2
    assert "--size 100000: expected 8 to 1024 pixels" in capsys.readouterr().err
    assert tiny_demo_file.read_bytes() == before and not tiny_demo_file.with_name("new.h5").exists()


def test_show_refuses_an_image_type_it_cannot_write(tiny_demo_file, capsys):
    out = tiny_demo_file.with_name("x.bmp")
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == f"viden show: error: {out}: cannot write '.bmp' images, expected ('.png', '.gif')" and not out.exists()
    )


def test_show_never_replaces_a_picture_unless_forced_and_never_writes_through_a_link(tiny_demo_file, capsys):
    out = tiny_demo_file.with_name("mine.png")
    out.write_bytes(b"my own picture")
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"viden show: error: {out}: is an existing file and would be replaced by the picture; refused "
        "(pass --force to replace it, or give another --out)"
    )
    assert out.read_bytes() == b"my own picture"
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--out", str(out), "--force"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    kept = tiny_demo_file.with_name("kept.txt")
    kept.write_text("not a picture\n")
    link = tiny_demo_file.with_name("link.png")
    link.symlink_to(kept)
    for extra in ([], ["--force"]):
        assert main(["show", str(tiny_demo_file), "--demo", "0", "--out", str(link), *extra]) == 2
        assert f"{link}: is a symbolic link (to {kept}); refused even with --force" in capsys.readouterr().err
    assert kept.read_text() == "not a picture\n" and link.is_symlink()
    dangling = tiny_demo_file.with_name("dangling.gif")
    dangling.symlink_to(tiny_demo_file.with_name("nowhere.gif"))
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--out", str(dangling), "--force"]) == 2
    assert not tiny_demo_file.with_name("nowhere.gif").exists()
    left = sorted(p.name for p in tiny_demo_file.parent.iterdir())
    assert left == ["dangling.gif", "kept.txt", "link.png", "mine.png", "tiny.h5"]  # no temporary file left


def test_show_keeps_an_existing_default_picture_beside_the_demo_file(tiny_demo_file, capsys):
    default = tiny_demo_file.with_name("tiny_demo_000.png")  # <file stem>_<demo id>.png
    assert main(["show", str(tiny_demo_file), "--demo", "0"]) == 0
    assert capsys.readouterr().out.strip() == f"{default}: demo 0 of {tiny_demo_file}"
    default.write_bytes(b"edited by hand")
    assert main(["show", str(tiny_demo_file), "--demo", "0"]) == 2
    assert f"{default}: is an existing file and would be replaced" in capsys.readouterr().err
    assert default.read_bytes() == b"edited by hand"
    default.unlink()
    default.symlink_to(tiny_demo_file)  # a link at the default path to the demo file itself
    before = tiny_demo_file.read_bytes()
    assert main(["show", str(tiny_demo_file), "--demo", "0", "--force"]) == 2
    assert "is a symbolic link" in capsys.readouterr().err and tiny_demo_file.read_bytes() == before


def _spoil(path, edit) -> None:
    """Edits a demo file in place with h5py, past the writer's checks (as another tool might write it)."""
    with h5py.File(path, "r+") as f:
        edit(f)


def _claim_frames(f, frames: int, chunk: int = 4096) -> None:
    """Makes demo_000 claim ``frames`` frames in datasets that were never written (their fill value is all the
    file holds of them: a few KiB)."""
    g = f["demo_000"]
    for name in ("stamp", "pose", "target", "target_visible", "depth"):
        shape, dtype = g[name].shape[1:], g[name].dtype
        del g[name]
        layout = {"chunks": (chunk, *shape), "compression": "gzip"} if frames else {}
        g.create_dataset(name, shape=(frames, *shape), dtype=dtype, **layout)


def _camera(**changed) -> str:
    import json

    return json.dumps({"fx": 16.0, "fy": 27.7, "cx": 16.0, "cy": 16.0, "width": 32, "height": 32, **changed})


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda f: f["demo_001/pose"].__setitem__(7, [np.nan, 0.0, 0.0]),
         "demo 'demo_001', field 'pose': frame 7 is [nan, 0.0, 0.0] (1 such frames), expected finite odometry"),
        (lambda f: (f["demo_000/target_visible"].__setitem__(3, True), f["demo_000/target"].__setitem__(3, np.nan)),
         "demo 'demo_000', field 'target': frame 3 is marked visible but target is [nan, nan], expected finite"),
        (lambda f: f.attrs.__setitem__("rate_hz", np.inf), "rate_hz = inf, expected a positive finite number"),
        (lambda f: [f.__delitem__(k) for k in list(f)], "holds no demos, expected at least one demo group"),
        (lambda f: f.attrs.__setitem__("camera", _camera(cx=float("nan"))),
         "Intrinsics.cx is nan, expected a finite number of pixels"),
        (lambda f: f.attrs.__setitem__("camera", _camera(cy=float("inf"))),
         "Intrinsics.cy is inf, expected a finite number of pixels"),
        (lambda f: f.attrs.__setitem__("camera", _camera(width=100000, height=100000)),
         "Intrinsics.width is 100000, expected 1 to 8192 pixels"),
        (lambda f: f.attrs.__setitem__("camera", _camera(width=32.5)),
         "Intrinsics.width is 32.5, expected a whole number of pixels"),
        (lambda f: _claim_frames(f, 0), "demo 'demo_000', field 'stamp': demo has no frames, expected T >= 1"),
        (lambda f: _claim_frames(f, 10**11), "field 'stamp': 100000000000 frames, expected at most 10000000"),
        (lambda f: _claim_frames(f, 10**6),
         "field 'depth': shape (1000000, 32, 32) claims 2048000000 bytes but the file stores 0 bytes of it"),
    ],
)  # fmt: skip
def test_info_and_training_refuse_bad_values_naming_file_demo_field_value(tiny_demo_file, capsys, edit, needle):
    from viden.data.datamodule import DemoDataModule
    from viden.demofile.file import DemoFileError

    _spoil(tiny_demo_file, edit)
    before = tiny_demo_file.read_bytes()
    assert main(["info", str(tiny_demo_file)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"viden info: error: {tiny_demo_file}: ") and needle in err and err.count("\n") == 0
    dm = DemoDataModule(tiny_demo_file, image_size=(32, 32), context=2, horizon=8, min_future=4)
    with pytest.raises(DemoFileError, match="expected"):
        dm.setup("fit")  # a training run stops here, before any step
    assert tiny_demo_file.read_bytes() == before


def test_a_writer_that_wrote_no_demos_makes_no_file(tmp_path):
    from viden.camera import Intrinsics
    from viden.demofile.file import DemoFileError, write_demos

    out = tmp_path / "empty.h5"
    with pytest.raises(DemoFileError, match="no demos were written, expected at least one"):
        write_demos(out, [], Intrinsics.zed_mini(8, 8), 10.0, "test")
    assert list(tmp_path.iterdir()) == []


def test_synth_passes_the_walk_start_passage_share_and_operator_to_the_synthesizer(tmp_path, capsys):
    out = tmp_path / "start.h5"
    assert main(["synth", "--out", str(out), "--demos", "1", "--size", "16", "--explore-fraction", "0",
                 "--scene-start-prob", "1.0", "--passage-prob", "1.0", "--operator", "planner"]) == 0  # fmt: skip
    with h5py.File(out, "r") as f:
        assert '"passage_prob": 1.0' in f.attrs["source"] and '"scene_start_prob": 1.0' in f.attrs["source"]
        assert '"operator": "planner"' in f.attrs["source"]
        assert f["sim_0000"].attrs["scene"].startswith(PASSAGE_PREFIX)
    bad = tmp_path / "bad.h5"
    assert main(["synth", "--out", str(bad), "--demos", "1", "--scene-start-prob", "1.5"]) == 2
    assert "--scene-start-prob must be in [0, 1], got 1.5" in capsys.readouterr().err
    assert main(["synth", "--out", str(bad), "--demos", "1", "--env", "indoor", "--passage-prob", "0.5"]) == 2
    assert (
        "--passage-prob 0.5: passage scenes are drawn in the outdoor park, not --env indoor" in capsys.readouterr().err
    )
    assert main(["synth", "--out", str(bad), "--demos", "1", "--operator", "planner", "--student", "x.ckpt"]) == 2
    assert (
        "--student x.ckpt: only the reactive operator takes a student, not --operator planner"
        in capsys.readouterr().err
    )
    assert main(["synth", "--out", str(bad), "--demos", "1", "--operator", "planner", "--look-away-rate", "1"]) == 2
    assert "--look-away-rate 1: only the reactive operator looks away" in capsys.readouterr().err
    assert main(["synth", "--out", str(bad), "--demos", "1", "--look-away-rate", "-1"]) == 2
    assert "--look-away-rate must be >= 0 per second, got -1.0" in capsys.readouterr().err
    assert not bad.exists()
    looks = tmp_path / "looks.h5"
    assert main(["synth", "--out", str(looks), "--demos", "1", "--size", "16", "--explore-fraction", "0",
                 "--look-away-rate", "0.5"]) == 0  # fmt: skip
    with h5py.File(looks, "r") as f:
        assert '"look_away_rate": 0.5' in f.attrs["source"]
