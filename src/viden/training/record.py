"""What a run was trained on: recorded in every checkpoint it writes, and from there in exported artifacts.

``PolicyModule`` stores the record as ``config["trained_on"]`` of its checkpoints (``viden.models.io``);
``viden.deploy.settings.settings_from_config`` takes the runner's frame rate from it and
``viden.deploy.export.export_artifact`` copies it into ``runner.yaml``, so that a deployed policy knows the time
base and camera of its demonstrations and which files and code made it::

    {"demo_files": [{"name": str (file name), "sha256": str (hex, of the file's bytes), "rate_hz": float,
                     "camera": Intrinsics.to_dict() of its depth frames, "source": str,
                     "camera_height": float | None (mean over its demos that record one, m)}, ...],
     "rate_hz": float | None (frames per second of every file; None when the files differ),
     "camera": {fx, fy, cx, cy, width, height, max_depth} | None (of every file; None when they differ),
     "context": int (C, past frames besides the current one), "spacing": int (frames between context frames),
     "version": str (viden's), "git_commit": str | None (of the source tree, when it is a git checkout)}

A fine-tuned run also records ``config["finetuned_from"]``: ``{"checkpoint": str, "sha256": str, "trained_on":
<the starting checkpoint's record or None>}``, and :func:`check_finetune_data` refuses new demos whose frame rate,
camera field of view or camera height (where the demos record one: the carrier, a hand at a robot's height or
another robot) differ from what the starting checkpoint was trained on, before any step is trained.
"""

from __future__ import annotations

import logging
import math
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import viden
from viden.demofile.file import DemoFile
from viden.deploy.artifact import sha256
from viden.errors import ConfigError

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
        with DemoFile(path, validate=False) as f:  # the DataModule validates it; here only the attributes
            rate, camera, source = f.rate_hz, f.camera.to_dict(), f.source
            heights = [f.meta(d).get("camera_height") for d in f.demo_ids]
        heights = [float(h) for h in heights if h is not None]
        height = round(sum(heights) / len(heights), 4) if heights else None
        files.append(
            {"name": Path(path).name, "sha256": sha256(path), "rate_hz": rate, "camera": camera, "source": source,
             "camera_height": height}
        )  # fmt: skip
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


def _fov_deg(camera: dict[str, Any]) -> tuple[float, float]:
    """(horizontal, vertical) field of view in degrees of an ``Intrinsics.to_dict()``."""
    pairs = (("width", "fx"), ("height", "fy"))
    return tuple(math.degrees(2 * math.atan(camera[n] / (2 * camera[f]))) for n, f in pairs)


def finetune_record(checkpoint: str | Path, parent_config: dict[str, Any]) -> dict[str, Any]:
    """``config["finetuned_from"]`` of a run that starts from ``checkpoint`` (whose run config is ``parent_config``)."""
    return {"checkpoint": str(checkpoint), "sha256": sha256(checkpoint), "trained_on": parent_config.get("trained_on")}


def _mean_height(record: dict[str, Any]) -> float | None:
    heights = [f["camera_height"] for f in record.get("demo_files", []) if f.get("camera_height") is not None]
    return sum(heights) / len(heights) if heights else None


def check_finetune_data(
    finetuned_from: dict[str, Any], trained_on: dict[str, Any], fov_tol_deg: float = 1.0, height_tol_m: float = 0.2
) -> None:
    """Raises :class:`ConfigError` when the new demos (``trained_on``, this run's record) were recorded at another
    frame rate, with a camera of another field of view, or with the camera at another height above the floor (by
    more than ``height_tol_m``, where both records hold one) than the demos of the checkpoint fine-tuning starts
    from (``finetuned_from["trained_on"]``): its waypoints are one per frame of that rate, and its depth CNN learned
    that camera's geometry, seen from that height. A starting checkpoint without a record (written before records
    existed) is not checked."""
    parent, ckpt = finetuned_from.get("trained_on"), finetuned_from.get("checkpoint")
    if not parent:
        log.warning("finetune.checkpoint=%s records no demo files: the new demos' rate, camera are not checked", ckpt)
        return

    def files(record):
        return ", ".join(f["name"] for f in record.get("demo_files", [])) or "?"

    recorded = {f["name"]: f.get("sha256") for f in parent.get("demo_files", [])}
    for f in trained_on.get("replayed", []):  # a synthesized file made again by a newer synthesizer, say
        if recorded.get(f["name"]) and f.get("sha256") != recorded[f["name"]]:
            log.warning("finetune: replaying %s, whose bytes differ from the file %s was trained on", f["name"], ckpt)

    rate, new_rate = parent.get("rate_hz"), trained_on.get("rate_hz")
    if rate is not None and new_rate is not None and not math.isclose(rate, new_rate, rel_tol=1e-6):
        raise ConfigError(
            f"finetune: finetune.checkpoint={ckpt} was trained on demos at {rate:g} Hz ({files(parent)}), data.path's "
            f"demos are at {new_rate:g} Hz ({files(trained_on)}): its waypoints are one per frame, so fine-tuning "
            "needs demos at the same rate (re-import them at it: viden import-bag --rate, or record at it)"
        )
    cam, new_cam = parent.get("camera"), trained_on.get("camera")
    if cam and new_cam:
        fov, new_fov = _fov_deg(cam), _fov_deg(new_cam)
        if max(abs(a - b) for a, b in zip(fov, new_fov)) > fov_tol_deg:
            raise ConfigError(
                f"finetune: finetune.checkpoint={ckpt} was trained on a camera of {fov[0]:.1f} x {fov[1]:.1f} degrees "
                f"({files(parent)}), data.path's demos on one of {new_fov[0]:.1f} x {new_fov[1]:.1f} degrees "
                f"({files(trained_on)}): its depth network learned the first camera's geometry; fine-tune on demos "
                "from the same camera (or one of the same field of view)"
            )
    height, new_height = _mean_height(parent), _mean_height(trained_on)
    if height is not None and new_height is not None and abs(height - new_height) > height_tol_m:
        raise ConfigError(
            f"finetune: finetune.checkpoint={ckpt} was trained on demos with the camera {height:.2f} m above the floor "
            f"({files(parent)}), data.path's demos hold it at {new_height:.2f} m ({files(trained_on)}): another "
            f"carrier (more than {height_tol_m:g} m apart), whose depth shows the floor and obstacles elsewhere; "
            "fine-tune on demos recorded at the height the checkpoint's were"
        )
