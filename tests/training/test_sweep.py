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
