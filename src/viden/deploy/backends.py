"""The runner's backend interface and its ONNX Runtime implementation (numpy and onnxruntime only).

A backend of a policy with ViDEN's split API runs the two halves of the policy (see :mod:`viden.deploy.graphs`):

- ``encode(depth (N, 1, H, W), target (N, 2), target_seen (N,)) -> (tokens (N, D), features (N, D))``:
  frame tokens and depth-CNN features (the memory token's input), run once per new frame (N = 1) by the
  caching runner;
- ``plan(inputs) -> (action (K, h, 4), waypoints (K, h, 3))``: transformer condition, the fixed-step DDIM
  loop from the given noise, and the normaliser with the robot's beta. ``inputs`` holds
  :data:`PLANNER_INPUTS`: the observation at batch 1 and the noise at batch K, the runner's candidates (1 = the
  paper); the condition is computed once and broadcast to the K samples. An exported planner graph has the K it
  was exported for (``RunnerSettings.candidates``).

A backend of any other policy (the plain policy API ``predict(obs)``: the regression baselines) has no
``encode``; its ``plan`` takes :data:`OBSERVATION_INPUTS` (the observation of :mod:`viden.keys` assembled
from the buffered frames, plus noise and beta). ``planner_inputs`` says which of the two a backend takes.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Protocol

import numpy as np

from viden import keys

ENCODER_INPUTS = ("depth", "target", "target_seen")
"""(1, 1, 1, H, W), (1, 1, 2), (1, 1) float32: one frame."""
ENCODER_OUTPUTS = ("frame_tokens", "depth_features")
"""(1, 1, D) float32 each."""
PLANNER_INPUTS = (
    "frame_tokens",  # (1, C+1, D) oldest first
    "goal",  # (1, 2) metres, body frame
    "goal_mask",  # (1,) 1 = hidden
    "memory_features",  # (1, D) depth-CNN features of the last detection's frame
    "memory_target",  # (1, 2) its target in the current body frame
    "memory_age",  # (1,) seconds
    "memory_valid",  # (1,) 1 = a memory exists
    "noise",  # (K, h, 4) initial DDIM samples, one per candidate
    "beta",  # (1,) the robot's metres per waypoint step
)
MEMORY_INPUTS = ("scan_raster", "search", "search_valid")
"""ViDEN-M's planner inputs beside :data:`PLANNER_INPUTS` (``viden.keys.MEMORY_KEYS``): (1, 1, R, Cr) obstacle raster,
(1, 2) search point, (1,) search flag; present only for a policy with ``memory_inputs``."""


def memory_input_names(spec) -> tuple[str, ...]:
    """The :data:`MEMORY_INPUTS` a ``viden.scanmemory.MemorySpec`` asks for (() for None: the paper's inputs)."""
    if spec is None:
        return ()
    return (("scan_raster",) if spec.raster else ()) + (("search", "search_valid") if spec.search else ())


def check_planner_inputs(names: list[str] | tuple[str, ...], where: str) -> tuple[str, ...]:
    """``names`` (a planner graph's inputs) when they are :data:`PLANNER_INPUTS` followed by some of
    :data:`MEMORY_INPUTS` in that order; else a ValueError naming ``where``."""
    names = tuple(names)
    extra = names[len(PLANNER_INPUTS) :]
    if names[: len(PLANNER_INPUTS)] != PLANNER_INPUTS or extra not in {(), *(_memory_orders())}:
        raise ValueError(
            f"{where}: planner inputs are {list(names)}, expected {list(PLANNER_INPUTS)} and then none or some of "
            f"{list(MEMORY_INPUTS)} in that order"
        )
    return names


def _memory_orders() -> list[tuple[str, ...]]:
    return [("scan_raster",), ("search", "search_valid"), MEMORY_INPUTS]


OBSERVATION_INPUTS = (*keys.OBSERVATION_KEYS, "noise", "beta")
"""Batch K, shapes of :mod:`viden.keys` (DEPTH (K, C+1, 1, H, W) ... MEMORY_VALID (K,)), noise (K, h, 4), beta (K,)."""
PLANNER_OUTPUTS = ("action", "waypoints")
"""(K, h, 4) normalised actions and (K, h, 3) (x, y, yaw) metres in the body frame."""


class Backend(Protocol):
    """What :class:`viden.deploy.runner.PolicyRunner` calls."""

    name: str
    planner_inputs: tuple[str, ...]  # PLANNER_INPUTS (cached frame tokens) or OBSERVATION_INPUTS (no encode)

    def encode(
        self, depth: np.ndarray, target: np.ndarray, target_seen: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def plan(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]: ...


ORT_OPTIMIZATION = ("disable", "basic", "extended", "all")
"""ONNX Runtime's graph optimisation levels (``GraphOptimizationLevel.ORT_ENABLE_<level>``, ``ORT_DISABLE_ALL``)."""


def ort_session(
    path: str | Path,
    threads: int = 2,
    spin: bool = True,
    worker_cpus: tuple[int, ...] = (),
    optimization: str = "all",
    parallel: bool = False,
):
    """An ONNX Runtime CPU session with ``threads`` intra-op threads.

    ``worker_cpus`` (0-based CPU ids, ``threads - 1`` of them) pins ORT's worker threads; the calling
    thread is the caller's to pin (:class:`OnnxBackend` does it with ``cpus``).

    ``optimization`` is the graph optimisation level (:data:`ORT_OPTIMIZATION`; "all", the default, was the
    fastest: "basic" made the paper-size runner 5 % and its planner 12 % slower in two interleaved runs) and
    ``parallel`` runs independent nodes side by side (``ExecutionMode.ORT_PARALLEL`` with ``threads`` inter-op
    threads; 1.5-1.6 x slower). Both are there to be measured (``benchmarks/bench_deploy.py``).

    ``spin`` (ONNX Runtime's default) lets the worker threads busy-wait for the next operator instead of
    sleeping. The planner runs ~1,500 small operators per step, and waking a sleeping thread for each
    costs more than the second thread saves: on the 2-core development machine the paper-size planner
    took 7.1 ms with 2 spinning threads, 9.0 ms with 1 thread and 10.3 ms with 2 sleeping ones. Turn it
    off (``spin=False``) when the runner shares its cores with busier processes.
    """
    import onnxruntime as ort

    if optimization not in ORT_OPTIMIZATION:
        raise ValueError(f"{path}: optimization={optimization!r}, expected one of {list(ORT_OPTIMIZATION)}")
    level = "ORT_DISABLE_ALL" if optimization == "disable" else f"ORT_ENABLE_{optimization.upper()}"
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = threads if parallel else 1
    opts.execution_mode = ort.ExecutionMode.ORT_PARALLEL if parallel else ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = getattr(ort.GraphOptimizationLevel, level)
    opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
    if worker_cpus:
        if len(worker_cpus) != threads - 1:
            raise ValueError(f"{path}: {threads} threads need {threads - 1} worker CPUs, got {list(worker_cpus)}")
        # ORT numbers logical processors from 1; ";" separates threads.
        opts.add_session_config_entry("session.intra_op_thread_affinities", ";".join(str(c + 1) for c in worker_cpus))
    opts.log_severity_level = 3
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def check_cpus(cpus, threads: int) -> tuple[int, ...]:
    """``cpus`` as a tuple of ``threads`` distinct CPU ids this process may run on (empty: no pinning)."""
    try:
        cpus = tuple(int(c) for c in (cpus or ()))
    except (TypeError, ValueError) as e:
        raise ValueError(f"cpus={cpus!r}: expected a list of integer CPU ids, e.g. [0, 1] ({e})") from e
    if not cpus:
        return ()
    allowed = os.sched_getaffinity(0)
    if len(cpus) != threads or len(set(cpus)) != threads or not set(cpus) <= allowed:
        raise ValueError(
            f"cpus={list(cpus)}: need {threads} distinct CPU ids (one per thread) among the allowed {sorted(allowed)}"
        )
    return cpus


class OnnxBackend:
    """The exported encoder and planner graphs in ONNX Runtime.

    Args:
        encoder: path of ``encoder.onnx``.
        planner: path of ``planner.onnx``.
        threads: intra-op threads of the planner session.
        spin: let the planner's worker threads busy-wait (see :func:`ort_session`).
        encoder_threads: intra-op threads of the encoder session. One by default: the encoder runs on
            one frame per step (about 1 ms), and a second session's spinning workers would compete with
            the planner's for the same cores (on 2 cores the runner step took 17 ms instead of 9).
        cpus: pin the runner to these CPUs (0-based ids, one per planner thread): the thread that calls
            ``encode`` / ``plan`` to the first, ORT's workers to the rest. A main thread and a spinning
            worker that the scheduler never puts on one core made the paper-size planner 17 % faster on
            the 2-core development machine. Default: no pinning.
        optimization, parallel: the planner session's graph optimisation level and execution mode (see
            :func:`ort_session`; the defaults were the fastest).
    """

    name = "onnx"
    planner_inputs = PLANNER_INPUTS

    def __init__(
        self,
        encoder: str | Path,
        planner: str | Path,
        threads: int = 2,
        spin: bool = True,
        encoder_threads: int = 1,
        cpus: tuple[int, ...] | None = None,
        optimization: str = "all",
        parallel: bool = False,
    ):
        self.cpus = check_cpus(cpus, threads)
        self.encoder = ort_session(encoder, encoder_threads, spin, self.cpus[1:encoder_threads])
        self.planner = ort_session(planner, threads, spin, self.cpus[1:], optimization, parallel)
        self._pinned: set[int] = set()  # ids of the calling threads already pinned to cpus[0]
        self.planner_inputs = check_planner_inputs([i.name for i in self.planner.get_inputs()], str(planner))
        self.batch = int(self.planner.get_inputs()[PLANNER_INPUTS.index("noise")].shape[0])  # candidates exported

    def _pin_caller(self) -> None:
        if self.cpus and threading.get_ident() not in self._pinned:
            os.sched_setaffinity(0, {self.cpus[0]})  # 0 = the calling thread
            self._pinned.add(threading.get_ident())

    def encode(self, depth: np.ndarray, target: np.ndarray, target_seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._pin_caller()
        tokens, feats = [], []
        for i in range(depth.shape[0]):  # the graph is exported for one frame
            feeds = dict(zip(ENCODER_INPUTS, (depth[i], target[i], target_seen[i])))
            feeds = {k: np.ascontiguousarray(v[None, None], np.float32) for k, v in feeds.items()}
            tok, feat = self.encoder.run(list(ENCODER_OUTPUTS), feeds)
            tokens.append(tok[0, 0])
            feats.append(feat[0, 0])
        return np.stack(tokens), np.stack(feats)

    def plan(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        self._pin_caller()
        feeds = {k: np.ascontiguousarray(inputs[k], np.float32) for k in self.planner_inputs}
        if feeds["noise"].shape[0] != self.batch:
            raise ValueError(
                f"the exported planner takes {self.batch} candidate(s), got {feeds['noise'].shape[0]}: "
                f"export again with runner.candidates={feeds['noise'].shape[0]}"
            )
        action, waypoints = self.planner.run(list(PLANNER_OUTPUTS), feeds)
        return action, waypoints
