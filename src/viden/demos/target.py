"""Target s_t from a detection: project the box onto the depth image and take the person's depth (paper II-A).

The box of a detected person also covers what is behind (a wall, the far end of a corridor) and below
(the floor at the feet). :func:`target_from_box` therefore looks only at the central part of the box, and
among its valid depths takes the **nearest cluster that holds a fair share of the pixels** (a histogram
mode): a person stands in front of the background, so the nearer substantial cluster is the person, while a
few stray near pixels (noise, an arm) are too small to count. Its median is the person's depth d; the
position is the body-frame point of the box's centre column at that depth (pinhole model,
``Intrinsics.pixel_to_body``): x = d forward, y = -(u_c - cx) d / fx to the left. The depth is that of the
person's front surface, which is what the demonstrations measure and what a robot sees at deployment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics


@dataclass(frozen=True)
class TargetEstimate:
    """A target position estimated from a box and a depth image.

    Attributes:
        position: (2,) float64 body-frame (x forward, y left) metres.
        depth: the person's z-depth in metres.
        valid_pixels: how many valid depth pixels the central region held.
        cluster_fraction: share of those pixels in the chosen (nearest substantial) depth cluster.
    """

    position: np.ndarray
    depth: float
    valid_pixels: int
    cluster_fraction: float


def scale_box(box: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """A box (u_min, v_min, u_max, v_max) in an image of ``from_size`` (W, H) moved to ``to_size`` (W, H).

    Both images must show the same field of view (the whole frame resized, as with the ZED's RGB and depth).
    """
    sx, sy = to_size[0] / from_size[0], to_size[1] / from_size[1]
    return np.asarray(box, dtype=np.float64) * np.array([sx, sy, sx, sy])


def nearest_cluster_depth(
    values: np.ndarray, bin_m: float = 0.1, min_fraction: float = 0.2, halfwidth_m: float = 0.3
) -> tuple[float, float]:
    """The median of the nearest depth cluster holding at least ``min_fraction`` of ``values``.

    A histogram with ``bin_m`` bins is smoothed over 3 bins; scanning from near to far, the first local maximum
    whose window of +-``halfwidth_m`` holds ``min_fraction`` of the values is the cluster. When no cluster is
    that large (a flat spread of depths), the 25th percentile is used: nearer than the background's bulk.

    Args:
        values: (N,) valid depths in metres, N >= 1.

    Returns:
        (depth, fraction of the values within +-halfwidth_m of it).
    """
    v = np.sort(np.asarray(values, dtype=np.float64).ravel())
    lo = v[0]
    n_bins = max(1, int(np.ceil((v[-1] - lo) / bin_m)) + 1)
    counts = np.bincount(((v - lo) / bin_m).astype(np.int64), minlength=n_bins).astype(np.float64)
    smooth = np.convolve(np.pad(counts, 1), np.ones(3), mode="valid")
    for b in range(n_bins):
        left = smooth[b - 1] if b > 0 else -1.0
        right = smooth[b + 1] if b + 1 < n_bins else -1.0
        if smooth[b] < left or smooth[b] < right or smooth[b] == 0:
            continue  # not a local maximum (plateaus count once, at their near end)
        centre = lo + (b + 0.5) * bin_m
        a, z = np.searchsorted(v, [centre - halfwidth_m, centre + halfwidth_m])
        if z - a >= min_fraction * v.size:
            cluster = v[a:z]
            d = float(np.median(cluster))
            a, z = np.searchsorted(v, [d - halfwidth_m, d + halfwidth_m])  # re-centre on the cluster's median
            return float(np.median(v[a:z])), (z - a) / v.size
    d = float(np.percentile(v, 25))
    a, z = np.searchsorted(v, [d - halfwidth_m, d + halfwidth_m])
    return d, (z - a) / v.size


def target_from_box(
    box: np.ndarray,
    depth: np.ndarray,
    intrinsics: Intrinsics,
    rgb_size: tuple[int, int] | None = None,
    central_fraction: float = 0.5,
    min_valid: int = 10,
    bin_m: float = 0.1,
    min_cluster_fraction: float = 0.2,
) -> TargetEstimate | None:
    """The body-frame position of the person in ``box``, or None when the box holds too few valid depths.

    Args:
        box: (4,) (u_min, v_min, u_max, v_max) pixels of the depth image, or of the RGB image if ``rgb_size``.
        depth: (H, W) depth in metres (0, NaN or beyond ``intrinsics.max_depth`` = invalid), matching
            ``intrinsics`` (width W, height H).
        intrinsics: the depth camera.
        rgb_size: (W, H) of the image the box was detected in, when that is not the depth image (same FoV).
        central_fraction: the central share of the box's width and height that is looked at.
        min_valid: fewer valid depth pixels in the central region means "not seen" (None).
        bin_m: histogram bin of the cluster search (metres).
        min_cluster_fraction: share of the central pixels a cluster needs to count as the person.

    Returns:
        A :class:`TargetEstimate` or None.
    """
    depth = np.asarray(depth)
    H, W = depth.shape
    if (intrinsics.width, intrinsics.height) != (W, H):
        raise ValueError(f"depth image is {W}x{H}, intrinsics are {intrinsics.width}x{intrinsics.height}")
    box = np.asarray(box, dtype=np.float64).reshape(4)
    if rgb_size is not None:
        box = scale_box(box, rgb_size, (W, H))
    if not np.isfinite(box).all() or box[2] <= box[0] or box[3] <= box[1]:
        return None
    cu, cv = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    hw, hh = central_fraction * (box[2] - box[0]) / 2, central_fraction * (box[3] - box[1]) / 2
    u0, u1 = max(0, int(np.floor(cu - hw))), min(W, int(np.ceil(cu + hw)))
    v0, v1 = max(0, int(np.floor(cv - hh))), min(H, int(np.ceil(cv + hh)))
    if u1 <= u0 or v1 <= v0:
        return None  # the box's centre lies outside the image
    region = depth[v0:v1, u0:u1].astype(np.float64)
    values = region[np.isfinite(region) & (region > 0) & (region <= intrinsics.max_depth)]
    if values.size < min_valid:
        return None
    d, fraction = nearest_cluster_depth(values, bin_m=bin_m, min_fraction=min_cluster_fraction)
    point = intrinsics.pixel_to_body(np.array(cu), np.array(intrinsics.cy), np.array(d))
    return TargetEstimate(
        position=point[:2].astype(np.float64), depth=d, valid_pixels=int(values.size), cluster_fraction=float(fraction)
    )


def relative_goal(target_xy: np.ndarray, standoff: float = 1.0) -> np.ndarray:
    """A relative target (paper II-A: "standing one meter in front of a detected human").

    The point ``standoff`` metres short of the person on the line from the camera to the person, i.e. the
    target moved towards the camera by ``standoff``; a person nearer than ``standoff`` gives the origin
    (already there).

    Args:
        target_xy: (..., 2) body-frame targets (NaN rows stay NaN).
        standoff: metres.

    Returns:
        (..., 2) points.
    """
    p = np.asarray(target_xy, dtype=np.float64)
    dist = np.linalg.norm(p, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(dist > standoff, (dist - standoff) / np.where(dist > 0, dist, 1.0), 0.0)
    return np.where(np.isnan(dist), np.nan, p * scale)
