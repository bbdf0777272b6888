"""The two modules that are exported: a per-frame encoder and "condition + fixed DDIM loop + normaliser".

Both wrap a ViDEN policy's split API (``encode_frames`` / ``condition`` / ``sample``) with positional
tensor inputs named in :mod:`viden.deploy.backends`, so that the eager backend runs exactly the module
that TorchScript traces and ONNX exports. The DDIM loop has a fixed number of steps whose timesteps are
Python ints, so tracing unrolls it into a static graph.
"""

from __future__ import annotations

from torch import Tensor, nn


class FrameEncoder(nn.Module):
    """(B, N, 1, H, W) depth, (B, N, 2) target, (B, N) seen -> (B, N, D) frame tokens."""

    def __init__(self, policy: nn.Module):
        super().__init__()
        self.policy = policy

    def forward(self, depth: Tensor, target: Tensor, target_seen: Tensor) -> Tensor:
        return self.policy.encode_frames(depth, target, target_seen)


class Planner(nn.Module):
    """Condition on the frame tokens, goal and memory, then run ``num_steps`` DDIM steps from ``noise``.

    Args:
        policy: a ViDEN policy (owns ``normalizer``).
        num_steps: DDIM steps (5 at deployment).

    Returns (from ``forward``): action (B, h, 4) normalised, waypoints (B, h, 3) metres scaled to ``beta``.
    """

    def __init__(self, policy: nn.Module, num_steps: int):
        super().__init__()
        self.policy = policy
        self.num_steps = int(num_steps)

    def forward(
        self,
        frame_tokens: Tensor,
        goal: Tensor,
        goal_mask: Tensor,
        memory_depth: Tensor,
        memory_target: Tensor,
        memory_age: Tensor,
        memory_valid: Tensor,
        noise: Tensor,
        beta: Tensor,
    ) -> tuple[Tensor, Tensor]:
        z = self.policy.condition(frame_tokens, goal, goal_mask, memory_depth, memory_target, memory_age, memory_valid)
        action = self.policy.sample(z, noise, self.num_steps)  # (B, h, 4)
        return action, self.policy.normalizer.unnormalize(action, beta[:, None, None])
