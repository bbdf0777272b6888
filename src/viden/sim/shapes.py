"""Distance and ray maths for the world's primitives: vertical circles (cylinders) and oriented boxes.

Every obstacle of the simulator is a vertical extrusion of one of these 2-D shapes (walls are thin boxes),
so the floor-plan maths here is all the geometry the world, the camera and the planner need. Functions
broadcast over any leading shapes; "range" is the distance along a unit 2-D direction.
"""

from __future__ import annotations

import numpy as np


def circle_sdf(px: np.ndarray, py: np.ndarray, cx: np.ndarray, cy: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Signed distance from points to circles (negative inside); all arguments broadcast."""
    return np.hypot(px - cx, py - cy) - r


def box_sdf(
    px: np.ndarray,
    py: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
) -> np.ndarray:
    """Signed distance from points to oriented rectangles (negative inside).

    Args:
        px, py: point coordinates.
        cx, cy: rectangle centres.
        hl, hw: half sizes along the rectangle's own x (length) and y (width) axes.
        cos, sin: cosine and sine of the rectangle's yaw.
    """
    dx, dy = px - cx, py - cy
    qx = np.abs(cos * dx + sin * dy) - hl
    qy = np.abs(-sin * dx + cos * dy) - hw
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return outside + np.minimum(np.maximum(qx, qy), 0.0)


def circle_ray(
    ox: float, oy: float, dx: np.ndarray, dy: np.ndarray, cx: np.ndarray, cy: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ranges of rays from ``(ox, oy)`` along unit directions through circles.

    Args:
        ox, oy: ray origin.
        dx, dy: unit directions, e.g. (1, R).
        cx, cy, r: circles, e.g. (P, 1).

    Returns:
        (r_in, r_out), broadcast shape, ``inf`` where a ray misses; ``r_in`` is 0 for an origin inside.
    """
    ocx, ocy = cx - ox, cy - oy
    b = dx * ocx + dy * ocy
    c = ocx * ocx + ocy * ocy - r * r
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
    r_in, r_out = b - root, b + root
    miss = (disc < 0.0) | (r_out < 0.0)
    return np.where(miss, np.inf, np.maximum(r_in, 0.0)), np.where(miss, np.inf, r_out)


def box_ray(
    ox: float,
    oy: float,
    dx: np.ndarray,
    dy: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ranges of rays through oriented rectangles (slab method); arguments as :func:`circle_ray`."""
    lx, ly = ox - cx, oy - cy
    o1, o2 = cos * lx + sin * ly, -sin * lx + cos * ly  # origin in the box frame
    d1, d2 = cos * dx + sin * dy, -sin * dx + cos * dy  # direction in the box frame
    d1 = np.where(np.abs(d1) < 1e-12, 1e-12, d1)
    d2 = np.where(np.abs(d2) < 1e-12, 1e-12, d2)
    inv1, inv2 = 1.0 / d1, 1.0 / d2
    a1, b1 = (-hl - o1) * inv1, (hl - o1) * inv1
    a2, b2 = (-hw - o2) * inv2, (hw - o2) * inv2
    t_near = np.maximum(np.minimum(a1, b1), np.minimum(a2, b2))
    t_far = np.minimum(np.maximum(a1, b1), np.maximum(a2, b2))
    miss = (t_far < t_near) | (t_far < 0.0)
    return np.where(miss, np.inf, np.maximum(t_near, 0.0)), np.where(miss, np.inf, t_far)
