"""The intermediate goal g_{t*} (paper sections II-C and II-F), defined once for training and deployment.

Training, for the window at frame t of a demo with frames 0 .. T-1:

1. t* is drawn uniformly from [t + h, T - 1]; when t + h >= T - 1, t* = T - 1 (the last frame).
2. The source frame k is the frame with a detection, at or after t, nearest to t* (ties go to the
   later frame). If the target is seen at t*, k = t*.
3. g = the target's WORLD position at k (target at k in the body frame at k -> world via the pose at k),
   expressed in the body frame at t, then placed: ``geometry.place_goal(g, lambda)``, i.e. at distance
   min(lambda, |g|) along its direction.
4. No detection at or after t, or a task-agnostic ("explore") demo: the goal is masked
   (goal = (0, 0), goal_mask = 1).

Deployment: the only target known is the detection s_t, so g = ``geometry.place_goal(s_t, lambda)``.
For a static target the two are the same point (s_t and the target at t* are one world point); for
a moving target training anticipates where it goes. The dataset never applies goal masking with
probability p_m nor target dropout: the policy does that in ``compute_loss`` (model hyper-parameters).
"""

from __future__ import annotations

import numpy as np

from viden.data.track import DemoTrack
from viden.geometry import place_goal, to_body


def sample_goal_time(t: int, length: int, horizon: int, rng: np.random.Generator) -> int:
    """t*, uniform in [t + h, T - 1]; T - 1 when that range is empty."""
    last = length - 1
    lo = t + horizon
    return last if lo >= last else int(rng.integers(lo, last + 1))


def goal_source_frame(seen_idx: np.ndarray, t: int, t_star: int) -> int:
    """The detection frame used for the goal: at or after ``t``, nearest to ``t_star``; -1 if none.

    Args:
        seen_idx: (K,) sorted frames with a detection.
        t: current frame.
        t_star: sampled goal time.
    """
    pos = int(np.searchsorted(seen_idx, t_star))  # seen_idx[pos] >= t_star
    after = int(seen_idx[pos]) if pos < len(seen_idx) else -1
    before = int(seen_idx[pos - 1]) if pos > 0 and seen_idx[pos - 1] >= t else -1
    if after < 0:
        return before
    if before < 0:
        return after
    return after if after - t_star <= t_star - before else before


def intermediate_goal(track: DemoTrack, t: int, t_star: int, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """The training goal of the window at ``t`` for goal time ``t_star``.

    Returns:
        goal ``(2,)`` float32 in the body frame at t (placed within ``lam`` metres) and goal_mask
        ``()`` float32, 1 when no goal exists.
    """
    k = -1 if track.task == "explore" else goal_source_frame(track.seen_idx, t, t_star)
    if k < 0:
        return np.zeros(2, np.float32), np.float32(1.0)
    g = to_body(track.pose[t], track.target_world[k])
    return place_goal(g, lam).astype(np.float32), np.float32(0.0)
