"""Reports: paper-style cells, summaries whose counts add up, sweep merging."""

from __future__ import annotations

import json

import pytest

from viden.evaluation.policies import row_labels
from viden.evaluation.report import cell, markdown, merge_results, summarize, write_results


def _row(model, level, outcome, t=5.0):
    return {"model": model, "level": level, "outcome": outcome, "success": outcome == "success",
            "collision": outcome == "collision", "timeout": outcome == "timeout",
            "time_to_goal": t if outcome == "success" else None, "path_length": 4.0,
            "min_clearance": None if level == "easy" else 0.5,
            "collided_with": "fence" if outcome == "collision" else None}  # fmt: skip


def _results():
    rows = [_row(0, "easy", "success", 4.0), _row(0, "easy", "success", 6.0), _row(0, "hard", "collision"),
            _row(0, "hard", "timeout"), _row(1, "easy", "timeout"), _row(1, "hard", "success")]  # fmt: skip
    summary = summarize(rows, ["viden", "straight"], ["easy", "hard"])
    models = {k: {"name": k, "checkpoint": k, "minutes": None, "levels": v} for k, v in summary.items()}
    published = {"viden": {"label": "ViDEN", "easy": 100, "hard": 84}}
    return {"suite": "t", "kind": "closed_loop", "seed": 0, "robot": {"name": "go2"}, "levels": ["easy", "hard"],
            "published": published, "models": models, "trials": rows}  # fmt: skip


def test_cells_and_summaries():
    assert cell({"successes": 21, "trials": 25}) == "84% (21/25)"
    assert cell({"successes": 0, "trials": 0}) == "0% (0/0)"
    s = _results()["models"]["viden"]["levels"]
    assert s["easy"] == {"successes": 2, "trials": 2, "rate": 1.0, "collisions": 0, "fence_hits": 0, "timeouts": 0,
                         "mean_time_to_goal": 5.0, "mean_path_length": 4.0, "mean_min_clearance": None}  # fmt: skip
    assert (s["hard"]["successes"], s["hard"]["collisions"], s["hard"]["timeouts"], s["hard"]["rate"]) == (0, 1, 1, 0)
    assert s["hard"]["fence_hits"] == 1


def test_markdown_has_the_paper_layout_and_published_numbers():
    md = markdown(_results())
    assert "| Model | easy | hard |" in md
    assert "| viden | 100% (2/2) | 0% (0/2) |" in md and "| straight | 0% (0/1) | 100% (1/1) |" in md
    assert "| ViDEN | 100% | 84% |" in md
    assert "| viden | 0 / 0 / 5.0 / - | 1 (1 fence) / 1 / - / 0.50 |" in md


def test_merge_results_of_a_sweep(tmp_path):
    for job in ("0_a", "1_b"):
        write_results(_results(), tmp_path / job)
    merged = merge_results(sorted(tmp_path.glob("*/results.json")))
    assert list(merged["models"]) == ["viden", "straight", "viden (job 1)", "straight (job 1)"]
    assert len(merged["trials"]) == 12 and {t["model"] for t in merged["trials"][6:]} == {2, 3}
    json.dumps(merged)
    other = _results() | {"suite": "other"}
    write_results(other, tmp_path / "2_c")
    with pytest.raises(ValueError, match="differs"):
        merge_results(sorted(tmp_path.glob("*/results.json")))


def test_row_labels_disambiguate_repeated_model_names():
    ckpts = ["runs/a/checkpoints/last.ckpt", "runs/b/checkpoints/last.ckpt", "straight"]
    assert row_labels(ckpts, ["viden", "viden", "straight"]) == ["viden (a)", "viden (b)", "straight"]
    assert row_labels(["x/last.ckpt", "x/last.ckpt"], ["viden", "viden"]) == ["viden (1)", "viden (2)"]
