"""Student-driven synthesis: a policy drives parts of the operator's walks, the operator takes over, and only the
operator's steps become labels (viden.demos.student)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.cli import summarize
from viden.data.dataset import WindowDataset
from viden.data.windows import WindowConfig
from viden.demofile.file import DemoFile
from viden.demos.demonstrator import WalkerParams
from viden.demos.operator import Operator, OperatorParams
from viden.demos.student import Student, StudentParams
from viden.demos.synth import SYNTH_SOURCE, SynthSettings, sensor, synth_source, synthesize
from viden.sim.suites import easy, moderate
from viden.sim.world import World

CAM = Intrinsics.zed_mini(32, 32)


@dataclass
class _Limits:
    takeover_m: float


class Scripted:
    """A stand-in for :class:`viden.demos.student.Student` that drives straight ahead from the walk's start for
    ``drive_s`` seconds (the operator's interface to a student, without a network)."""

    def __init__(self, drive_s: float, takeover_m: float = 0.45) -> None:
        self.p, self.drive_s, self.until, self.planned = _Limits(takeover_m), drive_s, -1.0, 0

    def begin(self, rng, camera_height):
        self.until = self.drive_s

    def plan(self, depth, t, target, box, pose):
        self.planned += 1  # it sees every frame, driving or not
        return np.stack([np.linspace(0.1, 3.2, 32), np.zeros(32), np.zeros(32)], -1)

    def driving(self, t, rng):
        return t < self.until

    def take_over(self):
        self.until = -1.0


def _walk(scene, student, seed=0):
    world = World(scene)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([seed]).spawn(3)]
    settings = SynthSettings(camera=CAM)
    operator = Operator(WalkerParams(), OperatorParams(drift_rate=0.0), CAM)
    start = np.array(
        [*scene.robot_start[:2], math.atan2(*(np.subtract(scene.target.start, scene.robot_start[:2]))[::-1])]
    )
    return operator.walk(world, rngs[0], start, sensor(world, settings, rngs[1], rngs[2]), "target", student), world


def test_the_students_segment_is_recorded_as_not_demonstrated_and_walked_at_the_operators_acceleration():
    student = Scripted(drive_s=1.0)
    walk, _ = _walk(easy(0, 1)[0], student)
    d = walk.frames["demonstrated"]
    assert d.dtype == bool and d.shape == (len(walk),)
    np.testing.assert_array_equal(d[:10], False)  # stamps 0.0 .. 0.9 s: the student's
    assert d[10:].all()  # then the operator's, to the end
    assert student.planned == len(walk) - 1  # every frame but the last, whose step is never taken
    # from rest at 0.8 m/s^2 (below every cruise speed within 1 s): frame j moves 0.08 j m/s for 0.1 s
    steps = np.hypot(*np.diff(walk.pose[:11, :2], axis=0).T)
    np.testing.assert_allclose(steps, 0.008 * np.arange(1, 11), atol=1e-9)


def test_the_operator_takes_over_before_the_student_comes_too_close():
    """Facing the human across moderate's obstacle, a student that drives straight on for 30 s is stopped short of
    it: no step it drove ends within takeover_m of an obstacle, and the operator walks on to the human."""
    scene = moderate(0, 1)[0]
    student = Scripted(drive_s=30.0, takeover_m=0.6)
    walk, world = _walk(scene, student)
    assert walk is not None  # the operator walked on and reached the human
    d = walk.frames["demonstrated"]
    k = int(np.argmax(d))  # the takeover
    assert 0 < k < len(walk) - 1 and d[k:].all()
    clear = world.clearance(walk.pose[1 : k + 1, :2], include_target=False)
    assert (clear >= 0.6).all()
    assert world.clearance(walk.pose[0, :2], include_target=False) > 1.0  # it started well clear
    ahead = world.clearance(walk.pose[k, :2] + 0.2 * np.array([math.cos(walk.pose[k, 2]), math.sin(walk.pose[k, 2])]))
    assert ahead < 0.6 + 0.2  # it was stopped heading at the obstacle


def test_without_a_student_the_walk_is_the_operators_own():
    a, _ = _walk(easy(0, 1)[0], None)
    b, _ = _walk(easy(0, 1)[0], None)
    assert "demonstrated" not in a.frames
    np.testing.assert_array_equal(a.pose, b.pose)


def test_student_settings_are_checked_naming_the_field(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"data.synth.student.checkpoint: .*nope.ckpt is not a file"):
        StudentParams(str(tmp_path / "nope.ckpt"))
    ckpt = tmp_path / "x.ckpt"
    ckpt.write_bytes(b"0")
    with pytest.raises(ValueError, match=r"drive_s must be \(min, max\)"):
        StudentParams(str(ckpt), drive_s=(2.0, 1.0))
    with pytest.raises(ValueError, match="unknown keys \\['speed'\\]"):
        StudentParams.from_dict({"checkpoint": str(ckpt), "speed": 1})
    assert StudentParams.from_dict({"checkpoint": None, "rate": 0.3}) is None
    with pytest.raises(ValueError, match=r"data.synth.student.planner: cannot import 'no_such.module.runner'"):
        Student(StudentParams(str(ckpt), planner="no_such.module.runner"), 0.1)
    with pytest.raises(ValueError, match="only the reactive operator takes a student"):
        SynthSettings(operator="planner", student=StudentParams(str(ckpt)))


@pytest.fixture(scope="module")
def student_ckpt(tmp_path_factory):
    """A tiny ViDEN-M trained 2 steps (its memory inputs run in the loop as on the robot)."""
    from tests.training.conftest import tiny_start

    return tiny_start(tmp_path_factory.mktemp("student"), "viden_m")[1]


def test_a_checkpoint_drives_synthesized_walks_and_only_the_operators_steps_are_labels(student_ckpt, tmp_path):
    student = {"checkpoint": str(student_ckpt), "start_prob": 1.0, "rate": 0.5}
    path = synthesize(tmp_path / "s.h5", 2, seed=3, explore_fraction=0.5, image_size=(32, 32), student=student,
                      progress=False)  # fmt: skip
    fields = StudentParams.from_dict(student).source_fields()
    assert len(fields["checkpoint"]) == 64  # the checkpoint by its bytes
    assert synth_source(student=student) != SYNTH_SOURCE and '"student"' in synth_source(student=student)
    with DemoFile(path) as f:
        assert f.source == synth_source(student=student)
        driven = [f.arrays(d)["demonstrated"] for d in f.demo_ids]
    assert all(not d[0] for d in driven)  # start_prob 1: each walk begins with the student driving
    assert all(d.any() for d in driven)  # and the operator drives too
    s = summarize(path)
    assert s["student_fraction"] == pytest.approx(sum((~d).sum() for d in driven) / s["frames"])
    ds = WindowDataset([path], window=WindowConfig(context=2, horizon=8, min_future=4), image_size=(32, 32))
    _, masks = ds.labels()
    for i in range(len(ds)):
        (_, did), t = ds.sample_ref(i)
        n = int(masks[i].sum())
        assert n >= 4 and driven[int(did[-1])][t : t + n].all()  # every labelled step was the operator's


@pytest.mark.slow
def test_student_driven_walks_are_the_same_for_any_number_of_workers(student_ckpt, tmp_path):
    student = {"checkpoint": str(student_ckpt), "start_prob": 1.0, "rate": 0.5}
    made = [
        synthesize(tmp_path / f"w{n}.h5", 2, seed=3, explore_fraction=0.5, image_size=(32, 32), student=student,
                   progress=False, workers=n)
        for n in (1, 2)
    ]  # fmt: skip
    with DemoFile(made[0]) as a, DemoFile(made[1]) as b:
        for did in a.demo_ids:  # one policy thread everywhere: the same walks
            np.testing.assert_array_equal(a.arrays(did)["pose"], b.arrays(did)["pose"])
            np.testing.assert_array_equal(a.arrays(did)["demonstrated"], b.arrays(did)["demonstrated"])
