"""``evaluate(cfg)``: the body of ``eval.py`` (closed-loop suites and the offline suite).

Writes into the Hydra run folder: ``results.json``, ``results.md``, ``success.png`` (bars per level),
``finetune.png`` (when fine-tuning minutes are known), ``trajectories/<scene>.png`` and rollout videos
``gifs/*.mp4`` (``video=gif``: ``*.gif``), and ends with one summary line, logged and printed, naming
``results.json``. With ``viewer=rerun`` every closed-loop trial is logged into one rerun recording
(``viden.evaluation.viewer``), saved to ``viewer.save`` or streamed to a spawned viewer.
In a ``-m`` sweep every job also refreshes ``results.json`` / ``results.md`` in the sweep folder with all
jobs finished so far, so several models end up in one table. ``trials.jsonl`` gets every trial as it finishes
(``viden.evaluation.journal``): with ``resume=true`` a killed evaluation started again with the same command runs
only the trials it lacks, and a finished one (its ``results.json`` has the same ``key``) runs nothing.
``results.json`` names what made it: the ``key`` of the evaluation, each checkpoint's path and sha256, the suite,
its seed, the runner options of each row and the ``code`` (package version, git commit).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf
from tqdm import tqdm

from viden.deploy.settings import runner_label, runner_overrides
from viden.errors import ConfigError
from viden.evaluation.closed_loop import TrialResult, default_workers, run_trials
from viden.evaluation.journal import JOURNAL, Journal, content_ids, evaluation_key, read_journal, trial_id
from viden.evaluation.plots import finetune_curve, scene_trajectories, success_bars
from viden.evaluation.policies import (
    BACKENDS,
    artifact_row,
    cached_export,
    check_runnable,
    checkpoint_config,
    export_for_eval,
    model_name,
    row_labels,
)
from viden.evaluation.reference import is_reference, reference_policy
from viden.evaluation.report import markdown, merge_results, summarize, write_results
from viden.evaluation.suites import Suite, load_suite, make_trials
from viden.evaluation.viewer import log_result, send_layout
from viden.runfolder import code_version, removes_empty_run_on_failure
from viden.sim.detector import DetectorParams
from viden.sim.playable import check_starts
from viden.video import VIDEO_FORMATS
from viden.viewer import recording

if TYPE_CHECKING:
    import rerun as rr

log = logging.getLogger(__name__)


def scene_seeds(spec: dict[str, Any] | str) -> dict[str, int]:
    """{level: the seed its scenes were drawn with} of a suite config (``suite=table1_s1``: 1 for every level);
    levels read from scene files, which have no seed, are left out."""
    levels = spec.get("levels", {}) if isinstance(spec, dict) else {}
    return {
        name: int(lv["scenes"]["seed"])
        for name, lv in (levels or {}).items()
        if isinstance(lv, dict) and isinstance(lv.get("scenes"), dict) and "seed" in lv["scenes"]
    }


def demo_minutes(paths: str | list[str]) -> float:
    """Total duration of the demos of demo file(s), minutes (frames / rate)."""
    from viden.demofile.file import DemoFile

    total = 0.0
    for p in [paths] if isinstance(paths, str) else paths:
        with DemoFile(p) as f:
            total += sum(f.meta(d)["length"] for d in f.demo_ids) / f.rate_hz
    return round(total / 60.0, 2)


def fine_tuning_minutes(
    minutes: list | None, metas: list[dict], curve: bool, references: list[bool] | None = None
) -> list[float | None]:
    """Fine-tuning minutes per checkpoint.

    Args:
        minutes: given on the command line (one per checkpoint), or None.
        metas: ``checkpoint_config`` of each checkpoint.
        curve: the suite plots a fine-tuning curve (generalization).
        references: per checkpoint, whether it is a reference policy (none when None).

    Returns:
        Per checkpoint: the given value; else None for a reference policy (it was never fine-tuned and is
        no point of the curve); else ``finetune.minutes`` of its run config; else, for a run with a
        ``finetune`` block, the duration of its demo file (``data.path``); else 0 in a curve suite (the
        zero-shot model) and None otherwise.
    """
    if minutes is not None:
        if len(minutes) != len(metas):
            raise ConfigError(f"minutes={list(minutes)} must have one entry per checkpoint ({len(metas)})")
        return [None if m is None else float(m) for m in minutes]
    out: list[float | None] = []
    for meta, reference in zip(metas, references or [False] * len(metas)):
        config = meta.get("config") or {}
        ft = config.get("finetune")
        if reference:
            out.append(None)
        elif isinstance(ft, dict) and ft.get("minutes") is not None:
            out.append(float(ft["minutes"]))
        elif isinstance(ft, dict) and (config.get("data") or {}).get("path"):
            try:
                out.append(demo_minutes(config["data"]["path"]))
            except (OSError, ValueError) as e:
                log.warning("fine-tuning minutes unknown (%s); pass minutes=[...]", e)
                out.append(None)
        else:
            out.append(0.0 if curve else None)
    return out


def evaluate_closed_loop(
    suite: Suite,
    checkpoints: list[str],
    labels: list[str],
    robot,
    seed: int,
    out: Path,
    workers: int,
    gifs: int = 0,
    trajectory_plots: bool = True,
    progress: bool = True,
    backend: str = "eager",
    artifacts: list[Path | None] | None = None,
    detector: DetectorParams | None = None,
    noise: str = "fresh",
    options: list[dict[str, Any]] | None = None,
    video: str = "mp4",
    viewer: rr.RecordingStream | None = None,
    viewer_depth: bool = True,
    precision: str = "fp32",
    journal: Journal | None = None,
    done: dict[tuple[int, str, str, int], TrialResult] | None = None,
) -> tuple[dict[str, dict], list[TrialResult], float]:
    """Runs every trial of ``suite`` for every checkpoint; returns (summary, results, wall seconds).

    ``backend="onnx"`` (or ``"openvino"``) runs the exported runner of each checkpoint that exports
    (``artifacts``, default :func:`export_artifacts` into ``out/artifacts/m<i>``) and the eager one of the others.
    ``detector``: the simulated person detector's parameters (None = defaults). ``noise``: the DDIM start noise
    per plan, "fresh" or "episode" (``viden.evaluation.closed_loop.run_trial``). ``options``: per model, the
    runner's ``RunnerSettings`` overrides (candidates, selection, monitor). ``video``: the rollout videos' format
    ("mp4" or "gif"). ``viewer``: a rerun recording that gets every trial as it finishes
    (``viden.evaluation.viewer``; with their depth frames unless ``viewer_depth`` is False), or None.
    ``precision``: OpenVINO's, "fp32" or "bf16". ``journal``: gets every trial as it finishes
    (``viden.evaluation.journal``); ``done``: trials already run (read back from a journal), which are not run
    again.
    """
    if artifacts is None:
        artifacts = export_artifacts(checkpoints, robot, out, backend, options)
    if backend == "openvino":  # once here, not in every worker at once
        from viden.deploy.artifact import convert_artifact

        for folder in artifacts:
            if folder is not None:
                convert_artifact(folder)
    trials = make_trials(suite, len(checkpoints), seed, gifs)
    held = {trial_id(t.model, t.level, t.scene.name, t.run) for t in trials} & (done or {}).keys()
    kept = [done[i] for i in held]
    if kept:
        log.info("%d of %d trials are in the journal already: running the other %d", len(kept), len(trials),
                 len(trials) - len(kept))  # fmt: skip
        trials = [t for t in trials if trial_id(t.model, t.level, t.scene.name, t.run) not in held]
    log.info(
        "%s: %d trials (%d models x %s) on %s with %d workers",
        suite.name,
        len(trials),
        len(checkpoints),
        {lv.name: len(lv.scenes) * lv.runs for lv in suite.levels},
        robot.name,
        workers,
    )
    start = time.perf_counter()
    results = list(kept)
    bar = tqdm(
        total=len(trials) + len(kept), initial=len(kept), desc=f"eval {suite.name}", unit="trial", disable=not progress
    )
    video_dir = out / "gifs" if gifs else None
    scenes = {(lv.name, sc.name): sc for lv in suite.levels for sc in lv.scenes}
    for r in run_trials(
        trials, checkpoints, robot, workers, video_dir, artifacts, detector=detector, noise=noise, options=options,
        video=video, trace=viewer is not None, trace_depth=viewer_depth, backend=backend, precision=precision,
    ):  # fmt: skip
        if r.trace is not None:  # logged here, where the recording is, and dropped
            log_result(viewer, r, scenes[(r.level, r.scene)], robot)
            r.trace = None
        if journal is not None:
            journal.add(r)
        results.append(r)
        bar.update()
        bar.set_postfix(ok=sum(x.outcome == "success" for x in results))
    bar.close()
    wall = time.perf_counter() - start
    results.sort(key=lambda r: (r.model, [lv.name for lv in suite.levels].index(r.level), r.scene, r.run))
    if viewer is not None:
        send_layout(viewer, [(r.model, r.level, r.scene, r.run) for r in results], labels)
    summary = summarize([r.row() for r in results], labels, [lv.name for lv in suite.levels])
    if trajectory_plots:
        for lv in suite.levels:
            for scene in lv.scenes:
                mine = [r for r in results if r.scene == scene.name and r.level == lv.name]
                names = [f"{labels[r.model]} run {r.run}: {r.outcome}" for r in mine]
                scene_trajectories(
                    scene,
                    [r.trajectory for r in mine],
                    names,
                    out / "trajectories" / f"{lv.name}_{scene.name}.png",
                    robot.radius,
                )
    return summary, results, wall


def export_artifacts(
    checkpoints: list[str],
    robot,
    out: Path,
    backend: str,
    options: list[dict[str, Any]] | None = None,
    cache: str | Path | None = None,
) -> list[Path | None]:
    """Per checkpoint, the artifact the closed loop runs, or None = eager.

    With ``backend="eager"`` all are None; with ``"onnx"`` or ``"openvino"`` a checkpoint that cannot be exported
    (a regression baseline, no split API) gets None too and runs eagerly (a logged note), so that a table mixing
    ViDEN and the baselines still runs (OpenVINO runs the ONNX graphs, converted by :func:`evaluate_closed_loop`).
    ``cache``: a folder of exports reused across runs (:func:`viden.evaluation.policies.cached_export`: a
    checkpoint evaluated again with the same runner options and robot exports nothing); None exports every
    checkpoint into this run's ``out/artifacts/m<i>``.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "eager":
        return [None] * len(checkpoints)
    options = options or [{}] * len(checkpoints)
    if cache is not None:
        folders = [cached_export(c, robot, cache, o) for c, o in zip(checkpoints, options)]
    else:
        folders = [
            export_for_eval(c, robot, out / "artifacts" / f"m{i}", o)
            for i, (c, o) in enumerate(zip(checkpoints, options))
        ]
    return folders


@removes_empty_run_on_failure
def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Evaluates ``cfg.checkpoint`` / ``cfg.checkpoints``, or the exported ``cfg.artifact`` folder, on ``cfg.suite``
    (see ``conf/eval.yaml``). With ``backend=onnx`` or ``openvino`` checkpoints are exported through
    ``cfg.artifact_cache`` (null: into the run folder); ``precision=bf16`` (OpenVINO only) runs bfloat16.

    Returns:
        The results dict written to ``results.json``.
    """
    out = Path(cfg.paths.output_dir)
    checkpoints = [str(c) for c in (cfg.checkpoints or [])] or ([str(cfg.checkpoint)] if cfg.checkpoint else [])
    artifact = str(cfg.artifact) if cfg.get("artifact") else None
    if artifact and checkpoints:
        raise ConfigError("eval: give artifact=<folder> or checkpoint(s), not both")
    if not checkpoints and not artifact:
        raise ConfigError(
            "eval: give checkpoint=<path|straight|reactive|planner>, checkpoints=[a,b,...] or artifact=<folder>"
        )
    video = str(cfg.get("video", "mp4"))
    if video not in VIDEO_FORMATS:
        raise ConfigError(f"eval: video={video!r}, expected one of {VIDEO_FORMATS}")
    precision = str(cfg.get("precision", "fp32"))
    if precision not in ("fp32", "bf16") or (precision != "fp32" and str(cfg.backend) != "openvino"):
        raise ConfigError(f"eval: precision={precision}: expected fp32, or bf16 with backend=openvino")
    robot = instantiate(cfg.robot)
    if artifact:  # one row, run with the options it was exported with
        if cfg.get("rows"):
            raise ConfigError("eval: rows= needs a checkpoint; an artifact=<folder> runs with its exported options")
        name, exported = artifact_row(artifact, robot)
        checkpoints, options, metas, names = [artifact], [exported], [{}], [name]
    else:
        checkpoints, options = runner_rows(checkpoints, cfg.get("runner"), cfg.get("rows"), cfg.get("reference"))
        for c, o in zip(checkpoints, options):
            if is_reference(c) and o:
                reference_policy(c, robot, o)  # unknown or bad parameters fail here, before any trial
        metas = [checkpoint_config(c) for c in checkpoints]
        names = [
            model_name(c, m) + (reference_label(o) if is_reference(c) else runner_label(o))
            for c, m, o in zip(checkpoints, metas, options)
        ]
    detector = DetectorParams.from_dict(OmegaConf.to_container(cfg.detector) if cfg.get("detector") else None)
    spec = OmegaConf.to_container(cfg.suite, resolve=True) if isinstance(cfg.suite, DictConfig) else str(cfg.suite)
    suite = load_suite(spec, cfg.runs, cfg.max_scenes)
    given = None if cfg.minutes is None else list(cfg.minutes)
    minutes = fine_tuning_minutes(given, metas, suite.curve, [is_reference(c) for c in checkpoints])
    shown = [n if m is None else f"{n} ({m:g} min)" for n, m in zip(names, minutes)]
    labels = row_labels(checkpoints, shown)
    shas = content_ids(checkpoints)
    key = evaluation_key(
        {
            "suite": suite.name, "seed": int(cfg.seed),
            "levels": [(lv.name, lv.runs, [asdict(sc) for sc in lv.scenes]) for lv in suite.levels],  # what runs
            "robot": asdict(robot), "detector": asdict(detector), "noise": str(cfg.get("noise", "fresh")),
            "options": options, "labels": labels, "backend": str(cfg.backend), "precision": precision,
            "offline": OmegaConf.to_container(cfg.offline, resolve=True) if suite.kind == "offline" else None,
        },
        checkpoints,
        shas,
    )  # fmt: skip
    resume = bool(cfg.get("resume", False))
    if resume and (out / "results.json").is_file():
        try:
            previous = json.loads((out / "results.json").read_text())
        except (OSError, json.JSONDecodeError):
            previous = {}
        if previous.get("key") == key:
            print(markdown(previous))
            _sweep_summary(out)
            summary = f"eval: {out / 'results.json'} holds this evaluation, finished: nothing to do"
            log.info("%s", summary)
            print(summary)
            return previous
    results: dict[str, Any] = {
        "key": key,
        "code": code_version(),
        "suite": suite.name,
        "kind": suite.kind,
        "seed": int(cfg.seed),
        "robot": asdict(robot),
        "detector": asdict(detector),
        "noise": str(cfg.get("noise", "fresh")),
        "checkpoints": checkpoints,
        "levels": [lv.name for lv in suite.levels],
        "scenes": {lv.name: {"scenes": [sc.name for sc in lv.scenes], "runs": lv.runs} for lv in suite.levels},
        "scene_seeds": scene_seeds(spec),
        "published": suite.published,
        "models": {},
        "trials": [],
    }
    if suite.kind == "offline":
        if artifact:
            raise ConfigError("eval: the offline suite scores a checkpoint's predictions; give checkpoint=<ckpt>")
        results["models"] = _offline(cfg, checkpoints, names, labels)
    else:
        for c, meta in zip(checkpoints, metas):
            if not artifact:
                check_runnable(c, meta)
        for lv in suite.levels:  # before any trial: a start inside an obstacle would count as the policy's failure
            for scene in lv.scenes:
                check_starts(scene, f"{scene.name} (suite {suite.name}, level {lv.name})", robot.radius)
        workers = trial_workers(cfg.get("workers"))
        cache = cfg.get("artifact_cache")
        artifacts = (
            [Path(artifact)]
            if artifact
            else export_artifacts(checkpoints, robot, out, str(cfg.backend), options, str(cache) if cache else None)
        )
        view = cfg.get("viewer")  # conf/viewer, when chosen
        done = read_journal(out / JOURNAL, key) if resume else {}
        with (
            recording("viden-eval", view is not None, view.get("save") if view else None) as rec,
            Journal(out, key, keep=resume) as journal,
        ):
            summary, trials, wall = evaluate_closed_loop(
                suite,
                checkpoints,
                labels,
                robot,
                int(cfg.seed),
                out,
                workers,
                int(cfg.gifs),
                bool(cfg.trajectory_plots),
                bool(cfg.progress),
                str(cfg.backend),
                artifacts,
                detector,
                str(cfg.get("noise", "fresh")),
                options,
                video,
                rec,
                bool(view.get("depth", True)) if view else True,
                precision,
                journal,
                done,
            )
        for i, label in enumerate(labels):
            results["models"][label] = {
                "name": names[i],
                "checkpoint": checkpoints[i],
                "checkpoint_sha256": shas[i],
                "minutes": minutes[i],
                "finetuned_from": ((metas[i].get("config") or {}).get("finetuned_from") or {}).get("sha256"),
                "backend": _backend(checkpoints[i], artifacts[i], str(cfg.backend)),
                "artifact": None if artifacts[i] is None else str(artifacts[i]),
                "runner": None if is_reference(checkpoints[i]) else options[i],
                "levels": summary[label],
            }
        results["trials"] = [r.row() for r in trials]
        resumed = sum(trial_id(r.model, r.level, r.scene, r.run) in done for r in trials)
        results.update(
            resumed_trials=resumed,
            wall_s=round(wall, 3),
            trials_per_s=round((len(trials) - resumed) / max(wall, 1e-9), 4),
            workers=workers,
            backend=str(cfg.backend),
            precision=precision,
        )
    write_results(results, out)
    _figures(results, out)
    _sweep_summary(out)
    print(markdown(results))  # the table, for people at the terminal
    summary = f"eval finished: results {out / 'results.json'} (results.md and the figures beside it)"
    log.info("%s", summary)
    print(summary)
    return results


def trial_workers(value: Any) -> int:
    """The trial processes of ``workers=``: None = :func:`viden.evaluation.closed_loop.default_workers`, else a
    whole number >= 1 (``workers=-1`` or ``0`` is refused, not run with one process and recorded as given)."""
    if value is None:
        return default_workers()
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"eval: workers={value!r}, expected a whole number of processes >= 1 (or null: min(2, CPUs))")
    return value


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def runner_rows(checkpoints: list[str], runner, rows, reference=None) -> tuple[list[str], list[dict[str, Any]]]:
    """Every checkpoint once per runner option set: (checkpoints, options), aligned.

    Args:
        checkpoints: the checkpoints (or reference names) to score.
        runner: the ``runner`` config (``conf/runner``), applied to every row.
        rows: a list of option dicts merged over ``runner``, one row each per checkpoint (a reference policy,
            which has no runner, gets one row); empty = one row.
        reference: the options of the reference policies' rows instead (``ReactiveParams`` overrides of the
            reactive ones, ``viden.evaluation.reference.reference_policy``); None = none.
    """
    if isinstance(reference, DictConfig):
        reference = OmegaConf.to_container(reference, resolve=True)
    if reference is not None and not isinstance(reference, dict):
        raise ConfigError(f"eval: reference must be a mapping of controller parameters, got {reference!r}")
    if reference and not any(is_reference(c) for c in checkpoints):
        raise ConfigError(f"eval: reference={reference} sets a reference policy's parameters, but no checkpoint is one")
    base = runner_overrides(runner)
    rows = OmegaConf.to_container(rows, resolve=True) if isinstance(rows, (DictConfig, ListConfig)) else rows
    rows = list(rows or [{}])
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise ConfigError(f"eval: rows[{i}] must be a mapping of runner options, got {r!r}")
    sets = [_merge(base, r) for r in rows]
    pairs = [(c, o) for c in checkpoints for o in ([dict(reference or {})] if is_reference(c) else sets)]
    return [c for c, _ in pairs], [o for _, o in pairs]


def reference_label(options: dict[str, Any]) -> str:
    """What a reference row's name adds for its options: " (scan_memory_s=1.0)"; "" without any."""
    return f" ({', '.join(f'{k}={v}' for k, v in sorted(options.items()))})" if options else ""


def _backend(checkpoint: str, artifact: Path | None, backend: str) -> str:
    """What ran a model: ``backend`` ("onnx" / "openvino": its artifact), "eager" (PyTorch) or "reference"."""
    return "reference" if is_reference(checkpoint) else (backend if artifact is not None else "eager")


def _figures(results: dict[str, Any], folder: Path) -> None:
    if results["kind"] != "closed_loop":
        return
    success_bars(results, folder / "success.png")
    finetune_curve(results, folder / "finetune.png")


def _offline(cfg: DictConfig, checkpoints: list[str], names: list[str], labels: list[str]) -> dict:
    from viden.deploy.backends import memory_input_names
    from viden.evaluation.offline import ABLATIONS, MEMORY_ABLATIONS, held_out_demos, offline_metrics
    from viden.models.io import load_policy

    o = cfg.offline
    ablations = list(o.get("ablations") or [])
    unknown = [a for a in ablations if a not in ABLATIONS]
    if unknown:  # before any scoring
        raise ConfigError(f"offline.ablations: unknown {unknown}; expected some of {list(ABLATIONS)}")
    models = {}
    for ckpt, name, label in zip(checkpoints, names, labels):
        if is_reference(ckpt):
            raise ConfigError(f"offline: the reference policy {ckpt!r} has no trajectory predictions to score")
        policy, config = load_policy(ckpt)
        held = memory_input_names(getattr(policy.config, "memory_inputs", None))
        lacking = [a for a in ablations if any(k not in held for k in MEMORY_ABLATIONS.get(a, ()))]
        if lacking:  # before any scoring of this checkpoint
            raise ConfigError(
                f"offline.ablations: {lacking} take away ViDEN-M memory inputs that {ckpt} does not have (its "
                f"memory inputs: {list(held) or 'none, the paper inputs'})"
            )
        files, demos = held_out_demos(config, o.path)
        args = (policy, config, files, demos, o.steps, o.max_windows, int(o.batch_size), int(cfg.seed))
        metrics = offline_metrics(*args)
        metrics["files"] = [str(f) for f in files]
        if ablations:  # the same windows and noise with one input taken away
            metrics["ablations"] = {a: offline_metrics(*args, ablation=a) for a in ablations}
        models[label] = {"name": name, "checkpoint": ckpt, "minutes": None, "offline": metrics}
    return models


def _sweep_summary(out: Path) -> None:
    """In a ``-m`` sweep, merges the finished jobs' results into the sweep folder (one table)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized() or str(HydraConfig.get().mode) != "RunMode.MULTIRUN":
        return
    sweep = Path(HydraConfig.get().sweep.dir)
    found = sorted(sweep.glob("*/results.json"))
    if not found:
        return
    merged = merge_results(found)
    write_results(merged, sweep)
    _figures(merged, sweep)
    log.info("sweep summary of %d jobs: %s", len(found), sweep / "results.md")
