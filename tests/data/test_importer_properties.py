"""Property tests of the importers: a valid dataset whose metadata is mutated at random imports, or is refused with
the importer's own error (one line from the ``viden`` CLI), never with a raw ``KeyError``, ``TypeError`` ...

Each test builds one valid dataset, and every example mutates one metadata file of it (a value replaced by a
hostile one, a key deleted, a list made longer, a parquet column dropped or retyped), imports it and puts the
file back. The default suite runs a few examples of each; ``make test-slow`` runs many more.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.data.test_lerobot import write_demo_file
from tests.data.test_viden_folder import write_later_layout
from viden.data.exporters.gnm import export_gnm
from viden.data.exporters.lerobot import export_lerobot
from viden.data.importers.gnm import GnmImportError
from viden.data.importers.lerobot import LeRobotImportError, import_lerobot
from viden.data.importers.viden_folder import FolderImportError, import_folder
from viden.demofile.file import DemoFile

FAST, SLOW = 25, 300  # examples per importer: in the default suite, in make test-slow
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e300, float("nan"), "", "10", "abc", "{chunk_index}", [], {}, [[]], [None]]),
    st.text(max_size=6),
    st.lists(st.one_of(st.none(), st.integers(-3, 3), st.floats(), st.text(max_size=2)), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(-3, 3), max_size=2),
)


def _paths(doc: Any, at: tuple = ()) -> list[tuple]:
    """Every path into a JSON document (keys and indices), the root included; long lists give a few indices."""
    out = [at]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*at, k))
    elif isinstance(doc, list):
        for i in sorted({0, 1, len(doc) - 1} & set(range(len(doc)))):
            out += _paths(doc[i], (*at, i))
    return out


def _mutate(doc: Any, data: st.DataObject) -> Any:
    """``doc`` with one value replaced, deleted or repeated, drawn by ``data``."""
    path = data.draw(st.sampled_from(_paths(doc)), label="path")
    if not path:
        return data.draw(HOSTILE, label="document")
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    how = data.draw(st.sampled_from(["replace", "delete", "repeat"]), label="how")
    key = path[-1]
    if how == "delete":
        del parent[key]
    elif how == "repeat" and isinstance(parent, list):
        parent.insert(key, parent[key])
    else:
        parent[key] = data.draw(HOSTILE, label="value")
    return doc


class Restored:
    """Puts the files of a dataset back as they were after an example changed one."""

    def __init__(self, root: Path):
        self.files = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}

    def __enter__(self) -> Restored:
        return self

    def __exit__(self, *exc) -> None:
        for p, data in self.files.items():
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)


def _json_example(file: Path, data: st.DataObject) -> None:
    doc = _mutate(json.loads(file.read_text()), data)
    file.write_text(json.dumps(doc))  # NaN / inf as JSON's extensions, as Python writes them


def _assert_imports_or_refuses(importer, errors: tuple[type[Exception], ...], out: Path) -> None:
    """Runs ``importer()``; a success leaves a valid demo file at ``out``, a refusal is one of ``errors``."""
    out.unlink(missing_ok=True)
    try:
        importer()
    except errors as e:
        assert str(e) and "\n" not in str(e).strip(), str(e)
        return
    with DemoFile(out) as f:
        assert len(f) >= 1


# ---- GNM / ViNT trajectory folders (import-folder) -------------------------------------------------------------------
@pytest.fixture
def gnm_dataset(tmp_path) -> Path:
    export_gnm(write_demo_file(tmp_path / "demos.h5"), tmp_path / "gnm")
    return tmp_path / "gnm"


def _gnm_example(root: Path, data: st.DataObject) -> None:
    traj = root / data.draw(st.sampled_from(["demo_000", "demo_001"]), label="trajectory")
    if data.draw(st.booleans(), label="pickle"):
        with open(traj / "traj_data.pkl", "rb") as fh:
            doc = {k: v.tolist() for k, v in pickle.load(fh).items()}
        doc = _mutate(doc, data)
        if isinstance(doc, dict) and data.draw(st.booleans(), label="as arrays"):
            doc = {k: np.asarray(v) if isinstance(v, list) and all(isinstance(x, float) for x in v) else v
                   for k, v in doc.items()}  # fmt: skip
        with open(traj / "traj_data.pkl", "wb") as fh:
            pickle.dump(doc, fh, protocol=4)
    else:
        _json_example(traj / "viden.json", data)


def _check_gnm(root: Path, out: Path, data: st.DataObject) -> None:
    with Restored(root):
        _gnm_example(root, data)
        _assert_imports_or_refuses(lambda: import_folder(root, out), (GnmImportError, FolderImportError), out)


@settings(max_examples=FAST, **SETTINGS)
@given(data=st.data())
def test_import_folder_of_gnm_trajectories_with_mutated_metadata_imports_or_refuses(gnm_dataset, tmp_path, data):
    _check_gnm(gnm_dataset, tmp_path / "out.h5", data)


@pytest.mark.slow
@settings(max_examples=SLOW, **SETTINGS)
@given(data=st.data())
def test_import_folder_of_gnm_trajectories_with_mutated_metadata_many_examples(gnm_dataset, tmp_path, data):
    _check_gnm(gnm_dataset, tmp_path / "out.h5", data)


# ---- the ViDEN authors' folders (import-folder) ---------------------------------------------------------------------
@pytest.fixture
def authors_dataset(tmp_path) -> Path:
    for name in ("walk_1", "walk_2"):
        write_later_layout(tmp_path / "authors" / name)
    return tmp_path / "authors"


def _check_authors(root: Path, out: Path, data: st.DataObject) -> None:
    folder = root / data.draw(st.sampled_from(["walk_1", "walk_2"]), label="folder")
    name = data.draw(st.sampled_from(["traj_robot_data.json", "metadata.json", "traj_target_data.json"]), label="file")
    with Restored(root):
        _json_example(folder / name, data)
        _assert_imports_or_refuses(lambda: import_folder(root, out), (FolderImportError,), out)


@settings(max_examples=FAST, **SETTINGS)
@given(data=st.data())
def test_import_folder_of_the_authors_layout_with_mutated_metadata_imports_or_refuses(authors_dataset, tmp_path, data):
    _check_authors(authors_dataset, tmp_path / "out.h5", data)


@pytest.mark.slow
@settings(max_examples=SLOW, **SETTINGS)
@given(data=st.data())
def test_import_folder_of_the_authors_layout_with_mutated_metadata_many_examples(authors_dataset, tmp_path, data):
    _check_authors(authors_dataset, tmp_path / "out.h5", data)


# ---- LeRobotDataset v3.0 (import-lerobot) ---------------------------------------------------------------------------
@pytest.fixture
def lerobot_dataset(tmp_path) -> Path:
    export_lerobot(write_demo_file(tmp_path / "demos.h5"), tmp_path / "lerobot")
    return tmp_path / "lerobot"


COLUMN_VALUES = st.sampled_from(["nulls", "strings", "negative", "huge", "nan", "lists", "drop"])


def _column(kind: str, n: int) -> pa.Array | None:
    """A replacement column of ``n`` rows of a hostile kind (None: drop the column)."""
    return {
        "nulls": lambda: pa.nulls(n),
        "strings": lambda: pa.array(["x"] * n),
        "negative": lambda: pa.array([-1] * n, pa.int64()),
        "huge": lambda: pa.array([2**62] * n, pa.int64()),
        "nan": lambda: pa.array([float("nan")] * n),
        "lists": lambda: pa.array([[1.0] * (i % 3) for i in range(n)]),
        "drop": lambda: None,
    }[kind]()


def _parquet_example(file: Path, data: st.DataObject) -> None:
    table = pq.read_table(file)
    name = data.draw(st.sampled_from(table.column_names), label="column")
    column = _column(data.draw(COLUMN_VALUES, label="kind"), len(table))
    i = table.column_names.index(name)
    table = table.remove_column(i) if column is None else table.set_column(i, name, column)
    pq.write_table(table, file)


def _check_lerobot(root: Path, out: Path, data: st.DataObject) -> None:
    files = ["meta/info.json", "meta/viden.json", "meta/episodes/chunk-000/file-000.parquet",
             "data/chunk-000/file-000.parquet"]  # fmt: skip
    name = data.draw(st.sampled_from(files), label="file")
    with Restored(root):
        (_json_example if name.endswith(".json") else _parquet_example)(root / name, data)
        _assert_imports_or_refuses(lambda: import_lerobot(root, out), (LeRobotImportError,), out)


@settings(max_examples=FAST, **SETTINGS)
@given(data=st.data())
def test_import_lerobot_with_mutated_metadata_imports_or_refuses(lerobot_dataset, tmp_path, data):
    _check_lerobot(lerobot_dataset, tmp_path / "out.h5", data)


@pytest.mark.slow
@settings(max_examples=SLOW, **SETTINGS)
@given(data=st.data())
def test_import_lerobot_with_mutated_metadata_many_examples(lerobot_dataset, tmp_path, data):
    _check_lerobot(lerobot_dataset, tmp_path / "out.h5", data)


# ---- known answers: the refusals the property tests found, one line naming file, field and value -------------------
def _edit_json(file: Path, edit) -> None:
    doc = json.loads(file.read_text())
    edit(doc)
    file.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d.update(camera=[16, 16]), "viden.json: field 'camera' missing or malformed (camera intrinsics are "
                                               "[16, 16], expected a mapping"),
        (lambda d: d.update(rate_hz="10"), "viden.json: field 'rate_hz' is '10', expected a positive finite number"),
        (lambda d: d.pop("rate_hz"), "viden.json: field 'rate_hz' is None, expected a positive finite number"),
        (lambda d: d["stamp"].__setitem__(2, None), "viden.json: field 'stamp[2]' is None, expected a finite number"),
        (lambda d: d["target"].__setitem__(0, [1.0]), "viden.json: field 'target[0]' is [1.0], expected a list of 2"),
        (lambda d: d.update(attrs=[1]), "viden.json: field 'attrs' is [1], expected a mapping (a JSON object)"),
    ],
)  # fmt: skip
def test_a_gnm_sidecar_field_of_the_wrong_kind_names_file_field_and_value(gnm_dataset, tmp_path, edit, needle):
    _edit_json(gnm_dataset / "demo_000" / "viden.json", edit)
    with pytest.raises(GnmImportError) as e:
        import_folder(gnm_dataset, tmp_path / "out.h5")
    assert str(e.value).startswith(str(gnm_dataset / "demo_000")) and needle in str(e.value)
    assert not (tmp_path / "out.h5").exists()


@pytest.mark.parametrize(
    ("file", "edit", "needle"),
    [
        ("metadata.json", lambda d: d.update(sync_rate="ten"),
         "metadata.json: field 'sync_rate' is 'ten', expected a positive finite number"),
        ("metadata.json", lambda d: d.update(sync_rate=float("nan")),
         "metadata.json: field 'sync_rate' is nan, expected a positive finite number"),
        ("metadata.json", lambda d: d.update(sync_rate=1e302),  # finite, but its stamps would underflow to 0
         "metadata.json: field 'sync_rate' is 1e+302, expected a number from 0.1 to 1000"),
        ("traj_robot_data.json", lambda d: d.update(odom_frame=[1, 2]),
         "traj_robot_data.json: field 'odom_frame' is [1, 2], expected a mapping (a JSON object)"),
        ("traj_robot_data.json", lambda d: d["odom_frame"].update(yaw=5),
         "traj_robot_data.json: field 'odom_frame.yaw' is 5, expected a list of entries"),
        ("traj_target_data.json", lambda d: d.__setitem__(1, "none"),
         "traj_target_data.json: field '[1]' is 'none', expected a mapping (a JSON object)"),
        ("traj_target_data.json", lambda d: d[0].update(bbox2d=7),
         "traj_target_data.json: field '[0].bbox2d' is 7, expected a list of entries"),
    ],
)  # fmt: skip
def test_an_authors_layout_field_of_the_wrong_kind_names_file_field_and_value(authors_dataset, tmp_path, file, edit,
                                                                               needle):  # fmt: skip
    _edit_json(authors_dataset / "walk_2" / file, edit)
    with pytest.raises(FolderImportError) as e:
        import_folder(authors_dataset, tmp_path / "out.h5")
    assert str(e.value).startswith(str(authors_dataset / "walk_2")) and str(e.value).endswith(needle)


def _set_column(file: Path, name: str, column) -> None:
    table = pq.read_table(file)
    pq.write_table(table.set_column(table.column_names.index(name), name, column), file)


@pytest.mark.parametrize(
    ("file", "edit", "needle"),
    [
        ("meta/episodes/chunk-000/file-000.parquet", lambda f: _set_column(f, "episode_index", pa.nulls(2)),
         "file-000.parquet: field 'row 0, episode_index' is None, expected a whole number from 0"),
        ("meta/episodes/chunk-000/file-000.parquet", lambda f: _set_column(f, "length", pa.array(["6", "6"])),
         "file-000.parquet: field 'row 0, length' is '6', expected a whole number from 1 to 10000000"),
        ("data/chunk-000/file-000.parquet", lambda f: _set_column(f, "frame_index", pa.array(["x"] * 12)),
         "episode 0, field 'frame_index': type string, expected numbers"),
        ("data/chunk-000/file-000.parquet",
         lambda f: _set_column(f, "viden.pose", pa.array([[0.0, 0.0]] * 12)),
         "episode 0, frame 0, field 'viden.pose': [0.0, 0.0], expected 3 values per frame"),
        ("meta/viden.json", lambda f: _edit_json(f, lambda d: d.pop("rate_hz")),
         "viden.json: field 'rate_hz' is None, expected a positive finite number"),
        ("meta/info.json", lambda f: _edit_json(f, lambda d: d.update(data_path="data/{chunk_index}/{file_index}/{x}")),
         "info.json: data_path = 'data/{chunk_index}/{file_index}/{x}', expected a template with {chunk_index} and "
         "{file_index}"),
    ],
)  # fmt: skip
def test_a_lerobot_field_of_the_wrong_kind_names_file_field_and_value(lerobot_dataset, tmp_path, file, edit, needle):
    edit(lerobot_dataset / file)
    with pytest.raises(LeRobotImportError) as e:
        import_lerobot(lerobot_dataset, tmp_path / "out.h5")
    assert str(e.value).startswith(str(lerobot_dataset)) and needle in str(e.value)
