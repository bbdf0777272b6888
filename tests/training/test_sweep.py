"""The command line: `python train.py -m model=viden,viden_simplified experiment=tiny` runs a two-job sweep; the
submitit launchers: `hydra/launcher=submitit_local` runs one on this machine, and `hydra/launcher=submitit_slurm`
writes the sbatch script of the Table I sweep (read here without a cluster)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_multirun_sweep_writes_one_checkpoint_per_job(tiny_demo_file, tmp_path):
    cmd = [
        sys.executable,
        "train.py",
        "-m",
        "model=viden,viden_simplified",
        "experiment=tiny",
        "data=h5",
        f"data.path={tiny_demo_file}",
        "logger=none",
        f"paths.log_dir={tmp_path}",
    ]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    jobs = sorted(p for p in (tmp_path / "train" / "multirun").glob("*/*") if p.is_dir())
    assert len(jobs) == 2, jobs
    for job in jobs:
        assert (job / "checkpoints" / "last.ckpt").is_file()
    overrides = sorted((job / ".hydra" / "overrides.yaml").read_text() for job in jobs)
    assert "model=viden\n" in overrides[0] and "model=viden_simplified" in overrides[1]


@pytest.mark.slow
def test_a_sweep_started_again_skips_the_finished_jobs(tiny_demo_file, tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "train.py", "-m", "model=viden,bc_convmlp", "experiment=tiny", "data=h5",
           f"data.path={tiny_demo_file}", "logger=none", f"hydra.sweep.dir={sweep}", "resume=true"]  # fmt: skip
    first = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-3000:]
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert [p.name for p in jobs] == ["0_data=h5,logger=none,model=viden", "1_data=h5,logger=none,model=bc_convmlp"]
    stamps = [(job / "checkpoints" / "last.ckpt").stat().st_mtime_ns for job in jobs]
    again = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    for job in jobs:  # each job says so, in its log and at the terminal
        assert "already holds this run, finished: nothing to do" in (job / "train.log").read_text()
        assert f"train: {job} already holds this run" in again.stdout
    assert [(job / "checkpoints" / "last.ckpt").stat().st_mtime_ns for job in jobs] == stamps


def _sbatch(monkeypatch, tmp_path: Path, *overrides: str) -> tuple[str, list]:
    """The sbatch script and the job overrides that ``hydra/launcher=submitit_slurm`` submits for a sweep of
    ``model=viden,bc_convmlp``; ``sbatch`` itself is not called (nor needed: submitit only looks for ``srun``)."""
    import submitit
    from hydra.utils import instantiate

    from tests.conftest import compose_config

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 1\n")
    (bin_dir / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    sweep = tmp_path / "sweep"
    cfg = compose_config("train", ["hydra/launcher=submitit_slurm", "data=h5", "data.path=x.h5",
                                   f"hydra.sweep.dir={sweep}", *overrides], sweep / "0")  # fmt: skip
    launcher = instantiate(cfg.hydra.launcher)
    launcher.setup(hydra_context=None, task_function=None, config=cfg)
    submitted = {}

    def map_array(executor, fn, *args):
        submitted.update(executor=executor, overrides=list(args[0]))
        return []

    monkeypatch.setattr(submitit.AutoExecutor, "map_array", map_array)
    assert launcher.launch([["model=viden"], ["model=bc_convmlp"]], 0) == []
    executor = submitted["executor"]._executor
    assert executor.max_num_timeout == 3  # a job stopped at its time limit is submitted again
    return executor._make_submission_file_text("python -u -m submitit.core._submit", "0"), submitted["overrides"]


def test_the_slurm_launcher_gives_each_table1_job_one_gpu(monkeypatch, tmp_path):
    script, overrides = _sbatch(monkeypatch, tmp_path, "experiment=paper")
    lines = set(script.splitlines())
    for line in ("--gpus-per-node=1", "--ntasks-per-node=1", "--nodes=1", "--cpus-per-task=6", "--mem=32GB",
                 "--time=240", "--signal=USR2@120", "--job-name=train"):  # fmt: skip
        assert f"#SBATCH {line}" in lines, (line, script)
    assert overrides == [["model=viden"], ["model=bc_convmlp"]]
    assert f"--output {tmp_path}/sweep/.submitit/%j/%j_%t_log.out" in script  # logs beside the sweep's jobs


def test_the_slurm_launcher_gives_a_ddp_job_one_task_per_gpu(monkeypatch, tmp_path):
    script, _ = _sbatch(monkeypatch, tmp_path, "experiment=paper", "trainer=ddp", "trainer.devices=4",
                        "trainer.num_nodes=2")  # fmt: skip
    lines = set(script.splitlines())
    assert {"#SBATCH --gpus-per-node=4", "#SBATCH --ntasks-per-node=4", "#SBATCH --nodes=2"} <= lines, script


@pytest.mark.slow
def test_a_submitit_local_sweep_runs_two_jobs_to_their_checkpoints(tiny_demo_file, tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "train.py", "-m", "hydra/launcher=submitit_local", "model=viden,bc_convmlp",
           "experiment=tiny", "data=h5", f"data.path={tiny_demo_file}", "logger=none",
           f"hydra.sweep.dir={sweep}"]  # fmt: skip
    env = dict(os.environ, OMP_NUM_THREADS="1")
    done = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert [p.name for p in jobs] == ["0_data=h5,logger=none,model=viden", "1_data=h5,logger=none,model=bc_convmlp"]
    for job in jobs:
        assert torch.load(job / "checkpoints" / "last.ckpt", weights_only=True)["global_step"] == 6
        record = json.loads((job / "run.json").read_text())
        assert record["finished"] is True and record["last_ckpt"] == str(job / "checkpoints" / "last.ckpt")
    logs = sorted((sweep / ".submitit").glob("*/*_0_log.out"))
    assert len(logs) == 2  # each job ran as a submitit job of its own
    assert all("train finished: run folder" in log.read_text() for log in logs)
