"""The demo file's layout as data: the one table that the reader checks and ``viden info --schema`` prints.

:mod:`viden.demofile.file` takes from here which attributes and datasets a file must (or may) have, with their
dtypes and shapes; ``docs/design.md#demo-file`` shows :func:`schema_markdown`'s output verbatim, and a test
compares the two, so the page and the checks cannot drift apart.

Shapes are tuples of sizes: an ``int`` is that size, ``"T"`` the demo's number of frames (``len(stamp)``),
``"H"`` / ``"W"`` the height and width of the file's camera, and any other letter a size the file chooses
(the colour frames' ``h`` and ``w``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viden.demofile.demo import TASKS

FORMAT_VERSION = 1
DOC = "docs/design.md#demo-file"


@dataclass(frozen=True)
class AttributeSpec:
    """An HDF5 attribute of the file's root or of a demo's group.

    Attributes:
        name: the attribute's name.
        kind: its type in words (``int``, ``float``, ``str``, ``str (JSON)``).
        rule: what a valid value is, in words.
    """

    name: str
    kind: str
    rule: str


@dataclass(frozen=True)
class DatasetSpec:
    """An HDF5 dataset of a demo's group.

    Attributes:
        name: the dataset's name (the :class:`~viden.demofile.demo.Demo` field it holds).
        dtype: its exact dtype; the reader refuses any other.
        shape: sizes (see the module docstring for ``"T"``, ``"H"``, ``"W"`` and free letters).
        required: False for a dataset a demo may leave out.
        meaning: what the values are, their unit and their storage.
    """

    name: str
    dtype: np.dtype
    shape: tuple[int | str, ...]
    required: bool
    meaning: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "dtype", np.dtype(self.dtype))  # a name such as "uint16" is fine

    def expected_shape(self, frames: int, height: int, width: int, found: tuple[int, ...] = ()) -> tuple:
        """The shape this dataset must have in a demo of ``frames`` frames and a ``height`` x ``width`` camera.

        A free size takes the size ``found`` has on that axis (any size is fine there); where ``found`` has no
        such axis, the letter stays in the tuple, so that a message shows what was expected.
        """
        sizes = {"T": frames, "H": height, "W": width}
        out: list[int | str] = []
        for i, s in enumerate(self.shape):
            if isinstance(s, int):
                out.append(s)
            elif s in sizes:
                out.append(sizes[s])
            else:
                out.append(found[i] if i < len(found) else s)
        return tuple(out)

    @property
    def shape_text(self) -> str:
        """The shape as written in the docs, e.g. ``(T, H, W)`` or ``(T,)``."""
        inner = ", ".join(str(s) for s in self.shape)
        return f"({inner},)" if len(self.shape) == 1 else f"({inner})"


ROOT_ATTRIBUTES = (
    AttributeSpec("format_version", "int", f"{FORMAT_VERSION}; a file of any other version is refused"),
    AttributeSpec("rate_hz", "float", "> 0: frames per second of every demo in the file"),
    AttributeSpec(
        "camera",
        "str (JSON)",
        "`Intrinsics.to_dict()` of the depth frames: fx, fy, cx, cy (pixels), width, height, max_depth (m)",
    ),
    AttributeSpec("source", "str", "where the demos come from, free text (the synthesizer writes its version here)"),
)

DEMO_ATTRIBUTES = (
    AttributeSpec("task", "str", " or ".join(f'"{t}"' for t in TASKS) + " (task-centric or task-agnostic)"),
    AttributeSpec("environment", "str", "free text, e.g. outdoor, indoor"),
    AttributeSpec("source", "str", "where this demo comes from, e.g. `sim`, `rosbag:<file>`, `viden-folder:<dir>`"),
)

_DEPTH = "millimetres, 0 = no measurement, clipped at camera max_depth; chunks (1, H, W), gzip 1 + shuffle"
DATASETS = (
    DatasetSpec("depth", "uint16", ("T", "H", "W"), True, _DEPTH),
    DatasetSpec("pose", "float64", ("T", 3), True, "odometry (x, y, yaw) in m, rad, w.r.t. the demo's first pose"),
    DatasetSpec("target", "float32", ("T", 2), True, "target s_t (x, y) in m, each frame's body frame; NaN = unseen"),
    DatasetSpec("target_visible", "bool", ("T",), True, "the target was detected in this frame"),
    DatasetSpec("stamp", "float64", ("T",), True, "seconds, finite, strictly increasing; T = len(stamp)"),
    DatasetSpec("rgb", "uint8", ("T", "h", "w", 3), False, "colour frames of any size; chunks (1, h, w, 3)"),
    DatasetSpec("bbox", "float32", ("T", 4), False, "box (u_min, v_min, u_max, v_max) in depth pixels; NaN = none"),
    DatasetSpec(
        "demonstrated",
        "bool",
        ("T",),
        False,
        "the step from this frame to the next is the demonstrator's; False = another driver (a student-driven "
        "synthesis), and labels end there; absent = all",
    ),
)


def schema() -> dict:
    """The layout as plain data (what ``viden info --schema --json`` prints)."""
    return {
        "format_version": FORMAT_VERSION,
        "doc": DOC,
        "root_attributes": [vars(a) for a in ROOT_ATTRIBUTES],
        "demo_attributes": [vars(a) for a in DEMO_ATTRIBUTES],
        "datasets": [{**vars(d), "dtype": d.dtype.name, "shape": list(d.shape)} for d in DATASETS],
    }


def schema_markdown() -> str:
    """The layout as three Markdown tables (what ``viden info --schema`` prints and docs/design.md shows)."""
    lines = ["Root attributes (`/`):", "", "| attribute | type | value |", "| --- | --- | --- |"]
    lines += [f"| `{a.name}` | {a.kind} | {a.rule} |" for a in ROOT_ATTRIBUTES]
    lines += ["", "Attributes of each demo's group (`/<demo_id>/`):", "", "| attribute | type | value |"]
    lines += ["| --- | --- | --- |"]
    lines += [f"| `{a.name}` | {a.kind} | {a.rule} |" for a in DEMO_ATTRIBUTES]
    lines += ["", "Datasets of each demo's group (`/<demo_id>/<name>`):", ""]
    lines += ["| dataset | dtype | shape | required | value |", "| --- | --- | --- | --- | --- |"]
    lines += [
        f"| `{d.name}` | {d.dtype.name} | {d.shape_text} | {'yes' if d.required else 'no'} | {d.meaning} |"
        for d in DATASETS
    ]
    return "\n".join(lines) + "\n"
