"""The action normaliser of the paper's eq. (1), fitted on the training split and saved in checkpoints.

A label trajectory is h poses (x, y, yaw) in the body frame at time t. The network sees it as
``(dx, dy, cos yaw, sin yaw)`` per step, where (dx, dy) is the step's displacement (metres per frame,
in the body frame at t) mapped by eq. (1) with the dataset's per-axis extremes beta_min / beta_max,
then stretched to [-1, 1] for the diffusion model:

    d_bar = 2 (d - beta_min) / (beta_max - beta_min) - 1

At deployment the output is denormalised and its positions scaled by ``beta / speed``, where ``beta``
is the robot's own maximum motion per frame (max speed x frame period) and ``speed`` the dataset's:
a slower robot gets a proportionally shorter trajectory over the same number of frames.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class Normalizer(nn.Module):
    """Maps metric trajectories to the network's action space and back.

    Buffers (saved in every checkpoint and exported artifact):
        beta_min: (2,) per-axis minimum per-step displacement, metres per frame.
        beta_max: (2,) per-axis maximum per-step displacement, metres per frame.
        speed: () the dataset's largest per-step motion |d|, metres per frame (the demonstrator's beta).
    """

    def __init__(self, beta_min: Tensor | None = None, beta_max: Tensor | None = None, speed: float = 1.0):
        super().__init__()
        self.register_buffer("beta_min", torch.as_tensor(beta_min if beta_min is not None else [-1.0, -1.0]).float())
        self.register_buffer("beta_max", torch.as_tensor(beta_max if beta_max is not None else [1.0, 1.0]).float())
        self.register_buffer("speed", torch.tensor(float(speed)))
        if bool((self.beta_max <= self.beta_min).any()):
            raise ValueError(
                f"Normalizer: beta_max {self.beta_max.tolist()} must exceed beta_min {self.beta_min.tolist()}"
            )

    @staticmethod
    def displacements(waypoints: Tensor) -> Tensor:
        """Per-step displacements (..., h, 2) of (..., h, 3) waypoints that start after the origin."""
        xy = waypoints[..., :2]
        prev = torch.cat([torch.zeros_like(xy[..., :1, :]), xy[..., :-1, :]], dim=-2)
        return xy - prev

    @classmethod
    def fit(cls, waypoints: Tensor, mask: Tensor | None = None, margin: float = 1e-3) -> Normalizer:
        """Fits beta_min, beta_max and speed on training labels.

        Args:
            waypoints: (N, h, 3) label trajectories in metres / radians.
            mask: (N, h) 1 for real steps, 0 for padding; padded steps are ignored.
            margin: metres per frame added on both sides so that the range is never empty.
        """
        d = cls.displacements(torch.as_tensor(waypoints, dtype=torch.float32))
        if mask is not None:
            d = d[torch.as_tensor(mask).bool()]
        d = d.reshape(-1, 2)
        if d.shape[0] == 0:
            raise ValueError("Normalizer.fit: no valid (unmasked) waypoint steps to fit on")
        bad = int((~torch.isfinite(d)).any(-1).sum())
        if bad:
            raise ValueError(
                f"Normalizer.fit: {bad} of {d.shape[0]} waypoint steps are NaN/inf, expected finite labels"
            )
        speed = float(d.norm(dim=-1).max().clamp_min(margin))
        return cls(d.min(0).values - margin, d.max(0).values + margin, speed)

    def normalize(self, waypoints: Tensor) -> Tensor:
        """(..., h, 3) metric waypoints -> (..., h, 4) normalised actions (dx, dy, cos, sin)."""
        d = self.displacements(waypoints)
        d = 2.0 * (d - self.beta_min) / (self.beta_max - self.beta_min) - 1.0
        yaw = waypoints[..., 2:3]
        return torch.cat([d, torch.cos(yaw), torch.sin(yaw)], dim=-1)

    def unnormalize(self, action: Tensor, beta: float | None = None, atan2=torch.atan2) -> Tensor:
        """(..., h, 4) normalised actions -> (..., h, 3) waypoints (x, y, yaw) in the body frame.

        Args:
            action: normalised trajectory, e.g. the policy's output.
            beta: the robot's maximum motion per frame (metres); ``None`` keeps the dataset's scale.
            atan2: ``(sin, cos) -> yaw``; the exported planner passes :func:`viden.deploy.graphs.graph_atan2`.
        """
        d = (action[..., :2] + 1.0) / 2.0 * (self.beta_max - self.beta_min) + self.beta_min
        if beta is not None:
            d = d * (beta / self.speed)
        xy = torch.cumsum(d, dim=-2)
        yaw = atan2(action[..., 3:4], action[..., 2:3])
        return torch.cat([xy, yaw], dim=-1)
