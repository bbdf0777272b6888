"""``eval.py resume=true``: a killed evaluation runs only the trials its journal lacks and ends with the results of an
uninterrupted run; a finished one runs nothing; the journal of another evaluation is refused, untouched."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import viden.evaluation.run as run_module
from viden.evaluation.journal import JOURNAL
from viden.evaluation.run import evaluate


def _eval(helpers, out: Path, scene_folder: Path, ckpt: Path, *more: str) -> dict:
    overrides = ["workers=1", "progress=false", "backend=eager", f"checkpoints=[{ckpt},straight]", "suite=scenes",
                 f"suite.path={scene_folder}", "runs=2", "gifs=0", "trajectory_plots=false", "seed=3",
                 *more]  # fmt: skip
    return evaluate(helpers.compose_config("eval", overrides, out))


@pytest.fixture
def counted(monkeypatch) -> list:
    """The trials each evaluation hands to ``run_trials``, one list per call."""
    calls: list = []
    real = run_module.run_trials

    def counting(trials, *args, **kwargs):
        calls.append([(t.model, t.level, t.scene.name, t.run) for t in trials])
        return real(trials, *args, **kwargs)

    monkeypatch.setattr(run_module, "run_trials", counting)
    return calls


def test_a_killed_evaluation_runs_only_the_missing_trials(tiny_ckpt, scene_folder, tmp_path, helpers, counted):
    whole = _eval(helpers, tmp_path / "whole", scene_folder, tiny_ckpt)
    lines = (tmp_path / "whole" / JOURNAL).read_text().splitlines()
    assert len(lines) == 1 + 8 and json.loads(lines[0])["key"] == whole["key"]
    assert whole["code"]["viden"] and whole["resumed_trials"] == 0
    assert whole["models"]["viden"]["checkpoint_sha256"] and whole["models"]["straight"]["checkpoint_sha256"] is None

    killed = tmp_path / "killed"  # as if stopped while writing its fourth trial
    killed.mkdir()
    (killed / JOURNAL).write_text("\n".join(lines[:4]) + "\n" + lines[4][:25])
    resumed = _eval(helpers, killed, scene_folder, tiny_ckpt, "resume=true")
    done = [tuple(json.loads(x)[k] for k in ("model", "level", "scene", "run")) for x in lines[1:4]]
    assert len(counted[-1]) == 5 and not set(done) & set(counted[-1])  # the 3 whole lines are not run again
    assert resumed["resumed_trials"] == 3 and resumed["key"] == whole["key"]
    assert resumed["trials"] == whole["trials"] and resumed["models"] == whole["models"]
    assert len((killed / JOURNAL).read_text().splitlines()) == 1 + 8

    again = _eval(helpers, killed, scene_folder, tiny_ckpt, "resume=true")
    assert len(counted) == 2 and again == json.loads((killed / "results.json").read_text())  # nothing ran


def test_resume_refuses_the_journal_of_another_evaluation(tiny_ckpt, scene_folder, tmp_path, helpers, counted):
    _eval(helpers, tmp_path, scene_folder, tiny_ckpt)
    (tmp_path / "results.json").unlink()
    before = (tmp_path / JOURNAL).read_bytes()
    with pytest.raises(ValueError, match=r"trials\.jsonl: field 'key' is .*another evaluation"):
        _eval(helpers, tmp_path, scene_folder, tiny_ckpt, "resume=true", "seed=4")
    assert (tmp_path / JOURNAL).read_bytes() == before and len(counted) == 1
