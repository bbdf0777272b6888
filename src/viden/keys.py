"""Names of the tensors in a batch (``dict[str, Tensor]``), defined once for every part of viden.

Shapes use B = batch, C = context frames (the current frame is the last of ``C + 1``), h = horizon,
H, W = depth image size. Positions are metres in the body frame of the frame they belong to
(REP-103: x forward, y left); the goal and the label waypoints are in the body frame at time t.
"""

DEPTH = "depth"  # (B, C+1, 1, H, W) float32 depth / max_depth in [0, 1]; 0 = invalid; oldest first
TARGET = "target"  # (B, C+1, 2) float32 target position in each frame's body frame; 0 where unseen
TARGET_SEEN = "target_seen"  # (B, C+1) float32 1 = target detected in that frame (after dropout)
GOAL = "goal"  # (B, 2) float32 intermediate goal (geometry.place_goal), body frame at t
GOAL_MASK = "goal_mask"  # (B,) float32 1 = goal hidden (paper's m = 1), 0 = goal used
MEMORY_DEPTH = "memory_depth"  # (B, 1, H, W) float32 depth of the last frame where the target was seen
MEMORY_TARGET = "memory_target"  # (B, 2) float32 target of that frame, in the body frame at t
MEMORY_AGE = "memory_age"  # (B,) float32 seconds since that frame
MEMORY_VALID = "memory_valid"  # (B,) float32 1 = a memory exists, 0 = "no memory" (inputs are zeros)
SCAN_RASTER = "scan_raster"  # (B, 1, R, Cr) float32 obstacle memory (viden.scanmemory.RasterGrid): 1 = a point
SEARCH = "search"  # (B, 2) float32 the search point (viden.scanmemory.SearchState), body frame at t; 0 if none
SEARCH_VALID = "search_valid"  # (B,) float32 1 = searching (no detection remembered), 0 = no search point
WAYPOINTS = "waypoints"  # (B, h, 3) float32 label poses t+1..t+h (x, y, yaw) in the body frame at t
WAYPOINTS_MASK = "waypoints_mask"  # (B, h) float32 1 = real label, 0 = padded past the demo's end
ACTION = "action"  # (B, h, 4) float32 normalised trajectory (dx, dy, cos, sin); see data.normalize

OBSERVATION_KEYS = (
    DEPTH,
    TARGET,
    TARGET_SEEN,
    GOAL,
    GOAL_MASK,
    MEMORY_DEPTH,
    MEMORY_TARGET,
    MEMORY_AGE,
    MEMORY_VALID,
)

MEMORY_KEYS = (SCAN_RASTER, SEARCH, SEARCH_VALID)
"""ViDEN-M's inputs beyond the paper's (``viden.scanmemory.MemorySpec``): present only where a spec asks for them."""
