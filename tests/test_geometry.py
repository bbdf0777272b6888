"""SE(2) maths against hand-computed values, for numpy and torch."""

import math

import numpy as np
import pytest
import torch

from viden import geometry as g


@pytest.fixture(params=["numpy", "torch"])
def arr(request):
    if request.param == "numpy":
        return lambda x: np.asarray(x, dtype=np.float64)
    return lambda x: torch.tensor(x, dtype=torch.float64)


def close(a, b, tol=1e-9):
    a = a.numpy() if isinstance(a, torch.Tensor) else a
    return np.allclose(a, b, atol=tol)


def test_wrap_angle(arr):
    assert close(
        g.wrap_angle(arr([0.0, math.pi / 2, 3 * math.pi / 2, -3 * math.pi / 2, 4 * math.pi])),
        [0.0, math.pi / 2, -math.pi / 2, math.pi / 2, 0.0],
    )
    assert close(g.wrap_angle(arr([math.pi])), [-math.pi])  # [-pi, pi)


def test_compose_hand_computed(arr):
    # Robot at (1, 2) facing +y; a point 1 m ahead and 0.5 m to its left lands at (0.5, 3), facing -x.
    a, b = arr([1.0, 2.0, math.pi / 2]), arr([1.0, 0.5, math.pi / 2])
    assert close(g.se2_compose(a, b), [0.5, 3.0, -math.pi])


def test_inverse_and_relative(arr):
    a = arr([1.0, 2.0, math.pi / 2])
    # Inverse of (1, 2, 90 deg): the world origin seen from the robot is 2 m behind-right... by hand: (-2, 1, -90 deg).
    assert close(g.se2_inverse(a), [-2.0, 1.0, -math.pi / 2])
    assert close(g.se2_compose(a, g.se2_inverse(a)), [0.0, 0.0, 0.0])
    poses = arr([[1.0, 3.0, math.pi / 2], [0.0, 2.0, math.pi]])
    # 1 m along +y is 1 m ahead; (0, 2) is 1 m to the robot's left, facing 90 deg to its left.
    assert close(g.se2_relative(a, poses), [[1.0, 0.0, 0.0], [0.0, 1.0, math.pi / 2]])


def test_points_body_world(arr):
    pose = arr([1.0, 2.0, math.pi / 2])
    world = arr([[1.0, 5.0], [0.0, 2.0]])
    body = g.to_body(pose, world)
    assert close(body, [[3.0, 0.0], [0.0, 1.0]])
    assert close(g.to_world(pose, body), world)


def test_batched_broadcast(arr):
    ref = arr([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi]])
    pts = arr([[1.0, 0.0], [1.0, 0.0]])
    assert close(g.to_body(ref, pts), [[1.0, 0.0], [-1.0, 0.0]])


def test_place_goal(arr):
    assert close(g.place_goal(arr([3.0, 4.0]), 2.5), [1.5, 2.0])  # |(3,4)| = 5 -> 2.5 along it
    assert close(g.place_goal(arr([0.6, 0.8]), 2.5), [0.6, 0.8])  # closer than lambda: unchanged
    assert close(g.place_goal(arr([0.0, 0.0]), 2.5), [0.0, 0.0])


def test_torch_gradients_flow():
    pose = torch.tensor([0.5, -0.2, 0.3], requires_grad=True)
    g.to_body(pose, torch.tensor([1.0, 1.0])).sum().backward()
    assert torch.isfinite(pose.grad).all()
