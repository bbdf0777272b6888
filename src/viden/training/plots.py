"""Validation trajectory plots (matplotlib, off-screen) for loggers that take images."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure


def trajectory_figure(
    label: np.ndarray, pred: np.ndarray, pred_masked: np.ndarray, goal: np.ndarray, goal_mask: np.ndarray
) -> Figure:
    """One panel per sample: label, prediction with the goal, prediction with the goal masked (top view).

    Args:
        label, pred, pred_masked: (N, h, 3) waypoints in metres, body frame (x forward, y left).
        goal: (N, 2) intermediate goals.
        goal_mask: (N,) 1 = the sample had no goal.
    """
    n = len(label)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 2.8), squeeze=False)
    for i, ax in enumerate(axes[0]):
        # Plot y (left) on the horizontal axis mirrored, x (forward) up: what a top view of the robot shows.
        ax.plot(-label[i, :, 1], label[i, :, 0], "k.-", ms=2, label="label")
        ax.plot(-pred[i, :, 1], pred[i, :, 0], "b.-", ms=2, label="goal")
        ax.plot(-pred_masked[i, :, 1], pred_masked[i, :, 0], ".-", color="orange", ms=2, label="masked")
        if goal_mask[i] < 0.5:
            ax.plot(-goal[i, 1], goal[i, 0], "r*", ms=8)
        ax.plot(0, 0, "k^")
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
    axes[0][0].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return fig


def figure_to_array(fig: Figure) -> np.ndarray:
    """(H, W, 3) uint8 RGB image of a figure (closes it)."""
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img
