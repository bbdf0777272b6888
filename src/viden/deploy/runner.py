"""PolicyRunner: camera frames + detections in, executable trajectories (or explicit stops) out.

Per frame the runner preprocesses the depth exactly as the training data was (``viden.data.depth``:
resize ignoring invalid pixels, ``depth / max_depth`` clipped to [0, 1]), locates a detection box in
the depth when no target is given (``viden.demos.target.target_from_box``), encodes the new frame once
and buffers its features, picks the context frames at the trained spacing, updates the memory of the
last detection, sets the intermediate goal (:mod:`viden.deploy.context`), runs the 5-step DDIM planner
and denormalises with the robot's beta; the trajectory is then held to the robot's limits (step length,
yaw rate, no sideways steps for a non-holonomic robot). Everything that is unsafe ends in ``stop=True``
with a reason.

Beyond the paper (:mod:`viden.deploy.selection`, off by default): ``settings.candidates = K > 1`` samples K
plans in one batch and keeps the one that clears the depth's obstacle points and gets nearest the goal;
``settings.monitor`` stops or slows the executed trajectory when depth points enter zones around the footprint.

Backends: eager PyTorch (``from_policy`` / ``from_checkpoint``) or an exported artifact
(``from_artifact``: ONNX Runtime or OpenVINO, needing neither torch nor the training code, or TorchScript).
A policy without ViDEN's split API (the regression baselines) runs eagerly through its plain ``predict``
(``viden.deploy.torch_backends.ObservationBackend``): the context, memory and goal are the same, but
instead of cached tokens the planner gets the observation dict of :mod:`viden.keys` assembled from the
buffered frames.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from viden import keys
from viden.data.depth import normalize_depth, resize_depth
from viden.demos.target import target_from_box
from viden.deploy.backends import MEMORY_INPUTS, OBSERVATION_INPUTS, Backend, memory_input_names
from viden.deploy.context import ContextBuffer, DetectionMemory, Frame, MemoryInputs, deploy_goal
from viden.deploy.safety import check_inputs, check_outputs, check_stamp, clip_steps
from viden.deploy.selection import monitor, obstacle_points, open_bearing, select, turn_in_place
from viden.deploy.settings import RunnerSettings
from viden.scan import depth_scan, free_view, without_target
from viden.scanmemory import ScanMemory

log = logging.getLogger(__name__)


@dataclass
class RunnerOutput:
    """One step's result.

    Attributes:
        waypoints: (execute, 3) float32 (x, y, yaw) metres in the body frame, to be executed; zeros on stop.
        full: (h, 3) float32 the whole predicted trajectory; zeros on stop.
        stop: True = do not move (see ``reason``).
        reason: "ok" or why the runner stopped.
        latency_ms: time spent in ``step``.
        action: (h, 4) normalised network output (None on stop before planning).
        goal: (2,) intermediate goal given to the network; goal_mask: 1.0 = hidden.
        target: (2,) the target used this step (None = not seen).
        candidates: (K, h, 3) every candidate's trajectory (within the limits) when K > 1, else None.
        chosen: the index of the executed candidate (0 with K = 1; None on a stop).
        rejected: (K,) bool, candidates refused by the clearance check (None with K = 1).
        speed: the collision monitor's speed factor (1.0 = not slowed, 0.0 = stopped by it).
        points: (N, 2) the body-frame obstacle points that selection and the monitor used (None when unused):
            the current scan and, with ``settings.memory_s`` > 0, the remembered ones.
        escape: the runner was blocked and turns in place toward open space instead of stopping
            (``settings.monitor.escape_s``); ``reason`` says why it was blocked.
        forgot: the remembered detection was forgotten this frame: the robot made no progress toward it
            (``settings.monitor.progress_s``); the goal is masked from this frame on, until the person is seen.
    """

    waypoints: np.ndarray
    full: np.ndarray
    stop: bool
    reason: str
    latency_ms: float
    action: np.ndarray | None = None
    goal: np.ndarray = field(default_factory=lambda: np.zeros(2, np.float32))
    goal_mask: float = 1.0
    target: np.ndarray | None = None
    candidates: np.ndarray | None = None
    chosen: int | None = None
    rejected: np.ndarray | None = None
    speed: float = 1.0
    points: np.ndarray | None = None
    escape: bool = False
    forgot: bool = False


class PolicyRunner:
    """Runs a policy frame by frame with cached encoder features.

    Args:
        backend: eager, TorchScript, ONNX or OpenVINO (see :mod:`viden.deploy.backends`); one whose
            ``planner_inputs`` are :data:`~viden.deploy.backends.OBSERVATION_INPUTS` plans from the
            assembled observation (nothing to cache).
        settings: deployment settings (robot beta, context, goal lambda, camera ...).
        cache_features: encode each frame once when it arrives (True) or re-encode all C + 1 context
            frames every step (False: the naive baseline; same outputs). Unused by an observation backend.
        seed: of the initial DDIM noise when ``step`` gets none.
        clock: "now" for the staleness check when ``step`` gets no ``now`` (e.g. ``time.time`` on a robot
            whose stamps use that clock); None = no staleness check unless ``now`` is given.
        warmup: run the backend twice on blank inputs now, so that the first real step is not slowed
            by one-off graph optimisation (TorchScript's profiling runs, ORT's first allocations).
    """

    def __init__(
        self,
        backend: Backend,
        settings: RunnerSettings,
        cache_features: bool = True,
        seed: int = 0,
        clock=None,
        warmup: bool = True,
    ):
        self.backend, self.settings = backend, settings
        self.observes = tuple(backend.planner_inputs) == OBSERVATION_INPUTS  # plans from raw observations
        if not self.observes:
            graph = tuple(n for n in backend.planner_inputs if n in MEMORY_INPUTS)
            given = memory_input_names(settings.memory_inputs)
            if graph != given:
                raise ValueError(
                    f"PolicyRunner: the {backend.name} planner takes the memory inputs {list(graph)}, the settings' "
                    f"memory_inputs give {list(given)} ({settings.memory_inputs}): an artifact's runner.yaml must "
                    "record the memory_inputs its policy was trained with (export it again from its checkpoint)"
                )
        held = memory_input_names(settings.memory_inputs)
        missing = [name for name in settings.hide_inputs if name not in held]
        if missing:
            raise ValueError(
                f"PolicyRunner: hide_inputs={list(settings.hide_inputs)}, but the policy has no {missing} input "
                f"(its memory inputs: {list(held) or 'none, the paper inputs'})"
            )
        self.cache_features = cache_features and not self.observes
        self.seed, self.clock = seed, clock
        self.buffer = ContextBuffer(settings.context_offsets(), tolerance=0.5 * settings.frame_dt)
        self.memory = DetectionMemory(settings.memory_max_age, settings.target_gate_m)
        self.scans = ScanMemory(settings.memory_s, hold_m=settings.memory_hold_m)  # selection's and the monitor's
        spec = settings.memory_inputs
        self.obstacles = ScanMemory(spec.memory_s) if spec is not None and spec.raster else None
        self.search = spec.search_state() if spec is not None and spec.search else None
        self.reset()
        if warmup:
            self.warmup()

    # ---- construction ----

    @classmethod
    def from_policy(cls, policy, settings: RunnerSettings, **kwargs) -> PolicyRunner:
        """An eager-PyTorch runner of a policy ``nn.Module``.

        ViDEN (``encode_frames`` / ``condition`` / ``sample``) gets the caching :class:`TorchBackend`; any other
        policy (``predict`` + ``normalizer``: the regression baselines) the :class:`ObservationBackend`.
        """
        from viden.deploy.torch_backends import ObservationBackend, TorchBackend

        if hasattr(policy, "encode_frames"):
            backend = TorchBackend.from_policy(policy, settings.num_steps)
        else:
            backend = ObservationBackend(policy, settings.num_steps)
        return cls(backend, settings, **kwargs)

    @classmethod
    def from_checkpoint(cls, ckpt: str | Path, robot, ema: bool = True, settings: dict | None = None, **kwargs):
        """An eager runner of a checkpoint (``viden.models.io.load_policy``) for ``robot`` (a ``RobotSpec``).

        Args:
            ckpt: checkpoint path.
            robot: the robot it drives (its max speed sets beta).
            ema: use the EMA weights when present.
            settings: overrides of :class:`RunnerSettings` fields.
            **kwargs: of the constructor (``cache_features``, ``seed``, ``clock``).
        """
        from viden.deploy.settings import settings_from_config
        from viden.models.io import load_policy

        policy, config = load_policy(ckpt, ema=ema)
        return cls.from_policy(policy, settings_from_config(config, policy.config, robot, **(settings or {})), **kwargs)

    @classmethod
    def from_artifact(
        cls,
        folder: str | Path,
        backend: str = "onnx",
        threads: int = 2,
        spin: bool = True,
        settings: dict | None = None,
        cpus: tuple[int, ...] | None = None,
        precision: str = "fp32",
        **kwargs,
    ) -> PolicyRunner:
        """A runner of an exported artifact folder (``runner.yaml`` + graphs).

        Args:
            folder: the artifact.
            backend: "onnx" (numpy + onnxruntime only), "openvino" (numpy + openvino only; the ONNX graphs
                converted to OpenVINO IR and cached in the folder) or "torchscript".
            threads: CPU threads of the backend.
            spin: ORT worker threads busy-wait for work during a run (see ``ort_session``).
            settings: overrides of the saved :class:`RunnerSettings` fields.
            cpus: ONNX only: CPUs to pin the stepping thread and ORT's workers to (one per thread).
            precision: OpenVINO only: "fp32" or "bf16" (see ``viden.deploy.openvino_backend``).
            **kwargs: of the constructor (``cache_features``, ``seed``, ``clock``).
        """
        from viden.deploy.artifact import load_artifact

        be, s = load_artifact(folder, backend, threads, spin, settings, cpus, precision)
        return cls(be, s, **kwargs)

    def reset(self) -> None:
        """Forgets the context, the memory, the kept scans, the chosen side and the noise generator's state."""
        self.buffer.reset()
        self.memory.reset()
        self.scans.reset()
        for part in (self.obstacles, self.search):
            if part is not None:
                part.reset()
        self._side = 0
        self._blocked_since: float | None = None  # the stamp at which every way on became blocked
        self._progress: tuple[float, np.ndarray] | None = None  # (stamp, odometry xy) the progress check counts from
        self._search_progress: tuple[float, np.ndarray] | None = None  # the same, for a ViDEN-M's search point
        self.rng = np.random.default_rng(self.seed)
        self._stopping = None  # the reason of the stop in progress (logged once, not every frame)

    def warmup(self, runs: int = 2) -> None:
        """Runs the backend on blank inputs (the runner's state is untouched)."""
        s = self.settings
        frame = Frame(0.0, np.zeros((1, *s.image_size), np.float32), np.zeros(2, np.float32), False)
        self._encode(frame)
        no_memory = MemoryInputs(None, np.zeros(2, np.float32), 0.0, 0.0)
        noise = np.zeros((s.candidates, s.horizon, 4), np.float32)
        for _ in range(runs):
            inputs = self._inputs(frame, [frame] * (s.context + 1), no_memory, np.zeros(2, np.float32), 1.0, noise)
            self.backend.plan({**inputs, **self._memory_inputs(None, None, 0.0, None, dry=True)})

    def _encode(self, frame: Frame) -> None:
        """Caches the frame's token and depth-CNN features when this runner caches them."""
        if self.cache_features:
            seen = np.array([float(frame.seen)], np.float32)
            tok, feat = self.backend.encode(frame.depth[None], frame.target[None], seen)
            frame.tokens, frame.features = tok[0], feat[0]

    def _memory_inputs(
        self,
        metres: np.ndarray | None,
        odom: np.ndarray | None,
        stamp: float,
        target: np.ndarray | None,
        forgot: bool = False,
        dry: bool = False,
    ) -> dict[str, np.ndarray]:
        """ViDEN-M's inputs of this frame (:data:`~viden.deploy.backends.MEMORY_INPUTS`; {} for the paper's inputs):
        the obstacle raster of the scan points of the last ``memory_s`` seconds (the depth at the policy's image
        size, ``viden.scan.depth_scan``, carried by odometry) and the search state (the operator's goal rule run on
        the detections, ``target``: the one of this frame or None, and odometry), computed as the training windows
        compute them (``viden.data.dataset.WindowDataset``). ``forgot``: the progress check gave up the remembered
        detection this frame, and the search state gives it up too. ``dry``: zeros, the state untouched (warm-up).
        """
        spec, out, s = self.settings.memory_inputs, {}, self.settings
        if spec is None:
            return out
        if self.obstacles is not None:
            if dry:
                out["scan_raster"] = np.zeros((1, 1, *spec.grid.shape), np.float32)
            else:
                pts = depth_scan(metres, s.camera, s.camera_height, s.camera_pitch, spec.min_height, spec.max_height)
                kept = self.obstacles.add(stamp, pts.astype(np.float32), odom)
                if "scan_raster" in s.hide_inputs:  # the closed-loop ablation: kept, but not shown to the policy
                    out["scan_raster"] = np.zeros((1, 1, *spec.grid.shape), np.float32)
                else:
                    out["scan_raster"] = spec.grid.raster(kept)[None, None]
        if self.search is not None:
            gave_up = not dry and self._no_search_progress(stamp, odom)
            if gave_up:
                log.debug("runner: no progress toward the search point in %g s: given up", s.monitor.search_progress_s)
            point, flag = (
                (np.zeros(2, np.float32), 0.0) if dry else self.search.update(stamp, odom, target, forgot, gave_up)
            )
            if "search" in s.hide_inputs:
                point, flag = np.zeros(2, np.float32), 0.0
            out["search"], out["search_valid"] = point[None], np.array([flag], np.float32)
        return out

    def _inputs(
        self, frame: Frame, ctx: list[Frame], mem: MemoryInputs, goal: np.ndarray, goal_mask: float, noise: np.ndarray
    ) -> dict[str, np.ndarray]:
        """The planner's inputs (the observation once, the K = ``settings.candidates`` noise samples) from one step's
        parts.

        Args:
            frame: the current frame; ctx: the C + 1 context frames, oldest first (the current one last).
            mem: the memory inputs; goal (2,), goal_mask: the intermediate goal; noise: (K, h, 4).

        Returns:
            :data:`~viden.deploy.backends.PLANNER_INPUTS` (cached or re-encoded frame tokens, the memory frame's
            depth-CNN features, zeroed without a memory; batch 1 but the noise) or, for an observation backend,
            :data:`~viden.deploy.backends.OBSERVATION_INPUTS` (the buffered frames' preprocessed depth and
            targets, the memory frame's depth, zeroed without a memory; repeated to batch K).
        """
        common = {
            "goal": goal[None],
            "goal_mask": np.array([goal_mask], np.float32),
            "memory_target": mem.target[None],
            "memory_age": np.array([mem.age], np.float32),
            "memory_valid": np.array([mem.valid], np.float32),
            "beta": np.array([self.settings.beta], np.float32),
        }
        if self.observes:
            mem_depth = mem.frame.depth if mem.frame is not None else np.zeros_like(frame.depth)  # (1, H, W)
            inputs = {
                keys.DEPTH: np.stack([f.depth for f in ctx])[None],  # (1, C+1, 1, H, W)
                keys.TARGET: np.stack([f.target for f in ctx])[None],  # (1, C+1, 2)
                keys.TARGET_SEEN: np.array([[float(f.seen) for f in ctx]], np.float32),  # (1, C+1)
                keys.MEMORY_DEPTH: mem_depth[None],  # (1, 1, H, W)
                **common,
            }
            return self._batch(inputs, noise)
        if self.cache_features:
            tokens = np.stack([f.tokens for f in ctx])  # (C+1, D)
            mem_features = (mem.frame or frame).features  # (D,)
        else:  # the naive baseline: every context frame and the memory frame through the encoder again
            again = [*ctx, mem.frame] if mem.frame is not None else ctx
            tok, feat = self.backend.encode(
                np.stack([f.depth for f in again]),
                np.stack([f.target for f in again]),
                np.array([float(f.seen) for f in again], np.float32),
            )
            tokens, mem_features = tok[: len(ctx)], feat[-1]
        if mem.frame is None:
            mem_features = np.zeros_like(mem_features)
        # the observation once: the planner conditions on it once and broadcasts it to the K noise samples
        return {"frame_tokens": tokens[None], "memory_features": mem_features[None], **common, "noise": noise}

    @staticmethod
    def _batch(inputs: dict[str, np.ndarray], noise: np.ndarray) -> dict[str, np.ndarray]:
        """Batch-1 observation inputs repeated for the K noise samples of ``noise`` (K, h, 4) (no copy with K = 1):
        a plain policy's ``predict`` takes one observation per sample."""
        k = noise.shape[0]
        out = {name: v if k == 1 else np.repeat(v, k, axis=0) for name, v in inputs.items()}
        out["noise"] = noise
        return out

    # ---- one frame ----

    def locate(self, box: np.ndarray, depth: np.ndarray, rgb_size: tuple[int, int] | None = None) -> np.ndarray | None:
        """The (2,) body-frame target of a detection box in a depth image (metres, any resolution), or None.

        ``viden.demos.target.target_from_box`` with the runner's camera scaled to the depth image: what
        labelled the demonstrations' targets.
        """
        camera = self.settings.camera.scaled(depth.shape[1], depth.shape[0])
        est = target_from_box(box, depth, camera, rgb_size=rgb_size)
        return None if est is None else est.position

    def preprocess(self, depth_m: np.ndarray) -> np.ndarray:
        """(H', W') metres at any resolution -> (1, H, W) float32 network input, as in training."""
        s = self.settings
        return normalize_depth(resize_depth(depth_m, s.image_size), s.max_depth)[None]

    def _stop(self, reason: str, start: float, target=None) -> RunnerOutput:
        s = self.settings
        kind = reason.split(":")[0]  # "timeout: step took 12.3 ms ..." -> "timeout"
        (log.debug if kind == self._stopping else log.warning)("runner stop: %s", reason)
        self._stopping = kind
        return RunnerOutput(
            waypoints=np.zeros((s.execute, 3), np.float32),
            full=np.zeros((s.horizon, 3), np.float32),
            stop=True,
            reason=reason,
            latency_ms=(time.perf_counter() - start) * 1e3,
            target=target,
        )

    def _blocked(
        self,
        reason: str,
        stamp: float,
        points: np.ndarray,
        goal: np.ndarray,
        goal_mask: float,
        start: float,
        target,
        forgot: bool,
    ) -> RunnerOutput:
        """Every way on is blocked (``reason``): the way out of a stop while ``monitor.escape_s`` lasts (a turn in
        place toward :func:`~viden.deploy.selection.open_bearing`), then the stop. The output reports this step's
        goal and ``forgot`` as an unblocked one does."""
        s, m = self.settings, self.settings.monitor
        if self._blocked_since is None:
            self._blocked_since = stamp
        if not (m.enabled and stamp - self._blocked_since < m.escape_s):
            if m.enabled and m.escape_s > 0:
                reason += f" (still blocked after turning toward open space for {m.escape_s:g} s)"
            out = self._stop(reason, start, target)
            out.goal, out.goal_mask, out.forgot = goal, goal_mask, forgot
            return out
        held = goal if goal_mask < 0.5 else None
        bearing, free = open_bearing(points, s.radius + s.selection.margin, held, m.escape_reach)
        full = clip_steps(turn_in_place(bearing, s.horizon, s.max_ang * s.frame_dt), s.beta, None, s.holonomic)
        log.debug("runner blocked (%s): turning %+.0f deg", reason, math.degrees(bearing))
        return RunnerOutput(
            waypoints=full[: s.execute],
            full=full,
            stop=False,
            reason=f"escape: {reason}; turning {math.degrees(bearing):+.0f} deg toward {free:.1f} m of open space",
            latency_ms=(time.perf_counter() - start) * 1e3,
            target=target,
            speed=0.0,
            escape=True,
            goal=goal,
            goal_mask=goal_mask,
            forgot=forgot,
        )

    def step(
        self,
        depth: np.ndarray,
        stamp: float,
        target: np.ndarray | None = None,
        box: np.ndarray | None = None,
        odom: np.ndarray | None = None,
        noise: np.ndarray | None = None,
        now: float | None = None,
        rgb_size: tuple[int, int] | None = None,
    ) -> RunnerOutput:
        """Plans from one camera frame.

        Args:
            depth: (H', W') float depth in metres (0 = invalid; NaN / inf stop), any resolution.
            stamp: the frame's time (s).
            target: (2,) body-frame target detected in this frame, or None.
            box: (4,) detection box (u_min, v_min, u_max, v_max) in the depth image (or the RGB image
                of size ``rgb_size``), used when ``target`` is None.
            odom: (3,) odometry pose (x, y, yaw) at this frame, or None (memory then assumes no motion).
            noise: (h, 4) initial DDIM sample; default drawn from the runner's seeded generator.
            now: current time for the staleness check (default ``clock()`` when a clock was given).
            rgb_size: (W, H) of the image ``box`` refers to, when not the depth image.

        Returns:
            A :class:`RunnerOutput`: ``stop=True`` with a reason for stale, future or non-monotonic stamps
            (one far behind the previous frame also resets the context and memory), malformed or non-finite
            inputs (any type: the step never raises on them), non-finite outputs and steps slower than
            ``timeout_ms``; else a trajectory within the robot's limits (``safety.clip_steps``: step length
            beta, yaw rate ``max_ang``, no sideways steps for a non-holonomic robot). A ``now`` (or a ``clock``
            value) that is not a finite number stops too. It never raises: an error of its own or of the backend
            is logged and ends in a stop ("error: ...").
        """
        start = time.perf_counter()
        try:
            return self._step(start, depth, stamp, target, box, odom, noise, now, rgb_size)
        except Exception as e:  # a bug or a backend failure: stop rather than leave the robot on its last plan
            log.exception("runner step failed")
            return self._stop(f"error: {type(e).__name__}: {e}", start)

    def _step(
        self,
        start: float,
        depth: np.ndarray,
        stamp: float,
        target: np.ndarray | None,
        box: np.ndarray | None,
        odom: np.ndarray | None,
        noise: np.ndarray | None,
        now: float | None,
        rgb_size: tuple[int, int] | None,
    ) -> RunnerOutput:
        """:meth:`step`'s body (``start``: when the step began, ``time.perf_counter()``)."""
        s = self.settings
        if now is None and self.clock is not None:
            try:
                now = self.clock()
            except Exception as e:  # a clock that fails gives no "now": the frame's age is unknown
                return self._stop(f"clock failed ({type(e).__name__}: {e}): the frame's age is unknown", start)
            if now is None:
                return self._stop("clock gave None: the frame's age is unknown", start)
        last = self.buffer.last_stamp
        reason = check_stamp(stamp, last, now, s.max_frame_age)
        if reason and last is not None and _behind(last, stamp) > s.max_frame_age:
            # Far behind the previous frame: the clock jumped back, or that frame's stamp was bogus (far
            # future). Its context and memory are of no use; forgetting them lets the next frames through.
            self.buffer.reset()
            self.memory.reset()
            for part in (self.scans, self.obstacles, self.search):
                if part is not None:
                    part.reset()
            self._blocked_since = None  # a block's time is measured on the clock it began on
            self._progress = self._search_progress = None
            reason += "; the clock jumped back: context and memory reset"
        reason = reason or check_inputs(depth, target, box, odom, rgb_size)
        if reason:
            return self._stop(reason, start)
        stamp = float(stamp)
        depth = np.asarray(depth, dtype=np.float32)
        target, box, odom = (
            None if a is None else np.asarray(a, dtype=np.float64).reshape(-1) for a in (target, box, odom)
        )
        rgb_size = None if rgb_size is None else (int(rgb_size[0]), int(rgb_size[1]))
        if target is None and box is not None:
            target = self.locate(box, depth, rgb_size)
        if target is not None and self.memory.occluded(target, stamp, odom):
            log.debug("runner: a sighting %.2f m away taken for an occluder in front of the person", np.hypot(*target))
            target = None
        metres = resize_depth(depth, s.image_size)  # (H, W) at the policy's image size
        x = normalize_depth(metres, s.max_depth)[None]  # (1, H, W), as self.preprocess(depth)
        seen = target is not None
        tgt = np.zeros(2, np.float32) if target is None else target.astype(np.float32)
        frame = Frame(stamp, x, tgt, seen)
        self._encode(frame)
        self.buffer.add(frame)
        if seen:
            self.memory.update(frame, odom)
        ctx = self.buffer.select(stamp)
        mem = self.memory.query(stamp, odom)
        near = float(np.hypot(*mem.target)) <= s.monitor.progress_near
        forgot = self._no_progress(stamp, odom, not seen and mem.valid > 0.5 and near)
        if forgot:
            log.debug("runner: no progress toward the remembered target in %g s: forgotten", s.monitor.progress_s)
            self.memory.reset()
            mem = self.memory.query(stamp, odom)
        goal, goal_mask = deploy_goal(None if target is None else tgt, mem, s.goal_lambda)
        k = s.candidates
        shape = (s.horizon, 4) if k == 1 else (k, s.horizon, 4)
        if noise is None:
            noise = self.rng.standard_normal(shape).astype(np.float32)
        try:
            noise = np.asarray(noise, np.float32)
        except (TypeError, ValueError):
            return self._stop(f"noise must be a finite {shape} array, got {type(noise).__name__}", start, target)
        if noise.shape != shape or not np.isfinite(noise).all():
            return self._stop(f"noise must be finite with shape {shape}, got {noise.shape}", start, target)
        inputs = self._inputs(frame, ctx, mem, goal, goal_mask, noise.reshape(k, *shape[-2:]))
        inputs.update(self._memory_inputs(metres, odom, stamp, tgt if seen else None, forgot))
        actions, plans = self.backend.plan(inputs)
        reason = check_outputs(actions, plans)
        if reason:
            return self._stop(reason, start, target)
        fulls = np.stack([clip_steps(p, s.beta, s.max_ang * s.frame_dt, s.holonomic) for p in plans])
        chosen, rejected, points, speed = 0, None, None, 1.0
        if k > 1 or s.monitor.enabled:
            # The person's body is not an obstacle where the person is seen now. Where the person was seen last is
            # no place to drop points from when a memory keeps them: a person who walked behind a wall leaves its
            # end there, not a body (the paper's runner, without memory, drops them there too).
            near = tgt if seen else (mem.target if mem.valid and s.memory_s == 0 else None)
            depth_m = x[0] * s.max_depth
            scan = obstacle_points(depth_m, s.camera, s.camera_height, s.camera_pitch, s.selection, near)
            view = None
            if s.memory_s > 0 and s.memory_clear_m > 0:  # inside the view the current frame decides
                sel = s.selection
                view = free_view(depth_m, s.camera, s.camera_height, s.camera_pitch, sel.min_height, sel.max_height)
            points = self.scans.add(stamp, scan, odom, view, s.memory_clear_m)
            points = without_target(points, near, s.selection.target_clearance)
        if k > 1:
            choice = select(
                fulls[:, : s.execute, :2], points, goal if goal_mask < 0.5 else None, s.radius, s.selection, self._side
            )
            rejected = choice.rejected
            if choice.index is None:
                out = self._blocked(
                    f"selection: all {k} candidates pass within {s.radius + s.selection.margin:.2f} m of an obstacle "
                    f"(best clearance {float(choice.clearance.max()):.2f} m)",
                    stamp,
                    points,
                    goal,
                    goal_mask,
                    start,
                    target,
                    forgot,
                )
                out.candidates, out.rejected, out.points = fulls, rejected, points
                return out
            chosen, self._side = choice.index, choice.side
        full = fulls[chosen]
        if s.monitor.enabled:
            full, why, speed = monitor(full, points, s.radius, s.monitor)
            if why:
                out = self._blocked(why, stamp, points, goal, goal_mask, start, target, forgot)
                out.candidates, out.rejected, out.speed, out.points = (fulls if k > 1 else None), rejected, 0.0, points
                return out
        action = actions[chosen]
        latency = (time.perf_counter() - start) * 1e3
        if latency > s.timeout_ms:
            return self._stop(f"timeout: step took {latency:.1f} ms (limit {s.timeout_ms:.1f} ms)", start, target)
        if self._stopping is not None:
            log.info("runner resumes after stops (%s)", self._stopping)
            self._stopping = None
        self._blocked_since = None
        return RunnerOutput(
            waypoints=full[: s.execute],
            full=full,
            stop=False,
            reason="ok",
            latency_ms=latency,
            action=action,
            goal=goal,
            goal_mask=goal_mask,
            target=None if target is None else tgt,
            candidates=fulls if k > 1 else None,
            chosen=chosen,
            rejected=rejected,
            speed=speed,
            points=points,
            forgot=forgot,
        )

    def _no_progress(self, stamp: float, odom: np.ndarray | None, remembered: bool) -> bool:
        """The progress check (``settings.monitor.progress_s``): True when the robot, steering for a nearby
        remembered detection (``remembered``) all the while, has stayed within ``progress_m`` of where it stood
        ``progress_s`` seconds ago. The check counts from a new spot whenever the robot gets that far from the
        last one (nav2's ``SimpleProgressChecker``), and starts over without a remembered goal or odometry."""
        m = self.settings.monitor
        on = m.enabled and m.progress_s > 0 and remembered and odom is not None
        self._progress, stalled = _stalled(self._progress, on, stamp, odom, m.progress_m, m.progress_s)
        return stalled

    def _no_search_progress(self, stamp: float, odom: np.ndarray | None) -> bool:
        """The progress check on a ViDEN-M's search point (``settings.monitor.search_progress_s``): True when the
        search state searched the previous frame and the robot has stayed within ``progress_m`` of where it stood
        ``search_progress_s`` seconds ago (counted as :meth:`_no_progress` counts)."""
        m = self.settings.monitor
        on = m.enabled and m.search_progress_s > 0 and self.search.mode == "search" and odom is not None
        self._search_progress, stalled = _stalled(
            self._search_progress, on, stamp, odom, m.progress_m, m.search_progress_s
        )
        return stalled


def _stalled(since, on: bool, stamp: float, odom, metres: float, seconds: float) -> tuple:
    """One frame of a progress check: (the (stamp, xy) it now counts from or None, whether the robot stayed within
    ``metres`` of that spot for ``seconds``). Off (``on`` False) it starts over; a stall starts it over too."""
    if not on:
        return None, False
    xy = np.asarray(odom[:2], np.float64)
    if since is None or math.hypot(*(xy - since[1])) > metres:
        return (stamp, xy), False
    if stamp - since[0] < seconds:
        return since, False
    return None, True


def _behind(last: float, stamp) -> float:
    """Seconds ``stamp`` lies before ``last`` (0 when it is not a number)."""
    try:
        return last - float(stamp)
    except (TypeError, ValueError):
        return 0.0
