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
import math

import torch
from torch import Tensor, nn

from viden.deploy.backends import memory_input_names


def graph_atan2(y: Tensor, x: Tensor) -> Tensor:
    """``torch.atan2`` as Atan, Sign and Where nodes, for the exported planner's yaw.

    torch's exporter writes atan2 as Atan(y / x) with quadrant corrections and a last ``Where(IsNaN(a), 0, a)``
    for y = x = 0. OpenVINO 2026.5's CPU plugin returns zeros for that last node on an AVX2 machine (an AMD
    EPYC without AVX-512; every intermediate node is right, the fused end is not), so the plans' yaw was 0 there.
    Here x = 0 is handled by its own Where and no NaN arises. The same values as ``torch.atan2`` but for
    y = -0.0 with x < 0 (+pi, not -pi).
    """
    t = torch.atan(y / torch.where(x == 0, torch.ones_like(x), x))
    t = torch.where(x < 0, torch.where(y < 0, t - math.pi, t + math.pi), t)
    return torch.where(x == 0, torch.sign(y) * (math.pi / 2), t)


class ExpMish(nn.Module):
    """Mish, ``x tanh(softplus(x))``, written as ``x / (1 + 2 / n)`` with ``n = e^x (e^x + 2)``: the same
    function (``tanh(log u) = (u^2 - 1) / (u^2 + 1)`` with ``u = 1 + e^x``), in seven operators that ONNX
    Runtime's CPU provider vectorises (a Reciprocal where the clamped ``x n / (n + 2)`` needed a Clip).
    Its own Mish expands into a Softplus that costs about 50 us per 2048 values, 80 x an Exp; the
    paper-size planner's 126 Mish nodes were a third of its time. It needs no clamp: ``e^x = inf`` gives
    ``x / (1 + 0) = x`` and ``e^x = 0`` gives ``x / inf = 0``.
    """

    def forward(self, x: Tensor) -> Tensor:
        e = torch.exp(x)
        return x / (1.0 + 2.0 / (e * (e + 2.0)))


class Conv1dAs2d(nn.Module):
    """A ``Conv1d`` run as a (1, k) ``Conv2d`` over (B, C, 1, L): ONNX Runtime's CPU provider has blocked
    (NCHWc) kernels for 2-D convolutions only; the U-Net planner runs 7-10 % faster with them."""

    def __init__(self, conv: nn.Conv1d):
        super().__init__()
        if conv.dilation != (1,) or conv.groups != 1 or conv.padding_mode != "zeros" or isinstance(conv.padding, str):
            raise ValueError(f"Conv1dAs2d: only plain zero-padded convolutions, got {conv}")
        self.conv = nn.Conv2d(
            conv.in_channels, conv.out_channels, (1, conv.kernel_size[0]), (1, conv.stride[0]),
            (0, conv.padding[0]), bias=conv.bias is not None,
        )  # fmt: skip
        with torch.no_grad():
            self.conv.weight.copy_(conv.weight[:, :, None, :])
            if conv.bias is not None:
                self.conv.bias.copy_(conv.bias)

    def forward(self, x: Tensor) -> Tensor:  # (B, C_in, L) -> (B, C_out, L')
        return self.conv(x.unsqueeze(2)).squeeze(2)


def onnx_friendly(policy: nn.Module) -> nn.Module:
    """A copy of ``policy`` for ONNX export that computes the same function in operators ONNX Runtime's
    CPU provider runs fast: ``nn.Mish`` -> :class:`ExpMish`, ``nn.Conv1d`` -> :class:`Conv1dAs2d`."""
    policy = copy.deepcopy(policy)
    for module in list(policy.modules()):
        for name, child in module.named_children():
            if isinstance(child, nn.Mish):
                setattr(module, name, ExpMish())
            elif type(child) is nn.Conv1d:
                setattr(module, name, Conv1dAs2d(child))
    return policy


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

    The observation inputs (tokens, goal, memory, ``beta``) have batch 1 and ``noise`` has batch K (the candidates):
    the condition is computed once and broadcast to the K samples, so K candidates cost K U-Net passes and one
    transformer pass.

    Returns (from ``forward``): action (K, h, 4) normalised, waypoints (K, h, 3) metres scaled to ``beta``.
    """

    def __init__(self, policy: nn.Module, num_steps: int):
        super().__init__()
        self.view = features_view(policy)
        self.num_steps = int(num_steps)
        self.memory_inputs = memory_input_names(getattr(policy.config, "memory_inputs", None))  # after ``beta``
        with torch.no_grad():  # the timestep MLP and its FiLM part become constants of the graph
            self.register_buffer("step_films", policy.step_films(self.num_steps), persistent=False)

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
        *memory_inputs: Tensor,
    ) -> tuple[Tensor, Tensor]:
        p = self.view
        mem = memory_features[:, :, None, None]  # (B, D, 1, 1): condition() adds the frame axis
        extra = dict(zip(self.memory_inputs, memory_inputs, strict=True))  # ViDEN-M's, by name
        memory = (mem, memory_target, memory_age, memory_valid)
        z = p.condition(frame_tokens, goal, goal_mask, *memory, **extra)
        if noise.shape[0] != z.shape[0]:  # resolved when the graph is traced: K = 1 adds no node
            z = z.expand(noise.shape[0], -1)
        action = p.sample(z, noise, self.num_steps, self.step_films)  # (B, h, 4)
        return action, p.normalizer.unnormalize(action, beta[:, None, None], atan2=graph_atan2)
