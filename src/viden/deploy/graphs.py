"""The two modules that are exported: a per-frame encoder and "condition + fixed DDIM loop + normaliser".

Both wrap a ViDEN policy's split API (``encode_frames`` / ``condition`` / ``sample``) with positional
tensor inputs named in :mod:`viden.deploy.backends`, so that the eager backend runs exactly the module
that TorchScript traces and ONNX exports. The DDIM loop has a fixed number of steps whose timesteps are
Python ints, so tracing unrolls it into a static graph.

The memory token is the encoding of a past frame (the last detection's) with a target that changes every
step (moved into the current body frame). So that no frame's depth CNN runs twice, the encoder also returns
each frame's depth-CNN features, and both graphs call the policy's own ``encode_frames`` / ``condition``
on a view of the policy whose depth CNN is :class:`KnownFeatures`: it passes features already computed
through, so the target MLP, fusion and memory logic stay the policy's (no copy of them here; the tests
compare against ``ViDEN.predict`` on raw depth).
"""

from __future__ import annotations

import copy

from torch import Tensor, nn


class KnownFeatures(nn.Module):
    """Stands in for the depth CNN when its output is known: (B, D, 1, 1) "images" -> (B, D) features."""

    def forward(self, x: Tensor) -> Tensor:
        return x.flatten(1)


def features_view(policy: nn.Module) -> nn.Module:
    """A shallow view of ``policy`` sharing every module and buffer except ``depth_cnn`` (:class:`KnownFeatures`)."""
    view = copy.copy(policy)
    view._modules = dict(policy._modules)  # a module dict of its own, so the policy keeps its CNN
    view.depth_cnn = KnownFeatures()
    return view


class FrameEncoder(nn.Module):
    """(B, N, 1, H, W) depth, (B, N, 2) target, (B, N) seen -> (B, N, D) frame tokens, (B, N, D) CNN features."""

    def __init__(self, policy: nn.Module):
        super().__init__()
        self.cnn = policy.depth_cnn
        self.view = features_view(policy)

    def forward(self, depth: Tensor, target: Tensor, target_seen: Tensor) -> tuple[Tensor, Tensor]:
        b, n = depth.shape[:2]
        feats = self.cnn(depth.flatten(0, 1)).reshape(b, n, -1)  # (B, N, D)
        tokens = self.view.encode_frames(feats[..., None, None], target, target_seen)  # (B, N, D)
        return tokens, feats


class Planner(nn.Module):
    """Condition on the frame tokens, goal and memory, then run ``num_steps`` DDIM steps from ``noise``.

    Args:
        policy: a ViDEN policy (owns ``normalizer``).
        num_steps: DDIM steps (5 at deployment).

    Returns (from ``forward``): action (B, h, 4) normalised, waypoints (B, h, 3) metres scaled to ``beta``.
    """

    def __init__(self, policy: nn.Module, num_steps: int):
        super().__init__()
        self.view = features_view(policy)
        self.num_steps = int(num_steps)

    def forward(
        self,
        frame_tokens: Tensor,
        goal: Tensor,
        goal_mask: Tensor,
        memory_features: Tensor,
        memory_target: Tensor,
        memory_age: Tensor,
        memory_valid: Tensor,
        noise: Tensor,
        beta: Tensor,
    ) -> tuple[Tensor, Tensor]:
        p = self.view
        mem = memory_features[:, :, None, None]  # (B, D, 1, 1): condition() adds the frame axis
        z = p.condition(frame_tokens, goal, goal_mask, mem, memory_target, memory_age, memory_valid)
        action = p.sample(z, noise, self.num_steps)  # (B, h, 4)
        return action, p.normalizer.unnormalize(action, beta[:, None, None])
