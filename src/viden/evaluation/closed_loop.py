"""Closed-loop trials: the policy (through the deploy runner) and the PD controller drive a robot in ``NavEnv``.

Per camera frame (10 Hz) the runner gets the depth, the person detector's box (or none; the detector that
labelled the demonstrations, ``viden.sim.detector``), the odometry and the frame's stamp; it locates the box
in the depth as on the robot and returns a trajectory; its executed waypoints are the env's action (the PD
controller tracks them at 30 Hz until the next frame re-plans). A runner stop commands a zero trajectory
(stand still) for that frame. The episode ends in success, collision or timeout (the scene's time limit).

``run_trials`` spreads trials over worker processes; each worker loads every policy once and reuses it.
All randomness of a trial (depth and detector noise, odometry drift, diffusion noise) comes from its
seed, so results do not depend on the number of workers. The diffusion noise is drawn anew for every plan
(``noise="fresh"``, as the runner does on the robot) or once per episode (``noise="episode"``).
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

from viden.evaluation.policies import load_runner
from viden.evaluation.suites import Trial
from viden.sim.detector import DetectorParams
from viden.sim.env import NavEnv
from viden.sim.robots import RobotSpec

log = logging.getLogger(__name__)

NOISE_MODES = ("fresh", "episode")


@dataclass
class TrialResult:
    """The outcome of one trial (``row()`` is its per-trial JSON row; ``trajectory`` stays out of the JSON).

    Attributes:
        outcome: "success", "collision" or "timeout".
        collided_with: on collision, what was hit: "obstacle", "fence" (the arena's edge) or "human"; else None.
        time: seconds simulated; time_to_goal: the same on success, else None.
        path_length: metres driven. min_clearance: closest approach to an obstacle (m, centre to surface).
        final_distance: robot centre to the human's centre at the end (m).
        frames: camera frames run. stops: frames on which the runner stopped.
        trajectory: (frames + 1, 3) world poses.
        gif: file name of the rollout GIF (in the ``gifs`` folder), or None.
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
    gif: str | None = None

    def row(self) -> dict[str, Any]:
        """The JSON row: every field but the trajectory, with success / collision / timeout flags."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "trajectory"}
        d.update(
            success=self.outcome == "success", collision=self.outcome == "collision", timeout=self.outcome == "timeout"
        )
        return d


def run_trial(
    policy,
    trial: Trial,
    robot: RobotSpec,
    gif_path: str | Path | None = None,
    detector: DetectorParams | None = None,
    noise: str = "fresh",
) -> TrialResult:
    """Runs one episode.

    Args:
        policy: a ``PolicyRunner`` (or anything with its ``settings`` / ``reset()`` / ``step()``).
        trial: scene, run and seed.
        robot: the embodiment driven by the PD controller.
        gif_path: write a rollout GIF (depth beside top-down) there, or None.
        detector: the person detector's parameters (None = the defaults of ``conf/detector/sim.yaml``).
        noise: the DDIM start noise of each plan: "fresh" (a new draw every frame) or "episode" (one draw held
            for the whole episode, so that similar views give similar plans instead of hopping between modes).

    Returns:
        The trial's :class:`TrialResult`.
    """
    if noise not in NOISE_MODES:
        raise ValueError(f"noise must be one of {NOISE_MODES}, got {noise!r}")
    s = policy.settings
    env = NavEnv(trial.scene, robot, intrinsics=s.camera, frame_dt=1.0 / s.rate_hz, detector=detector)
    env_seed, noise_seed = np.random.SeedSequence(trial.seed).generate_state(2)
    obs, info = env.reset(seed=int(env_seed))
    noise_rng = np.random.default_rng(int(noise_seed))
    policy.reset()
    if hasattr(policy, "attach"):  # a privileged reference policy (viden.evaluation.reference.PlannerPolicy)
        policy.attach(env)
    frames: list[np.ndarray] = []
    k = int(getattr(s, "candidates", 1))
    shape = (s.horizon, 4) if k == 1 else (k, s.horizon, 4)  # one start noise per candidate plan
    held = noise_rng.standard_normal(shape).astype(np.float32) if noise == "episode" else None
    n, stops, done = 0, 0, False
    while not done:
        if gif_path is not None:
            frames.append(_frame(env, obs["depth"], robot, s.max_depth))
        out = policy.step(
            obs["depth"],
            info["time"],
            box=obs["box"] if obs["detected"] else None,
            odom=obs["odometry"],
            noise=held if noise == "episode" else noise_rng.standard_normal(shape).astype(np.float32),
        )
        stops += int(out.stop)
        action = np.zeros((s.execute, 3)) if out.stop else np.asarray(out.waypoints, np.float64)
        obs, _, terminated, truncated, info = env.step(action)
        n += 1
        done = terminated or truncated
    outcome = "success" if info["success"] else ("collision" if info["collision"] else "timeout")
    gif = None
    if gif_path is not None:
        from viden.sim.render import write_video

        frames.append(_frame(env, obs["depth"], robot, s.max_depth))
        gif = str(write_video(gif_path, frames, fps=s.rate_hz).name)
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
        trajectory=np.array(env.trajectory),
        gif=gif,
    )


def _frame(env: NavEnv, depth: np.ndarray, robot: RobotSpec, max_depth: float) -> np.ndarray:
    from viden.sim.render import episode_frame, topdown_image

    top = topdown_image(env.world, [np.array(env.trajectory)], robot_pose=env.pose, radius=robot.radius, size=200)
    return episode_frame(depth, top, max_depth)


# ---- workers ------------------------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(
    checkpoints: list[str],
    artifacts: list,
    robot: RobotSpec,
    gif_dir: str | None,
    detector: DetectorParams | None,
    threads: int,
    noise: str = "fresh",
    options: list | None = None,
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
        gif_dir=gif_dir,
        detector=detector,
        noise=noise,
        options=options or [None] * len(checkpoints),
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
    gif = None
    if trial.record and _WORKER["gif_dir"]:
        gif = Path(_WORKER["gif_dir"]) / f"m{trial.model}_{trial.scene.name}_run{trial.run}.gif"
    return run_trial(_policy(trial.model), trial, _WORKER["robot"], gif, _WORKER["detector"], _WORKER["noise"])


def default_workers() -> int:
    """min(2, CPUs available to this process)."""
    return max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def run_trials(
    trials: list[Trial],
    checkpoints: list[str],
    robot: RobotSpec,
    workers: int = 1,
    gif_dir: str | Path | None = None,
    artifacts: list[str | Path | None] | None = None,
    start_method: str = "spawn",
    detector: DetectorParams | None = None,
    noise: str = "fresh",
    options: list[dict[str, Any] | None] | None = None,
    backend: str = "onnx",
    precision: str = "fp32",
) -> Iterator[TrialResult]:
    """Runs trials, in ``workers`` processes when more than one, yielding results as they finish.

    Args:
        trials: what to run (``trial.model`` indexes ``checkpoints``).
        checkpoints: checkpoint paths or reference policy names (``straight``, ``reactive``, ``planner``).
        robot: the robot.
        workers: processes; 1 = in this process (torch limited to one thread, like each worker).
        gif_dir: folder for the GIFs of trials with ``record``; None = no GIFs.
        artifacts: per model, an exported artifact folder to run with ``backend`` instead of the eager checkpoint
            (or None).
        start_method: multiprocessing start method of the workers ("spawn" is safe with torch threads).
        detector: the person detector's parameters (None = the defaults).
        noise: the DDIM start noise of each plan, "fresh" or "episode" (see :func:`run_trial`).
        options: per model, the runner's ``RunnerSettings`` overrides (candidates, selection, monitor) or None.
        backend: what runs the artifacts, "onnx" or "openvino"; precision: OpenVINO's, "fp32" or "bf16".

    Yields:
        :class:`TrialResult` in completion order (sort by (model, level, scene, run) for a stable order).
    """
    arts = [None if a is None else str(a) for a in (artifacts or [None] * len(checkpoints))]
    args = (
        list(checkpoints),
        arts,
        robot,
        None if gif_dir is None else str(gif_dir),
        detector,
        1,
        noise,
        list(options) if options else None,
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
