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
    depth = np.asarray(depth, dtype=np.float64)
    h, w = depth.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise ValueError(f"depth_scan: depth is {w}x{h}, intrinsics are {intrinsics.width}x{intrinsics.height}")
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
    height = z + camera_height
    hit = valid & (height >= min_height) & (height <= max_height)
    fwd = np.where(hit, x, np.inf)  # (H, W)
    row = np.argmin(fwd, axis=0)  # (W,) nearest obstacle pixel per column
    cols = np.arange(w)
    keep = np.isfinite(fwd[row, cols])
    return np.stack([x[row, cols], np.broadcast_to(y, (h, w))[row, cols]], axis=-1)[keep]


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
