"""A failed run leaves no run folder that holds only Hydra's files; one with results of its own is kept."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from viden.runfolder import holds_only_hydra_files, remove_if_empty

ROOT = Path(__file__).resolve().parents[1]


def _hydra_run(folder: Path) -> Path:
    (folder / ".hydra").mkdir(parents=True)
    for name in ("config.yaml", "hydra.yaml", "overrides.yaml"):
        (folder / ".hydra" / name).write_text("a: 1\n")
    (folder / "eval.log").write_text("[INFO] - starting\n")
    (folder / "checkpoints").mkdir()  # made by a callback, still empty
    return folder


def test_a_folder_of_hydra_files_and_empty_folders_is_removed(tmp_path):
    run = _hydra_run(tmp_path / "run")
    assert holds_only_hydra_files(run)
    assert remove_if_empty(run) and not run.exists()
    assert not remove_if_empty(run) and not remove_if_empty(None)


def test_a_folder_with_a_file_of_its_own_is_kept(tmp_path):
    for extra in ("checkpoints/last.ckpt", "results.json", "csv/version_0/metrics.csv"):
        run = _hydra_run(tmp_path / extra.replace("/", "_"))
        (run / extra).parent.mkdir(parents=True, exist_ok=True)
        (run / extra).write_bytes(b"x")
        assert not holds_only_hydra_files(run)
        assert not remove_if_empty(run) and (run / extra).is_file()
    nested_log = _hydra_run(tmp_path / "nested")
    (nested_log / "sub").mkdir()
    (nested_log / "sub" / "job.log").write_text("a job's own log in a subfolder is not Hydra's\n")
    assert not remove_if_empty(nested_log)


def test_a_failed_eval_leaves_no_run_folder_and_its_error_names_the_problem(tmp_path):
    run = tmp_path / "eval_run"
    proc = subprocess.run(
        [sys.executable, "eval.py", f"checkpoint={tmp_path / 'missing.ckpt'}", f"hydra.run.dir={run}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0
    assert "missing.ckpt" in proc.stderr
    assert not run.exists()


def test_config_key_names_a_configuration_not_its_key_order():
    from viden.runfolder import config_key

    a = config_key({"model": {"lr": 1e-3, "layers": [1, 2]}, "seed": 0})
    assert a == config_key({"seed": 0, "model": {"layers": [1, 2], "lr": 1e-3}}) and len(a) == 64
    assert a != config_key({"seed": 1, "model": {"layers": [1, 2], "lr": 1e-3}})


def test_code_version_names_the_package_and_this_checkout():
    from viden import __version__
    from viden.runfolder import code_version

    found = code_version()
    assert found["viden"] == __version__
    if (ROOT / ".git").exists():  # a source checkout: the commit git reports
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        if head.returncode == 0:
            assert found["commit"] == head.stdout.strip() and isinstance(found["dirty"], bool)


def test_write_json_replaces_a_record_whole(tmp_path):
    import json

    from viden.runfolder import write_json

    path = tmp_path / "run" / "run.json"
    write_json(path, {"finished": False})
    write_json(path, {"finished": True, "metrics": {"val/ade": 0.4}})
    assert json.loads(path.read_text()) == {"finished": True, "metrics": {"val/ade": 0.4}}
    assert [p.name for p in path.parent.iterdir()] == ["run.json"]  # no temporary file left beside it


def test_a_failed_run_in_a_folder_of_the_users_removes_nothing_of_it(tmp_path, in_process, capsys):
    mylogs = tmp_path / "mylogs"
    mylogs.mkdir()
    (mylogs / "server.log").write_text("keep\n")  # a log of the user's: a *.log at the top, as Hydra's are
    assert in_process("eval_main", f"checkpoint={tmp_path / 'nonexistent.ckpt'}", f"hydra.run.dir={mylogs}") == 2
    assert "nonexistent.ckpt: no such checkpoint file" in capsys.readouterr().err
    assert sorted(p.name for p in mylogs.iterdir()) == ["server.log"]  # Hydra's files of this run are gone
    assert (mylogs / "server.log").read_text() == "keep\n"
    (mylogs / ".hydra").mkdir()
    (mylogs / ".hydra" / "overrides.yaml").write_text("- an earlier run's overrides\n")
    (mylogs / "eval.log").write_text("an earlier run's log\n")
    assert in_process("eval_main", f"checkpoint={tmp_path / 'nonexistent.ckpt'}", f"hydra.run.dir={mylogs}") == 2
    assert (mylogs / ".hydra" / "overrides.yaml").read_text() == "- an earlier run's overrides\n"  # given back
    assert sorted(p.name for p in (mylogs / ".hydra").iterdir()) == ["overrides.yaml"]
    assert sorted(p.name for p in mylogs.iterdir()) == [".hydra", "eval.log", "server.log"]


def test_a_second_training_in_a_run_folder_is_refused_before_hydra_writes_there(tmp_path, in_process, capsys):
    import torch

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    torch.save({"global_step": 7}, run / "checkpoints" / "last.ckpt")  # a run of 7 steps, made here before
    (run / ".hydra").mkdir()
    (run / ".hydra" / "overrides.yaml").write_text("- model=viden\n")
    before = {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()}
    args = ["experiment=tiny", "data=h5", f"data.path={tmp_path / 'demos.h5'}", f"hydra.run.dir={run}"]
    assert in_process("train_main", *args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"train: error: {run / 'checkpoints' / 'last.ckpt'}: holds step 7 and this run starts at")
    assert "\n" not in err
    assert {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file()} == before  # nothing written


def test_without_a_record_only_the_files_of_one_hydra_job_make_a_folder_removable(tmp_path):
    from viden.runfolder import remove_if_empty

    run = _hydra_run(tmp_path / "run")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "server.log").write_text("keep\n")
    assert not remove_if_empty(mine, job="eval") and (mine / "server.log").is_file()
    assert remove_if_empty(run, job="eval") and not run.exists()


def test_in_a_sweep_a_failed_job_gives_its_folder_back_and_a_new_job_folder_goes(tmp_path):
    from viden.runfolder import clean_failed_run, record_sweep_before

    sweep = tmp_path / "sweep"
    old = _hydra_run(sweep / "0_model=viden")
    (old / ".hydra" / "overrides.yaml").write_text("- model=viden\n")
    record_sweep_before(sweep)  # as the apps' callback does before the sweep's first job
    (old / ".hydra" / "overrides.yaml").write_text("- model=bc_convmlp\n")  # what Hydra writes for the new job
    (old / "train.log").write_text("refused\n")
    clean_failed_run(old)
    assert (old / ".hydra" / "overrides.yaml").read_text() == "- model=viden\n" and not (old / "train.log").exists()
    new = _hydra_run(sweep / "1_model=bc_convmlp")  # made by its job: removed like a single run's
    clean_failed_run(new)
    assert not new.exists() and old.is_dir()
