"""Figures of an evaluation: success bars per level, the fine-tuning curve and top-down trajectories per scene."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from viden.evaluation.report import finetune_curves, wilson_interval
from viden.sim.render import plot_scene
from viden.sim.scene import Scene


def legend_name(label: str, minutes: bool = True) -> str:
    """A row's label as a legend shows it: without the parenthesised settings of its runner (a group holding a comma
    or an ``=``, such as ``(K=8, fallback 5)``), which can run to a hundred characters and squeeze the axes; with
    ``minutes=False`` also without its ``(N min)`` (a curve's x axis says it)."""
    out = re.sub(r" \([^()]*[,=][^()]*\)", "", label)
    return out if minutes else re.sub(r" \([0-9.]+ min\)", "", out)


def legend_names(labels: Sequence[str], minutes: bool = True) -> list[str]:
    """:func:`legend_name` of each label, or the labels as they are where two would read alike (rows that differ
    only in their settings keep them)."""
    short = [legend_name(label, minutes) for label in labels]
    return short if len(set(short)) == len(short) else list(labels)


def success_bars(results: dict[str, Any], path: str | Path) -> Path:
    """Grouped bars: success rate (%) per level, one bar per model, with the rate's 95 % Wilson interval as an error
    bar (from the counts, :func:`viden.evaluation.report.wilson_interval`); the paper's numbers as black ticks."""
    levels, models = results["levels"], results["models"]
    published = results.get("published") or {}
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(levels), 3.6))
    width = 0.8 / max(1, len(models))
    x = np.arange(len(levels))
    for i, (m, name) in enumerate(zip(models.values(), legend_names(list(models)))):
        rates = np.array([100 * m["levels"][lv]["rate"] for lv in levels])
        bounds = np.array([wilson_interval(m["levels"][lv]["successes"], m["levels"][lv]["trials"]) for lv in levels])
        yerr = np.clip([rates - 100 * bounds[:, 0], 100 * bounds[:, 1] - rates], 0.0, None)  # (2, levels)
        bars = ax.bar(
            x + (i - (len(models) - 1) / 2) * width, rates, width, label=name, yerr=yerr, capsize=2,
            error_kw={"lw": 0.8, "ecolor": "0.3"},
        )  # fmt: skip
        paper = published.get(m.get("name"), {})
        for b, lv in zip(bars, levels):
            if paper.get(lv) is not None:
                ax.plot([b.get_x(), b.get_x() + b.get_width()], [paper[lv]] * 2, color="k", lw=2)
    if any(p for p in published.values()):
        ax.plot([], [], color="k", lw=2, label="paper (same model)")
    ax.set_xticks(x, levels)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%), 95 % interval")
    ax.set_title(f"{results['suite']} on {results.get('robot', {}).get('name', '?')}", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def finetune_curve(results: dict[str, Any], path: str | Path) -> Path | None:
    """Success rate (%) vs minutes of fine-tuning demos, one curve per zero-shot model
    (:func:`viden.evaluation.report.finetune_curves`), each row a
    point with its 95 % interval, the line through the mean of the rows at the same minutes (training seeds).

    Returns None (no figure) when no model has minutes.
    """
    models, levels = results["models"], results["levels"]
    groups = finetune_curves(models)
    if not groups:
        return None
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    for pts, short in zip(groups.values(), legend_names(list(groups), minutes=False)):
        for lv in levels:
            cells = [(x, models[label]["levels"][lv]) for x, label in pts]
            rate = np.array([100 * c["rate"] for _, c in cells])
            low = np.array([100 * c.get("rate_low", c["rate"]) for _, c in cells])
            high = np.array([100 * c.get("rate_high", c["rate"]) for _, c in cells])
            xs = np.array([x for x, _ in cells])
            tag = short if len(levels) == 1 else f"{short} ({lv})"
            bars = ax.errorbar(xs, rate, yerr=[rate - low, high - rate], fmt="o", ms=4, capsize=3, alpha=0.8)
            mean_x = sorted(set(xs.tolist()))
            mean_y = [float(rate[xs == x].mean()) for x in mean_x]
            ax.plot(mean_x, mean_y, "-", color=bars[0].get_color(), label=tag)
    zero = [p.get(lv) for p in (results.get("published") or {}).values() for lv in levels if p.get(lv) is not None]
    if zero:
        ax.plot([0], zero[:1], "k*", ms=10, label="paper zero-shot")
    ax.set_xlabel("fine-tuning demonstrations (minutes)")
    ax.set_ylabel("success rate (%), 95 % interval")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def scene_trajectories(
    scene: Scene, trajectories: Sequence[np.ndarray], labels: Sequence[str], path: str | Path, robot_radius: float
) -> Path:
    """Top-down picture of a scene (the sim's drawing) with the robot's paths of every run."""
    fig = plot_scene(scene, list(trajectories), robot_radius=robot_radius, labels=list(labels))
    return _save(fig, path)


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
