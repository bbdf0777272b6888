"""A privileged planner: shortest collision-free paths on the world's inflated occupancy raster.

Used to check that every scene is solvable and by the demonstrator to walk demonstrations. The search
is an optimal 8-connected grid search (Dijkstra from the goal region in scipy's C code: the same paths as
A*, without Python loops); corners of occupied cells are never cut. ``smooth_path`` shortcuts the
staircase with exact clearance checks and ``resample_path`` spaces points evenly (e.g. one per frame).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from viden.sim.scene import Scene
from viden.sim.world import World

_MOVES = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))  # (di, dj, cost)


def grid_graph(free: np.ndarray) -> coo_matrix:
    """Undirected 8-connected graph of the free cells of a (ny, nx) raster; cost in cells."""
    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, costs = [], [], []
    for di, dj, cost in _MOVES:
        i0, i1 = 0, ny - di
        j0, j1 = max(0, -dj), nx - max(0, dj)
        a = (slice(i0, i1), slice(j0, j1))
        b = (slice(i0 + di, i1 + di), slice(j0 + dj, j1 + dj))
        ok = free[a] & free[b]
        if di and dj:  # a diagonal step needs both side cells free (no corner cutting)
            ok &= free[(slice(i0 + di, i1 + di), slice(j0, j1))] & free[(slice(i0, i1), slice(j0 + dj, j1 + dj))]
        rows.append(idx[a][ok])
        cols.append(idx[b][ok])
        costs.append(np.full(int(ok.sum()), cost))
    n = ny * nx
    return coo_matrix((np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


class GridGraph:
    """The 8-connected graph of a raster of fixed shape, built once, for many searches of rasters of that shape.

    :meth:`csr` gives the graph of a raster's free cells as one fixed sparse structure whose blocked edges
    (an end cell, or a side cell of a diagonal step, not free: no corner cutting) weigh :data:`BLOCKED`; search
    it with ``dijkstra(..., directed=True, limit=BLOCKED / 2)``, which leaves cells behind blocked edges
    unreached (``inf``). Both directions of every edge are listed, so no symmetrising is needed.
    """

    BLOCKED = 1e9

    def __init__(self, shape: tuple[int, int]) -> None:
        ny, nx = shape
        self.shape = (ny, nx)
        idx = np.arange(ny * nx).reshape(ny, nx)
        a, b, s1, s2, costs = [], [], [], [], []
        for di, dj, cost in _MOVES:
            i0, i1 = 0, ny - di
            j0, j1 = max(0, -dj), nx - max(0, dj)
            ia, ib = idx[i0:i1, j0:j1].ravel(), idx[i0 + di : i1 + di, j0 + dj : j1 + dj].ravel()
            if di and dj:
                sa, sb = idx[i0 + di : i1 + di, j0:j1].ravel(), idx[i0:i1, j0 + dj : j1 + dj].ravel()
            else:
                sa, sb = ia, ib
            a.append(ia), b.append(ib), s1.append(sa), s2.append(sb), costs.append(np.full(len(ia), cost))
        u = np.concatenate([*a, *b])
        v = np.concatenate([*b, *a])
        order = np.lexsort((v, u))  # CSR order: by row, then column
        self._u, self._v = u[order], v[order]
        self._s1 = np.concatenate([*s1, *s1])[order]
        self._s2 = np.concatenate([*s2, *s2])[order]
        self._cost = np.concatenate([*costs, *costs])[order]
        self._indptr = np.searchsorted(self._u, np.arange(ny * nx + 1)).astype(np.int32)
        self._indices = self._v.astype(np.int32)

    def csr(self, free: np.ndarray, penalty: np.ndarray | None = None) -> csr_matrix:
        """The graph of ``free`` (the fixed shape): cost in cells, :data:`BLOCKED` on edges it must not use.

        Args:
            free: (ny, nx) bool raster.
            penalty: (ny, nx) >= 0, optional: an edge into a cell costs ``1 + penalty`` times its length (e.g.
                to keep away from obstacles where there is room).
        """
        f = np.asarray(free, dtype=bool).ravel()
        ok = f[self._u] & f[self._v] & f[self._s1] & f[self._s2]
        n = f.size
        cost = self._cost if penalty is None else self._cost * (1.0 + np.asarray(penalty, np.float64).ravel()[self._v])
        data = np.where(ok, cost, self.BLOCKED)
        return csr_matrix((data, self._indices, self._indptr), shape=(n, n))


def grid_route(free: np.ndarray, start: tuple[int, int], region: np.ndarray) -> np.ndarray | None:
    """The shortest 8-connected route over the free cells of a raster from a goal region to ``start``.

    Args:
        free: (ny, nx) bool raster.
        start: (i, j) cell.
        region: (ny, nx) bool goal cells (free ones).

    Returns:
        (N, 2) int (i, j) cells from ``start`` to a goal cell (inclusive), or None when none is reachable.
    """
    ny, nx = free.shape
    sources = np.flatnonzero((region & free).ravel())
    if not len(sources):
        return None
    _, pred, _ = dijkstra(
        grid_graph(free).tocsr(), directed=False, indices=sources, min_only=True, return_predecessors=True
    )
    node = start[0] * nx + start[1]
    if pred[node] < 0 and not region[start]:
        return None
    cells = [node]
    while pred[node] >= 0:
        node = int(pred[node])
        cells.append(node)
    return np.array(np.unravel_index(np.array(cells), (ny, nx))).T


def plan_path(
    world: World,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    radius: float,
    resolution: float = 0.1,
    goal_tolerance: float = 0.0,
    include_target: bool = True,
) -> np.ndarray | None:
    """Shortest path for a circular footprint from ``start_xy`` to within ``goal_tolerance`` of ``goal_xy``.

    Args:
        world: the world at the time of interest (moving parts where ``world.step`` left them).
        start_xy: (2,) start position.
        goal_xy: (2,) goal position, e.g. the human's centre.
        radius: footprint radius (m); cells with clearance <= radius are blocked.
        resolution: raster cell size (m).
        goal_tolerance: any free cell within this distance of the goal ends the path (m).
        include_target: whether the human's body is an obstacle (it is for the robot).

    Returns:
        (N, 2) waypoints from exactly ``start_xy`` to a free point of the goal region (cell centres between),
        or None when the start is in collision or no path exists inside the scene's bounds.
    """
    start, goal = np.asarray(start_xy, dtype=np.float64), np.asarray(goal_xy, dtype=np.float64)
    if world.collides(start, radius, include_target):
        return None
    occupied, origin = world.occupancy(resolution, radius, include_target)
    free = ~occupied
    ny, nx = free.shape
    cell = lambda p: (int((p[1] - origin[1]) // resolution), int((p[0] - origin[0]) // resolution))  # noqa: E731
    si, sj = cell(start)
    if not (0 <= si < ny and 0 <= sj < nx):
        return None
    free[si, sj] = True  # the exact start is free even if its cell centre is not
    centres_x = origin[0] + (np.arange(nx) + 0.5) * resolution
    centres_y = origin[1] + (np.arange(ny) + 0.5) * resolution
    dist = np.hypot(centres_x[None, :] - goal[0], centres_y[:, None] - goal[1])
    region = (dist <= goal_tolerance) & free
    gi, gj = cell(goal)
    goal_in_cell = 0 <= gi < ny and 0 <= gj < nx and free[gi, gj]
    if goal_in_cell:
        region[gi, gj] = True
    if not region.any():
        return None
    if region[si, sj]:
        return np.stack([start, goal]) if goal_in_cell and (si, sj) == (gi, gj) else start[None].copy()
    ij = grid_route(free, (si, sj), region)
    if ij is None:
        return None
    pts = np.stack([centres_x[ij[:, 1]], centres_y[ij[:, 0]]], axis=1)
    pts[0] = start
    if goal_in_cell and tuple(ij[-1]) == (gi, gj):
        pts[-1] = goal
    return pts


def segment_free(
    world: World, a: np.ndarray, b: np.ndarray, radius: float, step: float = 0.05, include_target: bool = True
) -> bool:
    """Whether a footprint of ``radius`` sweeping the straight segment a -> b stays collision-free."""
    n = max(2, math.ceil(float(np.hypot(*(np.asarray(b) - a))) / step) + 1)
    pts = np.linspace(a, b, n)
    return bool(np.all(world.clearance(pts, include_target) > radius))


def smooth_path(
    world: World, path: np.ndarray, radius: float, step: float = 0.05, include_target: bool = True
) -> np.ndarray:
    """Shortcuts a path: from each kept point, jumps to the farthest later point in free line of sight.

    Args:
        world: the world the path was planned in.
        path: (N, 2) collision-free waypoints.
        radius: footprint radius (m).
        step: collision-check spacing along segments (m).

    Returns:
        (M, 2) waypoints, M <= N, same endpoints.
    """
    path = np.asarray(path, dtype=np.float64)
    if len(path) <= 2:
        return path.copy()
    out, i = [path[0]], 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not segment_free(world, path[i], path[j], radius, step, include_target):
            j -= 1
        out.append(path[j])
        i = j
    return np.array(out)


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along a polyline (N, 2), from its start; the end point is appended."""
    path = np.asarray(path, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] <= 0:
        return path[:1].copy()
    q = np.arange(0.0, s[-1], spacing)
    if s[-1] - q[-1] > 1e-9:
        q = np.append(q, s[-1])
    return np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], axis=1)


def path_length(path: np.ndarray) -> float:
    """Length of a polyline (N, 2) in metres."""
    return float(np.linalg.norm(np.diff(np.asarray(path), axis=0), axis=1).sum())


def solvable(scene: Scene, radius: float = 0.35) -> bool:
    """Whether the planner reaches the human (within 0.9 x goal radius) at the start and after all motion, for a
    footprint of ``radius`` (0.35 m: a Go2)."""
    world = World(scene)
    times = [0.0, *(m.t + m.duration for m in scene.moving_obstacles)]
    if scene.target.path:
        walk = float(np.linalg.norm(np.diff(np.array([scene.target.start, *scene.target.path]), axis=0), axis=1).sum())
        times.append(scene.target.start_time + walk / scene.target.speed)
    for t in sorted(set(times)):
        world.step(t)
        start = np.array(scene.robot_start[:2])
        if plan_path(world, start, world.target_xy, radius, 0.1, 0.9 * scene.goal_radius) is None:
            return False
    return True
