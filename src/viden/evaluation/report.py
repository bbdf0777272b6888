"""Reports: per-model, per-level counts (``results.json``) and the paper-style table (``results.md``).

``results.json``::

    {"suite": str, "kind": "closed_loop" | "offline", "seed": int, "robot": {RobotSpec fields},
     "detector": {DetectorParams fields} (the simulated person detector), "noise": "fresh" | "episode",
     "levels": [level, ...], "scenes": {level: {"scenes": [scene name, ...], "runs": int}},
     "published": {model name: {"label": str, level: percent}},
     "models": {row label: {"name": str, "checkpoint": str, "minutes": float | null,
                            "finetuned_from": str | null (sha256 of the checkpoint a fine-tuned one started from),
                            "backend": "onnx" | "openvino" | "eager" | "reference" (closed loop: what ran it),
                            "artifact": str | null (the exported folder that ran it, with "onnx" or "openvino"),
                            "runner": {RunnerSettings overrides: candidates, selection, monitor} | null,
                            "levels": {level: {"successes", "trials", "rate", "rate_low", "rate_high"
                                               (the rate's 95 % Wilson score interval), "collisions",
                                               "fence_hits" (collisions with the arena's fence), "timeouts",
                                               "mean_time_to_goal", "mean_path_length", "mean_min_clearance",
                                               "escaped_trials" (trials in which the runner turned out of a
                                               block: ``runner.monitor.escape_s``)}},
                            "offline": {...} (offline suites)}},
     "trials": [per-trial rows, see TrialResult.row], "wall_s": float, "trials_per_s": float,
     "workers": int, "backend": "eager" | "onnx" | "openvino" (asked for; baselines run eagerly under "onnx" and
     "openvino"), "precision": "fp32" | "bf16" (OpenVINO's; the other backends run fp32)}

Cells read "84% (21/25) [65-94]": the rate and the counts as in the paper's Table I, then the 95 % Wilson score
interval of the rate in percent (:func:`wilson_interval`); rows are models, columns are levels. The interval is
computed from the counts, so tables of results files written before it existed show it too.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any


def finetune_curves(models: dict[str, dict[str, Any]]) -> dict[str, list[tuple[float, str]]]:
    """The fine-tuning curves among a results file's models: {the zero-shot row's label (or "from <sha256[:8]>" when
    it was not evaluated): [(minutes, row label), ...] by minutes}.

    A fine-tuned row joins the curve of the checkpoint it started from (``finetuned_from``). A row of more than 0
    minutes whose start is unknown (minutes given by hand) joins the zero-shot row when there is one, else a curve
    of its own named "fine-tuned"; rows without minutes (reference policies) join none.
    """
    by_sha = {m.get("checkpoint_sha256"): label for label, m in models.items() if m.get("checkpoint_sha256")}
    timed = {label: m for label, m in models.items() if m.get("minutes") is not None}
    zero = [label for label, m in timed.items() if not m.get("finetuned_from") and float(m["minutes"]) == 0]
    out: dict[str, list[tuple[float, str]]] = {}
    for label, m in timed.items():
        start, minutes = m.get("finetuned_from"), float(m["minutes"])
        if start:
            name = by_sha.get(start, f"from {str(start)[:8]}")
        elif minutes == 0:
            name = label
        else:
            name = zero[0] if len(zero) == 1 else "fine-tuned"
        out.setdefault(name, []).append((minutes, label))
    return {k: sorted(v) for k, v in out.items()}


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate.

    With p = k / n: centre = (p + z^2 / 2n) / (1 + z^2 / n) and half-width
    z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n). Unlike the normal interval p +- z sqrt(p (1 - p) / n),
    it does not collapse to a point at 0 % or 100 % and stays inside [0, 1], which matters at 25 trials.

    Args:
        successes: k, successful trials (0 <= k <= n).
        trials: n, trials run.
        z: the standard normal quantile of the confidence level (1.96: 95 %).

    Returns:
        (low, high), fractions in [0, 1]; low is 0 exactly for k = 0 and high 1 exactly for k = n;
        (0, 1) for no trials (nothing is known).
    """
    if trials < 0 or not 0 <= successes <= trials:
        raise ValueError(f"wilson_interval: successes={successes} must be in [0, trials={trials}]")
    if trials == 0:
        return 0.0, 1.0
    p, z2 = successes / trials, z * z
    denom = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denom
    half = z * math.sqrt(p * (1.0 - p) / trials + z2 / (4 * trials * trials)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def level_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts and means of one model's trials on one level (rows of ``TrialResult.row()``)."""
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    low, high = wilson_interval(len(ok), n)

    def mean(key: str, sel: Sequence[dict[str, Any]]) -> float | None:
        vals = [r[key] for r in sel if r[key] is not None]
        return round(sum(vals) / len(vals), 4) if vals else None

    return {
        "successes": len(ok),
        "trials": n,
        "rate": round(len(ok) / n, 4) if n else 0.0,
        "rate_low": round(low, 4),
        "rate_high": round(high, 4),
        "collisions": sum(bool(r["collision"]) for r in rows),
        "fence_hits": sum(r.get("collided_with") == "fence" for r in rows),
        "timeouts": sum(bool(r["timeout"]) for r in rows),
        "mean_time_to_goal": mean("time_to_goal", ok),
        "mean_path_length": mean("path_length", rows),
        "mean_min_clearance": mean("min_clearance", rows),
        "escaped_trials": sum(r.get("escapes", 0) > 0 for r in rows),
    }


def summarize(rows: Iterable[dict[str, Any]], labels: Sequence[str], levels: Sequence[str]) -> dict[str, dict]:
    """``{label: {level: level_summary}}`` from trial rows (``row["model"]`` indexes ``labels``)."""
    rows = list(rows)
    return {
        label: {lv: level_summary([r for r in rows if r["model"] == m and r["level"] == lv]) for lv in levels}
        for m, label in enumerate(labels)
    }


def cell(s: dict[str, Any]) -> str:
    """ "84% (21/25) [65-94]": rate, counts and the 95 % Wilson interval in percent ("0% (0/0)" without trials)."""
    k, n = s["successes"], s["trials"]
    if not n:
        return f"0% ({k}/{n})"
    low, high = wilson_interval(k, n)
    return f"{round(100 * k / n)}% ({k}/{n}) [{100 * low:.0f}-{100 * high:.0f}]"


def _table(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    return out + ["| " + " | ".join(str(c) for c in r) + " |" for r in body]


def markdown(results: dict[str, Any]) -> str:
    """The ``results.md`` text of a results dict (closed-loop or offline)."""
    levels, models = results["levels"], results["models"]
    robot = results.get("robot", {}).get("name", "?")
    kind = results["kind"].replace("_", "-")
    drawn = sorted(set(results.get("scene_seeds", {}).values()))
    scenes = f", scene seed {', '.join(map(str, drawn))}" if drawn else ""
    lines = [f"# {results['suite']}: {kind} evaluation (robot {robot}, trial seed {results['seed']}{scenes})", ""]
    if results["kind"] == "offline":
        body = [
            [
                lab,
                m["offline"]["demos"],
                m["offline"]["windows"],
                f"{m['offline']['ade']:.3f}",
                f"{m['offline']['fde']:.3f}",
                f"{m['offline']['heading_deg']:.1f}",
            ]
            for lab, m in models.items()
        ]
        lines += _table(["Model", "demos", "windows", "ADE (m)", "FDE (m)", "heading error (deg)"], body)
        beside = [(lab, m["offline"]) for lab, m in models.items() if m["offline"].get("beside")]
        if beside:  # where the person went out of view and is remembered at the walker's side
            rows = [
                [
                    lab,
                    o["beside"],
                    f"{o['ade_beside']:.3f}",
                    f"{o['label_path_beside_m']:.3f}",
                    f"{o['path_beside_m']:.3f}",
                ]
                for lab, o in beside
            ]
            lines += ["", "The windows whose person is remembered beside the walker (60-120 deg off, 1 m on; m):", ""]
            lines += _table(["Model", "windows", "ADE", "path demonstrated", "path planned"], rows)
        ablated = [(lab, m["offline"]) for lab, m in models.items() if m["offline"].get("ablations")]
        if ablated:
            lines += ["", "Input ablations (the same windows and noise; ADE / FDE in m):", ""]
            names = list(ablated[0][1]["ablations"])

            def pair(m: dict) -> str:
                return f"{m['ade']:.3f} / {m['fde']:.3f}"

            rows = [[lab, pair(o), *(pair(o["ablations"][a]) for a in names)] for lab, o in ablated]
            lines += _table(["Model", "real inputs", *names], rows)
            if "depth_mirrored" in names and all("ade_plan_mirrored" in o for _, o in ablated):

                def rise(a: float, o: dict) -> str:
                    return f"{a:.3f} ({100 * (a / o['ade'] - 1):+.1f} %)"

                rows = [
                    [lab, rise(o["ablations"]["depth_mirrored"]["ade"], o), rise(o["ade_plan_mirrored"], o)]
                    for lab, o in ablated
                ]
                lines += ["", "Mirrored depth against its ceiling: the real plans mirrored (ADE in m):", ""]
                lines += _table(["Model", "depth_mirrored", "plans mirrored"], rows)
            walked = [(lab, o) for lab, o in ablated if "path_m" in o]
            if walked:  # how far the plans go: a policy that reads its own motion from the context slows when frozen
                rows = [
                    [
                        lab,
                        f"{o['label_path_m']:.3f}",
                        f"{o['path_m']:.3f}",
                        *(f"{o['ablations'][a]['path_m']:.3f}" for a in names),
                    ]
                    for lab, o in walked
                ]
                lines += ["", "Path length of the plans over the scored steps (m):", ""]
                lines += _table(["Model", "demonstrated", "real inputs", *names], rows)
            searched = [(lab, o) for lab, o in ablated if o.get("searching")]
            if searched:  # ViDEN-M: the windows in search alone, where its search state counts
                rows = [
                    [
                        lab,
                        o["searching"],
                        f"{o['ade_searching']:.3f}",
                        *(f"{o['ablations'][a]['ade_searching']:.3f}" for a in names),
                    ]
                    for lab, o in searched
                ]
                lines += ["", "The windows in search (the person neither seen nor remembered; ADE in m):", ""]
                lines += _table(["Model", "windows", "real inputs", *names], rows)
        return "\n".join(lines) + "\n"
    curve = any(m.get("minutes") is not None for m in models.values())
    head = ["Model", *(["fine-tuning (min)"] if curve else []), *levels]
    body = [
        [lab, *([_num(m.get("minutes"))] if curve else []), *(cell(m["levels"][lv]) for lv in levels)]
        for lab, m in models.items()
    ]
    lines += _table(head, body)
    lines += [
        "",
        "Details: collisions (of them with the arena's fence) / timeouts / mean time to goal (s) / mean minimum "
        "clearance (m).",
        "",
    ]
    details = [[lab, *(_detail(m["levels"][lv]) for lv in levels)] for lab, m in models.items()]
    lines += _table(["Model", *levels], details)
    published = results.get("published") or {}
    if published:
        lines += ["", "The paper's published numbers (real Go2; for reference):", ""]
        body = [[p.get("label", name), *(_pct(p.get(lv)) for lv in levels)] for name, p in published.items()]
        lines += _table(["Model (paper)", *levels], body)
    if results.get("trials_per_s"):
        lines += [
            "",
            f"{len(results.get('trials', []))} trials in {results['wall_s']:.1f} s "
            f"({results['trials_per_s']:.2f} trials/s, {results.get('workers', 1)} workers).",
        ]
    return "\n".join(lines) + "\n"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:g}"


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:g}%"


def _detail(s: dict[str, Any]) -> str:
    t = "-" if s["mean_time_to_goal"] is None else f"{s['mean_time_to_goal']:.1f}"
    c = "-" if s["mean_min_clearance"] is None else f"{s['mean_min_clearance']:.2f}"
    fence = s.get("fence_hits", 0)
    collisions = f"{s['collisions']} ({fence} fence)" if fence else str(s["collisions"])
    return f"{collisions} / {s['timeouts']} / {t} / {c}"


def write_results(results: dict[str, Any], folder: str | Path) -> tuple[Path, Path]:
    """Writes ``results.json`` and ``results.md`` into ``folder``; returns both paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    js, md = folder / "results.json", folder / "results.md"
    js.write_text(json.dumps(results, indent=1, default=float))
    md.write_text(markdown(results))
    return js, md


def _job(folder: str) -> str:
    num = folder.split("_", 1)[0]
    return f"job {num}" if num.isdigit() else folder


def merge_results(paths: Iterable[str | Path]) -> dict[str, Any]:
    """One results dict of several runs of the same suite (e.g. the jobs of a ``-m`` sweep).

    Rows keep their labels; a label seen twice gets its job ("job 1" for a sweep's ``1_...`` folder) or
    run folder name appended. Trial rows are re-indexed to the merged model order.
    """
    merged: dict[str, Any] | None = None
    for p in sorted(Path(x) for x in paths):
        r = json.loads(Path(p).read_text())
        if merged is None:
            merged = {**r, "models": {}, "trials": [], "checkpoints": [], "sources": []}
        if r["suite"] != merged["suite"] or r["kind"] != merged["kind"]:
            raise ValueError(f"{p}: suite {r['suite']!r} ({r['kind']}) differs from {merged['suite']!r}")
        offset = len(merged["models"])
        for label, m in r["models"].items():
            key = label if label not in merged["models"] else f"{label} ({_job(Path(p).parent.name)})"
            merged["models"][key] = m
            merged["checkpoints"].append(m.get("checkpoint"))
        merged["trials"] += [{**t, "model": t["model"] + offset} for t in r.get("trials", [])]
        merged["sources"].append(str(p))
        merged.setdefault("scenes", {}).update(r.get("scenes") or {})
        for lv in r["levels"]:
            if lv not in merged["levels"]:
                merged["levels"].append(lv)
    if merged is None:
        raise FileNotFoundError("merge_results: no results.json given")
    merged.pop("trials_per_s", None)
    merged.pop("resumed_trials", None)
    merged.pop("key", None)  # each source's key stays in its own results.json
    return merged
