"""The OpenVINO backend: the artifact's ONNX graphs as cached IR, within 1e-4 of eager PyTorch in fp32."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml

from tests.deploy.test_export import BLOCKED, TOL, drive, run_with_blocked_imports
from viden.deploy import artifact as artifact_files
from viden.deploy.artifact import IR_RECORD
from viden.deploy.backends import PLANNER_INPUTS
from viden.deploy.runner import PolicyRunner

SLOW_OK = {"timeout_ms": 1e6}  # a busy test machine must not turn the comparison into stops
IR_FILES = {"encoder.xml", "encoder.bin", "planner.xml", "planner.bin", IR_RECORD}


@pytest.fixture
def folder(artifact, tmp_path):
    """A copy of the session's artifact (ONNX + TorchScript, no IR yet), for the IR cache to be written into."""
    return shutil.copytree(artifact, tmp_path / "artifact")


def _no_conversion(monkeypatch):
    """Makes any ONNX -> IR conversion fail the test."""
    import openvino

    def refuse(*args, **kwargs):
        raise AssertionError("converted again")

    monkeypatch.setattr(openvino, "convert_model", refuse)


def test_openvino_fp32_agrees_with_eager(folder, tiny_ckpt, go2, record_property):
    eager = drive(PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2, seed=3, settings=SLOW_OK))
    runner = PolicyRunner.from_artifact(folder, "openvino", 2, seed=3, settings=SLOW_OK)
    assert (runner.backend.name, runner.backend.precision, runner.backend.batch) == ("openvino", "fp32", 1)
    outs = drive(runner)
    assert [o.reason for o in outs] == ["ok"] * len(outs)
    diff = max(float(np.abs(a.action - b.action).max()) for a, b in zip(outs, eager))
    for a, b in zip(outs, eager):
        np.testing.assert_allclose(a.full, b.full, atol=1e-4)
    record_property("max_abs_diff", diff)
    print(f"max |openvino fp32 - eager| (normalised): {diff:.2e}")
    assert diff <= TOL
    assert [o.goal_mask for o in eager] == [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # masks and memory both exercised


def test_every_candidate_agrees_with_eager(k4):
    policy, settings, folder = k4
    assert {p.name for p in folder.iterdir()} >= IR_FILES  # converted at export
    runner = PolicyRunner.from_artifact(folder, "openvino", threads=1, seed=5)
    eager = PolicyRunner.from_policy(policy, settings, seed=5)
    assert runner.backend.batch == 4
    rng = np.random.default_rng(0)
    for i in range(3):
        depth = rng.uniform(0.5, 9.0, (32, 32)).astype(np.float32)
        a, b = (x.step(depth, 0.1 * i, target=np.array([3.0, 0.5])) for x in (runner, eager))
        assert a.candidates.shape == (4, 32, 3)
        np.testing.assert_allclose(a.candidates, b.candidates, atol=1e-4)
        assert not np.allclose(a.candidates[0], a.candidates[1])  # four different samples
    with pytest.raises(ValueError, match=r"export again with runner\.candidates=1"):
        PolicyRunner.from_artifact(folder, "openvino", threads=1, settings={"candidates": 1})
    feeds = {name: np.zeros((1, 1), np.float32) for name in PLANNER_INPUTS}
    with pytest.raises(ValueError, match=r"takes 4 candidate\(s\), got 1"):
        runner.backend.plan({**feeds, "noise": np.zeros((1, 32, 4), np.float32)})


def test_ir_is_cached_in_the_folder_and_reused(folder, monkeypatch):
    first = drive(PolicyRunner.from_artifact(folder, "openvino", 1, seed=3, settings=SLOW_OK))
    assert {p.name for p in folder.iterdir()} >= IR_FILES
    assert not list(folder.glob("*.tmp*"))  # nothing left of the temporary files
    record = yaml.safe_load((folder / IR_RECORD).read_text())
    assert set(record["graphs"]) == {"encoder", "planner"}
    assert record["graphs"]["planner"]["onnx"] == "planner.onnx"
    assert set(record["graphs"]["planner"]["files"]) == {"planner.xml", "planner.bin"}
    with monkeypatch.context() as m:  # a second load reads the IR and converts nothing
        _no_conversion(m)
        again = drive(PolicyRunner.from_artifact(folder, "openvino", 1, seed=3, settings=SLOW_OK))
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.action, b.action)


@pytest.mark.parametrize("stale", ["weights", "version"])
def test_stale_ir_is_converted_again(folder, stale):
    PolicyRunner.from_artifact(folder, "openvino", 1, warmup=False)
    if stale == "weights":
        with open(folder / "planner.bin", "r+b") as f:  # a corrupt cache file
            f.write(b"\0" * 64)
    else:
        record = yaml.safe_load((folder / IR_RECORD).read_text())
        record["openvino"] = "2020.1"  # converted by another OpenVINO
        (folder / IR_RECORD).write_text(yaml.safe_dump(record))
    before = (folder / IR_RECORD).read_text()
    out = drive(PolicyRunner.from_artifact(folder, "openvino", 1, seed=3, settings=SLOW_OK))
    assert [o.reason for o in out] == ["ok"] * len(out)
    record = yaml.safe_load((folder / IR_RECORD).read_text())
    assert (folder / IR_RECORD).read_text() != before and record["openvino"] != "2020.1"


def test_a_folder_that_cannot_be_written_converts_in_memory(folder, monkeypatch, caplog):
    def read_only(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(artifact_files, "_write_ir", read_only)
    with caplog.at_level("WARNING", logger="viden.deploy.artifact"):
        out = drive(PolicyRunner.from_artifact(folder, "openvino", 1, settings=SLOW_OK))
    assert [o.reason for o in out] == ["ok"] * len(out)
    assert "cannot cache OpenVINO IR" in caplog.text and not (folder / IR_RECORD).exists()


def _cpu_has_bf16() -> bool:
    from viden.deploy.openvino_backend import import_openvino

    return "BF16" in import_openvino().Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")


def test_bf16_is_an_explicit_option(folder, record_property):
    if not _cpu_has_bf16():  # an AVX2 CPU: the plugin would compile float32, and the runner says so
        with pytest.raises(ValueError, match=r"precision='bf16': OpenVINO's CPU plugin compiled f32 on this CPU"):
            PolicyRunner.from_artifact(folder, "openvino", 1, settings=SLOW_OK, precision="bf16")
        return
    fp32 = drive(PolicyRunner.from_artifact(folder, "openvino", 1, seed=3, settings=SLOW_OK))
    runner = PolicyRunner.from_artifact(folder, "openvino", 1, seed=3, settings=SLOW_OK, precision="bf16")
    compiled = runner.backend.planner.get_compiled_model()
    assert str(compiled.get_property("INFERENCE_PRECISION_HINT")) == "<Type: 'bfloat16'>"
    outs = drive(runner)
    assert [o.reason for o in outs] == ["ok"] * len(outs)
    diff = max(float(np.abs(a.action - b.action).max()) for a, b in zip(outs, fp32))
    record_property("bf16_max_abs_diff", diff)
    print(f"max |openvino bf16 - fp32| (normalised): {diff:.2e}")
    assert diff > TOL  # it runs in bfloat16 ...
    assert all(np.isfinite(o.full).all() for o in outs)  # ... and plans


@pytest.mark.parametrize(
    ("backend", "kwargs", "match"),
    [
        ("onnx", {"precision": "bf16"}, "only the 'openvino' backend has a precision option"),
        ("openvino", {"precision": "fp16"}, r"precision='fp16': expected one of \['bf16', 'fp32'\]"),
        ("openvino", {"cpus": [0, 1]}, "pinning is an ONNX Runtime option"),
        ("tensorrt", {}, r"unknown backend 'tensorrt'; expected one of \['onnx', 'openvino', 'torchscript'\]"),
    ],
)
def test_bad_options_are_refused(artifact, backend, kwargs, match):
    with pytest.raises(ValueError, match=match):
        PolicyRunner.from_artifact(artifact, backend, 2, **kwargs)


def test_openvino_runner_runs_without_torch_lightning_or_training_code(folder):
    proc = run_with_blocked_imports(
        BLOCKED,
        f"""
        import os
        import numpy as np
        from viden.deploy.runner import PolicyRunner
        runner = PolicyRunner.from_artifact({str(folder)!r}, "openvino", 1)
        out = runner.step(np.full((32, 32), 3.0, np.float32), 0.0, target=np.array([4.0, 0.5]))
        assert not out.stop, out.reason
        assert out.waypoints.shape == (16, 3)
        loaded = [m for m in sys.modules if any(m == b or m.startswith(b + ".") for b in BLOCKED)]
        assert not loaded, loaded
        assert os.environ["OPENVINO_TELEMETRY_OPTOUT"] == "1"
        print("OK", out.waypoints[0].tolist())
        """,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.startswith("OK")
