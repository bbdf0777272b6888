"""The exported artifact: ONNX, TorchScript and eager agree; it runs without torch or the training code."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml

from viden.deploy.artifact import read_manifest
from viden.deploy.runner import PolicyRunner

TOL = 1e-4  # normalised action units


def drive(runner: PolicyRunner, n: int = 6):
    rng = np.random.default_rng(7)
    outs = []
    for i in range(n):
        depth = rng.uniform(0.3, 9.0, (32, 32)).astype(np.float32)
        target = np.array([3.0 + i, -1.0]) if i in (2, 3, 5) else None  # no goal/memory, seen, memory, seen
        outs.append(runner.step(depth, 0.1 * i, target=target, odom=np.array([0.1 * i, 0.0, 0.0])))
    return outs


def test_onnx_torchscript_and_eager_agree(artifact, tiny_ckpt, go2, record_property):
    slow_ok = {"timeout_ms": 1e6}  # a busy test machine must not turn the comparison into stops
    eager = drive(PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2, seed=3, settings=slow_ok))
    diffs = {}
    for backend in ("onnx", "torchscript"):
        outs = drive(PolicyRunner.from_artifact(artifact, backend, seed=3, settings=slow_ok))
        assert [o.reason for o in outs] == ["ok"] * len(outs)
        diffs[backend] = max(float(np.abs(a.action - b.action).max()) for a, b in zip(outs, eager))
        for a, b in zip(outs, eager):
            np.testing.assert_allclose(a.full, b.full, atol=1e-4)
    record_property("max_abs_diff", diffs)
    print(f"max |exported - eager| (normalised): {diffs}")
    assert max(diffs.values()) <= TOL
    assert [o.goal_mask for o in eager] == [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # masks and memory both exercised
    assert eager[4].target is None


def test_runner_yaml_describes_the_artifact(artifact):
    m = read_manifest(artifact)
    s = m["settings"]
    assert (s["robot"], s["beta"], s["goal_lambda"], s["context"], s["spacing"]) == ("go2", 0.1, 2.5, 2, 2)
    assert (s["horizon"], s["execute"], s["num_steps"], s["image_size"]) == (32, 16, 5, [32, 32])
    assert m["inputs"]["planner"]["frame_tokens"] == [1, 3, 32]
    assert m["inputs"]["encoder"]["depth"] == [1, 1, 1, 32, 32]
    assert m["outputs"]["planner"]["waypoints"] == [1, 32, 3]
    assert m["graphs"]["onnx"]["opset"] >= 17
    assert m["normalizer"]["speed"] == pytest.approx(0.15)
    assert set(m["checksums"]) == {"encoder.onnx", "planner.onnx", "encoder.pt", "planner.pt"}


def test_a_changed_graph_is_refused(artifact, tmp_path):
    import shutil

    copy = shutil.copytree(artifact, tmp_path / "copy")
    with open(copy / "planner.onnx", "ab") as f:
        f.write(b"x")
    with pytest.raises(ValueError, match=r"checksum of planner\.onnx"):
        read_manifest(copy)
    m = yaml.safe_load((copy / "runner.yaml").read_text())
    m["format"] = 99
    (copy / "runner.yaml").write_text(yaml.safe_dump(m))
    with pytest.raises(ValueError, match="format"):
        read_manifest(copy)


def _resave(folder, edit) -> None:
    """Edits ``folder``'s runner.yaml in place (as a person with a text editor would)."""
    m = yaml.safe_load((folder / "runner.yaml").read_text())
    edit(m)
    (folder / "runner.yaml").write_text(yaml.safe_dump(m, sort_keys=False))


def test_an_edited_runner_yaml_is_refused_like_a_changed_graph(artifact, tmp_path):
    import shutil

    from viden.deploy.artifact import ArtifactError

    copy = shutil.copytree(artifact, tmp_path / "copy")
    assert read_manifest(copy)["sha256"] == yaml.safe_load((artifact / "runner.yaml").read_text())["sha256"]
    _resave(copy, lambda m: m["settings"].update(beta=5.0))  # 5 m per frame for a 1 m/s robot at 10 Hz
    with pytest.raises(ArtifactError, match=r"runner\.yaml: field 'sha256' is '[0-9a-f]{64}' but the content's"):
        PolicyRunner.from_artifact(copy, "torchscript")
    (copy / "runner.yaml").write_text("settings: {beta: [unclosed\n")
    with pytest.raises(ArtifactError) as e:
        read_manifest(copy)
    assert str(e.value).startswith(f"{copy / 'runner.yaml'}: not a readable runner.yaml (") and "line 1" in str(e.value)


def test_a_beta_beyond_the_robots_speed_is_refused():
    from viden.deploy.settings import RunnerSettings

    assert RunnerSettings(beta=0.05, max_lin=1.0, rate_hz=10.0).beta == 0.05  # slower than the robot can: fine
    with pytest.raises(ValueError, match=r"beta=5\.0 m per step is more than the robot's max_lin / rate_hz = 1\.0 / "):
        RunnerSettings(beta=5.0, max_lin=1.0, rate_hz=10.0)


def test_deploy_never_writes_over_another_export_or_the_users_files(tiny_ckpt, tmp_path):
    from tests.deploy.conftest import compose, model_cfg, tiny_policy
    from viden.deploy.artifact import ArtifactError
    from viden.deploy.export import check_artifact_out, deploy
    from viden.deploy.settings import RunnerSettings
    from viden.models.io import save_policy

    out = tmp_path / "art"
    args = [f"out={out}", "formats=[torchscript]"]
    deploy(compose("deploy", [f"checkpoint={tiny_ckpt}", *args], tmp_path / "run1"))
    m = read_manifest(out)
    assert m["source"]["checkpoint"] == "tiny.ckpt"
    settings = RunnerSettings.from_dict(m["settings"])
    check_artifact_out(out, m["source"], settings, force=False)  # the same export again: allowed
    before = (out / "runner.yaml").read_bytes()
    other = save_policy(tmp_path / "other.ckpt", tiny_policy(seed=1), model_cfg(), {"data": {"context": 2}})
    with pytest.raises(ArtifactError) as e:
        deploy(compose("deploy", [f"checkpoint={other}", *args], tmp_path / "run3"))
    assert str(e.value) == (
        f"out={out}: holds the artifact of another checkpoint (tiny.ckpt), which the export would overwrite; "
        "refused (give another out=, or force=true to write over it)"
    )
    assert (out / "runner.yaml").read_bytes() == before
    deploy(compose("deploy", [f"checkpoint={other}", *args, "force=true"], tmp_path / "run4"))
    assert read_manifest(out)["source"]["checkpoint"] == "other.ckpt"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep\n")
    with pytest.raises(ArtifactError, match=r"holds files that are not this export's \(notes\.txt\)"):
        deploy(compose("deploy", [f"checkpoint={other}", f"out={mine}", "formats=[torchscript]"], tmp_path / "run5"))
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


BLOCKED = ("torch", "lightning", "pytorch_lightning", "viden.training", "viden.data.windows", "viden.data.datamodule",
           "viden.data.dataset", "viden.models", "hydra", "diffusers")  # fmt: skip


def run_with_blocked_imports(blocked: tuple[str, ...], body: str) -> subprocess.CompletedProcess:
    """Runs ``body`` (Python source, may use ``BLOCKED``) in a fresh interpreter where importing any of
    ``blocked`` (or a submodule) raises ImportError."""
    header = textwrap.dedent(
        f"""
        import sys
        BLOCKED = {blocked!r}
        class Blocker:
            def find_spec(self, name, path=None, target=None):
                if any(name == b or name.startswith(b + ".") for b in BLOCKED):
                    raise ImportError(f"blocked for this test: {{name}}")
        sys.meta_path.insert(0, Blocker())
        """
    )
    script = header + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)


def test_the_runners_selection_preference_travels_with_the_export(tiny_ckpt, tmp_path):
    """``runner=monitor runner.selection.prefer=policy`` (the vetoing safety layer, docs/findings/monitor-veto.md)
    is written into runner.yaml, and the runner made from the artifact selects by it."""
    from tests.deploy.conftest import compose
    from viden.deploy.export import deploy
    from viden.deploy.runner import PolicyRunner

    out = tmp_path / "art"
    overrides = [f"checkpoint={tiny_ckpt}", f"out={out}", "formats=[torchscript]", "runner=monitor"]
    deploy(compose("deploy", [*overrides, "runner.selection.prefer=policy"], tmp_path / "run"))
    m = read_manifest(out)
    assert m["settings"]["candidates"] == 8 and m["settings"]["selection"]["prefer"] == "policy"
    runner = PolicyRunner.from_artifact(out, "torchscript", threads=1)
    assert runner.settings.selection.prefer == "policy" and runner.settings.monitor.enabled


def test_onnx_runner_runs_without_torch_lightning_or_training_code(artifact):
    proc = run_with_blocked_imports(
        BLOCKED,
        f"""
        import numpy as np
        from viden.deploy.runner import PolicyRunner
        runner = PolicyRunner.from_artifact({str(artifact)!r}, "onnx")
        out = runner.step(np.full((32, 32), 3.0, np.float32), 0.0, target=np.array([4.0, 0.5]))
        assert not out.stop, out.reason
        assert out.waypoints.shape == (16, 3)
        loaded = [m for m in sys.modules if any(m == b or m.startswith(b + ".") for b in BLOCKED)]
        assert not loaded, loaded
        print("OK", out.waypoints[0].tolist())
        """,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.startswith("OK")


def test_no_deploy_module_imports_lightning_or_the_training_code():
    banned = ("lightning", "pytorch_lightning", "viden.training", "viden.data.windows", "viden.data.datamodule")
    modules = ["artifact", "backends", "context", "draw", "export", "graphs", "messages", "openvino_backend",
               "replay", "ros2", "runner", "safety", "settings", "torch_backends", "viewer"]  # fmt: skip
    body = f"""
        import importlib
        for m in {modules!r}:
            importlib.import_module("viden.deploy." + m)
        print("OK")
        """
    proc = run_with_blocked_imports(banned, body)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.startswith("OK")


def test_pinned_runner_pins_its_stepping_thread_and_plans_the_same(artifact):
    import os
    import threading

    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) < 2:
        pytest.skip("pinning two threads needs two CPUs")
    cpus = allowed[-2:]
    free = drive(PolicyRunner.from_artifact(artifact, "onnx", seed=3))
    seen = {}

    def work():  # in a thread of its own: pinning must not leak into the test process's main thread
        runner = PolicyRunner.from_artifact(artifact, "onnx", 2, cpus=cpus, seed=3)
        seen["outs"] = drive(runner)
        seen["affinity"] = os.sched_getaffinity(0)

    worker = threading.Thread(target=work)
    worker.start()
    worker.join()
    assert seen["affinity"] == {cpus[0]}
    assert os.sched_getaffinity(0) == set(allowed)
    for a, b in zip(seen["outs"], free):
        np.testing.assert_allclose(a.action, b.action, atol=1e-6)


@pytest.mark.parametrize(
    ("cpus", "backend", "match"),
    [
        ([0], "onnx", "need 2 distinct CPU ids"),
        ([0, 0], "onnx", "distinct"),
        (["0", "x"], "onnx", r"cpus=\['0', 'x'\]: expected a list of integer CPU ids"),
        ([0, 1], "torchscript", "ONNX Runtime"),
    ],
)
def test_bad_cpus_are_refused(artifact, cpus, backend, match):
    with pytest.raises(ValueError, match=match):
        PolicyRunner.from_artifact(artifact, backend, 2, cpus=cpus)
