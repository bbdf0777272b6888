"""The obstacle memory: depth scan points of the last seconds, carried by odometry, and their raster.

A robot's camera sees 90 degrees ahead; what it passed (a gap's edge, a low planter under the camera, the end of
a wall it turned round) leaves the view. The memory keeps every frame's scan points (``viden.scan.depth_scan``:
floor-plan points in that frame's body frame) in the odometry frame for ``memory_s`` seconds and hands them back
in the current body frame. It forgets everything when the odometry jumps (a reset or a relocalisation: points
carried across it would lie in the wrong place). One implementation serves every part that remembers: the
operator's controller (``viden.demos.reactive``), the ViDEN-M training windows (:func:`window_points`, from a
demo's arrays) and the deploy runner (:class:`ScanMemory`, from its streams), so that training and deployment see
the same points for the same frames.

:class:`RasterGrid` turns the points into a robot-centred occupancy raster (1 = a point in the cell), the input
of ViDEN-M's obstacle-memory token.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from viden.geometry import to_body, to_world, wrap_angle
from viden.scan import FreeView

JUMP_M, JUMP_RAD = 1.0, 0.5
"""An odometry step larger than this between two frames (m, rad) is a jump: the memory is cleared."""


class ScanMemory:
    """Scan points of the last ``memory_s`` seconds, kept in the odometry frame.

    Args:
        memory_s: how long points are kept (s); 0 keeps the current frame's only.
        jump_m, jump_rad: an odometry step beyond either clears the memory (see :data:`JUMP_M`).
        hold_m: with ``memory_s`` > 0, a scan older than ``memory_s`` is still kept while the robot has travelled
            at most this far (m, summed over the odometry steps) since it was taken: odometry drifts with travel,
            not with time, and a robot that turns on the spot must not forget the obstacle it turned from
            (0: time alone decides, as for the operator's controller and ViDEN-M's raster).
    """

    def __init__(self, memory_s: float, jump_m: float = JUMP_M, jump_rad: float = JUMP_RAD, hold_m: float = 0.0):
        if not math.isfinite(memory_s) or memory_s < 0:
            raise ValueError(f"ScanMemory.memory_s must be a finite number of seconds >= 0, got {memory_s!r}")
        if not math.isfinite(hold_m) or hold_m < 0:
            raise ValueError(f"ScanMemory.hold_m must be a finite number of metres >= 0, got {hold_m!r}")
        self.memory_s, self.jump_m, self.jump_rad = float(memory_s), float(jump_m), float(jump_rad)
        self.hold_m = float(hold_m) if memory_s > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Forgets every point."""
        self._scans: list[tuple[float, float, np.ndarray]] = []  # (stamp, travel, (N, 2) odometry-frame points)
        self._pose: np.ndarray | None = None
        self._travel = 0.0  # metres travelled since the memory was last cleared

    def add(
        self,
        stamp: float,
        points: np.ndarray,
        pose: np.ndarray | None,
        view: FreeView | None = None,
        clear_margin: float = 0.0,
    ) -> np.ndarray:
        """Adds a frame's scan and returns every kept point in the current body frame.

        Args:
            stamp: the frame's time (s).
            points: (N, 2) this frame's scan points in its body frame.
            pose: (3,) the odometry pose at this frame; None = motion unknown (only this frame's points are kept).
            view: what this frame shows free (``viden.scan.free_view``); the remembered points it sees through, by
                more than ``clear_margin`` m, are forgotten for good: the camera looks through where drift and noise
                put them, or where a person walked. None keeps them all (time and travel alone decide).

        Returns:
            (M, 2) float64 points in the current body frame, this frame's last.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pose is None:
            self.reset()
            return pts.copy()
        pose = np.asarray(pose, dtype=np.float64)
        if self._pose is not None and _jumped(self._pose, pose, self.jump_m, self.jump_rad):
            self.reset()
        if self._pose is not None:
            self._travel += math.hypot(pose[0] - self._pose[0], pose[1] - self._pose[1])
        self._pose = pose
        self._scans = [(t, d, q) for t, d, q in self._scans if self._keeps(stamp - t, self._travel - d)]
        if view is not None:  # only the scans still kept are looked through
            self._scans = [(t, d, q[~view.sees_through(to_body(pose, q), clear_margin)]) for t, d, q in self._scans]
        self._scans.append((float(stamp), self._travel, to_world(pose, pts)))
        kept = np.concatenate([q for _, _, q in self._scans])
        return to_body(pose, kept) if len(kept) else np.zeros((0, 2))

    def _keeps(self, age: float, travelled: float) -> bool:
        """Whether a scan ``age`` seconds old, taken ``travelled`` metres ago, is kept (none from the future: a clock
        that jumped back)."""
        return age >= 0 and (age <= self.memory_s or (self.hold_m > 0 and travelled <= self.hold_m))


def _jumped(a: np.ndarray, b: np.ndarray, jump_m: float, jump_rad: float) -> bool:
    return bool(math.hypot(b[0] - a[0], b[1] - a[1]) > jump_m or abs(float(wrap_angle(b[2] - a[2]))) > jump_rad)


def _first_frame(stamp: np.ndarray, t: int, memory_s: float, jumped: Callable[[int], bool]) -> int:
    """The oldest frame a memory of ``memory_s`` seconds holds at frame ``t``: none older than that, none from
    before an odometry jump (``jumped(k)``: a jump between frames k - 1 and k)."""
    first = t
    while first > 0 and stamp[t] - stamp[first - 1] <= memory_s and not jumped(first):
        first -= 1
    return first


def window_points(
    scans: list[np.ndarray],
    pose: np.ndarray,
    stamp: np.ndarray,
    t: int,
    memory_s: float,
    jump_m: float = JUMP_M,
    jump_rad: float = JUMP_RAD,
) -> np.ndarray:
    """The points a :class:`ScanMemory` fed frames 0..t of a recording holds at frame ``t``, in its body frame.

    Args:
        scans: per frame, (N_k, 2) scan points in that frame's body frame.
        pose: (T, 3) odometry poses; stamp: (T,) seconds.
        t: the current frame.
        memory_s, jump_m, jump_rad: as :class:`ScanMemory`.

    Returns:
        (M, 2) float64 points in the body frame at ``t``, oldest frame first (the same points, in the same order,
        as ``ScanMemory.add`` returns at frame ``t``).
    """
    first = _first_frame(stamp, t, memory_s, lambda k: _jumped(pose[k - 1], pose[k], jump_m, jump_rad))
    parts = [to_world(pose[k], np.asarray(scans[k], np.float64).reshape(-1, 2)) for k in range(first, t + 1)]
    kept = np.concatenate(parts)
    return to_body(pose[t], kept) if len(kept) else np.zeros((0, 2))


def window_rasters(
    scans: list[np.ndarray], pose: np.ndarray, stamp: np.ndarray, memory_s: float, grid: RasterGrid
) -> np.ndarray:
    """``grid.raster(window_points(scans, pose, stamp, t, memory_s))`` for every frame t of a recording, computed
    once per recording: (T, rows, cols) uint8 (each frame's points are carried into the odometry frame once, as
    :class:`ScanMemory` carries them, instead of once per window that reaches back to them)."""
    world = [to_world(pose[k], np.asarray(scans[k], np.float64).reshape(-1, 2)) for k in range(len(scans))]
    jumped = [False] + [_jumped(pose[k - 1], pose[k], JUMP_M, JUMP_RAD) for k in range(1, len(scans))]
    out = np.zeros((len(scans), *grid.shape), np.uint8)
    for t in range(len(scans)):
        kept = np.concatenate(world[_first_frame(stamp, t, memory_s, jumped.__getitem__) : t + 1])
        out[t] = grid.raster(to_body(pose[t], kept) if len(kept) else np.zeros((0, 2)))
    return out


@dataclass(frozen=True)
class RasterGrid:
    """A robot-centred raster of the floor plan: ``x`` from ``-behind`` to ``ahead``, ``y`` within ``+-side``.

    Attributes:
        ahead, behind, side: extent (m); cell: cell size (m).

    Cell (i, j) covers x in [-behind + i cell, -behind + (i + 1) cell) and y in [side - (j + 1) cell,
    side - j cell): rows run forward, columns from the left to the right, as a map seen from above with the
    robot facing up would be flipped to have forward first (a fixed convention: the network learns it).
    """

    ahead: float = 6.0
    behind: float = 2.0
    side: float = 4.0
    cell: float = 0.25

    def __post_init__(self) -> None:
        for name in ("ahead", "behind", "side", "cell"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"RasterGrid.{name} must be a finite number of metres >= 0, got {v!r}")
        if self.cell <= 0 or self.ahead + self.behind <= 0 or self.side <= 0:
            raise ValueError(f"RasterGrid: empty raster ({self})")

    @property
    def shape(self) -> tuple[int, int]:
        """(rows along x, columns along y)."""
        return round((self.ahead + self.behind) / self.cell), round(2 * self.side / self.cell)

    def raster(self, points: np.ndarray) -> np.ndarray:
        """(rows, cols) float32 occupancy: 1 where a body-frame point (N, 2) falls in the cell, else 0."""
        rows, cols = self.shape
        out = np.zeros((rows, cols), np.float32)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        i = np.floor((pts[:, 0] + self.behind) / self.cell).astype(np.int64)
        j = np.floor((self.side - pts[:, 1]) / self.cell).astype(np.int64)
        ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        out[i[ok], j[ok]] = 1.0
        return out

    def to_dict(self) -> dict[str, float]:
        """The grid's fields (for artifacts and checkpoints)."""
        return {"ahead": self.ahead, "behind": self.behind, "side": self.side, "cell": self.cell}


@dataclass(frozen=True)
class MemorySpec:
    """ViDEN-M's two inputs beyond the paper, as the training windows and the runner compute them alike.

    Attributes:
        raster: give the obstacle-memory raster (the scan points of the last ``memory_s`` seconds on ``grid``).
        memory_s: how long scan points are remembered (s; the operator's controller: 6 s).
        grid: the raster's extent and cell.
        min_height, max_height: the band above the floor that counts as an obstacle (``viden.scan.depth_scan``).
        search: give the search state (see :class:`SearchState`: the operator's goal rule).
        search_distance: how far ahead of the robot a search point is set (m; the operator's: 6 m).
        look_s, target_memory_s, stop_distance: the rest of the operator's rule (s, s, m; its 4 s, 10 s, 0.5 m):
            how long it looks around at a search point, how long it heads for a sighting, how near the target it
            stops.
    """

    raster: bool = True
    memory_s: float = 6.0
    grid: RasterGrid = RasterGrid()
    min_height: float = 0.05
    max_height: float = 1.5
    search: bool = True
    search_distance: float = 6.0
    look_s: float = 4.0
    target_memory_s: float = 10.0
    stop_distance: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.grid, Mapping):  # from a config, a checkpoint's or an artifact's plain config
            object.__setattr__(self, "grid", RasterGrid(**dict(self.grid)))
        if not (self.raster or self.search):
            raise ValueError("MemorySpec: neither raster nor search: use no memory spec instead")
        for name in ("memory_s", "search_distance", "look_s", "target_memory_s", "stop_distance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"MemorySpec.{name} must be a finite number >= 0, got {v!r}")
        if not self.min_height < self.max_height:
            raise ValueError(f"MemorySpec: min_height {self.min_height} must be below max_height {self.max_height}")

    def to_dict(self) -> dict:
        """The spec's fields (the grid as a dict): what artifacts and results record."""
        return {
            "raster": self.raster,
            "memory_s": self.memory_s,
            "grid": self.grid.to_dict(),
            "min_height": self.min_height,
            "max_height": self.max_height,
            "search": self.search,
            "search_distance": self.search_distance,
            "look_s": self.look_s,
            "target_memory_s": self.target_memory_s,
            "stop_distance": self.stop_distance,
        }

    def search_state(self) -> SearchState:
        """A fresh search state by this spec (the training windows and the runner each run one)."""
        return SearchState(self.search_distance, self.look_s, self.target_memory_s, self.stop_distance)


class SearchState:
    """The operator's goal rule while it walks to a target (one implementation: the operator's controller,
    ``viden.demos.reactive``, ViDEN-M's training windows and the deploy runner all run it):

    1. the target seen now: head for it;
    2. else the last sighting, carried by odometry, for ``target_memory_s`` seconds; once within
       ``stop_distance + 0.3`` m of that spot and a second or more after the sighting, look around;
    3. else a search point ``distance`` ahead, set when the search begins and kept in the odometry frame until
       within ``reach`` of it; there, look around (turn on the spot) for ``look_s`` seconds, then set the next
       point ahead.

    :meth:`goal` gives the goal and the mode ("target", "memory", "look", "search"); :meth:`update` gives
    ViDEN-M's search state: the search point in the body frame with flag 1 while searching, the robot's own place
    (0, 0) with flag 1 while it looks around, zeros and 0 while the target is seen or remembered. An odometry jump
    (:data:`JUMP_M`) forgets the sighting and the search; without odometry (pose None) a search point is set afresh
    every frame.

    Args:
        distance: how far ahead a search point is set (m).
        look_s: how long to look around at a search point or a remembered spot (s; 0: walk on to the next point).
        target_memory_s: how long a sighting is headed for (s).
        stop_distance: how near the target a walk ends (m; the remembered spot is given up 0.3 m beyond).
        reach: how near a search point counts as reached (m).
        kept: keep a search point until reached (the operator's way); False sets one every frame.
    """

    def __init__(
        self,
        distance: float,
        look_s: float = 4.0,
        target_memory_s: float = 10.0,
        stop_distance: float = 0.5,
        reach: float = 1.0,
        kept: bool = True,
    ):
        self.distance, self.look_s, self.target_memory_s = float(distance), float(look_s), float(target_memory_s)
        self.stop_distance, self.reach, self.kept = float(stop_distance), float(reach), bool(kept)
        self.reset()

    def reset(self) -> None:
        """Forgets the sighting, the search and the look."""
        self._target: tuple[float, np.ndarray] | None = None  # (stamp, (2,) odometry-frame position)
        self._search: np.ndarray | None = None  # the search point (odometry frame)
        self._look_until = -math.inf
        self._pose: np.ndarray | None = None
        self.mode = ""  # the last frame's mode (:meth:`update`)

    def forget(self, stamp: float) -> None:
        """Gives up the remembered sighting as on arriving at it: look around, then search."""
        if self._target is not None:
            self._target, self._look_until = None, float(stamp) + self.look_s

    def give_up(self, stamp: float) -> None:
        """Gives up the search point as on reaching it: look around, then set the next point ahead (a search
        point beyond a fence is never reached; the runner's ``monitor.search_progress_s``)."""
        if self.mode == "search":
            self._search, self._look_until, self.mode = None, float(stamp) + self.look_s, "look"

    def goal(
        self,
        stamp: float,
        pose: np.ndarray,
        target: np.ndarray | None,
        offset: Callable[[], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, str]:
        """This frame's goal in the body frame and the mode.

        Args:
            stamp: seconds; pose: (3,) odometry pose; target: (2,) the target seen now (body frame) or None.
            offset: gives the (2,) body-frame offset of a new search point, called only when one is set (default
                ``distance`` straight ahead).
        """
        if target is not None:
            self._target, self._search, self._look_until = (stamp, to_world(pose, np.asarray(target, float))), None, -1
            return np.asarray(target, dtype=np.float64), "target"
        if self._target is not None and stamp - self._target[0] <= self.target_memory_s:
            goal = to_body(pose, self._target[1])
            if float(np.hypot(*goal)) > self.stop_distance + 0.3 or stamp - self._target[0] < 1.0:
                return goal, "memory"  # (a detection missed for a moment near the target: hold on)
            self._look_until = stamp + self.look_s  # at the remembered place and nothing seen for 1 s: look around
        self._target = None
        if stamp < self._look_until:
            return np.zeros(2), "look"
        ahead = np.array([self.distance, 0.0])
        if self._search is None or not self.kept:
            self._search = to_world(pose, ahead if offset is None else np.asarray(offset(), dtype=np.float64))
        goal = to_body(pose, self._search)
        if float(np.hypot(*goal)) < self.reach:  # there: look around (for look_s), then search on ahead
            self._search = None
            if self.look_s > 0:
                self._look_until = stamp + self.look_s
                return np.zeros(2), "look"
            self._search = to_world(pose, ahead)
            goal = to_body(pose, self._search)
        return goal, "search"

    def update(
        self,
        stamp: float,
        pose: np.ndarray | None,
        target: np.ndarray | None,
        forget: bool = False,
        give_up: bool = False,
    ) -> tuple[np.ndarray, float]:
        """ViDEN-M's search state at this frame: ((2,) float32 body-frame point, flag 1.0 / 0.0); ``mode`` is then
        this frame's (:meth:`goal`).

        Args:
            stamp: seconds; pose: (3,) odometry pose, None = motion unknown; target: the detection now or None.
            forget: the runner gave up the remembered sighting this frame (:meth:`forget`).
            give_up: the runner gave up the search point this frame (:meth:`give_up`).
        """
        pose_now = np.zeros(3) if pose is None else np.asarray(pose, dtype=np.float64)
        if self._pose is not None and _jumped(self._pose, pose_now, JUMP_M, JUMP_RAD):
            self.reset()
        self._pose = None if pose is None else pose_now
        if pose is None:
            self._search = None
        if forget:
            self.forget(stamp)
        if give_up:
            self.give_up(stamp)
        goal, mode = self.goal(float(stamp), pose_now, target)
        self.mode = mode
        if mode in ("target", "memory"):
            return np.zeros(2, np.float32), 0.0
        return goal.astype(np.float32), 1.0


def search_states(
    stamp: np.ndarray, pose: np.ndarray, target: np.ndarray, seen: np.ndarray, state: SearchState
) -> tuple[np.ndarray, np.ndarray]:
    """``state`` (fresh) run over a recording: ((T, 2) float32 body-frame points, (T,) float32 flags).

    Args:
        stamp: (T,) seconds; pose: (T, 3) odometry; target: (T, 2) body-frame detections, used where ``seen`` (T,).
    """
    out = [state.update(float(t), p, x if v else None) for t, p, x, v in zip(stamp, pose, target, seen, strict=True)]
    return np.stack([p for p, _ in out]).reshape(-1, 2), np.array([f for _, f in out], np.float32)
