"""DDP on CPU (gloo): ``python train.py experiment=tiny trainer=ddp trainer.devices=2 trainer.accelerator=cpu``.

The slow tests start the script (Lightning starts the second rank by running the command line again) and look inside
the ranks through ``tests/training/ddp_probe.py``:

- the two ranks draw disjoint halves of the training windows, and train on exactly those;
- rank 0 writes every checkpoint, rank 1 none;
- the normaliser is the same, bit for bit, on both ranks and in a single-process run from the same seed (it is
  fitted on the training split before training);
- the EMA weights are the same, bit for bit, on both ranks; against one process they match to float rounding only
  where one process sees the same global batch and the loss is the mean of per-sample losses with no random draws
  (``ddp_probe.PlainPolicy``): the single-process run is ``trainer.devices=1`` (DistributedSampler of one replica:
  its batch of 8 is the union of the two ranks' batches of 4) with ``data.batch_size=8``, and after 6 steps every
  EMA weight is within ``EMA_ATOL`` of it (measured: 1.5e-8, while the EMA trails the trained weights by up to
  7.5e-4). The models' own losses divide by the batch's count of valid label steps and the diffusion ViDEN draws
  noise per batch position, so for them the two runs differ: for the ViDEN the test checks the ranks against each
  other;
- ``resume=true`` continues a DDP run stopped at step 2 from its ``last.ckpt`` to step 6, on both ranks.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import lightning as L
import pytest
import torch
from lightning.pytorch.strategies import DDPStrategy
from omegaconf import open_dict, read_write

from viden.training.distributed import is_rank_zero, refuse_relaunch_in_sweep, trainer_overrides
from viden.training.train import RUN_RECORD, train

REPO = Path(__file__).resolve().parents[2]
EMA_ATOL = 1e-6  # |EMA weight, two ranks x 4 - EMA weight, one process x 8| after 6 steps at lr 1e-3
DDP = ["trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu"]
PROBE = "tests.training.ddp_probe"


def run_train(*overrides: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    """``python train.py <overrides>`` from the repository root, one thread per rank; the whole process group (the
    ranks Lightning starts) is killed if it outlives ``timeout`` seconds."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "train.py", *overrides]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{' '.join(cmd)} ran past {timeout} s:\n{err[-3000:]}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def tiny(demo_file: Path, run: Path, *more: str) -> list[str]:
    return ["experiment=tiny", "data=h5", f"data.path={demo_file}", f"hydra.run.dir={run}", *more]


def probe(folder: Path) -> list[str]:
    return [f"+callbacks.probe._target_={PROBE}.RankProbe", f"+callbacks.probe.folder={folder}"]


def read_probe(folder: Path, rank: int) -> tuple[dict, dict]:
    return json.loads((folder / f"rank{rank}.json").read_text()), torch.load(folder / f"rank{rank}.pt")


def summaries(done: subprocess.CompletedProcess) -> int:
    """How many summary lines a run printed (the logged copies, also on stdout, start with the log's prefix)."""
    return sum(line.startswith("train finished: run folder") for line in done.stdout.splitlines())


def logged(run: Path, name: str) -> list[float]:
    """The values of ``name`` in the run's ``csv/metrics.csv``, in step order."""
    import csv

    with open(run / "csv" / "metrics.csv") as f:
        return [float(row[name]) for row in csv.DictReader(f) if row.get(name)]


def test_rank_zero_is_where_no_launcher_variable_names_another_rank():
    assert is_rank_zero({}) and is_rank_zero({"LOCAL_RANK": "0", "NODE_RANK": "0", "RANK": "0"})
    for name in ("RANK", "LOCAL_RANK", "NODE_RANK", "GROUP_RANK", "SLURM_PROCID", "JSM_NAMESPACE_RANK"):
        assert not is_rank_zero({name: "1"}), name
    assert not is_rank_zero({"LOCAL_RANK": "0", "NODE_RANK": "1"})  # the first process of the second node


def test_sync_batchnorm_is_turned_off_where_there_is_no_cuda():
    assert trainer_overrides({"sync_batchnorm": True, "accelerator": "cpu"}) == {"sync_batchnorm": False}
    assert trainer_overrides({"sync_batchnorm": False, "accelerator": "cpu"}) == {}
    gpu = trainer_overrides({"sync_batchnorm": True, "accelerator": "gpu"})
    assert gpu == ({} if torch.cuda.is_available() else {"sync_batchnorm": False})


def _hydra_mode(cfg, mode: str) -> None:
    """Sets ``hydra.mode`` of a composed config (``RUN`` / ``MULTIRUN``) as Hydra's launcher would."""
    from hydra.core.hydra_config import HydraConfig

    with read_write(cfg.hydra), open_dict(cfg.hydra):
        cfg.hydra.mode = mode
    HydraConfig.instance().set_config(cfg)


def test_a_relaunching_ddp_run_inside_a_sweep_is_refused(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "logger=none", *DDP))
    _hydra_mode(cfg, "MULTIRUN")
    with pytest.raises(ValueError, match=r"runs the whole sweep in each of them.*submitit_slurm"):
        train(cfg)
    assert not (tmp_path / "run" / RUN_RECORD).exists()  # refused before anything was written
    refuse_relaunch_in_sweep(L.Trainer(devices=1, accelerator="cpu", logger=False))  # a one-process job of a sweep
    _hydra_mode(cfg, "RUN")
    refuse_relaunch_in_sweep(L.Trainer(strategy=DDPStrategy(), devices=2, accelerator="cpu", logger=False))


@pytest.mark.slow
def test_two_ranks_shard_the_windows_and_match_one_process(tiny_demo_file, tmp_path):
    plain = ["model=bc_convmlp", f"model._target_={PROBE}.PlainPolicy", "logger=csv", "trainer.precision=32-true"]
    two = run_train(*tiny(tiny_demo_file, tmp_path / "ddp", *plain, *DDP, *probe(tmp_path / "probe2")))
    assert two.returncode == 0, two.stderr[-3000:]
    one = ["trainer=ddp", "trainer.devices=1", "trainer.accelerator=cpu", "data.batch_size=8"]
    single = run_train(*tiny(tiny_demo_file, tmp_path / "one", *plain, *one, *probe(tmp_path / "probe1")))
    assert single.returncode == 0, single.stderr[-3000:]
    (r0, s0), (r1, s1) = read_probe(tmp_path / "probe2", 0), read_probe(tmp_path / "probe2", 1)
    ref, ref_state = read_probe(tmp_path / "probe1", 0)

    # Both ranks built the same split (2 training demos, 104 windows) and drew disjoint halves of it each epoch.
    assert (r0["rank"], r1["rank"], r0["world_size"], ref["world_size"]) == (0, 1, 2, 1)
    assert r0["train_demos"] == r1["train_demos"] == ref["train_demos"] and r0["n_windows"] == r1["n_windows"] == 104
    for epoch in ("0", "1"):
        a, b, whole = r0["epochs"][epoch]["order"], r1["epochs"][epoch]["order"], ref["epochs"][epoch]["order"]
        assert len(a) == len(b) == 52 and not set(a) & set(b) and sorted(a + b) == list(range(104))
        assert a == whole[0::2] and b == whole[1::2]  # the one-process order, dealt out in turn
    # ... and trained on exactly the first 3 batches of 4 of their half (the labels of the windows drawn).
    for r in (r0, r1):
        for epoch, batch, sums in r["batches"]:
            expected = r["epochs"][str(epoch)]["labels"][4 * batch : 4 * batch + 4]
            assert sums == pytest.approx(expected, rel=1e-6)
        assert [(e, b) for e, b, _ in r["batches"]] == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]

    # Checkpoints: rank 0 wrote them all (last.ckpt after each of the 6 steps, best after each epoch), rank 1 none.
    assert r1["writes"] == []
    assert sorted(set(r0["writes"])) == ["best_epoch000.ckpt", "best_epoch001.ckpt", "last.ckpt"]
    assert r0["writes"].count("last.ckpt") == 6
    assert sorted(p.name for p in (tmp_path / "ddp" / "checkpoints").iterdir()) == ["best_epoch001.ckpt", "last.ckpt"]
    assert json.loads((tmp_path / "ddp" / RUN_RECORD).read_text())["finished"] is True
    assert summaries(two) == 1  # one summary line, from rank 0

    # The normaliser: identical everywhere, and the one the checkpoint carries.
    ckpt = torch.load(tmp_path / "ddp" / "checkpoints" / "last.ckpt", weights_only=True)
    for name, value in s0["normalizer"].items():
        assert torch.equal(value, s1["normalizer"][name]) and torch.equal(value, ref_state["normalizer"][name]), name
        assert torch.equal(value, ckpt["state_dict"][f"policy.normalizer.{name}"]), name
    # EMA: the same on both ranks; within EMA_ATOL of one process's after the same 6 steps.
    assert s0["global_step"] == s1["global_step"] == ref_state["global_step"] == 6 == s0["ema_step"]
    moved = 0.0
    for name, value in s0["ema"].items():
        assert torch.equal(value, s1["ema"][name]), name
        torch.testing.assert_close(value, ref_state["ema"][name], rtol=0, atol=EMA_ATOL, msg=name)
        moved = max(moved, float((value - ckpt["state_dict"][f"policy.{name}"]).abs().max()))
    assert moved > 1e-4  # the EMA trails the trained weights: a real comparison, not of two initialisations
    # The logged loss is the global batch's (sync_dist), and validation covers the same 16 windows.
    assert logged(tmp_path / "ddp", "train/loss") == pytest.approx(logged(tmp_path / "one", "train/loss"), rel=1e-5)
    assert logged(tmp_path / "ddp", "val/ade") == pytest.approx(logged(tmp_path / "one", "val/ade"), rel=1e-5)


@pytest.mark.slow
def test_resume_continues_a_ddp_run_from_its_last_checkpoint(tiny_demo_file, tmp_path):
    run = tmp_path / "run"
    base = tiny(tiny_demo_file, run, "model=viden", "logger=none", *DDP)
    stop = ["+callbacks.stop._target_=tests.training.test_checkpoints.StopAt", "+callbacks.stop.step=2"]
    stop.append("callbacks.last.every_n_train_steps=100")  # only the interrupt writes last.ckpt
    stopped = run_train(*base, *stop)
    assert stopped.returncode == 1, stopped.stderr[-3000:]  # Lightning's exit after a KeyboardInterrupt
    last = run / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 2
    assert json.loads((run / RUN_RECORD).read_text())["finished"] is False

    resumed = run_train(*base, "resume=true", *probe(tmp_path / "probe"))
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert summaries(resumed) == 1
    ckpt = torch.load(last, weights_only=True)
    assert (ckpt["global_step"], ckpt["epoch"]) == (6, 1)  # 2 epochs x 3 steps in all: 4 more, not 6
    assert json.loads((run / RUN_RECORD).read_text())["finished"] is True
    (r0, s0), (r1, s1) = read_probe(tmp_path / "probe", 0), read_probe(tmp_path / "probe", 1)
    for r in (r0, r1):  # the rest of epoch 0, then epoch 1
        assert [(e, b) for e, b, _ in r["batches"]] == [(0, 2), (1, 0), (1, 1), (1, 2)]
    assert s0["global_step"] == s1["global_step"] == s0["ema_step"] == s1["ema_step"] == 6
    assert r1["writes"] == [] and "last.ckpt" in r0["writes"]
    for name, value in s0["ema"].items():  # the diffusion ViDEN's ranks hold one EMA
        assert torch.equal(value, s1["ema"][name]), name


@pytest.mark.slow
def test_a_batchnorm_baseline_trains_on_two_cpu_ranks(tiny_demo_file, tmp_path):
    """trainer=ddp asks for SyncBatchNorm, which torch runs on CUDA only; on CPU each rank keeps its own statistics."""
    done = run_train(*tiny(tiny_demo_file, tmp_path / "run", "model=bc_convmlp", "logger=none", *DDP))
    assert done.returncode == 0, done.stderr[-3000:]
    assert torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=True)["global_step"] == 6
    assert "SyncBatchNorm runs on CUDA devices only" in (tmp_path / "run" / "train.log").read_text()
