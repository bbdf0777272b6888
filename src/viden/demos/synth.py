"""Synthesis of the demonstration dataset in the simulator (the embedded stand-in for the paper's 120 demos).

Each demo: a scene from the simulator's ``outdoor`` (training, default) or ``indoor`` (generalization study)
generator, seeded per demo from a range disjoint from the evaluation suites' seeds; the hand-held
demonstrator walks it (:mod:`viden.demos.demonstrator`); every frame at ``rate_hz`` records

- depth from the simulator's depth camera at the walk's camera height, with the scene's depth noise;
- the human's box from the simulator's detector (``viden.sim.detector.SimDetector``, the one the closed loop
  uses, with the parameters of ``conf/detector/sim.yaml``) and the target s_t extracted from it on the noisy
  depth by :func:`viden.demos.target.target_from_box` (NaN and ``target_visible`` False when there is no
  detection);
- odometry with visual-inertial-like drift w.r.t. the demo's start pose (``viden.sim.robots.Odometry``).

Task-agnostic demos (share ``explore_fraction``, the paper's kappa) wander with the human removed from the
scene (moved far beyond the camera's range), so no target is ever in view. The task of every index and every
random draw derive from ``(seed, index)`` only, so the file is identical for any number of ``workers``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from viden.camera import Intrinsics
from viden.demofile.demo import Demo
from viden.demofile.file import DemoWriter
from viden.demos.demonstrator import Demonstrator, Walk, WalkerParams
from viden.demos.operator import Operator, OperatorParams
from viden.demos.student import Student, StudentParams
from viden.demos.target import target_from_box
from viden.sim.camera import DepthCamera, DepthNoise
from viden.sim.detector import DetectorParams, SimDetector
from viden.sim.robots import Odometry, OdometryNoise
from viden.sim.scene import Scene, Target
from viden.sim.suites import OUTDOOR_HEDGE_PROB, indoor, is_passage, outdoor
from viden.sim.world import World

log = logging.getLogger(__name__)

ENVIRONMENTS = ("outdoor", "indoor")
OPERATORS = ("reactive", "planner")
SCENE_SEED_BASE = 1_000_000  # demo scenes use seeds from here on; the evaluation suites use small seeds
VIO_DRIFT = OdometryNoise(scale_std=0.01, yaw_bias_std=0.005, xy_walk=0.005, yaw_walk=0.003)
HEIGHT_STEP = 0.005  # camera heights are rendered in steps of 5 mm (cameras are cached per height)
MAX_ATTEMPTS = 20
SYNTH_VERSION = 6
"""Bump when the simulator, the scene generator or the demonstrator changes what a seed synthesizes: a
cached file (``data=sim``) written by another version is then synthesized again."""
SYNTH_SOURCE = f"sim (viden synth v{SYNTH_VERSION})"
"""The ``source`` attribute of the files :func:`synthesize` writes with the default detector."""


def synth_source(
    detector: DetectorParams | None = None,
    scene_start_prob: float = 0.0,
    operator: str = "reactive",
    look_s: float = OperatorParams.look_s,
    hedge_prob: float = OUTDOOR_HEDGE_PROB,
    search: str = OperatorParams.search,
    passage_prob: float = 0.0,
    student: StudentParams | dict | None = None,
    look_away_rate: float = 0.0,
) -> str:
    """The ``source`` attribute of a synthesized file: the synthesizer's version, and the synthesis options that
    are not the defaults (so that a cached file made with other options is recognised as stale)."""
    extra: dict = {}
    student = StudentParams.from_dict(student)
    if student is not None:
        extra["student"] = student.source_fields()
    if float(look_s) != OperatorParams.look_s:
        extra["look_s"] = float(look_s)
    if float(hedge_prob) != OUTDOOR_HEDGE_PROB:
        extra["hedge_prob"] = float(hedge_prob)
    if search != OperatorParams.search:
        extra["search"] = str(search)
    if float(passage_prob):
        extra["passage_prob"] = float(passage_prob)
    if float(look_away_rate):
        extra["look_away_rate"] = float(look_away_rate)
    if detector is not None and detector != DetectorParams():
        extra["detector"] = dataclasses.asdict(detector)
    if scene_start_prob:
        extra["scene_start_prob"] = float(scene_start_prob)
    if operator != "reactive":
        extra["operator"] = operator
    return SYNTH_SOURCE if not extra else f"{SYNTH_SOURCE[:-1]}; {json.dumps(extra, sort_keys=True)})"


@dataclass(frozen=True)
class SynthSettings:
    """Everything that shapes a synthetic demo besides its seed and index.

    Attributes:
        env: "outdoor" or "indoor" scene generator.
        camera: the depth camera's intrinsics (the policy resolution).
        rate_hz: frame rate.
        walker: the demonstrator's walking parameters.
        operator: who decides the walk: "reactive" (default: :mod:`viden.demos.operator`, by what its own camera
            sees, realisable) or "planner" (the privileged planner on the whole map, :mod:`viden.demos.demonstrator`).
        operator_params: the reactive operator's own parameters.
        detector: the simulator's person detector (the closed loop's too).
        odometry: drift of the recorded odometry.
        scene_start_prob: probability that a walk to the human starts at its scene's robot start, facing the
            human, as the robot starts its trials (the scene generators put an obstacle across that direct way
            in about a third of the scenes); otherwise the demonstrator chooses a start (about 8-20 s away).
        hedge_prob: the ``outdoor`` generator's chance of a hedge row with a narrow gap
            (``viden.sim.suites.outdoor``; the default gives one in about 18 % of the scenes).
        passage_prob: the share of ``outdoor`` scenes drawn as passage scenes, the hard level's kind
            (``viden.sim.suites.outdoor``); a walk to the human in one starts at its robot start, facing the human,
            as a hard trial does, so that it goes through the corridor and round the low hedge.
        student: a trained policy that drives parts of the reactive operator's walks (:mod:`viden.demos.student`);
            None = the operator walks alone.
    """

    env: str = "outdoor"
    camera: Intrinsics = dataclasses.field(default_factory=Intrinsics.zed_mini)
    rate_hz: float = 10.0
    walker: WalkerParams = dataclasses.field(default_factory=WalkerParams)
    operator: str = "reactive"
    operator_params: OperatorParams = dataclasses.field(default_factory=OperatorParams)
    detector: DetectorParams = dataclasses.field(default_factory=DetectorParams)
    odometry: OdometryNoise = VIO_DRIFT
    scene_start_prob: float = 0.0
    hedge_prob: float = OUTDOOR_HEDGE_PROB
    passage_prob: float = 0.0
    student: StudentParams | None = None

    def __post_init__(self) -> None:
        if self.student is not None and self.operator != "reactive":
            raise ValueError(
                f"synth student: only the reactive operator takes a student, got operator={self.operator!r}"
            )
        if self.env not in ENVIRONMENTS:
            raise ValueError(f"synth env must be one of {ENVIRONMENTS}, got {self.env!r}")
        if self.operator not in OPERATORS:
            raise ValueError(f"synth operator must be one of {OPERATORS}, got {self.operator!r}")
        if not 0.0 <= self.scene_start_prob <= 1.0:
            raise ValueError(f"synth scene_start_prob must be in [0, 1], got {self.scene_start_prob}")
        if not 0.0 <= self.hedge_prob <= 1.0:
            raise ValueError(f"synth hedge_prob must be in [0, 1], got {self.hedge_prob}")
        if not 0.0 <= self.passage_prob <= 1.0:
            raise ValueError(f"synth passage_prob must be in [0, 1], got {self.passage_prob}")


@dataclass
class GroundTruth:
    """What the simulator knows about a synthesized demo (for tests and plots; not stored in the file).

    Attributes:
        walk: the true walk (world camera poses, heights, the human's centre).
        scene: the scene walked (with the human removed for task-agnostic demos).
        target_true: (T, 2) the human's nearest surface point in the body frame (what box-on-depth measures),
            NaN for task-agnostic demos.
    """

    walk: Walk
    scene: Scene
    target_true: np.ndarray


def demo_tasks(n_demos: int, explore_fraction: float, seed: int) -> list[str]:
    """The task of each demo index: ``round(explore_fraction * n_demos)`` "explore", spread by ``seed``."""
    if not 0.0 <= explore_fraction <= 1.0:
        raise ValueError(f"explore_fraction must be in [0, 1], got {explore_fraction}")
    n_explore = round(explore_fraction * n_demos)
    order = np.random.default_rng(np.random.SeedSequence([seed, 0x5EED])).permutation(n_demos)
    tasks = ["target"] * n_demos
    for i in order[:n_explore]:
        tasks[int(i)] = "explore"
    return tasks


def without_human(scene: Scene) -> Scene:
    """The scene with the human moved far beyond any camera's range (the World always holds one human)."""
    far = (scene.bounds[2] + 1000.0, scene.bounds[3] + 1000.0)
    return dataclasses.replace(scene, target=Target(start=far, radius=scene.target.radius, height=scene.target.height))


def demo_scene(
    env: str,
    seed: int,
    index: int,
    attempt: int,
    explore: bool,
    hedge_prob: float = OUTDOOR_HEDGE_PROB,
    passage_prob: float = 0.0,
) -> tuple[Scene, int]:
    """The scene of one demo attempt and its generator seed (disjoint from the evaluation suites' seeds)."""
    scene_seed = SCENE_SEED_BASE + int(np.random.SeedSequence([seed, index, attempt]).generate_state(1)[0] >> 1)
    scene = outdoor(scene_seed, 1, hedge_prob, passage_prob)[0] if env == "outdoor" else indoor(scene_seed, 1)[0]
    # demos are walked in a static scene: no pushes (they act on robots), no moving obstacles
    scene = dataclasses.replace(scene, pushes=(), moving_obstacles=())
    return (without_human(scene) if explore else scene), scene_seed


class _Cameras:
    """Depth cameras of one intrinsics and noise, cached per height (heights quantised to ``HEIGHT_STEP``)."""

    def __init__(self, intrinsics: Intrinsics, noise: DepthNoise) -> None:
        self.intrinsics, self.noise, self._cache = intrinsics, noise, {}

    def at(self, height: float) -> DepthCamera:
        key = round(height / HEIGHT_STEP)
        if key not in self._cache:
            self._cache[key] = DepthCamera(self.intrinsics, key * HEIGHT_STEP, 0.0, self.noise)
        return self._cache[key]


def sensor(world: World, settings: SynthSettings, rng_depth: np.random.Generator, rng_det: np.random.Generator):
    """The demo camera and detector of a world: ``sense(pose, height, t) -> (depth, target or None, box or None)``.

    Renders the depth (the scene's depth noise, from ``rng_depth``), runs the simulator's detector (from
    ``rng_det``) and locates its box in that depth (:func:`viden.demos.target.target_from_box`); the world must
    be at time t already. What the operator sees while walking, and what is recorded.
    """
    k = settings.camera
    cams = _Cameras(k, DepthNoise.for_lighting(world.scene.lighting))
    detector = SimDetector(k, settings.detector)

    def sense(pose: np.ndarray, height: float, t: float) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        depth = cams.at(height).render(world, pose, rng_depth)
        det = detector.detect(world, pose, height, rng_det)
        est = None if det is None else target_from_box(det.box, depth, k)
        return (depth, None, None) if est is None else (depth, est.position, det.box)

    return sense


def record(walk: Walk, world: World, settings: SynthSettings, rngs: list[np.random.Generator]) -> dict:
    """The recorded arrays of a walk: depth, drifting odometry, detections and extracted targets.

    Args:
        walk: the ground-truth walk; its frames are rendered here (:func:`sensor`) unless the walker recorded
            them while walking (``walk.frames``, the realisable operator).
        world: its world.
        settings: camera, detector and odometry settings.
        rngs: three generators: depth noise, detector, odometry.

    Returns:
        Dict of depth (T, H, W) float32, pose (T, 3), target (T, 2) float32, target_visible (T,),
        bbox (T, 4) float32, stamp (T,), target_true (T, 2), demonstrated (T,) bool or None (no student).
    """
    rng_depth, rng_det, rng_odo = rngs
    n = len(walk)
    frames = walk.frames
    if frames is None:
        sense = sensor(world, settings, rng_depth, rng_det)
        seen = []
        for i in range(n):
            world.step(float(walk.stamp[i]))
            seen.append(sense(walk.pose[i], float(walk.height[i]), float(walk.stamp[i])))
        frames = {
            "depth": np.stack([d for d, _, _ in seen]),
            "target": np.array([np.full(2, np.nan) if t is None else t for _, t, _ in seen]),
            "bbox": np.array([np.full(4, np.nan) if b is None else b for _, _, b in seen]),
        }
    true = np.full((n, 2), np.nan)
    odo = Odometry(walk.pose[0], settings.odometry, rng_odo)
    pose = np.zeros((n, 3))
    radius = world.circles[-1, 2]
    for i in range(n):
        p = walk.pose[i]
        pose[i] = odo.update(p) if i else 0.0  # the start pose is the origin by definition
        if walk.task == "explore":
            continue
        rel = walk.human[i] - p[:2]
        near = rel * (1.0 - radius / max(float(np.hypot(*rel)), 1e-9))  # nearest surface point, world-aligned
        c, s = np.cos(p[2]), np.sin(p[2])
        true[i] = (c * near[0] + s * near[1], -s * near[0] + c * near[1])
    target = frames["target"].astype(np.float32)
    if walk.task == "explore":
        target[:] = np.nan
    visible = np.isfinite(target[:, 0])
    return {
        "depth": frames["depth"].astype(np.float32),
        "pose": pose,
        "target": target,
        "target_visible": visible,
        "bbox": np.where(visible[:, None], frames["bbox"], np.nan).astype(np.float32),
        "stamp": walk.stamp.astype(np.float64),
        "target_true": true,
        "demonstrated": frames.get("demonstrated"),
    }


def make_demo(seed: int, index: int, task: str, settings: SynthSettings) -> tuple[Demo, GroundTruth]:
    """Synthesizes demo ``index`` of a dataset seeded ``seed``; the same arguments always give the same demo.

    Args:
        seed: the dataset's seed.
        index: the demo's index (its id is ``sim_<index>``).
        task: "target" (walk to the human) or "explore" (wander, no human).
        settings: scene generator, camera, walking, detector and odometry settings.

    Returns:
        (the recorded demo, its ground truth).
    """
    demonstrator = Demonstrator(settings.walker, settings.rate_hz)
    explore = task == "explore"
    for attempt in range(MAX_ATTEMPTS):
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([seed, index, attempt, 1]).spawn(4)]
        scene, scene_seed = demo_scene(
            settings.env, seed, index, attempt, explore, settings.hedge_prob, settings.passage_prob
        )
        world = World(scene)
        start = None
        from_scene_start = not explore and (
            is_passage(scene) or (settings.scene_start_prob > 0 and rngs[0].random() < settings.scene_start_prob)
        )
        if from_scene_start:
            start = demonstrator.start_facing(np.array(scene.robot_start[:2]), world.target_xy, rngs[0])
        if settings.operator == "reactive":
            operator = Operator(settings.walker, settings.operator_params, settings.camera, settings.rate_hz)
            if start is None and explore:
                xy = demonstrator.free_points(world, rngs[0], 1)
                start = None if not len(xy) else np.array([*xy[0], rngs[0].uniform(-np.pi, np.pi)])
            elif start is None:
                start = operator.start(world, rngs[0])
            sense = sensor(world, settings, rngs[1], rngs[2])
            student = None if settings.student is None else Student(settings.student, 1.0 / settings.rate_hz)
            walk = None if start is None else operator.walk(world, rngs[0], start, sense, task, student)
        elif explore:
            walk = demonstrator.wander(world, rngs[0])
        else:
            walk = demonstrator.walk_to_target(world, rngs[0], start=start)
        if walk is not None:
            break
        log.debug("demo %d: attempt %d in scene %s failed, trying another scene", index, attempt, scene.name)
    else:
        raise RuntimeError(f"demo {index} (seed {seed}, {task}): no walkable scene in {MAX_ATTEMPTS} attempts")
    rec = record(walk, world, settings, rngs[1:])
    demo = Demo(
        demo_id=f"sim_{index:04d}",
        depth=rec["depth"],
        pose=rec["pose"],
        target=rec["target"],
        target_visible=rec["target_visible"],
        stamp=rec["stamp"],
        task=task,
        environment=settings.env,
        source="sim",
        bbox=rec["bbox"],
        demonstrated=rec.get("demonstrated"),
        attrs={
            "scene": scene.name,
            "scene_seed": int(scene_seed),
            "seed": int(seed),
            "index": int(index),
            "cruise_speed": float(walk.cruise),
            "camera_height": float(np.mean(walk.height)),
        },
    )
    return demo, GroundTruth(walk=walk, scene=scene, target_true=rec["target_true"])


def _make(job: tuple[int, int, str, SynthSettings]) -> Demo:
    return make_demo(*job)[0]


def synthesize(
    path: str | Path,
    n_demos: int,
    seed: int = 0,
    explore_fraction: float = 0.2,
    env: str = "outdoor",
    workers: int = 1,
    image_size: tuple[int, int] = (96, 96),
    rate_hz: float = 10.0,
    detector: DetectorParams | dict | None = None,
    scene_start_prob: float = 0.0,
    operator: str = "reactive",
    look_s: float = OperatorParams.look_s,
    hedge_prob: float = OUTDOOR_HEDGE_PROB,
    search: str = OperatorParams.search,
    passage_prob: float = 0.0,
    student: StudentParams | dict | None = None,
    look_away_rate: float = 0.0,
    progress: bool = True,
    overwrite: bool = True,
) -> Path:
    """Synthesizes a demo file of ``n_demos`` demonstrations (the paper: 120 demos of ~30 s, kappa = 20 %).

    Args:
        path: the demo file to write (atomically; replaced if it exists).
        n_demos: number of demos.
        seed: dataset seed; demo i depends only on (seed, i).
        explore_fraction: share of task-agnostic demos (kappa).
        env: "outdoor" (training scenes) or "indoor" (generalization study).
        workers: processes; > 1 uses a multiprocessing pool (same output for any count).
        image_size: (H, W) of the depth images.
        rate_hz: frame rate.
        detector: the simulated detector's parameters (a ``DetectorParams`` or its fields; None = defaults).
        scene_start_prob: share of walks to the human that start at their scene's robot start
            (``SynthSettings.scene_start_prob``).
        operator: "reactive" (the realisable operator) or "planner" (the privileged planner walks).
        look_s: seconds the reactive operator turns on the spot to look around where a search leads nowhere
            (``OperatorParams.look_s``; 0: it walks on).
        hedge_prob: how often an ``outdoor`` scene has a hedge row with a narrow gap (``SynthSettings.hedge_prob``).
        search: how the reactive operator chooses where to search while it has not seen the human
            (``OperatorParams.search``: "kept", "ahead" or "farthest").
        passage_prob: the share of ``outdoor`` scenes drawn as the hard level's kind (``SynthSettings.passage_prob``).
        student: a trained policy that drives parts of the walks (``StudentParams`` or its fields, e.g.
            ``{"checkpoint": "<run>/checkpoints/last.ckpt"}``; None or a null checkpoint = none).
        look_away_rate: per second while the reactive operator heads for a remembered human, the chance that it
            looks away and turns back (``OperatorParams.look_away_rate``; 0 = never).
        progress: show a progress bar.
        overwrite: replace an existing ``path`` (the default: a synthesized file is remade from its seed);
            False refuses one (``viden synth`` without ``--force``).

    Returns:
        The path written.
    """
    if n_demos < 1:
        raise ValueError(f"n_demos must be >= 1, got {n_demos}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not isinstance(detector, DetectorParams):
        detector = DetectorParams.from_dict(detector)
    settings = SynthSettings(
        env=env,
        camera=Intrinsics.zed_mini(int(image_size[1]), int(image_size[0])),
        rate_hz=float(rate_hz),
        detector=detector,
        scene_start_prob=float(scene_start_prob),
        operator=str(operator),
        operator_params=OperatorParams(
            look_s=float(look_s), search=str(search), look_away_rate=float(look_away_rate)
        ),
        hedge_prob=float(hedge_prob),
        passage_prob=float(passage_prob),
        student=StudentParams.from_dict(student),
    )
    jobs = [(seed, i, task, settings) for i, task in enumerate(demo_tasks(n_demos, explore_fraction, seed))]
    log.info(
        "synthesizing %d %s demos (seed %d, kappa %.2f) into %s with %d worker(s)",
        n_demos,
        env,
        seed,
        explore_fraction,
        path,
        workers,
    )
    source = synth_source(
        detector, scene_start_prob, operator, look_s, hedge_prob, search, passage_prob, settings.student,
        look_away_rate,
    )
    writer = DemoWriter(path, settings.camera, settings.rate_hz, source, overwrite=overwrite)
    threads = _torch_threads() if settings.student is not None else None  # a student's runner takes one thread
    try:
        _write(writer, jobs, workers, progress, n_demos)
    finally:
        if threads is not None:
            import torch

            torch.set_num_threads(threads)
    log.info(
        "wrote %d demos, %d frames (%.1f min) to %s",
        n_demos,
        writer.frames_written,
        writer.frames_written / rate_hz / 60,
        path,
    )
    return path


def _torch_threads() -> int:
    import torch

    return torch.get_num_threads()


def _write(writer: DemoWriter, jobs: list, workers: int, progress: bool, n_demos: int) -> None:
    """Makes the jobs' demos (in a pool of ``workers`` processes when > 1) and writes them in order."""
    with writer:
        bar = tqdm(total=n_demos, desc="synth", unit="demo", disable=not progress)
        if workers > 1:
            with multiprocessing.get_context().Pool(min(workers, n_demos)) as pool:
                for demo in pool.imap(_make, jobs):
                    writer.add(demo)
                    bar.update()
        else:
            for job in jobs:
                writer.add(_make(job))
                bar.update()
        bar.close()
