"""The exported modules: the ONNX-friendly copy computes the policy's function, and leaves the policy alone."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from tests.deploy.conftest import tiny_policy
from viden.deploy.export import example_inputs
from viden.deploy.graphs import Conv1dAs2d, ExpMish, FrameEncoder, Planner, graph_atan2, onnx_friendly
from viden.deploy.settings import settings_from_config
from viden.sim.robots import RobotSpec


def test_exp_mish_is_mish():
    x = torch.cat([torch.linspace(-60.0, 60.0, 12001), torch.tensor([0.0, 1e-8, -1e-8, 44.0, 45.0, 88.0, 89.0])])
    ours, ref = ExpMish()(x), nn.functional.mish(x)
    assert torch.isfinite(ours).all()
    np.testing.assert_allclose(ours.numpy(), ref.numpy(), rtol=1e-6, atol=1e-6)
    # e^x overflows (x > 88) and underflows (x < -104) without a clamp: x / (1 + 0) = x, x / inf = 0
    np.testing.assert_array_equal(ExpMish()(torch.tensor([1e4, 89.0, -1e4, -200.0])).numpy(), [1e4, 89.0, 0.0, 0.0])


def test_conv1d_as_2d_is_the_conv():
    torch.manual_seed(0)
    x = torch.randn(2, 6, 16)
    for conv in (nn.Conv1d(6, 8, 3, padding=1), nn.Conv1d(6, 8, 3, 2, 1), nn.Conv1d(6, 4, 1, bias=False)):
        np.testing.assert_allclose(Conv1dAs2d(conv)(x).detach().numpy(), conv(x).detach().numpy(), atol=1e-6)


def test_friendly_copy_plans_the_same_and_leaves_the_policy_alone():
    policy = tiny_policy()
    robot = RobotSpec("go2", radius=0.35, max_lin=1.0, max_ang=1.5, holonomic=True, camera_height=0.28)
    settings = settings_from_config({}, policy.config, robot)
    enc_in, plan_in = example_inputs(policy, settings)
    friendly = onnx_friendly(policy)
    with torch.no_grad():
        for a, b in zip(FrameEncoder(policy)(*enc_in), FrameEncoder(friendly)(*enc_in)):
            np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
        for a, b in zip(Planner(policy, 5)(*plan_in), Planner(friendly, 5)(*plan_in)):
            np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
    kinds = {type(m) for m in policy.modules()}
    assert nn.Mish in kinds and nn.Conv1d in kinds and ExpMish not in kinds and Conv1dAs2d not in kinds
    kinds = {type(m) for m in friendly.modules()}
    assert nn.Mish not in kinds and nn.Conv1d not in kinds


def test_graph_atan2_is_atan2_in_every_quadrant_and_on_the_axes():
    # (x, y): the origin, the four half-axes, the four quadrants, both sides of the negative x axis, x nearly 0
    pts = [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.3, 0.4), (-0.3, 0.4), (-0.3, -0.4),
           (0.3, -0.4), (-1.0, 1e-8), (-1.0, -1e-8), (1e-30, 1.0)]  # fmt: skip
    x, y = (torch.tensor([p[i] for p in pts]) for i in (0, 1))
    expected = torch.tensor([math.atan2(p[1], p[0]) for p in pts])
    torch.testing.assert_close(graph_atan2(y, x), expected, atol=1e-6, rtol=0)
