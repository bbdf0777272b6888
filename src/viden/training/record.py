"""What a run was trained on: recorded in every checkpoint it writes, and from there in exported artifacts.

``PolicyModule`` stores the record as ``config["trained_on"]`` of its checkpoints (``viden.models.io``);
``viden.deploy.settings.settings_from_config`` takes the runner's frame rate from it and
``viden.deploy.export.export_artifact`` copies it into ``runner.yaml``, so that a deployed policy knows the time
base and camera of its demonstrations and which files and code made it::

    {"demo_files": [{"name": str (file name), "sha256": str (hex, of the file's bytes), "rate_hz": float,
                     "camera": Intrinsics.to_dict() of its depth frames, "source": str}, ...],
     "rate_hz": float | None (frames per second of every file; None when the files differ),
     "camera": {fx, fy, cx, cy, width, height, max_depth} | None (of every file; None when they differ),
     "context": int (C, past frames besides the current one), "spacing": int (frames between context frames),
     "version": str (viden's), "git_commit": str | None (of the source tree, when it is a git checkout)}
"""

from __future__ import annotations

import logging
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import viden
from viden.demofile.file import DemoFile
from viden.deploy.artifact import sha256

log = logging.getLogger(__name__)


def git_commit(folder: str | Path | None = None) -> str | None:
    """The commit checked out where ``folder`` (default: the viden package's source) lives; None outside git."""
    folder = Path(folder) if folder is not None else Path(viden.__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):  # no git, not a checkout, or it hangs
        return None
    commit = out.stdout.strip()
    return commit or None


def _common(values: list[Any], name: str, files: Sequence[str]) -> Any:
    if all(v == values[0] for v in values):
        return values[0]
    log.warning("the demo files %s differ in %s (%s): none is recorded as the run's", list(files), name, values)
    return None


def training_record(paths: Sequence[str | Path], context: int, spacing: int) -> dict[str, Any]:
    """The ``trained_on`` record of a run on the demo files ``paths`` (see the module's docstring).

    Args:
        paths: the run's demo files (``data.path``), which exist (after ``prepare_data``).
        context: C, past context frames of the training windows.
        spacing: camera frames between context frames.
    """
    files = []
    for path in paths:
        with DemoFile(path, validate=False) as f:  # the DataModule validates it; here only the root attributes
            rate, camera, source = f.rate_hz, f.camera.to_dict(), f.source
        files.append(
            {"name": Path(path).name, "sha256": sha256(path), "rate_hz": rate, "camera": camera, "source": source}
        )
    names = [f["name"] for f in files]
    return {
        "demo_files": files,
        "rate_hz": _common([f["rate_hz"] for f in files], "rate_hz", names) if files else None,
        "camera": _common([f["camera"] for f in files], "camera", names) if files else None,
        "context": int(context),
        "spacing": int(spacing),
        "version": viden.__version__,
        "git_commit": git_commit(),
    }
