"""A fast depth camera for the simulator: exact pinhole ray casting of a 2.5-D world, plus stereo-like noise.

Every solid is a vertical extrusion, so a pixel's ray is cast in the floor plan (2-D) and its height along
the ray decides what it sees. The camera sits ``height`` metres above the floor, pitched down by ``pitch``
radians (REP-103: positive pitch = nose down). Pixel ``[i, j]`` looks through (u, v) = (j + 0.5, i + 0.5),
so ``Intrinsics.from_fov``'s centred principal point gives a symmetric field of view. Output is z-depth
(metres along the optical axis), float32, 0 = invalid (no surface, or beyond ``max_depth``).

Speed: for a level camera all pixels of a column share one floor-plan ray, so one ray per column is cast
and each solid paints, per column, every row whose ray passes under its top (a running minimum down the
rows); a pitched camera casts one ray per pixel (exact, slower). Tables are precomputed per camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics
from viden.sim.world import World


@dataclass(frozen=True)
class DepthNoise:
    """Stereo-like depth noise; every probability is per pixel.

    Attributes:
        sigma_coef: depth error std = ``sigma_coef * z**2`` (m), as for stereo disparity noise.
        edge_threshold: a relative depth jump to a neighbour beyond this marks a discontinuity.
        edge_dropout: probability that a discontinuity pixel is invalid.
        far_start: beyond this depth (m) the invalid probability ramps linearly up to ``far_dropout`` at max.
        far_dropout: invalid probability at ``max_depth``.
        hole_prob: probability of an isolated invalid pixel.
        blob_prob: probability that a ``blob_size`` x ``blob_size`` block is a hole (low texture / low light).
        blob_size: hole block size in pixels.
    """

    sigma_coef: float = 0.004
    edge_threshold: float = 0.1
    edge_dropout: float = 0.5
    far_start: float = 8.0
    far_dropout: float = 0.5
    hole_prob: float = 0.002
    blob_prob: float = 0.0
    blob_size: int = 8

    @classmethod
    def low_light(cls) -> DepthNoise:
        """Low light: three times the depth error, more holes, blobs of missing depth, shorter range."""
        return cls(
            sigma_coef=0.012,
            edge_dropout=0.8,
            far_start=5.0,
            far_dropout=0.9,
            hole_prob=0.02,
            blob_prob=0.06,
            blob_size=8,
        )

    @classmethod
    def for_lighting(cls, lighting: str) -> DepthNoise:
        """The noise of a scene's ``lighting`` ("normal" | "low")."""
        return cls.low_light() if lighting == "low" else cls()

    def apply(self, depth: np.ndarray, rng: np.random.Generator, max_depth: float = 10.0) -> np.ndarray:
        """A noisy copy of a clean (H, W) float32 depth image; invalid pixels (0) stay invalid."""
        valid = depth > 0
        z = depth.astype(np.float64)
        noisy = z + rng.standard_normal(z.shape) * (self.sigma_coef * z * z)
        drop = rng.random(z.shape)
        bad = drop < self.hole_prob
        if self.edge_dropout > 0:
            jump = np.zeros(z.shape, dtype=bool)
            rel = self.edge_threshold * np.maximum(z[:, 1:], z[:, :-1])
            jx = np.abs(z[:, 1:] - z[:, :-1]) > rel
            rel = self.edge_threshold * np.maximum(z[1:], z[:-1])
            jy = np.abs(z[1:] - z[:-1]) > rel
            jump[:, 1:] |= jx
            jump[:, :-1] |= jx
            jump[1:] |= jy
            jump[:-1] |= jy
            bad |= jump & (rng.random(z.shape) < self.edge_dropout)
        if self.far_dropout > 0 and self.far_start < max_depth:
            p_far = np.clip((z - self.far_start) / (max_depth - self.far_start), 0.0, 1.0) * self.far_dropout
            bad |= drop > 1.0 - p_far
        if self.blob_prob > 0:
            h, w, b = z.shape[0], z.shape[1], self.blob_size
            blobs = rng.random((-(-h // b), -(-w // b))) < self.blob_prob
            bad |= np.repeat(np.repeat(blobs, b, 0), b, 1)[:h, :w]
        out = np.where(valid & ~bad & (noisy > 0) & (noisy <= max_depth), noisy, 0.0)
        return out.astype(np.float32)


class DepthCamera:
    """A pinhole depth camera mounted ``height`` m above the floor, pitched down by ``pitch`` rad.

    Args:
        intrinsics: pinhole intrinsics (``Intrinsics.zed_mini()`` = 96x96, 90 x 60 deg).
        height: optical centre above the floor (m).
        pitch: downward tilt (rad), |pitch| < 60 deg.
        noise: depth noise, or None for clean depth.
    """

    def __init__(
        self, intrinsics: Intrinsics, height: float, pitch: float = 0.0, noise: DepthNoise | None = None
    ) -> None:
        if not height > 0:
            raise ValueError(f"DepthCamera.height must be > 0 m, got {height!r}")
        if not abs(pitch) < math.radians(60):
            raise ValueError(f"DepthCamera.pitch must be within +-60 deg, got {pitch!r} rad")
        self.intrinsics, self.height, self.pitch, self.noise = intrinsics, float(height), float(pitch), noise
        k = intrinsics
        lat = -(np.arange(k.width) + 0.5 - k.cx) / k.fx  # (W,) left per unit forward
        self._dz = -(np.arange(k.height) + 0.5 - k.cy) / k.fy  # (H,) up per unit forward
        c, s = math.cos(pitch), math.sin(pitch)
        self.level = pitch == 0.0
        if self.level:  # one floor-plan ray per column
            hx, hy, vz = np.ones((1, k.width)), lat[None, :], self._dz[:, None]
        else:  # one per pixel: the ray (1, lat, dz) rotated down by the pitch
            hx = c + s * self._dz[:, None] + 0.0 * lat[None, :]
            hy = np.broadcast_to(lat[None, :], hx.shape)
            vz = -s + c * self._dz[:, None]
        hnorm = np.hypot(hx, hy)
        self._ax, self._ay = hx / hnorm, hy / hnorm  # (Rh, W) unit floor-plan directions, camera frame
        self._inv_s = np.broadcast_to(1.0 / hnorm, (k.height, k.width))  # z-depth per metre of range
        self._hnorm = hnorm
        self._g = vz / hnorm  # (H, W) or (H, 1): rise per metre of floor-plan range
        g = np.broadcast_to(self._g, (k.height, k.width))
        with np.errstate(divide="ignore"):
            self._floor_r = np.where(g < 0, -self.height / np.where(g < 0, g, -1.0), np.inf)  # (H, W)
        self._neg_dz = -self._dz  # ascending, for searchsorted
        self._cols = np.arange(k.width)

    @property
    def hfov(self) -> float:
        """Horizontal field of view (rad)."""
        return 2.0 * math.atan(self.intrinsics.width / (2.0 * self.intrinsics.fx))

    def floor_depth(self) -> np.ndarray:
        """(H, W) z-depth of the empty floor (``inf`` above the horizon): pose-independent."""
        return self._floor_r * self._inv_s

    def render(self, world: World, pose: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Renders the depth image seen from a camera pose.

        Args:
            world: the world, at its current time.
            pose: (3,) camera pose (x, y, yaw) in the world.
            rng: seeded generator, required when the camera has noise.

        Returns:
            (H, W) float32 z-depth in metres, 0 = invalid.
        """
        r = self._range_level(world, pose) if self.level else self._range_general(world, pose)
        depth = r * self._inv_s
        depth = np.where(depth <= self.intrinsics.max_depth, depth, 0.0).astype(np.float32)
        if self.noise is None:
            return depth
        if rng is None:
            raise ValueError("DepthCamera.render needs an explicit rng (np.random.Generator) when noise is set")
        return self.noise.apply(depth, rng, self.intrinsics.max_depth)

    def _hits(self, world: World, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cy, sy = math.cos(pose[2]), math.sin(pose[2])
        wx, wy = cy * self._ax - sy * self._ay, sy * self._ax + cy * self._ay
        r_in, r_out, top = world.ray_hits(np.asarray(pose[:2], dtype=np.float64), wx, wy)
        return np.maximum(r_in, 1e-9), r_out, top - self.height

    def _range_level(self, world: World, pose: np.ndarray) -> np.ndarray:
        """(H, W) floor-plan range of the first surface, for a level camera (one ray per column)."""
        k = self.intrinsics
        r_in, r_out, rise = self._hits(world, pose)  # (P, 1, W), (P, 1, W), (P,)
        r_in, r_out = r_in[:, 0], r_out[:, 0]
        # a side face is seen by the rows whose ray is under the top at r_in: dz <= rise * hnorm / r_in
        with np.errstate(divide="ignore", invalid="ignore"):
            x = rise[:, None] * self._hnorm / r_in  # (P, W)
        rows = np.searchsorted(self._neg_dz, -x.ravel(), side="left")  # first row with dz <= x
        paint = np.full((k.height + 1, k.width), np.inf)
        np.minimum.at(paint, (rows, np.tile(self._cols, len(r_in))), r_in.ravel())
        r = np.minimum(np.minimum.accumulate(paint[:-1], axis=0), self._floor_r)
        low = np.flatnonzero((rise < 0) & np.isfinite(r_in).any(axis=1))
        if len(low):  # solids below the camera also show their top face
            g = self._g  # (H, 1)
            with np.errstate(divide="ignore", invalid="ignore"):
                for p in low:
                    top_r = np.maximum(r_in[p], rise[p] / g)  # (H, W)
                    r = np.minimum(r, np.where(g * r_out[p] <= rise[p], top_r, np.inf))
        return r

    def _range_general(self, world: World, pose: np.ndarray) -> np.ndarray:
        """(H, W) floor-plan range of the first surface, one ray per pixel (any pitch)."""
        r_in, r_out, rise = self._hits(world, pose)  # (P, H, W), (P, H, W), (P,)
        rise3 = rise[:, None, None]
        g = self._g[None]
        low = rise3 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            seen = np.where(low, g * r_out <= rise3, g * r_in <= rise3)
            value = np.where(low, np.maximum(r_in, rise3 / g), r_in)
        cand = np.where(seen, value, np.inf).min(axis=0) if len(rise) else np.inf
        return np.minimum(cand, self._floor_r)
