"""backend=onnx / openvino: the closed loop runs the exported artifact (as deploy.py ships it) through the runner."""

from __future__ import annotations

import numpy as np
import pytest

from viden.evaluation.closed_loop import run_trials
from viden.evaluation.policies import export_for_eval, load_runner
from viden.evaluation.suites import Trial, trial_seed


@pytest.mark.slow
def test_onnx_runner_drives_like_the_eager_one(tiny_ckpt, go2, scenes, tmp_path):
    folder = export_for_eval(str(tiny_ckpt), go2, tmp_path / "art")
    runner = load_runner(str(tiny_ckpt), go2, folder)
    assert runner.backend.name == "onnx" and runner.settings.timeout_ms >= 1e6  # sim time is not wall time
    scene = scenes.straight_ahead(time_limit=1.0)
    trials = [Trial(0, "easy", scene, 0, trial_seed(0, scene.name, 0))]
    eager = next(run_trials(trials, [str(tiny_ckpt)], go2))
    onnx = next(run_trials(trials, [str(tiny_ckpt)], go2, artifacts=[folder]))
    assert (onnx.outcome, onnx.frames) == (eager.outcome, eager.frames)
    np.testing.assert_allclose(onnx.trajectory, eager.trajectory, atol=1e-3)
    assert export_for_eval("straight", go2, tmp_path / "none") is None


def test_a_baseline_is_not_exported_and_loads_eagerly(baseline_ckpts, go2, tmp_path):
    ckpt = str(baseline_ckpts["vint_relative"])
    assert export_for_eval(ckpt, go2, tmp_path / "art") is None and not (tmp_path / "art").exists()
    runner = load_runner(ckpt, go2, None)
    assert runner.backend.name == "eager" and runner.observes


@pytest.mark.slow
def test_openvino_runner_drives_like_the_eager_one(tiny_ckpt, go2, scenes, tmp_path):
    folder = export_for_eval(str(tiny_ckpt), go2, tmp_path / "art")
    runner = load_runner(str(tiny_ckpt), go2, folder, backend="openvino")
    assert (runner.backend.name, runner.backend.precision) == ("openvino", "fp32")
    assert runner.settings.timeout_ms >= 1e6
    scene = scenes.straight_ahead(time_limit=1.0)
    trials = [Trial(0, "easy", scene, 0, trial_seed(0, scene.name, 0))]
    eager = next(run_trials(trials, [str(tiny_ckpt)], go2))
    openvino = next(run_trials(trials, [str(tiny_ckpt)], go2, artifacts=[folder], backend="openvino"))
    assert (openvino.outcome, openvino.frames) == (eager.outcome, eager.frames)
    np.testing.assert_allclose(openvino.trajectory, eager.trajectory, atol=1e-3)
    assert (folder / "openvino.yaml").is_file()  # converted once, cached beside the ONNX graphs
