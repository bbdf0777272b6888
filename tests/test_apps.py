"""The console scripts of ``pyproject.toml`` point at callables that run the root scripts' Hydra apps.

``importlib.metadata`` sees new entry points only after a reinstall, so the targets are read from the text of
``pyproject.toml`` and imported here; two short runs check the apps end to end from a folder outside the
repository.
"""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = {
    "viden": "viden.cli:main",
    "viden-train": "viden.apps:train_main",
    "viden-eval": "viden.apps:eval_main",
    "viden-deploy": "viden.apps:deploy_main",
    "viden-replay": "viden.apps:replay_main",
}


def _scripts() -> dict[str, str]:
    """``[project.scripts]`` of pyproject.toml (text: tomllib is not in Python 3.10)."""
    block = (REPO / "pyproject.toml").read_text().split("[project.scripts]\n", 1)[1].split("\n[", 1)[0]
    return dict(re.findall(r'^([\w-]+) = "([\w.:]+)"$', block, flags=re.M))


def test_every_console_script_resolves_to_a_callable():
    assert _scripts() == SCRIPTS
    for name, target in SCRIPTS.items():
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func)), name


def test_the_apps_read_the_repositorys_configs():
    from viden.apps import conf_dir

    assert conf_dir() == (REPO / "conf").resolve()


def _app(func: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    code = f"import sys; sys.argv[0] = 'viden-app'; from viden.apps import {func}; {func}()"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_apps_compose_the_same_configs_as_the_scripts(tmp_path):
    for func, args, task in (
        ("train_main", ["--cfg", "job"], "train"),
        ("deploy_main", ["replay", "--cfg", "job", "bag=walk"], "replay"),  # deploy.py's replay dispatch
        ("replay_main", ["--cfg", "job", "bag=walk"], "replay"),
    ):
        done = _app(func, *args, cwd=tmp_path)
        assert done.returncode == 0, done.stderr[-3000:]
        assert f"task_name: {task}\n" in done.stdout, func


def test_viden_eval_runs_an_evaluation_from_another_folder(tmp_path):
    from tests.evaluation.conftest import straight_ahead
    from viden.sim.scene import save_scene

    save_scene(straight_ahead(time_limit=4.0), tmp_path / "scenes" / "ahead.yaml")
    args = ["checkpoint=straight", "suite=scenes", f"suite.path={tmp_path / 'scenes'}", "runs=1", "gifs=0",
            "trajectory_plots=false", "workers=1", "progress=false", "backend=eager",
            f"paths.log_dir={tmp_path / 'outputs'}", "hydra.run.dir=${paths.log_dir}/eval/run"]  # fmt: skip
    done = _app("eval_main", *args, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    run = tmp_path / "outputs" / "eval" / "run"
    results = json.loads((run / "results.json").read_text())
    assert results["models"]["straight"]["levels"]["easy"]["successes"] == 1
    assert (run / "eval.log").is_file()  # named after the task, as python eval.py names it
    assert done.stdout.splitlines()[-1].startswith(f"eval finished: results {run / 'results.json'}")


def test_a_refusal_is_one_line_and_exit_code_2_from_train_eval_and_deploy(tmp_path, in_process, capsys):
    missing = tmp_path / "nonexistent.ckpt"
    for func, task, args in (
        ("eval_main", "eval", [f"checkpoint={missing}"]),
        ("deploy_main", "deploy", [f"checkpoint={missing}"]),
        ("train_main", "train", ["experiment=tiny", "data=h5", f"data.path={tmp_path}", f"checkpoint={missing}"]),
    ):
        assert in_process(func, *args, f"hydra.run.dir={tmp_path / task}") == 2, task
        err = capsys.readouterr().err
        assert "Traceback" not in err, err
        last = err.strip().splitlines()[-1]  # after the INFO lines of the libraries' own loggers
        assert last.startswith(f"{task}: error: ") and err.endswith(last + "\n"), err
        assert last.endswith(f"{missing}: no such checkpoint file")
        assert not (tmp_path / task).exists()  # the run folder it made is gone


def test_an_unexpected_error_keeps_its_traceback_and_a_wrapped_refusal_is_one_line(capsys):
    from hydra.errors import InstantiationException

    from viden.apps import reported
    from viden.demofile.file import DemoFileError

    with pytest.raises(ZeroDivisionError), reported("eval"):
        1 / 0  # noqa: B018
    with pytest.raises(SystemExit) as e, reported("train"):
        try:
            raise DemoFileError("d.h5: holds no demos,\n expected at least one demo group")
        except DemoFileError as cause:
            raise InstantiationException("Error in call to target 'viden.data.datamodule.DemoDataModule'") from cause
    assert e.value.code == 2
    assert capsys.readouterr().err == "train: error: d.h5: holds no demos, expected at least one demo group\n"
