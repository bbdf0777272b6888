"""Closed-loop trials in the rerun viewer: a saved recording read back holds every trial's entities with the trial's
own frame count, the candidates, the stops, and the traces come back from worker processes."""

from __future__ import annotations

import numpy as np

from viden.evaluation.closed_loop import run_trial, run_trials
from viden.evaluation.reference import StraightPolicy
from viden.evaluation.suites import Trial, trial_seed
from viden.evaluation.viewer import TraceRecorder, log_result
from viden.viewer import frame_counts, recording


def _trial(scene, run=0, model=0):
    return Trial(model, scene.level, scene, run, trial_seed(0, scene.name, run))


def _traced(policy, trial, robot):
    return run_trial(policy, trial, robot, trace=TraceRecorder(policy.settings.camera, policy.settings.max_depth))


def _column(path, entity: str, column: str) -> list:
    """Every row's value of one component column of ``entity`` in a saved recording, in frame order."""
    from rerun.chunk import RrdReader

    rows = []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.entity_path == entity and column in batch.schema.names:
            rows += list(zip(batch.column("frame").to_pylist(), batch.column(column).to_pylist()))
    return [v for _, v in sorted(rows, key=lambda r: r[0])]


def test_a_trial_logs_its_world_robot_plan_and_stops(go2, scenes, tmp_path):
    class Stopper(StraightPolicy):
        def step(self, depth, stamp, **kw):
            out = super().step(depth, stamp)
            out.stop, out.reason = True, "test stop"
            return out

    aside, stopped = scenes.aside(time_limit=3.0), scenes.straight_ahead(name="stopped", time_limit=1.0)
    drives = _traced(StraightPolicy.for_robot(go2), _trial(aside), go2)
    stops = _traced(Stopper.for_robot(go2), _trial(stopped), go2)
    assert (drives.frames, stops.frames, stops.stops) == (30, 10, 10)  # 3 s and 1 s at 10 Hz
    assert drives.trace.depth.shape == (30, 96, 96) and drives.trace.depth.dtype == np.uint16
    with recording("viden-eval", True, tmp_path / "trials.rrd") as rec:
        log_result(rec, drives, aside, go2)
        log_result(rec, stops, stopped, go2)
    counts = frame_counts(tmp_path / "trials.rrd")
    a, s = "/m0/easy/aside/run_0", "/m0/easy/stopped/run_0"
    assert counts[f"{a}/world/obstacles/boxes"] == 0  # static: the fence
    assert counts[f"{a}/world/human"] == counts[f"{a}/world/robot/camera/depth"] == 30
    assert counts[f"{a}/world/robot"] == 31  # every frame and the end pose
    assert counts[f"{a}/world/robot/plan/executed"] == counts[f"{a}/world/robot/plan/candidates"] == 30
    assert counts[f"{a}/status"] == 1 and counts[f"{a}/world/path"] == 0  # only the outcome; the static path
    assert counts[f"{s}/status"] == 11  # ten stops and the outcome
    lines = _column(tmp_path / "trials.rrd", f"{s}/status", "TextLog:text")
    assert lines == [["stop: test stop"]] * 10 + [["timeout after 1 s (10 stops of 10 frames)"]]
    outcome = _column(tmp_path / "trials.rrd", f"{a}/status", "TextLog:text")
    assert outcome == [["timeout after 3 s (0 stops of 30 frames)"]]


def test_eval_viewer_rerun_saves_every_trial_with_its_candidates(tiny_ckpt, scene_folder, tmp_path, helpers):
    from rerun.chunk import RrdReader

    from viden.evaluation.run import evaluate
    from viden.video import count_frames

    out, rrd = tmp_path / "eval", tmp_path / "eval.rrd"
    overrides = ["workers=1", "progress=false", "backend=eager", f"checkpoints=[{tiny_ckpt},straight]",
                 "rows=[{candidates:3}]", "suite=scenes", f"suite.path={scene_folder}", "runs=1", "gifs=1",
                 "trajectory_plots=false", "viewer=rerun", f"viewer.save={rrd}"]  # fmt: skip
    rows = evaluate(helpers.compose_config("eval", overrides, out))["trials"]
    assert len(rows) == 4
    counts = frame_counts(rrd)
    for r in rows:
        trial = f"/m{r['model']}/{r['level']}/{r['scene']}/run_{r['run']}"
        assert counts[f"{trial}/world/robot"] == r["frames"] + 1
        assert counts[f"{trial}/world/robot/plan/candidates"] == counts[f"{trial}/world/human"] == r["frames"]
    assert counts["/m1/moderate/blocked/run_0/world/obstacles/boxes"] == 0  # the crate and the fence, static
    strips = _column(rrd, "/m0/easy/ahead/run_0/world/robot/plan/candidates", "LineStrips3D:strips")
    assert {len(s) for s in strips if s is not None} == {3}  # the tiny ViDEN's three candidates, every plan
    assert len(_column(rrd, "/m1/easy/ahead/run_0/world/robot/plan/candidates", "LineStrips3D:strips")) == 0
    assert len(RrdReader(str(rrd)).blueprints()) == 1  # one tab per trial
    ahead = next(r for r in rows if r["model"] == 0 and r["scene"] == "ahead")
    assert ahead["gif"] == "m0_ahead_run0.mp4" and count_frames(out / "gifs" / ahead["gif"]) == ahead["frames"]


def test_traces_come_back_from_worker_processes(go2, scenes):
    trials = [_trial(scenes.aside(time_limit=2.0)), _trial(scenes.blocked(time_limit=2.0))]
    results = list(run_trials(trials, ["straight"], go2, workers=2, trace=True, trace_depth=False))
    assert sorted(r.scene for r in results) == ["aside", "blocked"]
    for r in results:
        assert len(r.trace.outputs) == len(r.trace.time) == r.frames > 0 and r.trace.depth is None
        assert "trace" not in r.row()
