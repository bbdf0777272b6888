"""Known answers for the lr schedule and the trajectory metrics."""

from __future__ import annotations

import math

import pytest
import torch

from viden.training.metrics import trajectory_errors
from viden.training.schedulers import warmup_cosine


def test_warmup_cosine_shape():
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1.0)
    sched = warmup_cosine(opt, warmup_steps=4, total_steps=14, min_lr_ratio=0.1)
    lrs = []
    for _ in range(16):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[:4] == pytest.approx([0.2, 0.4, 0.6, 0.8])
    assert lrs[4] == pytest.approx(1.0)
    assert lrs[9] == pytest.approx(0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * 0.5)))  # half-way: 0.55
    assert lrs[14] == pytest.approx(0.1) and lrs[15] == pytest.approx(0.1)
    assert all(v is None for v in sched.state_dict()["lr_lambdas"])  # nothing unpicklable in checkpoints


def test_trajectory_errors_known_answer():
    label = torch.zeros(2, 4, 3)
    label[..., 0] = torch.arange(1, 5).float()  # straight ahead, 1 m per step
    pred = label.clone()
    pred[0, :, 1] = 1.0  # sample 0: 1 m to the left everywhere, heading off by 0.5 rad at the end
    pred[0, -1, 2] = 0.5
    pred[1, 2:, 1] = 2.0  # sample 1: off by 2 m on steps 3..4, but step 4 is padding
    pred[1, 3, 2] = 3.0
    mask = torch.tensor([[1, 1, 1, 1], [1, 1, 1, 0]]).float()
    e = trajectory_errors(pred, label, mask)
    torch.testing.assert_close(e["ade"], torch.tensor([1.0, 2.0 / 3.0]))
    torch.testing.assert_close(e["fde"], torch.tensor([1.0, 2.0]))
    torch.testing.assert_close(e["heading_err"], torch.tensor([0.5, 0.0]))


def test_trajectory_figure_renders():
    import numpy as np

    from viden.training.plots import figure_to_array, trajectory_figure

    wp = np.zeros((2, 8, 3))
    wp[..., 0] = np.arange(1, 9) * 0.1
    img = figure_to_array(trajectory_figure(wp, wp + 0.05, wp - 0.05, wp[:, -1, :2], np.array([0.0, 1.0])))
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.shape[1] > img.shape[0]
