"""Reports: Wilson intervals, paper-style cells, summaries whose counts add up, sweep merging, error bars."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from viden.evaluation.policies import row_labels
from viden.evaluation.report import cell, markdown, merge_results, summarize, wilson_interval, write_results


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


def test_wilson_intervals_of_known_counts():
    # By hand, z = 1.96, z^2 = 3.8416, n = 25, denominator 1 + z^2 / n = 1.153664:
    # 0/25: centre = (z^2 / 50) / 1.153664 = 0.066598, half-width = 1.96 sqrt(z^2 / 2500) / 1.153664 = 0.066598,
    #       so [0, 0.133197]; 25/25 is its mirror image [0.866803, 1].
    # 12/25: p = 0.48, centre = (0.48 + 0.076832) / 1.153664 = 0.482664,
    #        half-width = 1.96 sqrt(0.48 * 0.52 / 25 + 3.8416 / 2500) / 1.153664 = 1.96 * 0.107334 / 1.153664
    #        = 0.182354, so [0.300310, 0.665018].
    assert wilson_interval(0, 25) == (0.0, pytest.approx(0.133197, abs=1e-5))
    assert wilson_interval(25, 25) == (pytest.approx(0.866803, abs=1e-5), 1.0)
    low, high = wilson_interval(12, 25)
    assert (low, high) == (pytest.approx(0.30031, abs=1e-4), pytest.approx(0.66502, abs=1e-4))
    assert math.isclose((low + high) / 2, 0.482664, abs_tol=1e-5)  # pulled towards 1/2 from p = 0.48
    assert wilson_interval(0, 0) == (0.0, 1.0)  # no trials: nothing known
    lo99, hi99 = wilson_interval(12, 25, z=2.576)
    assert lo99 < low and hi99 > high
    with pytest.raises(ValueError, match=r"successes=3 must be in \[0, trials=2\]"):
        wilson_interval(3, 2)


def test_cells_and_summaries():
    assert cell({"successes": 21, "trials": 25}) == "84% (21/25) [65-94]"
    assert cell({"successes": 0, "trials": 25}) == "0% (0/25) [0-13]"
    assert cell({"successes": 25, "trials": 25}) == "100% (25/25) [87-100]"
    assert cell({"successes": 0, "trials": 0}) == "0% (0/0)"
    s = _results()["models"]["viden"]["levels"]
    assert s["easy"] == {"successes": 2, "trials": 2, "rate": 1.0, "rate_low": 0.3424, "rate_high": 1.0,
                         "collisions": 0, "fence_hits": 0, "timeouts": 0, "mean_time_to_goal": 5.0,
                         "mean_path_length": 4.0, "mean_min_clearance": None, "escaped_trials": 0}  # fmt: skip
    assert (s["hard"]["rate_low"], s["hard"]["rate_high"]) == (0.0, 0.6576)  # 0/2
    assert (s["hard"]["successes"], s["hard"]["collisions"], s["hard"]["timeouts"], s["hard"]["rate"]) == (0, 1, 1, 0)
    assert s["hard"]["fence_hits"] == 1


def test_markdown_has_the_paper_layout_and_published_numbers():
    md = markdown(_results())
    assert "| Model | easy | hard |" in md
    assert "| viden | 100% (2/2) [34-100] | 0% (0/2) [0-66] |" in md
    assert "| straight | 0% (0/1) [0-79] | 100% (1/1) [21-100] |" in md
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


def test_success_bars_carry_the_wilson_intervals_as_error_bars(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    from viden.evaluation.plots import success_bars

    drawn, bar = [], Axes.bar

    def spy(self, *args, **kwargs):
        drawn.append(np.asarray(kwargs.get("yerr")))
        return bar(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "bar", spy)
    path = success_bars(_results(), tmp_path / "success.png")
    assert path.stat().st_size > 0 and len(drawn) == 2  # one bar series per model
    # viden: easy 2/2 -> 100 % in [34.2, 100]; hard 0/2 -> 0 % in [0, 65.8]; as (below, above) the bar, in %
    np.testing.assert_allclose(drawn[0], [[100 - 34.237, 0.0], [0.0, 65.763]], atol=1e-2)


def test_an_offline_report_tables_the_windows_with_a_person_remembered_beside_the_walker():
    scores = {"demos": 1, "windows": 40, "ade": 0.3, "fde": 0.5, "heading_deg": 4.0}
    beside = {"beside": 17, "ade_beside": 0.45, "path_beside_m": 0.0, "label_path_beside_m": 0.8}
    models = {"still": {"offline": {**scores, **beside}}, "none": {"offline": {**scores, "beside": 0}}}
    md = markdown({"suite": "offline", "kind": "offline", "seed": 0, "levels": [], "models": models})
    assert "| still | 17 | 0.450 | 0.800 | 0.000 |" in md
    assert "| none | 0 |" not in md  # a policy without such windows gets no row
