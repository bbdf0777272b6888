"""What a deploy runner needs to know besides the network: time base, goal, memory, camera, robot scale.

The same values that cut the training windows (``viden.data.windows.WindowConfig``) and preprocessed
their depth must be used at deployment; :func:`settings_from_config` reads them from a checkpoint's run
config (the frame rate from what training recorded, ``trained_on``), and the exported artifact stores them in
``runner.yaml``.

The camera stream must be at least as fast as the demonstrations (:func:`check_stream_rate`): the runner picks
its context frames by time, ``spacing / rate_hz`` seconds apart, so a faster stream has them (the frames in
between go unused) while a slower one would repeat frames or take them further apart than in any training
window. The stream's rate is known where it is given as ``stream_rate_hz`` (``conf/runner``) and where bag
replay measures the bag's depth topic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from viden.camera import Intrinsics
from viden.deploy.selection import MonitorParams, SelectionParams, params_from_dict, to_plain
from viden.errors import ConfigError
from viden.scanmemory import MemorySpec

# A stream this much slower than the training rate still passes (measured rates jitter, a bag drops frames).
STREAM_RATE_TOLERANCE = 0.05


def check_stream_rate(rate_hz: float, stream_hz: float | None, where: str = "runner.stream_rate_hz") -> None:
    """Refuses a camera stream slower than the frame rate the policy was trained at.

    Args:
        rate_hz: frames per second of the training demos (``RunnerSettings.rate_hz``).
        stream_hz: frames per second of the stream the runner is fed; None = unknown, not checked.
        where: what gave ``stream_hz``, for the message (an option, a bag's topic).

    Raises:
        ValueError: naming both rates, when ``stream_hz`` is below ``rate_hz`` by more than
            :data:`STREAM_RATE_TOLERANCE`, or is not a positive number.
    """
    if stream_hz is None:
        return
    if not (math.isfinite(stream_hz) and stream_hz > 0):
        raise ConfigError(f"{where}: {stream_hz!r} Hz, expected a positive frame rate")
    if stream_hz < rate_hz * (1.0 - STREAM_RATE_TOLERANCE):
        raise ConfigError(
            f"{where}: the stream gives {stream_hz:g} Hz frames, but the policy was trained on {rate_hz:g} Hz "
            f"demonstrations (rate_hz): its context needs a frame every {1.0 / rate_hz:g} s; feed it "
            f"at least {rate_hz:g} Hz, or train on demonstrations recorded at {stream_hz:g} Hz"
        )


HIDEABLE_INPUTS = ("scan_raster", "search")
"""``RunnerSettings.hide_inputs``: ViDEN-M's obstacle raster and its search state (point and flag)."""


@dataclass(frozen=True)
class RunnerSettings:
    """Deployment settings (seconds, metres).

    Attributes:
        context: C, past frames besides the current one.
        spacing: camera frames between context frames in training.
        rate_hz: camera frame rate of the training data (one waypoint per frame).
        stream_rate_hz: camera frame rate of the stream the runner is fed, when known (None): one slower than
            ``rate_hz`` is refused (:func:`check_stream_rate`).
        horizon: h, predicted steps.
        execute: leading steps returned for execution (paper: 16 of 32).
        num_steps: DDIM steps (paper: 5).
        goal_lambda: lambda, largest distance of the intermediate goal (paper: 2.5 m).
        memory_max_age: seconds; an older last detection gives "no memory" (``None`` = no limit).
        target_gate_m: metres; beyond the paper: > 0 takes a sighting this much nearer than the last remembered one
            (and farther from it than a person walks meanwhile) for something in front of the person, and the frame
            for one without a detection (``viden.deploy.context.DetectionMemory.occluded``); 0 = every sighting
            counts. The checkpoint's ``data.target_gate_m`` (its training windows' rule) unless a runner sets it.
        image_size: (H, W) of the policy's depth input.
        max_depth: metres mapped to 1.0.
        camera: intrinsics at ``image_size`` (used to locate boxes; scaled to the input's resolution).
        beta: the robot's largest motion per waypoint step (max speed / rate), metres.
        max_frame_age: a frame whose stamp is older than this vs "now" is stale (stop), seconds.
        timeout_ms: a step slower than this stops, milliseconds.
        robot: robot name.
        max_lin, max_ang: the robot's speed limits (m/s, rad/s).
        holonomic: the robot can move sideways.
        radius: the robot's footprint radius (m); camera_height, camera_pitch: its depth camera's height above
            the floor (m) and downward tilt (rad). Used by candidate selection and the collision monitor.
        candidates: K plans sampled per frame as one batch (1 = the paper: one sample, no selection).
        selection: how one of K > 1 candidates is chosen (``viden.deploy.selection.SelectionParams``).
        monitor: the collision monitor (``viden.deploy.selection.MonitorParams``; off by default).
        memory_s: seconds of depth scan points that selection and the monitor remember, moved by odometry
            (``viden.scanmemory.ScanMemory``); 0 = the current frame's only. With a memory, points near the last
            seen (not the current) target are kept: the person has moved on from there.
        memory_hold_m: with ``memory_s`` > 0, older points are still kept until the robot has travelled this far
            since they were seen (``ScanMemory.hold_m``; 0 = time alone decides).
        memory_clear_m: with ``memory_s`` > 0 and this > 0, a remembered point that the current depth frame sees
            through by more than this margin (m) is forgotten (``viden.scan.FreeView``): what the camera shows now
            decides inside its view, the memory only outside it (0 = remembered points are kept regardless).
        memory_inputs: ViDEN-M's memory inputs (``viden.scanmemory.MemorySpec``: the obstacle raster's
            ``memory_s`` and grid, the search distance), the policy's own; None = the paper's inputs.
        hide_inputs: a closed-loop input ablation (:data:`HIDEABLE_INPUTS`): ViDEN-M memory inputs the policy is given
            hidden, as the offline ablations hide them (``scan_raster``: an empty raster, nothing remembered;
            ``search``: no search point). The runner still keeps them (the safety layer and the progress checks
            work as before). () = none, the deployed runner.
    """

    context: int = 4
    spacing: int = 1
    rate_hz: float = 10.0
    stream_rate_hz: float | None = None
    horizon: int = 32
    execute: int = 16
    num_steps: int = 5
    goal_lambda: float = 2.5
    memory_max_age: float | None = 10.0
    target_gate_m: float = 0.0
    image_size: tuple[int, int] = (96, 96)
    max_depth: float = 10.0
    camera: Intrinsics = field(default_factory=Intrinsics.zed_mini)
    beta: float = 0.1
    max_frame_age: float = 0.5
    timeout_ms: float = 200.0
    robot: str = "go2"
    max_lin: float = 1.0
    max_ang: float = 1.5
    holonomic: bool = True
    radius: float = 0.35
    camera_height: float = 0.28
    camera_pitch: float = 0.0
    candidates: int = 1
    selection: SelectionParams = field(default_factory=SelectionParams)
    monitor: MonitorParams = field(default_factory=MonitorParams)
    memory_s: float = 0.0
    memory_hold_m: float = 0.0
    memory_clear_m: float = 0.0
    memory_inputs: MemorySpec | None = None
    hide_inputs: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "image_size", tuple(int(v) for v in self.image_size))
        object.__setattr__(self, "selection", _without_history(self.selection))
        if isinstance(self.camera, dict):
            object.__setattr__(self, "camera", Intrinsics.from_dict(self.camera))
        object.__setattr__(self, "selection", params_from_dict(SelectionParams, self.selection, "runner.selection"))
        object.__setattr__(self, "monitor", params_from_dict(MonitorParams, self.monitor, "runner.monitor"))
        if isinstance(self.memory_inputs, Mapping):
            object.__setattr__(self, "memory_inputs", MemorySpec(**dict(self.memory_inputs)))
        hidden = (self.hide_inputs,) if isinstance(self.hide_inputs, str) else self.hide_inputs
        object.__setattr__(self, "hide_inputs", tuple(str(v) for v in hidden))
        unknown = [v for v in self.hide_inputs if v not in HIDEABLE_INPUTS]
        if unknown:
            raise ConfigError(f"RunnerSettings: hide_inputs has {unknown}; expected some of {list(HIDEABLE_INPUTS)}")
        checks = {
            "context": self.context >= 0,
            "spacing": self.spacing >= 1,
            "rate_hz": self.rate_hz > 0,
            "horizon": self.horizon >= 1,
            "execute": 1 <= self.execute <= self.horizon,
            "num_steps": self.num_steps >= 1,
            "goal_lambda": self.goal_lambda > 0,
            "beta": math.isfinite(self.beta) and self.beta > 0,
            "max_frame_age": self.max_frame_age > 0,
            "timeout_ms": self.timeout_ms > 0,
            "max_lin": self.max_lin > 0,
            "max_ang": self.max_ang > 0,
            "radius": math.isfinite(self.radius) and self.radius > 0,
            "camera_height": math.isfinite(self.camera_height) and self.camera_height > 0,
            "camera_pitch": math.isfinite(self.camera_pitch),
            "candidates": isinstance(self.candidates, int) and 1 <= self.candidates <= 256,
            "memory_s": isinstance(self.memory_s, (int, float))
            and not isinstance(self.memory_s, bool)
            and math.isfinite(self.memory_s)
            and 0 <= self.memory_s <= 60,
            "memory_hold_m": isinstance(self.memory_hold_m, (int, float))
            and not isinstance(self.memory_hold_m, bool)
            and math.isfinite(self.memory_hold_m)
            and self.memory_hold_m >= 0,
            "memory_clear_m": isinstance(self.memory_clear_m, (int, float))
            and not isinstance(self.memory_clear_m, bool)
            and math.isfinite(self.memory_clear_m)
            and self.memory_clear_m >= 0,
            "target_gate_m": isinstance(self.target_gate_m, (int, float))
            and not isinstance(self.target_gate_m, bool)
            and math.isfinite(self.target_gate_m)
            and self.target_gate_m >= 0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(f"RunnerSettings: invalid {', '.join(f'{k}={getattr(self, k)!r}' for k in bad)}")
        if self.beta > self.max_lin / self.rate_hz * (1.0 + 1e-6):
            raise ConfigError(
                f"RunnerSettings: beta={self.beta!r} m per step is more than the robot's max_lin / rate_hz = "
                f"{self.max_lin!r} / {self.rate_hz!r} = {self.max_lin / self.rate_hz:g} m: its plans would step "
                "faster than the robot can move; expected at most that"
            )
        if (self.camera.height, self.camera.width) != self.image_size:
            raise ConfigError(
                f"RunnerSettings: camera is {self.camera.width}x{self.camera.height} (W x H), "
                f"image_size (H, W) is {self.image_size}"
            )
        check_stream_rate(self.rate_hz, self.stream_rate_hz)

    @property
    def frame_dt(self) -> float:
        """Seconds between consecutive camera frames of the training data."""
        return 1.0 / self.rate_hz

    def context_offsets(self) -> list[float]:
        """(C+1,) seconds before "now" of the context frames, oldest first, last 0."""
        return [k * self.spacing * self.frame_dt for k in range(self.context, -1, -1)]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["camera"] = self.camera.to_dict()
        d["selection"], d["monitor"] = to_plain(self.selection), to_plain(self.monitor)
        d["memory_inputs"] = None if self.memory_inputs is None else self.memory_inputs.to_dict()
        d["image_size"] = list(self.image_size)
        d["hide_inputs"] = list(self.hide_inputs)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunnerSettings:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"RunnerSettings: unknown field(s) {unknown}; known: {sorted(known)}")
        return cls(**d)


_MISSING = object()

# Runner options whose None (``conf/runner/default.yaml``) means "the checkpoint's own": its training rule.
FROM_CHECKPOINT = ("target_gate_m",)


def _without_history(selection: Any) -> Any:
    """A ``selection`` mapping without the former ``history`` (past frames' scans), which ``memory_s`` (seconds)
    replaced: 0, what every earlier artifact records unless it was changed, is dropped; another value is refused
    with the field to use instead."""
    if not isinstance(selection, Mapping) or "history" not in selection:
        return selection
    rest = {k: v for k, v in selection.items() if k != "history"}
    if selection["history"]:
        raise ConfigError(
            f"runner.selection.history={selection['history']!r}: past scans are now kept by seconds, not frames; "
            "set runner.memory_s instead (history / rate_hz seconds) and drop selection.history"
        )
    return rest


def _get(cfg: dict, key: str, default: Any, none_ok: bool = False) -> Any:
    value = cfg.get(key, _MISSING) if isinstance(cfg, dict) else _MISSING
    if value is _MISSING or (value is None and not none_ok):
        return default
    return value


def settings_from_config(config: dict, model_config: Any, robot: Any, **overrides: Any) -> RunnerSettings:
    """Settings for a policy trained with run config ``config`` deployed on ``robot``.

    Args:
        config: the run's resolved config as a plain dict (``load_policy``'s second value; ``{}`` = unknown,
            then the training defaults apply). Read: ``data.spacing``, ``data.goal_lambda``,
            ``data.memory_max_age``, ``data.target_gate_m``, ``data.max_depth`` (``conf/data/h5.yaml``) and the demo
            files' frame rate: ``trained_on.rate_hz``, which training records (``viden.training.record``), else
            ``data.rate_hz``, else 10 Hz (the project's rate; checkpoints written before training recorded it).
        model_config: the policy's config (``VidenConfig``, or a baseline's): context, horizon, image size,
            DDIM steps (``infer_steps``; a config without it, a regression baseline's, keeps the default).
        robot: a ``viden.sim.robots.RobotSpec`` (name, speed limits, holonomic, radius, camera height and pitch).
        **overrides: any :class:`RunnerSettings` field, e.g. ``goal_lambda=2.0``.
    """
    data = _get(config, "data", {})
    for key in ("context", "image_size"):
        trained, model = _get(data, key, None), getattr(model_config, key)
        if trained is not None and tuple(np.atleast_1d(trained)) != tuple(np.atleast_1d(model)):
            raise ConfigError(f"run config: data.{key}={trained} but the policy's {key}={model}")
    rate_hz = float(_get(_get(config, "trained_on", {}), "rate_hz", _get(data, "rate_hz", 10.0)))
    image_size = tuple(int(v) for v in model_config.image_size)
    max_depth = float(_get(data, "max_depth", 10.0))
    base = dict(
        context=int(model_config.context),
        spacing=int(_get(data, "spacing", 1)),
        rate_hz=rate_hz,
        horizon=int(model_config.horizon),
        execute=min(16, int(model_config.horizon)),
        num_steps=int(getattr(model_config, "infer_steps", RunnerSettings.num_steps)),  # regression: unused
        goal_lambda=float(_get(data, "goal_lambda", 2.5)),
        memory_max_age=_get(data, "memory_max_age", 10.0, none_ok=True),
        target_gate_m=float(_get(data, "target_gate_m", 0.0)),
        image_size=image_size,
        max_depth=max_depth,
        camera=Intrinsics.zed_mini(image_size[1], image_size[0], max_depth),
        beta=float(robot.max_lin) / rate_hz,
        robot=str(robot.name),
        max_lin=float(robot.max_lin),
        max_ang=float(robot.max_ang),
        holonomic=bool(robot.holonomic),
        radius=float(robot.radius),
        camera_height=float(robot.camera_height),
        camera_pitch=float(robot.camera_pitch),
        memory_inputs=getattr(model_config, "memory_inputs", None),
    )
    base.update({k: v for k, v in overrides.items() if not (k in FROM_CHECKPOINT and v is None)})
    return RunnerSettings(**base)


def runner_overrides(options: Any, keep_defaults: bool = True) -> dict[str, Any]:
    """``RunnerSettings`` overrides from a ``runner`` config (``conf/runner``; a DictConfig or a dict).

    Args:
        options: the config's ``runner`` node (None = none).
        keep_defaults: False drops the options equal to the defaults of :class:`RunnerSettings`, so that an
            exported artifact keeps what it was exported with (its candidates, selection, monitor) unless the
            config changes it.
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        from omegaconf import OmegaConf

        options = OmegaConf.to_container(options, resolve=True)
    out = {k: v for k, v in options.items() if not (k in FROM_CHECKPOINT and v is None)}  # None: the checkpoint's
    if not keep_defaults:
        defaults = RunnerSettings()
        plain = {"selection": to_plain(defaults.selection), "monitor": to_plain(defaults.monitor)}
        out = {k: v for k, v in out.items() if v != plain.get(k, getattr(defaults, k, _MISSING))}
    return out


def runner_label(options: dict[str, Any]) -> str:
    """A row suffix naming the runner options beyond the paper: "", " + selection (K=8)", " + monitor",
    " + selection (K=8) + monitor (memory 6 s, escape 3 s)" ..."""
    parts = []
    k = int(options.get("candidates", 1) or 1)
    if k > 1:
        selection = options.get("selection") or {}
        steps = int(selection.get("commit_steps", 0) or 0)
        extras = [f"fallback {steps}"] if steps else []
        prefer = selection.get("prefer", "goal")
        extras += ["the policy's medoid"] if prefer == "policy" else []
        extras += ["the policy's sample, vetoed"] if prefer == "sample" else []
        parts.append(f"selection (K={k}" + (f", {', '.join(extras)})" if extras else ")"))
    monitor = options.get("monitor") or {}
    memory, escape = float(options.get("memory_s", 0) or 0), float(monitor.get("escape_s", 0) or 0)
    hold = float(options.get("memory_hold_m", 0) or 0) if memory else 0.0
    clear = float(options.get("memory_clear_m", 0) or 0) if memory else 0.0
    kept = [f"memory {memory:g} s"] if memory else []
    kept += [f"hold {hold:g} m"] if hold else []
    kept += [f"view-cleared {clear:g} m"] if clear else []
    gate = float(options.get("target_gate_m") or 0)
    if monitor.get("enabled"):
        progress = float(monitor.get("progress_s", 0) or 0)
        extras = kept + ([f"escape {escape:g} s"] if escape else [])
        if progress:
            m, near = (float(monitor.get(k, getattr(MonitorParams, k))) for k in ("progress_m", "progress_near"))
            extras.append(f"progress {m:g} m in {progress:g} s within {near:g} m")
        searching = float(monitor.get("search_progress_s", 0) or 0)
        extras += [f"search progress in {searching:g} s"] if searching else []
        parts.append("monitor" + (f" ({', '.join(extras)})" if extras else ""))
    elif kept and k > 1:
        parts[-1] = parts[-1][:-1] + f", {', '.join(kept)})"
    if gate:
        parts.append(f"target gate {gate:g} m")
    hidden = options.get("hide_inputs") or ()
    if hidden:
        parts.append(f"{' and '.join([hidden] if isinstance(hidden, str) else hidden)} hidden")
    return "".join(f" + {p}" for p in parts)
