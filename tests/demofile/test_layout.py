"""The demo file's layout table: the reader checks every row of it, and ``viden info --schema`` prints it."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.cli import main
from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile, DemoFileError, write_demos
from viden.demofile.layout import DATASETS, DEMO_ATTRIBUTES, DOC, ROOT_ATTRIBUTES, schema, schema_markdown

CAM = Intrinsics.zed_mini(16, 12)
T = 4
REQUIRED = [d for d in DATASETS if d.required]


def _file(tmp_path, rgb_size=(6, 8)):
    """A demo file with one demo 'd0' of T frames holding every dataset of the table, optional ones too."""
    rng = np.random.default_rng(0)
    demo = Demo(
        "d0",
        depth=rng.uniform(0.5, 5.0, (T, CAM.height, CAM.width)).astype(np.float32),
        pose=rng.normal(size=(T, 3)),
        target=rng.normal(size=(T, 2)).astype(np.float32),
        target_visible=np.ones(T, bool),
        stamp=np.arange(T) / 10.0,
        rgb=rng.integers(0, 255, (T, *rgb_size, 3), dtype=np.uint8),
        bbox=np.zeros((T, 4), np.float32),
        demonstrated=np.arange(T) % 3 > 0,
    )
    path = tmp_path / "a.h5"
    write_demos(path, [demo], CAM, 10.0, "unit")
    return path


def _replace(path, name, data):
    with h5py.File(path, "a") as h:
        del h[f"d0/{name}"]
        h[f"d0/{name}"] = data


def test_a_file_with_every_dataset_reads_back(tmp_path):
    with DemoFile(_file(tmp_path)) as f:
        demo = f["d0"]
    for spec in DATASETS:
        a = getattr(demo, spec.name)
        assert a.shape == spec.expected_shape(T, CAM.height, CAM.width, a.shape)


@pytest.mark.parametrize("attr", [a.name for a in ROOT_ATTRIBUTES])
def test_reader_refuses_a_missing_root_attribute(tmp_path, attr):
    path = _file(tmp_path)
    with h5py.File(path, "a") as h:
        del h.attrs[attr]
    with pytest.raises(DemoFileError, match=rf"root attribute '{attr}' missing; expected the layout of {DOC}"):
        DemoFile(path)


@pytest.mark.parametrize("attr", [a.name for a in DEMO_ATTRIBUTES])
def test_reader_refuses_a_missing_demo_attribute(tmp_path, attr):
    path = _file(tmp_path)
    with h5py.File(path, "a") as h:
        del h["d0"].attrs[attr]
    with pytest.raises(DemoFileError, match=rf"demo 'd0', field '{attr}': attribute missing; see {DOC}"):
        DemoFile(path)


@pytest.mark.parametrize("spec", REQUIRED, ids=lambda d: d.name)
def test_reader_refuses_a_missing_required_dataset(tmp_path, spec):
    path = _file(tmp_path)
    with h5py.File(path, "a") as h:
        del h[f"d0/{spec.name}"]
    with pytest.raises(DemoFileError, match=rf"field '{spec.name}': dataset missing; see {DOC}"):
        DemoFile(path)


@pytest.mark.parametrize("spec", [d for d in DATASETS if not d.required], ids=lambda d: d.name)
def test_an_optional_dataset_may_be_left_out(tmp_path, spec):
    path = _file(tmp_path)
    with h5py.File(path, "a") as h:
        del h[f"d0/{spec.name}"]
    with DemoFile(path) as f:
        assert getattr(f["d0"], spec.name) is None


@pytest.mark.parametrize("spec", DATASETS, ids=lambda d: d.name)
def test_reader_checks_the_dtype_of_every_dataset(tmp_path, spec):
    path = _file(tmp_path)
    with h5py.File(path) as h:
        shape = h[f"d0/{spec.name}"].shape
    wrong = np.dtype(np.int32)
    _replace(path, spec.name, np.zeros(shape, wrong))
    with pytest.raises(DemoFileError, match=rf"field '{spec.name}': dtype int32, expected {spec.dtype}; see {DOC}"):
        DemoFile(path)


@pytest.mark.parametrize("spec", [d for d in DATASETS if d.name != "stamp"], ids=lambda d: d.name)
def test_reader_checks_the_shape_of_every_dataset(tmp_path, spec):
    # stamp is left out: its length is T, which every other dataset is checked against
    path = _file(tmp_path)
    with h5py.File(path) as h:
        shape = h[f"d0/{spec.name}"].shape
    bad = (*shape[:-1], shape[-1] + 1)
    _replace(path, spec.name, np.zeros(bad, spec.dtype))
    with pytest.raises(DemoFileError, match=rf"field '{spec.name}': shape \({bad[0]},.*expected \({shape[0]},"):
        DemoFile(path)


def test_colour_frames_of_any_size_are_accepted(tmp_path):
    with DemoFile(_file(tmp_path, rgb_size=(3, 5))) as f:
        assert f["d0"].rgb.shape == (T, 3, 5, 3)


def test_info_schema_prints_the_table(capsys):
    assert main(["info", "--schema"]) == 0
    assert capsys.readouterr().out == schema_markdown()
    assert main(["info", "--schema", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == schema() and printed["doc"] == DOC
    dtypes = {d["name"]: d["dtype"] for d in printed["datasets"]}
    assert list(dtypes) == [d.name for d in DATASETS]
    assert dtypes["depth"] == "uint16" and dtypes["target_visible"] == "bool" and dtypes["rgb"] == "uint8"


def test_info_without_a_file_says_what_to_give(capsys):
    assert main(["info"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--schema" in err
