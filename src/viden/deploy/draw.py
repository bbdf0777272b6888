"""Pictures of what the runner planned: over the depth frame (the camera's view) and from above (the body frame).

``draw_frame`` colourises a depth frame and projects the plan onto the floor in it; ``topdown_plan`` draws the
same plan, the candidates and the depth's obstacle points in a bird's-eye view of the body frame (the robot at
the bottom, x up the image, y to the left), which needs no map: it is what replay shows beside the depth, and
the closed-loop evaluation shows the simulator's top-down view of the world there instead. Colours, in both:
the executed waypoints thick and the full trajectory thin (white over depth, magenta from above), candidates
refused by the clearance check black, kept ones magenta over depth and grey from above.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np

from viden.camera import Intrinsics
from viden.deploy.runner import RunnerOutput
from viden.scan import depth_scan

MAGENTA, BLACK, WHITE, GREY = (220, 0, 220), (0, 0, 0), (255, 255, 255), (150, 150, 150)


def colorize_depth(depth_m: np.ndarray, max_depth: float) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 RGB (turbo colour map, near = red; invalid pixels black)."""
    v = np.clip(depth_m / max_depth, 0.0, 1.0)
    img = cv2.applyColorMap((255 * (1.0 - v)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    img = np.ascontiguousarray(img)
    img[depth_m <= 0] = 0
    return img


def project_waypoints(waypoints: np.ndarray, camera: Intrinsics, camera_height: float) -> np.ndarray:
    """(k, 2) pixels of body-frame waypoints on the floor (``camera_height`` below the camera); NaN behind it."""
    wp = np.asarray(waypoints, dtype=np.float64)
    pts = np.stack([wp[:, 0], wp[:, 1], np.full(len(wp), -camera_height)], -1)
    uv = camera.body_to_pixel(np.where(pts[:, :1] > 0.05, pts, np.nan))
    return uv


def draw_frame(
    depth_m: np.ndarray, out: RunnerOutput, camera: Intrinsics, camera_height: float, max_depth: float, scale: int = 4
) -> np.ndarray:
    """The colourised depth frame with the executed (solid) and full (thin) trajectories and the status line;
    with candidate selection also every other candidate's executed part (rejected black, kept magenta).

    Args:
        depth_m: (H, W) metres of the frame.
        out: the runner's output for it.
        camera: intrinsics at the depth's resolution.
        camera_height: metres above the floor.
        max_depth: of the colour map.
        scale: the image is enlarged this many times (nearest) before drawing.

    Returns:
        (scale H, scale W, 3) uint8 RGB.
    """
    img = colorize_depth(depth_m, max_depth)
    img = np.ascontiguousarray(cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST))

    def polyline(wps: np.ndarray, colour: tuple[int, int, int], width: int) -> None:
        uv = project_waypoints(np.concatenate([np.zeros((1, 3)), wps]), camera, camera_height) * scale
        pts = [tuple(int(c) for c in p) for p in uv if np.isfinite(p).all() and np.abs(p).max() < 1e5]
        for a, b in itertools.pairwise(pts):
            cv2.line(img, a, b, colour, width, cv2.LINE_AA)

    if out.candidates is not None:  # candidate selection: rejected black, kept magenta, the chosen one white
        n = len(out.waypoints)
        for i, cand in enumerate(out.candidates):
            if i != out.chosen:
                polyline(cand[:n], BLACK if out.rejected[i] else (255, 0, 255), 1)
    if not out.stop:
        for wps, width in ((out.full, 1), (out.waypoints, 2)):
            polyline(wps, WHITE, width)
        if out.target is not None:
            uv = project_waypoints(np.array([[*out.target, 0.0]]), camera, camera_height)[0] * scale
            if np.isfinite(uv).all() and np.abs(uv).max() < 1e5:
                cv2.drawMarker(img, tuple(int(c) for c in uv), (255, 0, 255), cv2.MARKER_CROSS, 12, 2)
    text = f"STOP: {out.reason}" if out.stop else f"{out.latency_ms:.1f} ms"
    cv2.putText(img, text[:48], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1, cv2.LINE_AA)
    return img


def scan_points(
    depth_m: np.ndarray, out: RunnerOutput, camera: Intrinsics, camera_height: float, camera_pitch: float = 0.0
) -> np.ndarray:
    """(N, 2) body-frame obstacle points of a frame: those candidate selection or the monitor used, else the depth's
    scan (``viden.scan.depth_scan``, the nearest obstacle of every column)."""
    if out.points is not None:
        return np.asarray(out.points, np.float64)
    return depth_scan(depth_m, camera, camera_height, camera_pitch)


def topdown_plan(
    out: RunnerOutput, points: np.ndarray | None = None, size: int = 240, ahead: float = 6.0
) -> np.ndarray:
    """A (size, size, 3) uint8 bird's-eye view of the body frame: the robot at the bottom centre, ``ahead`` metres
    up the image and as wide, 1 m rings; obstacle ``points`` ((N, 2) body frame) dark, the plan and candidates in
    the colours of the module docstring, the target a red cross and the goal (unless hidden) a red ring."""
    img = np.full((size, size, 3), 245, np.uint8)
    res = ahead / size  # metres per pixel
    origin = np.array([size / 2, size - 0.1 * size])  # (u, v) of the body origin

    def px(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        return np.stack([origin[0] - xy[:, 1] / res, origin[1] - xy[:, 0] / res], -1)

    def polyline(xy: np.ndarray, colour: tuple[int, int, int], width: int) -> None:
        p = px(np.concatenate([np.zeros((1, 2)), np.asarray(xy)[:, :2]])).round().astype(np.int32)
        cv2.polylines(img, [p], False, colour, width, cv2.LINE_AA)

    centre = tuple(int(c) for c in origin)
    for r in range(1, int(ahead * 1.2) + 1):
        cv2.circle(img, centre, round(r / res), (222, 222, 222), 1, cv2.LINE_AA)
    if points is not None and len(points):
        for u, v in px(points).round().astype(int):
            if 0 <= u < size and 0 <= v < size:
                cv2.circle(img, (int(u), int(v)), 2, (70, 70, 70), -1)
    if out.candidates is not None:
        n = len(out.waypoints)
        for i, cand in enumerate(out.candidates):
            if i != out.chosen:
                polyline(cand[:n], BLACK if out.rejected[i] else GREY, 1)
    if not out.stop:
        polyline(out.full, MAGENTA, 1)
        polyline(out.waypoints, MAGENTA, 2)
    if out.goal_mask < 0.5:
        cv2.circle(img, tuple(int(c) for c in px(out.goal)[0].round()), 5, (220, 40, 40), 1, cv2.LINE_AA)
    if out.target is not None:
        cv2.drawMarker(img, tuple(int(c) for c in px(out.target)[0].round()), (220, 40, 40), cv2.MARKER_CROSS, 10, 2)
    cv2.circle(img, centre, 4, (40, 90, 220), -1)
    if out.stop:
        cv2.putText(
            img, f"STOP: {out.reason}"[:40], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (200, 0, 0), 1, cv2.LINE_AA
        )
    return img
