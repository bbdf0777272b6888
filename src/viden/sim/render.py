"""Pictures of scenes and episodes: a top-down matplotlib plot (PNG) and fast numpy frames for videos.

``plot_scene`` draws obstacles, the human and its walk, moving obstacles (start and end), pushes and
trajectories; ``topdown_image`` rasterises the world at one instant (no matplotlib, fast enough per frame),
optionally with the plan being driven; ``episode_frame`` puts a colour-mapped depth image beside it
(``viden.video.write_video`` saves such frames as MP4 or GIF).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patches

from viden.sim.scene import Box, Cylinder, MovingObstacle, Obstacle, Scene, Wall
from viden.sim.world import FENCE_THICKNESS, World
from viden.video import side_by_side


def _patch(o: Obstacle, **style) -> patches.Patch:
    if isinstance(o, Cylinder):
        return patches.Circle((o.x, o.y), o.radius, **style)
    if isinstance(o, Wall):
        (x0, y0), (x1, y1) = o.start, o.end
        length, yaw = math.hypot(x1 - x0, y1 - y0), math.atan2(y1 - y0, x1 - x0)
        cx, cy, hl, hw = (x0 + x1) / 2, (y0 + y1) / 2, length / 2, o.thickness / 2
    else:
        cx, cy, hl, hw, yaw = o.x, o.y, o.length / 2, o.width / 2, o.yaw
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [(cx + c * a - s * b, cy + s * a + c * b) for a, b in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))]
    return patches.Polygon(corners, closed=True, **style)


def moving_ends(m: MovingObstacle) -> tuple[np.ndarray, np.ndarray]:
    """Where a moving obstacle's centre starts and where it ends, after its ``duration`` at ``velocity``."""
    o = m.obstacle
    start = np.array((o.x, o.y) if isinstance(o, (Box, Cylinder)) else np.mean([o.start, o.end], axis=0), float)
    return start, start + np.asarray(m.velocity, dtype=np.float64) * m.duration


def plot_scene(
    scene: Scene,
    trajectories: list[np.ndarray] | None = None,
    ax: plt.Axes | None = None,
    robot_radius: float = 0.35,
    labels: list[str] | None = None,
) -> plt.Figure:
    """Top-down plot of a scene (x right, y up), optionally with (N, 2|3) world-frame trajectories.

    Returns:
        The matplotlib figure (save it with ``fig.savefig(path)``; close it with ``plt.close(fig)``).
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6))
    fig = ax.figure
    x0, y0, x1, y1 = scene.bounds
    if scene.fence:  # the arena's fence: an obstacle, its inner face on the bounds
        t = FENCE_THICKNESS
        outline = patches.Rectangle((x0 - t / 2, y0 - t / 2), x1 - x0 + t, y1 - y0 + t, fill=False, lw=3, ec="sienna")
        ax.add_patch(outline)
    else:
        ax.add_patch(patches.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", ec="grey"))
    for o in scene.obstacles:
        ax.add_patch(_patch(o, fc="tab:brown" if isinstance(o, Cylinder) else "dimgrey", ec="k", alpha=0.8))
    for m in scene.moving_obstacles:
        ax.add_patch(_patch(m.obstacle, fc="orange", ec="k", alpha=0.8))
        (sx, sy), (ex, ey) = moving_ends(m)
        ax.annotate("", (ex, ey), (sx, sy), arrowprops={"arrowstyle": "->", "color": "orange"})
        ax.text(ex, ey, f"t={m.t:g}s", fontsize=7, color="darkorange")
    tg = scene.target
    walk = np.array([tg.start, *tg.path])
    ax.add_patch(patches.Circle(tg.start, tg.radius, fc="tab:red", ec="k"))
    ax.add_patch(patches.Circle(tg.start, scene.goal_radius, fill=False, ec="tab:red", ls="--"))
    if len(walk) > 1:
        ax.plot(walk[:, 0], walk[:, 1], "r--", lw=1)
        ax.add_patch(patches.Circle(walk[-1], tg.radius, fc="none", ec="tab:red"))
    rx, ry, ryaw = scene.robot_start
    ax.add_patch(patches.Circle((rx, ry), robot_radius, fc="tab:blue", ec="k", alpha=0.7))
    tip = (rx + (robot_radius + 0.5) * math.cos(ryaw), ry + (robot_radius + 0.5) * math.sin(ryaw))
    ax.annotate("", tip, (rx, ry), arrowprops={"arrowstyle": "-|>", "color": "navy", "lw": 1.5})
    for p in scene.pushes:
        ax.text(rx, ry - 0.6, f"push t={p.t:g}s ({p.dx:+.2f}, {p.dy:+.2f})", fontsize=7, color="purple")
        ry -= 0.3
    for i, tr in enumerate(trajectories or []):
        tr = np.asarray(tr)
        ax.plot(tr[:, 0], tr[:, 1], lw=1.5, label=labels[i] if labels else None)
    if labels:  # beside the arena, not over it (an evaluation of several models draws 25 paths or more)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_title(f"{scene.name} ({scene.level}, {scene.lighting} light)", fontsize=9)
    return fig


def save_scene_png(scene: Scene, path: str | Path, trajectories: list[np.ndarray] | None = None, **kw) -> Path:
    """Writes :func:`plot_scene` to a PNG file; returns the path."""
    fig = plot_scene(scene, trajectories, **kw)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def topdown_image(
    world: World,
    trajectories: list[np.ndarray] | None = None,
    robot_pose: np.ndarray | None = None,
    radius: float = 0.35,
    size: int = 240,
    plan: np.ndarray | None = None,
) -> np.ndarray:
    """A (size, size, 3) uint8 raster of the world now: obstacles dark, human red, robot blue, paths green and
    ``plan`` ((k, 2|3) world points, e.g. the executed waypoints) magenta."""
    x0, y0, x1, y1 = world.bounds
    res = max(x1 - x0, y1 - y0) / size
    xs = x0 + (np.arange(size) + 0.5) * res
    ys = y1 - (np.arange(size) + 0.5) * res  # image rows go down = -y
    pts = np.stack(np.meshgrid(xs, ys), axis=-1)
    img = np.full((size, size, 3), 245, dtype=np.uint8)
    img[world.clearance(pts, include_target=False) <= 0] = (70, 70, 70)
    if world.n_fence:  # the fence lies just outside the bounds: a border line
        img[[0, 1, -2, -1], :] = (140, 80, 40)
        img[:, [0, 1, -2, -1]] = (140, 80, 40)

    img[np.hypot(*(pts - world.target_xy).transpose(2, 0, 1)) <= world.scene.target.radius] = (220, 40, 40)

    def to_px(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.clip(((y1 - p[:, 1]) / res).astype(int), 0, size - 1), np.clip(
            ((p[:, 0] - x0) / res).astype(int), 0, size - 1
        )

    for tr in trajectories or []:
        tr = np.asarray(tr, dtype=np.float64)[:, :2]
        if len(tr) > 1:  # dense points along the polyline
            s = np.linspace(0, 1, 8)[:, None, None]
            tr = (tr[:-1][None] * (1 - s) + tr[1:][None] * s).reshape(-1, 2)
        img[to_px(tr)] = (30, 160, 60)
    if plan is not None and len(plan):
        p = np.asarray(plan, dtype=np.float64)[:, :2]
        if robot_pose is not None:
            p = np.concatenate([np.asarray(robot_pose, dtype=np.float64)[None, :2], p])
        s = np.linspace(0, 1, 8)[:, None, None]
        p = (p[:-1][None] * (1 - s) + p[1:][None] * s).reshape(-1, 2) if len(p) > 1 else p
        img[to_px(p)] = (220, 0, 220)
    if robot_pose is not None:
        rp = np.asarray(robot_pose, dtype=np.float64)
        img[np.hypot(*(pts - rp[:2]).transpose(2, 0, 1)) <= radius] = (40, 90, 220)
        tip = rp[:2] + np.outer(np.linspace(0, 2 * radius, 12), [math.cos(rp[2]), math.sin(rp[2])])
        img[to_px(tip)] = (10, 20, 90)
    return img


def depth_image(depth: np.ndarray, max_depth: float = 10.0) -> np.ndarray:
    """A colour-mapped (turbo) uint8 (H, W, 3) picture of an (H, W) depth image; invalid pixels black."""
    rgb = (matplotlib.colormaps["turbo"](np.clip(depth / max_depth, 0, 1))[..., :3] * 255).astype(np.uint8)
    rgb[depth <= 0] = 0
    return rgb


def episode_frame(depth: np.ndarray, topdown: np.ndarray, max_depth: float = 10.0) -> np.ndarray:
    """The depth frame (scaled to the top-down view's height) beside the top-down view: (h, w, 3) uint8."""
    return side_by_side(depth_image(depth, max_depth), topdown)
