"""Closed-loop trials: the policy (through the deploy runner) and the PD controller drive a robot in ``NavEnv``.

Per camera frame (10 Hz) the runner gets the depth, the person detector's box (or none; the detector that
labelled the demonstrations, ``viden.sim.detector``), the odometry and the frame's stamp; it locates the box
in the depth as on the robot and returns a trajectory; its executed waypoints are the env's action (the PD
controller tracks them at 30 Hz until the next frame re-plans). A runner stop commands a zero trajectory
(stand still) for that frame. The episode ends in success, collision or timeout (the scene's time limit).

A trial can write a rollout video (MP4 or GIF, by its file's suffix: each frame the depth with the plan drawn
over it beside the simulator's top-down view with the plan in it) and gather a trace for the rerun viewer
(``viden.evaluation.viewer``), which travels back with its result to the process that holds the recording.

``run_trials`` spreads trials over worker processes; each worker loads every policy once and reuses it.
All randomness of a trial (depth and detector noise, odometry drift, diffusion noise) comes from its
seed, so results do not depend on the number of workers. The diffusion noise is drawn anew for every plan
(``noise="fresh"``, as the runner does on the robot) or once per episode (``noise="episode"``). With K > 1
candidate plans the first one's noise is the K = 1 runner's: the trials of the two runners are paired.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from viden.deploy.runner import RunnerOutput
from viden.evaluation.policies import load_runner
from viden.evaluation.suites import Trial
from viden.evaluation.viewer import TraceRecorder, TrialTrace
from viden.sim.detector import DetectorParams
from viden.sim.env import NavEnv
from viden.sim.robots import RobotSpec

log = logging.getLogger(__name__)

NOISE_MODES = ("fresh", "episode")


@dataclass
class TrialResult:
    """The outcome of one trial (``row()`` is its per-trial JSON row; ``trajectory`` and ``trace`` stay out of it).

    Attributes:
        outcome: "success", "collision" or "timeout".
        collided_with: on collision, what was hit: "obstacle", "fence" (the arena's edge) or "human"; else None.
        time: seconds simulated; time_to_goal: the same on success, else None.
        path_length: metres driven. min_clearance: closest approach to an obstacle (m, centre to surface).
        final_distance: robot centre to the human's centre at the end (m).
        frames: camera frames run. stops: frames on which the runner stopped. escapes: frames on which it was
            blocked and turned in place toward open space instead (``runner.monitor.escape_s``). forgets: frames on
            which it forgot the remembered detection for want of progress toward it (``runner.monitor.progress_s``).
        trajectory: (frames + 1, 3) world poses.
        gif: file name of the rollout video, MP4 or GIF (in the ``gifs`` folder), or None.
        trace: what the rerun viewer shows of the trial, when it was asked for; else None.
    """

    model: int
    level: str
    scene: str
    run: int
    seed: int
    outcome: str
    collided_with: str | None
    time: float
    time_to_goal: float | None
    path_length: float
    min_clearance: float | None
    final_distance: float
    frames: int
    stops: int
    trajectory: np.ndarray
    escapes: int = 0
    forgets: int = 0
    gif: str | None = None
    trace: TrialTrace | None = None

    def row(self) -> dict[str, Any]:
        """The JSON row: every field but the trajectory and the trace, with success / collision / timeout flags."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("trajectory", "trace")}
        d.update(
            success=self.outcome == "success", collision=self.outcome == "collision", timeout=self.outcome == "timeout"
        )
        return d


def run_trial(
    policy,
    trial: Trial,
    robot: RobotSpec,
    video_path: str | Path | None = None,
    detector: DetectorParams | None = None,
    noise: str = "fresh",
    trace: TraceRecorder | None = None,
) -> TrialResult:
    """Runs one episode.

    Args:
        policy: a ``PolicyRunner`` (or anything with its ``settings`` / ``reset()`` / ``step()``).
        trial: scene, run and seed.
        robot: the embodiment driven by the PD controller.
        video_path: write a rollout video there (``.mp4`` or ``.gif``: ``viden.video.write_video``), or None.
        detector: the person detector's parameters (None = the defaults of ``conf/detector/sim.yaml``).
        noise: the DDIM start noise of each plan: "fresh" (a new draw every frame) or "episode" (one draw held
            for the whole episode, so that similar views give similar plans instead of hopping between modes).
        trace: gathers every frame for the rerun viewer (``TrialResult.trace``), or None.

    Returns:
        The trial's :class:`TrialResult`.
    """
    if noise not in NOISE_MODES:
        raise ValueError(f"noise must be one of {NOISE_MODES}, got {noise!r}")
    s = policy.settings
    env = NavEnv(trial.scene, robot, intrinsics=s.camera, frame_dt=1.0 / s.rate_hz, detector=detector)
    env_seed, noise_seed, extra_seed = np.random.SeedSequence(trial.seed).generate_state(3)
    obs, info = env.reset(seed=int(env_seed))
    noise_rng = np.random.default_rng(int(noise_seed))
    extra_rng = np.random.default_rng(int(extra_seed))
    policy.reset()
    if hasattr(policy, "attach"):  # a privileged reference policy (viden.evaluation.reference.PlannerPolicy)
        policy.attach(env)
    frames: list[np.ndarray] = []
    k = int(getattr(s, "candidates", 1))

    def draw() -> np.ndarray:
        """One start noise per candidate plan. The first candidate's comes from the stream a single-sample runner
        draws from, the others' from a second one: common random numbers, so that with K > 1 the first candidate
        is the plan the K = 1 runner would make from the same view."""
        first = noise_rng.standard_normal((s.horizon, 4)).astype(np.float32)
        if k == 1:
            return first
        return np.concatenate([first[None], extra_rng.standard_normal((k - 1, s.horizon, 4)).astype(np.float32)])

    held = draw() if noise == "episode" else None
    n, stops, escapes, forgets, done = 0, 0, 0, 0, False
    while not done:
        box = obs["box"] if obs["detected"] else None
        out = policy.step(
            obs["depth"],
            info["time"],
            box=box,
            odom=obs["odometry"],
            noise=held if noise == "episode" else draw(),
        )
        if video_path is not None:
            frames.append(_frame(env, obs["depth"], out, robot, s))
        if trace is not None:
            trace.add(info["time"], obs["depth"], box, out)
        stops += int(out.stop)
        escapes += int(getattr(out, "escape", False))
        forgets += int(getattr(out, "forgot", False))
        action = np.zeros((s.execute, 3)) if out.stop else np.asarray(out.waypoints, np.float64)
        obs, _, terminated, truncated, info = env.step(action)
        n += 1
        done = terminated or truncated
    outcome = "success" if info["success"] else ("collision" if info["collision"] else "timeout")
    video = None
    if video_path is not None:
        from viden.video import write_video

        video = str(write_video(video_path, frames, fps=s.rate_hz).name)
    return TrialResult(
        model=trial.model,
        level=trial.level,
        scene=trial.scene.name,
        run=trial.run,
        seed=trial.seed,
        outcome=outcome,
        collided_with=info["collided_with"],
        time=round(float(info["time"]), 4),
        time_to_goal=round(float(info["time"]), 4) if outcome == "success" else None,
        path_length=float(info["path_length"]),
        min_clearance=float(info["min_clearance"]) if np.isfinite(info["min_clearance"]) else None,
        final_distance=float(info["distance_to_target"]),
        frames=n,
        stops=stops,
        escapes=escapes,
        forgets=forgets,
        trajectory=np.array(env.trajectory),
        gif=video,
        trace=None if trace is None else trace.finish(),
    )


def _frame(env: NavEnv, depth: np.ndarray, out: RunnerOutput, robot: RobotSpec, settings) -> np.ndarray:
    """One video frame: the depth with the plan drawn over it (as replay draws it) beside the top-down view, where
    the executed waypoints are magenta, the path so far green."""
    from viden.deploy.draw import draw_frame
    from viden.geometry import to_world
    from viden.sim.render import topdown_image
    from viden.video import side_by_side

    view = draw_frame(
        depth, out, settings.camera, robot.camera_height, settings.max_depth, max(1, round(200 / len(depth)))
    )
    plan = None if out.stop else to_world(env.pose, np.asarray(out.waypoints, np.float64)[:, :2])
    top = topdown_image(
        env.world, [np.array(env.trajectory)], robot_pose=env.pose, radius=robot.radius, size=len(view), plan=plan
    )
    return side_by_side(view, top)


# ---- workers ------------------------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(
    checkpoints: list[str],
    artifacts: list,
    robot: RobotSpec,
    video_dir: str | None,
    detector: DetectorParams | None,
    threads: int,
    noise: str = "fresh",
    options: list | None = None,
    video: str = "mp4",
    trace: tuple[bool, bool] = (False, True),
    backend: str = "onnx",
    precision: str = "fp32",
) -> None:
    import torch

    torch.set_num_threads(threads)
    _WORKER.update(
        checkpoints=checkpoints,
        artifacts=artifacts,
        backend=backend,
        precision=precision,
        robot=robot,
        video_dir=video_dir,
        detector=detector,
        noise=noise,
        options=options or [None] * len(checkpoints),
        video=video,
        trace=trace,
        policies={},
    )


def _policy(model: int):
    policies = _WORKER["policies"]
    if model not in policies:  # loaded once per worker, on first use
        policies[model] = load_runner(
            _WORKER["checkpoints"][model],
            _WORKER["robot"],
            _WORKER["artifacts"][model],
            _WORKER["options"][model],
            _WORKER["backend"],
            _WORKER["precision"],
        )
    return policies[model]


def _run(trial: Trial) -> TrialResult:
    video = None
    if trial.record and _WORKER["video_dir"]:
        video = Path(_WORKER["video_dir"]) / f"m{trial.model}_{trial.scene.name}_run{trial.run}.{_WORKER['video']}"
    policy, (traced, depth) = _policy(trial.model), _WORKER["trace"]
    trace = TraceRecorder(policy.settings.camera, policy.settings.max_depth, depth) if traced else None
    return run_trial(policy, trial, _WORKER["robot"], video, _WORKER["detector"], _WORKER["noise"], trace)


def default_workers() -> int:
    """min(2, CPUs available to this process)."""
    return max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def run_trials(
    trials: list[Trial],
    checkpoints: list[str],
    robot: RobotSpec,
    workers: int = 1,
    video_dir: str | Path | None = None,
    artifacts: list[str | Path | None] | None = None,
    start_method: str = "spawn",
    detector: DetectorParams | None = None,
    noise: str = "fresh",
    options: list[dict[str, Any] | None] | None = None,
    video: str = "mp4",
    trace: bool = False,
    trace_depth: bool = True,
    backend: str = "onnx",
    precision: str = "fp32",
) -> Iterator[TrialResult]:
    """Runs trials, in ``workers`` processes when more than one, yielding results as they finish.

    Args:
        trials: what to run (``trial.model`` indexes ``checkpoints``).
        checkpoints: checkpoint paths or reference policy names (``straight``, ``reactive``, ``planner``).
        robot: the robot.
        workers: processes; 1 = in this process (torch limited to one thread, like each worker).
        video_dir: folder for the rollout videos of trials with ``record``; None = no videos.
        artifacts: per model, an exported artifact folder to run with ``backend`` instead of the eager checkpoint
            (or None).
        start_method: multiprocessing start method of the workers ("spawn" is safe with torch threads).
        detector: the person detector's parameters (None = the defaults).
        noise: the DDIM start noise of each plan, "fresh" or "episode" (see :func:`run_trial`).
        options: per model, the runner's ``RunnerSettings`` overrides (candidates, selection, monitor) or None.
        video: the videos' format, "mp4" or "gif".
        trace: every result carries its :class:`~viden.evaluation.viewer.TrialTrace` (for the rerun viewer);
            ``trace_depth`` keeps its depth frames.
        backend: what runs the artifacts, "onnx" or "openvino"; precision: OpenVINO's, "fp32" or "bf16".

    Yields:
        :class:`TrialResult` in completion order (sort by (model, level, scene, run) for a stable order).
    """
    arts = [None if a is None else str(a) for a in (artifacts or [None] * len(checkpoints))]
    args = (
        list(checkpoints),
        arts,
        robot,
        None if video_dir is None else str(video_dir),
        detector,
        1,
        noise,
        list(options) if options else None,
        video,
        (trace, trace_depth),
        backend,
        precision,
    )
    if workers <= 1 or len(trials) <= 1:
        import torch

        threads = torch.get_num_threads()
        _init_worker(*args)
        try:
            for t in trials:
                yield _run(t)
        finally:
            torch.set_num_threads(threads)
            _WORKER.clear()
        return
    ctx = mp.get_context(start_method)
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, initargs=args) as pool:
        longest_first = sorted(trials, key=lambda t: -t.scene.time_limit)  # less idle tail at the end
        futures = [pool.submit(_run, t) for t in longest_first]
        for f in as_completed(futures):
            yield f.result()
