"""The rerun viewer: recordings of demos, closed-loop trials and bag replays, saved to ``.rrd`` or shown live.

``open_recording`` starts a recording that is saved to a file (``rerun <file>.rrd`` opens it later) or, without
one, streamed to a viewer it spawns. Every recording of the project keeps these conventions:

- **world**: the floor is z = 0, z up (``RIGHT_HAND_Z_UP``), metres. A demo's world is its start pose (the only
  frame a demo file knows), a trial's the scene's, a replay's the odometry's.
- **timelines**: ``frame`` (the camera frame's index) and ``time`` (seconds since the first frame).
- **the body frame** is an entity whose ``Transform3D`` is the SE(2) pose (:func:`pose_transform`); the depth
  camera is its child (:func:`log_camera`: the camera's height and pitch and a pinhole in the body's own axes,
  x forward, y left, z up), so body-frame points (plans, targets, goals) are logged under the body entity as
  they are, on the floor, and the viewer back-projects the depth image logged under the camera into 3-D.

:func:`frame_counts` reads a saved recording back (entity path -> frames), which is what the tests check.
"""

from __future__ import annotations

import logging
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from viden.camera import Intrinsics

if TYPE_CHECKING:
    import rerun as rr

log = logging.getLogger(__name__)

FRAME, TIME = "frame", "time"  # the timelines


def open_recording(application_id: str, save: str | Path | None = None) -> rr.RecordingStream:
    """A new recording, saved to ``save`` (an ``.rrd`` file, its folder created) or, when None, streamed to a viewer
    spawned for it. Use it as a context manager: leaving the ``with`` block finishes the file.

    Raises:
        ValueError: ``save`` does not end in ``.rrd``.
    """
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())  # a new one per call, not per process
    if save is None:
        rr.spawn(recording=rec, executable_path=viewer_executable())
    else:
        save = Path(save)
        if save.suffix != ".rrd":
            raise ValueError(f"viewer.save={save}: a rerun recording is written to a file ending in .rrd")
        save.parent.mkdir(parents=True, exist_ok=True)
        rec.save(save)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


@contextmanager
def recording(
    application_id: str, enabled: bool, save: str | Path | None = None
) -> Iterator[rr.RecordingStream | None]:
    """``with recording(...) as rec``: :func:`open_recording` when ``enabled``, else None (nothing is imported)."""
    if not enabled:
        yield None
        return
    with open_recording(application_id, save) as rec:
        yield rec
    log.info("rerun recording %s", f"saved: {save} (open it with `rerun {save}`)" if save else "streamed to the viewer")


def viewer_executable() -> str | None:
    """The ``rerun`` command installed beside this Python (rerun-sdk's), so that a viewer is found from a venv that
    is not activated; None (look in PATH) when there is none."""
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.is_file() else None


def set_frame(rec: rr.RecordingStream, frame: int, seconds: float) -> None:
    """Sets both timelines: what is logged next belongs to camera frame ``frame``, ``seconds`` after the first."""
    rec.set_time(FRAME, sequence=int(frame))
    rec.set_time(TIME, duration=float(seconds))


def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions (x, y, z, w) of rotations by ``yaw`` (N,) radians about z."""
    yaw = np.asarray(yaw, np.float64).reshape(-1)
    return np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], -1)


def pose_transform(pose: np.ndarray) -> rr.Transform3D:
    """The body frame of an SE(2) pose (x, y, yaw) on the floor, as a child of the world."""
    import rerun as rr

    x, y, yaw = (float(v) for v in pose[:3])
    return rr.Transform3D(translation=[x, y, 0.0], quaternion=yaw_quaternions(yaw)[0])


def on_floor(xy: np.ndarray, z: float = 0.0) -> np.ndarray:
    """(N, 3) points of (N, 2+) floor-plan points at height ``z``."""
    xy = np.asarray(xy, np.float64).reshape(-1, np.shape(xy)[-1])[:, :2]
    return np.concatenate([xy, np.full((len(xy), 1), z)], -1)


def log_walk(rec: rr.RecordingStream, entity: str, poses: np.ndarray, colour=(40, 90, 220)) -> None:
    """A whole path ((N, 2|3) world poses) as one static line on the floor at ``entity``."""
    import rerun as rr

    if len(poses) > 1:
        rec.log(entity, rr.LineStrips3D([on_floor(poses)], colors=[colour], radii=[0.02]), static=True)


def log_camera(
    rec: rr.RecordingStream, entity: str, camera: Intrinsics, height: float, pitch: float = 0.0, static: bool = True
) -> None:
    """The depth camera at ``entity`` (a child of a body entity): ``height`` m above its floor, tilted ``pitch`` rad
    nose down, with the pinhole of ``camera`` (pixels, in the body's axes: x forward, y left, z up)."""
    import rerun as rr

    tilt = [0.0, np.sin(pitch / 2), 0.0, np.cos(pitch / 2)]  # about y: positive pitch turns x towards -z
    rec.log(entity, rr.Transform3D(translation=[0.0, 0.0, height], quaternion=tilt), static=static)
    rec.log(
        entity,
        rr.Pinhole(
            focal_length=[camera.fx, camera.fy],
            principal_point=[camera.cx, camera.cy],
            resolution=[camera.width, camera.height],
            camera_xyz=rr.ViewCoordinates.FLU,
            image_plane_distance=0.3,
        ),
        static=static,
    )


def depth_image(depth: np.ndarray, max_depth: float) -> rr.DepthImage:
    """An (H, W) depth frame as a rerun depth image (0 = no measurement), coloured up to ``max_depth`` metres: float
    metres, or uint16 millimetres as on disk (half the bytes)."""
    import rerun as rr

    depth = np.asarray(depth)
    mm = depth.dtype == np.uint16
    return rr.DepthImage(
        depth if mm else depth.astype(np.float32), meter=1000.0 if mm else 1.0, depth_range=[0.0, float(max_depth)]
    )


def frame_counts(path: str | Path, timeline: str = FRAME) -> dict[str, int]:
    """What a saved recording holds: entity path -> the number of distinct ``timeline`` values it has data at (0 for
    an entity logged only statically). Reads the file's first recording with ``rerun.chunk.RrdReader``."""
    from rerun.chunk import RrdReader

    times: dict[str, set[int]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path.startswith("/__"):  # the recording's own properties
            continue
        seen = times.setdefault(chunk.entity_path, set())
        if timeline in chunk.timeline_names:
            seen.update(chunk.to_record_batch().column(timeline).to_pylist())
    return {entity: len(t) for entity, t in times.items()}
