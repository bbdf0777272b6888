"""The runner that drives the synthesizer's walks in a student-driven synthesis (:mod:`viden.demos.student`)."""

from __future__ import annotations

from viden.deploy.runner import PolicyRunner
from viden.sim.robots import get_robot


def runner(params) -> PolicyRunner:
    """An eager runner of ``params.checkpoint`` (a ``viden.demos.student.StudentParams``) with ``params.robot``'s
    limits and its EMA weights when ``params.ema``. No step is too slow: a simulated walk waits for the policy, so
    the walks are the same on any machine."""
    return PolicyRunner.from_checkpoint(params.checkpoint, get_robot(params.robot), params.ema, {"timeout_ms": 1e9})
