"""The command line: `python train.py -m model=viden,viden_simplified experiment=tiny` runs a two-job sweep."""

import subprocess
import sys
from pathlib import Path

import pytest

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
