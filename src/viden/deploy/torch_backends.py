"""Backends that run torch modules: the eager policy, or the TorchScript graphs of an exported artifact.

:class:`TorchBackend` runs ViDEN's split API (cached frame tokens); :class:`ObservationBackend` runs any
policy through its plain ``predict(obs)`` (the regression baselines), on the observation the runner
assembles from its buffered frames.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from viden import keys
from viden.deploy.backends import OBSERVATION_INPUTS, PLANNER_INPUTS, memory_input_names
from viden.deploy.graphs import FrameEncoder, Planner


class TorchBackend:
    """Runs an encoder and a planner module (eager ``nn.Module`` or TorchScript) on CPU numpy inputs.

    Args:
        encoder: module (B, N, 1, H, W), (B, N, 2), (B, N) -> (B, N, D) tokens, (B, N, D) features.
        planner: module taking :data:`PLANNER_INPUTS` -> (action, waypoints).
        name: "eager" or "torchscript".
    """

    planner_inputs = PLANNER_INPUTS

    def __init__(self, encoder: nn.Module, planner: nn.Module, name: str, memory: tuple[str, ...] = ()):
        self.encoder, self.planner, self.name = encoder, planner, name
        self.planner_inputs = PLANNER_INPUTS + tuple(memory)  # ViDEN-M's MEMORY_INPUTS after the paper's

    @classmethod
    def from_policy(cls, policy: nn.Module, num_steps: int) -> TorchBackend:
        """The eager backend of a ViDEN policy (put in eval mode)."""
        policy.eval()
        memory = memory_input_names(getattr(policy.config, "memory_inputs", None))
        return cls(FrameEncoder(policy).eval(), Planner(policy, num_steps).eval(), "eager", memory)

    @classmethod
    def from_torchscript(cls, encoder: str | Path, planner: str | Path, memory: tuple[str, ...] = ()) -> TorchBackend:
        """The TorchScript graphs ``encoder.pt`` / ``planner.pt`` of an artifact (``memory``: the ViDEN-M inputs its
        planner was traced with, :func:`~viden.deploy.backends.memory_input_names` of its settings)."""
        with warnings.catch_warnings():  # torch >= 2.9 deprecates TorchScript; it is still the C++-loadable format
            warnings.simplefilter("ignore", DeprecationWarning)
            enc, plan = torch.jit.load(str(encoder)), torch.jit.load(str(planner))
        return cls(enc.eval(), plan.eval(), "torchscript", memory)

    @torch.inference_mode()
    def encode(self, depth: np.ndarray, target: np.ndarray, target_seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = [torch.from_numpy(np.ascontiguousarray(a, np.float32))[None] for a in (depth, target, target_seen)]
        tokens, feats = self.encoder(*t)
        return tokens[0].numpy(), feats[0].numpy()

    @torch.inference_mode()
    def plan(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        args = [torch.from_numpy(np.ascontiguousarray(inputs[k], np.float32)) for k in self.planner_inputs]
        action, waypoints = self.planner(*args)
        return action.numpy(), waypoints.numpy()


class ObservationBackend:
    """The eager backend of a policy with only the plain policy API (no per-frame encoder to cache).

    ``plan`` gets :data:`OBSERVATION_INPUTS` (batch K), calls ``policy.predict(obs, num_steps, noise)`` and
    ``policy.normalizer.unnormalize(action, beta)``.

    Args:
        policy: an ``nn.Module`` with ``predict`` -> (B, h, 4) normalised actions and ``normalizer`` (put in
            eval mode).
        num_steps: passed to ``predict`` (DDIM steps; the regression baselines ignore it).
    """

    name = "eager"
    planner_inputs = OBSERVATION_INPUTS

    def __init__(self, policy: nn.Module, num_steps: int):
        self.policy, self.num_steps = policy.eval(), int(num_steps)

    def encode(self, depth: np.ndarray, target: np.ndarray, target_seen: np.ndarray):
        raise TypeError(f"{type(self.policy).__name__} has no per-frame encoder: the runner plans from observations")

    @torch.inference_mode()
    def plan(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        t = {k: torch.from_numpy(np.ascontiguousarray(inputs[k], np.float32)) for k in OBSERVATION_INPUTS}
        obs = {k: t[k] for k in keys.OBSERVATION_KEYS}
        action = self.policy.predict(obs, num_steps=self.num_steps, noise=t["noise"])  # (K, h, 4)
        waypoints = self.policy.normalizer.unnormalize(action, t["beta"][:, None, None])  # (K, h, 3)
        return action.numpy(), waypoints.numpy()
