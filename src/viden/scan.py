"""From a depth image to what is in the way: a robot-frame obstacle scan and the free distance per heading.

A depth pixel (u, v) with z-depth d is the camera-frame point ``Intrinsics.pixel_to_body`` (x forward, y left,
z up), turned by the camera's pitch (REP-103: positive = nose down) into the body frame and lifted by the
camera's height above the floor. Pixels whose point lies between ``min_height`` and ``max_height`` above the
floor are obstacles (the floor itself and overhangs above the robot are not); per image column the nearest
one is kept, like one beam of a laser scan. :func:`free_distance` then tells how far a circular footprint can
move along each heading before it touches a scan point, and :func:`path_clearance` how near a path passes to one.

Used by the reactive controller (``viden.demos.reactive``: the demonstrator and the classical baseline), the
runner's candidate selection (``viden.deploy.selection``) and the training sampler that draws windows passing near
an obstacle more often (``viden.data.datamodule``), and free of any simulator or network code, so that a robot
can run it on its own depth stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics


def depth_scan(
    depth: np.ndarray,
    intrinsics: Intrinsics,
    camera_height: float,
    camera_pitch: float = 0.0,
    min_height: float = 0.05,
    max_height: float = 1.5,
) -> np.ndarray:
    """The nearest obstacle point of every image column, in the body frame (floor plan).

    Args:
        depth: (H, W) z-depth in metres, 0 (or non-finite) = invalid; its size must match ``intrinsics``.
        intrinsics: the depth camera.
        camera_height: the optical centre's height above the floor (m).
        camera_pitch: downward tilt (rad).
        min_height, max_height: the band above the floor that counts as an obstacle (m).

    Returns:
        (K, 2) float64 body-frame (x forward, y left) points, K <= W (columns without an obstacle give none).
    """
    valid, x, y, height = _project(depth, intrinsics, camera_height, camera_pitch, "depth_scan")
    h, w = valid.shape
    hit = valid & (height >= min_height) & (height <= max_height)
    fwd = np.where(hit, x, np.inf)  # (H, W)
    row = np.argmin(fwd, axis=0)  # (W,) nearest obstacle pixel per column
    cols = np.arange(w)
    keep = np.isfinite(fwd[row, cols])
    return np.stack([x[row, cols], np.broadcast_to(y, (h, w))[row, cols]], axis=-1)[keep]


def _project(
    depth: np.ndarray, intrinsics: Intrinsics, camera_height: float, camera_pitch: float, caller: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every pixel in the body frame: ((H, W) valid, (H, W) x forward, (1, W) or (H, W) y left, (H, W) height above
    the floor), metres."""
    depth = np.asarray(depth, dtype=np.float64)
    h, w = depth.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise ValueError(f"{caller}: depth is {w}x{h}, intrinsics are {intrinsics.width}x{intrinsics.height}")
    u = np.arange(w) + 0.5
    v = np.arange(h)[:, None] + 0.5
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0)
    x = d
    y = -(u - intrinsics.cx) * d / intrinsics.fx
    z = -(v - intrinsics.cy) * d / intrinsics.fy
    if camera_pitch:
        c, s = math.cos(camera_pitch), math.sin(camera_pitch)
        x, z = c * x + s * z, -s * x + c * z
    return valid, x, y, z + camera_height


@dataclass(frozen=True)
class FreeView:
    """Where one depth frame shows the obstacle band empty: per image column, the forward distances (body x, m)
    between ``near`` (the nearest thing the column sees: the floor at the image's lower edge, or an obstacle) and
    ``far`` (its nearest obstacle, or without one its farthest floor pixel). A floor pixel's ray crosses the whole
    band on its way down, so between the two an obstacle of the band would have been seen; nearer than ``near`` lies
    what passes under the camera's view, beyond ``far`` what the obstacle hides. A column without a valid pixel shows
    nothing (``near`` = inf, ``far`` = -inf).

    Attributes:
        intrinsics: the camera of the frame (its columns).
        camera_pitch: its downward tilt (rad).
        near, far: (W,) metres.
    """

    intrinsics: Intrinsics
    camera_pitch: float
    near: np.ndarray
    far: np.ndarray

    def sees_through(self, points: np.ndarray, margin: float) -> np.ndarray:
        """(N,) bool: which body-frame ``points`` (N, 2) this frame sees through, at least ``margin`` m inside its
        free interval. A point is placed in the column its floor-plan bearing falls in (at the camera's height when
        the camera is pitched); the two edge columns, partly outside the view, see through nothing."""
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        k = self.intrinsics
        depth = pts[:, 0] * math.cos(self.camera_pitch)  # z-depth of a point at the camera's height
        ahead = depth > 1e-3
        u = k.cx - k.fx * pts[:, 1] / np.where(ahead, depth, 1.0)
        col = np.floor(np.where(ahead, u, -1.0)).astype(np.int64)
        inside = ahead & (col >= 1) & (col <= k.width - 2)
        out = np.zeros(len(pts), bool)
        j, x = col[inside], pts[inside, 0]
        out[inside] = (x > self.near[j] + margin) & (x < self.far[j] - margin)
        return out


def free_view(
    depth: np.ndarray,
    intrinsics: Intrinsics,
    camera_height: float,
    camera_pitch: float = 0.0,
    min_height: float = 0.05,
    max_height: float = 1.5,
) -> FreeView:
    """The :class:`FreeView` of one depth frame (the arguments are :func:`depth_scan`'s)."""
    valid, x, _, height = _project(depth, intrinsics, camera_height, camera_pitch, "free_view")
    hit = valid & (height >= min_height) & (height <= max_height)
    floor = valid & (height < min_height)
    obstacle = np.where(hit, x, np.inf).min(axis=0)
    far = np.where(np.isfinite(obstacle), obstacle, np.where(floor, x, -np.inf).max(axis=0))
    near = np.where(valid, x, np.inf).min(axis=0)
    return FreeView(intrinsics, float(camera_pitch), near, far)


def free_distance(points: np.ndarray, headings: np.ndarray, radius: float, max_range: float = 10.0) -> np.ndarray:
    """How far a disc of ``radius`` at the origin can travel along each heading before touching a point.

    Args:
        points: (N, 2) obstacle points in the body frame.
        headings: (K,) directions (rad, 0 = forward, positive = left).
        radius: the disc's radius (footprint plus margin), m.
        max_range: the distance reported when nothing is in the way (m).

    Returns:
        (K,) metres in [0, max_range]; 0 when a point ahead is already inside the disc (points behind, along
        the heading, never stop it).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    th = np.asarray(headings, dtype=np.float64).reshape(-1, 1)
    if not len(p):
        return np.full(th.shape[0], float(max_range))
    ux, uy = np.cos(th), np.sin(th)  # (K, 1)
    along = p[:, 0] * ux + p[:, 1] * uy  # (K, N)
    side = np.abs(-p[:, 0] * uy + p[:, 1] * ux)
    hit = (side < radius) & (along > 0.0)  # a point behind the start is left behind, even inside the disc
    reach = along - np.sqrt(np.maximum(radius * radius - side * side, 0.0))
    dist = np.where(hit, np.maximum(reach, 0.0), max_range).min(axis=1)
    return np.minimum(dist, max_range)


def path_clearance(paths: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K,) the smallest distance from each path (the polyline origin -> its (n, 2) waypoints) to any point.

    Args:
        paths: (K, n, 2) body-frame positions.
        points: (N, 2) obstacle points.

    Returns:
        (K,) metres; inf without points.
    """
    paths = np.asarray(paths, np.float64)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if not len(pts):
        return np.full(paths.shape[0], np.inf)
    start = np.concatenate([np.zeros((paths.shape[0], 1, 2)), paths[:, :-1]], axis=1)  # (K, n, 2)
    seg = paths - start
    rel = pts[None, None] - start[:, :, None]  # (K, n, N, 2)
    length2 = np.maximum((seg**2).sum(-1), 1e-12)[..., None]  # (K, n, 1)
    t = np.clip((rel * seg[:, :, None]).sum(-1) / length2, 0.0, 1.0)
    nearest = start[:, :, None] + t[..., None] * seg[:, :, None]
    return np.sqrt(((pts[None, None] - nearest) ** 2).sum(-1)).min(axis=(1, 2))


def without_target(points: np.ndarray, target: np.ndarray | None, clearance: float) -> np.ndarray:
    """``points`` (N, 2) without those within ``clearance`` of ``target`` (x, y): the person's own body, which
    the depth shows as an obstacle where a walk ends next to it. ``target`` None returns the points as they are."""
    if target is None or not len(points):
        return points
    return points[np.hypot(*(points - np.asarray(target, np.float64)[:2]).T) > clearance]
