"""LeRobotDataset v3.0: a tiny demo file exported and imported back, the layout's known answers, bad datasets."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.conftest import make_tiny_demos
from viden.cli import main
from viden.data.exporters.lerobot import export_lerobot
from viden.data.imagefiles import decode_depth_png
from viden.data.importers.lerobot import LeRobotImportError, import_lerobot
from viden.demofile.file import DemoFile, depth_to_mm, write_demos

T, SIZE = 6, 8


def write_demo_file(path, rgb: bool = False):
    """Two 6-frame 8x8 demos (make_tiny_demos): demo_000 walks an arc to a target and has boxes in frames 1-2,
    demo_001 walks straight at 0.08 m per frame (task-agnostic) with absolute, uneven stamps."""
    camera, demos = make_tiny_demos(n=2, frames=T, size=SIZE)
    demos[0].bbox = np.full((T, 4), np.nan, np.float32)
    demos[0].bbox[1:3] = [[1.0, 2.0, 5.0, 7.5], [1.5, 2.0, 5.5, 7.0]]
    demos[0].attrs = {"scene": "park", "seed": 3, "cruise_speed": 0.8}
    demos[1].stamp = 1.7e9 + demos[1].stamp + [0.0, 0.003, -0.002, 0.0, 0.001, 0.0]
    if rgb:
        rng = np.random.default_rng(1)
        for d in demos:
            d.rgb = rng.integers(0, 256, (T, 4, 6, 3), dtype=np.uint8)
    write_demos(path, demos, camera=camera, rate_hz=10.0, source="fixture")
    return path


def assert_same_demos(a_path, b_path, rgb: bool = False):
    """Every demo of b equals a's: depth (mm), pose, targets, stamps, boxes, ids, tasks and attributes."""
    with DemoFile(a_path) as a, DemoFile(b_path) as b:
        assert a.camera == b.camera and a.rate_hz == b.rate_hz and a.demo_ids == b.demo_ids
        for x, y in zip(a, b):
            np.testing.assert_array_equal(depth_to_mm(y.depth, b.camera.max_depth), depth_to_mm(x.depth, 10.0))
            np.testing.assert_array_equal(y.pose, x.pose)
            np.testing.assert_array_equal(y.target, x.target)  # NaN where unseen, in the same frames
            np.testing.assert_array_equal(y.target_visible, x.target_visible)
            np.testing.assert_array_equal(y.stamp, x.stamp)
            assert (y.task, y.environment, y.source, y.attrs) == (x.task, x.environment, x.source, x.attrs)
            assert (x.bbox is None) == (y.bbox is None)
            if x.bbox is not None:
                np.testing.assert_array_equal(y.bbox, x.bbox)
            if rgb:
                np.testing.assert_array_equal(y.rgb, x.rgb)


@pytest.mark.parametrize("rgb", [False, True])
def test_round_trip_gives_the_same_demos(tmp_path, rgb):
    src = write_demo_file(tmp_path / "demos.h5", rgb=rgb)
    assert export_lerobot(src, tmp_path / "lerobot") == (2, 2 * T)
    back = tmp_path / "back.h5"
    assert import_lerobot(tmp_path / "lerobot", back, rgb=rgb) == 2 * T
    assert_same_demos(src, back, rgb=rgb)


def test_the_layout_has_lerobots_files_fields_and_values(tmp_path):
    src = write_demo_file(tmp_path / "demos.h5")
    out = tmp_path / "lerobot"
    export_lerobot(src, out)
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10 and info["video_path"] is None
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (2, 12, 2)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    depth = info["features"]["observation.images.depth"]
    assert depth["dtype"] == "image" and depth["shape"] == [SIZE, SIZE, 1] and depth["info"]["is_depth_map"]
    assert info["features"]["observation.state"] == {"dtype": "float32", "shape": [3], "names": ["x", "y", "yaw"]}
    assert "observation.images.rgb" not in info["features"]  # the demos have no colour frames

    frames = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [r["index"] for r in frames] == list(range(12)) and frames[T]["episode_index"] == 1
    assert [r["frame_index"] for r in frames[T:]] == list(range(T))
    assert frames[T + 3]["timestamp"] == pytest.approx(0.3)  # frame_index / fps, not the uneven stamp
    assert frames[T + 3]["viden.stamp"] == 1.7e9 + 0.3
    np.testing.assert_allclose(frames[T + 3]["action"], [0.08, 0.0, 0.0], atol=1e-6)  # demo_001 walks straight
    assert frames[T - 1]["action"] == [0.0, 0.0, 0.0]  # an episode's last frame has no next step
    assert frames[1]["observation.bbox"] == [1.0, 2.0, 5.0, 7.5] and frames[0]["observation.bbox"] == [0.0] * 4
    with DemoFile(src) as f:
        mm = depth_to_mm(f["demo_001"].depth, 10.0)
        mm_max = max(int(depth_to_mm(d.depth, 10.0).max()) for d in f)
        seen = f["demo_000"].target_visible
    np.testing.assert_array_equal(decode_depth_png(frames[T + 2]["observation.images.depth"]["bytes"], "x"), mm[2])
    unseen = int(np.flatnonzero(~seen)[0])
    assert frames[unseen]["observation.target"] == [0.0, 0.0] and not frames[unseen]["observation.target_visible"]

    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [(e["dataset_from_index"], e["dataset_to_index"], e["length"]) for e in episodes] == [(0, 6, 6), (6, 12, 6)]
    assert episodes[1]["tasks"] == ["explore; there is no person to reach"] and episodes[1]["data/file_index"] == 0
    tasks = pq.read_table(out / "meta" / "tasks.parquet")
    assert tasks.column("task").to_pylist() == ["walk to the person", "explore; there is no person to reach"]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert stats["frame_index"] == {"min": [0.0], "max": [5.0], "mean": [2.5], "std": [pytest.approx(1.7078, 1e-4)],
                                    "count": [12]}  # fmt: skip
    assert stats["observation.images.depth"]["max"] == [[[float(mm_max)]]]  # (C, 1, 1), millimetres


def test_a_dataset_without_the_viden_extras_imports_from_lerobots_own_fields(tmp_path):
    """No sidecar, no viden.pose / viden.stamp: names from the episode index, stamps from timestamp."""
    src = write_demo_file(tmp_path / "demos.h5")
    out = tmp_path / "lerobot"
    export_lerobot(src, out)
    (out / "meta" / "viden.json").unlink()
    data = out / "data" / "chunk-000" / "file-000.parquet"
    pq.write_table(pq.read_table(data).drop_columns(["viden.pose", "viden.stamp"]), data)
    back = tmp_path / "back.h5"
    import_lerobot(out, back)
    with DemoFile(src) as a, DemoFile(back) as b:
        assert b.demo_ids == ["episode_000000", "episode_000001"] and b.source == "lerobot:lerobot"
        x, y = a["demo_001"], b["episode_000001"]
        assert y.task == "explore" and b["episode_000000"].task == "target"
        np.testing.assert_allclose(y.stamp, np.arange(T) / 10.0, atol=1e-7)
        np.testing.assert_allclose(y.pose, x.pose, atol=1e-6)  # float32 observation.state
        np.testing.assert_array_equal(y.depth, x.depth)


def _spoil_info(path, edit):
    info = json.loads(path.read_text())
    edit(info)
    path.write_text(json.dumps(info))


@pytest.mark.parametrize(
    ("spoil", "needle"),
    [
        (lambda out: (out / "meta" / "info.json").unlink(), "no meta/info.json, expected a LeRobotDataset v3.0 folder"),
        (lambda out: _spoil_info(out / "meta" / "info.json", lambda i: i.update(codebase_version="v2.1")),
         "meta/info.json: codebase_version = 'v2.1', expected 'v3.0'"),
        (lambda out: _spoil_info(out / "meta" / "info.json",
                                 lambda i: i["features"]["observation.images.depth"].update(shape=[8, 10, 1])),
         "meta/viden.json: camera 8x8, expected 10x8 (the depth frames' size in meta/info.json)"),
        (lambda out: (_spoil_info(out / "meta" / "info.json",
                                  lambda i: i["features"]["observation.images.depth"].update(shape=[8, 10, 1])),
                      (out / "meta" / "viden.json").unlink()),
         "field 'observation.images.depth': frames of 8x8 pixels (height x width), expected 8x10 from meta/info.json"),
        (lambda out: _spoil_info(out / "meta" / "info.json",
                                 lambda i: i["features"]["observation.images.depth"].update(shape=[8, 8, 3])),
         "features.observation.images.depth.shape = [8, 8, 3], expected 3 sizes ending in 1"),
        (lambda out: _spoil_info(out / "meta" / "info.json", lambda i: i.update(total_frames=13)),
         "meta/info.json: total_frames = 13, expected 12 (as in meta/episodes)"),
    ],
)  # fmt: skip
def test_a_bad_dataset_fails_in_one_line_naming_file_field_and_value(tmp_path, capsys, spoil, needle):
    out = tmp_path / "lerobot"
    export_lerobot(write_demo_file(tmp_path / "demos.h5"), out)
    spoil(out)
    with pytest.raises(LeRobotImportError, match="expected"):
        import_lerobot(out, tmp_path / "x.h5")
    assert main(["import-lerobot", str(out), "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"viden import-lerobot: error: {out}") and needle in err and err.count("\n") == 0
    assert not (tmp_path / "x.h5").exists()


def test_commands_refuse_to_replace_what_they_were_not_told_to(tmp_path, capsys):
    src = write_demo_file(tmp_path / "demos.h5")
    out = tmp_path / "lerobot"
    assert main(["export", str(src), "--format", "lerobot", "--out", str(out)]) == 0
    assert "wrote 2 episodes, 12 frames (LeRobotDataset v3.0)" in capsys.readouterr().out
    assert main(["export", str(src), "--format", "lerobot", "--out", str(out)]) == 2
    assert f"{out}: exists already and would be replaced; refused (pass --force" in capsys.readouterr().err
    assert main(["export", str(src), "--format", "lerobot", "--out", str(out), "--force"]) == 0  # an export: replaced
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "mine.txt").write_text("not a dataset\n")
    assert main(["export", str(src), "--format", "lerobot", "--out", str(notes), "--force"]) == 2
    assert "is not a LeRobot dataset; refused even with --force" in capsys.readouterr().err
    assert [p.name for p in notes.iterdir()] == ["mine.txt"]

    demo_file = tmp_path / "back.h5"
    demo_file.write_text("my notes\n")
    assert main(["import-lerobot", str(out), "--out", str(demo_file)]) == 2
    assert f"{demo_file}: exists already and would be replaced; refused" in capsys.readouterr().err
    assert demo_file.read_text() == "my notes\n"
    assert main(["import-lerobot", str(out), "--out", str(demo_file), "--force"]) == 0
    assert_same_demos(src, demo_file)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["back.h5", "demos.h5", "lerobot", "notes"]  # no temp left


def test_a_rate_that_is_not_whole_frames_per_second_is_refused(tmp_path):
    from viden.data.exporters.output import ExportError

    camera, demos = make_tiny_demos(n=1, frames=3, size=SIZE)
    src = tmp_path / "odd.h5"
    write_demos(src, demos, camera=camera, rate_hz=7.5, source="fixture")
    with pytest.raises(ExportError, match=r"rate_hz = 7.5, expected a whole number of frames per second"):
        export_lerobot(src, tmp_path / "lerobot")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["odd.h5"]


def test_export_refuses_an_out_folder_that_holds_its_own_input_even_with_force(tmp_path, capsys):
    ds = tmp_path / "ds"
    export_lerobot(write_demo_file(tmp_path / "demos.h5"), ds)
    src = write_demo_file(ds / "back.h5")  # the demo file now lies inside the dataset it is exported over
    before = src.read_bytes()
    assert main(["export", str(src), "--format", "lerobot", "--out", str(ds), "--force"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"viden export: error: {ds}: holds the demo file being exported ({src})") and "\n" not in err
    assert src.read_bytes() == before and (ds / "meta" / "info.json").is_file()
    link = tmp_path / "link"
    link.symlink_to(ds)  # the same folder under another name
    assert main(["export", str(link / "back.h5"), "--format", "lerobot", "--out", str(ds), "--force"]) == 2
    assert "holds the demo file being exported" in capsys.readouterr().err and src.read_bytes() == before
