"""The ``viden`` console script for data work: ``info``, ``import-bag``, ``import-folder``, ``import-lerobot``,
``export``, ``synth``, ``show``; and ``results add`` / ``results collect``, which keep the measured tables of the
README and ``docs/`` in files (``viden.evaluation.results``).

Each subcommand is a small ``add_<name>(subparsers)`` function that declares its arguments and sets
``func`` to the function that runs it; :data:`COMMANDS` lists them in one place. A user error (a bad file,
field or value) prints one line to stderr and exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections import Counter
from pathlib import Path

log = logging.getLogger(__name__)


class UserError(Exception):
    """An error to report to the user in one line (exit code 2)."""


def check_out(args) -> None:
    """Refuses ``--out`` before any work when it is a folder, or an existing file without --append / --force."""
    from viden.demofile.file import check_out_path

    appends = hasattr(args, "append")
    how = "pass --append to add demos to it or --force to replace it" if appends else "pass --force to replace it"
    check_out_path(args.out, appends and args.append, args.force, how)


# --- info ---------------------------------------------------------------------------------------------------
def summarize(path) -> dict:
    """Summary figures of a demo file (reads only the small arrays and, for validity, the depth frames)."""
    import numpy as np

    from viden.demofile.file import DemoFile

    with DemoFile(path) as f:
        frames = seen = valid = pixels = driven = 0
        tasks, envs = Counter(), Counter()
        seconds = 0.0
        for did in f.demo_ids:
            meta, a = f.meta(did), f.arrays(did)
            T = meta["length"]
            frames += T
            seen += int(a["target_visible"].sum())
            driven += int((~a["demonstrated"]).sum()) if "demonstrated" in a else 0
            seconds += T / f.rate_hz
            tasks[meta["task"]] += 1
            envs[meta["environment"]] += 1
            for start in range(0, T, 256):  # chunked so that a long demo never sits in memory whole
                d = f.depth_frames(did, np.arange(start, min(T, start + 256)))
                valid += int((d > 0).sum())
                pixels += d.size
        return {
            "file": str(path),
            "source": f.source,
            "rate_hz": f.rate_hz,
            "camera": f.camera.to_dict(),
            "demos": len(f),
            "frames": frames,
            "minutes": seconds / 60.0,
            "tasks": dict(tasks),
            "environments": dict(envs),
            "target_visible_fraction": seen / frames if frames else 0.0,
            "depth_valid_fraction": valid / pixels if pixels else 0.0,
            "student_fraction": driven / frames if frames else 0.0,
        }


def checkpoint_summary(path) -> dict:
    """What a checkpoint is and where it came from: its model, parameters, step, the demo files it was trained on
    (and replayed) and, for a fine-tuned one, the checkpoint it started from (with that one's demo files)."""
    import torch

    from viden.models.io import read_checkpoint

    ckpt, meta = read_checkpoint(path)
    config = meta.get("config") or {}
    weights = [v for k, v in ckpt["state_dict"].items() if k.startswith(meta["weights_prefix"])]
    trained_on = config.get("trained_on") or {}
    start = config.get("finetuned_from") or None
    return {
        "file": str(path),
        "model": config.get("model_name") or meta["model_cfg"].get("_target_", "?").rsplit(".", 1)[-1],
        "target": meta["model_cfg"].get("_target_"),
        "parameters": int(sum(w.numel() for w in weights if isinstance(w, torch.Tensor) and w.is_floating_point())),
        "global_step": ckpt.get("global_step"),
        "demo_files": trained_on.get("demo_files", []),
        "replayed": trained_on.get("replayed", []),
        "rate_hz": trained_on.get("rate_hz"),
        "git_commit": trained_on.get("git_commit"),
        "finetuned_from": start,
    }


def _files_line(files) -> str:
    def one(f):
        height = f" camera {f['camera_height']:.2f} m" if f.get("camera_height") is not None else ""
        return f"{f['name']} ({str(f.get('sha256', ''))[:12]}, {f.get('rate_hz', 0):g} Hz{height})"

    return ", ".join(one(f) for f in files) or "-"


def _print_checkpoint(s: dict) -> None:
    step = "-" if s["global_step"] is None else f"{s['global_step']:,}"
    print(f"{s['file']}: {s['model']} ({s['target']}), {s['parameters'] / 1e6:.2f} M parameters, step {step}")
    print(f"  trained on: {_files_line(s['demo_files'])}")
    if s["replayed"]:
        print(f"  replayed: {_files_line(s['replayed'])}")
    start = s["finetuned_from"]
    if start:
        parent = start.get("trained_on") or {}
        print(f"  fine-tuned from: {start['checkpoint']} ({str(start.get('sha256', ''))[:12]})")
        print(f"    which was trained on: {_files_line(parent.get('demo_files', []))}")
    print(f"  code: {s['git_commit'] or '-'}")


def cmd_info(args) -> int:
    if args.schema:
        from viden.demofile.layout import schema, schema_markdown

        print(json.dumps(schema(), indent=2) if args.json else schema_markdown().rstrip("\n"))
        return 0
    if args.file is None:
        raise UserError("give a demo file to summarise, or --schema for the layout every demo file must have")
    if args.file.suffix == ".ckpt":
        from viden.models.io import CheckpointError

        try:
            s = checkpoint_summary(args.file)
        except CheckpointError as e:
            raise UserError(str(e)) from e
        if args.json:
            print(json.dumps(s, indent=2))
        else:
            _print_checkpoint(s)
        return 0
    s = summarize(args.file)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    cam = s["camera"]
    print(f"{s['file']}: {s['demos']} demos, {s['frames']} frames, {s['minutes']:.2f} min at {s['rate_hz']:g} Hz")
    print(f"  source: {s['source']}; camera {cam['width']}x{cam['height']} fx={cam['fx']:.2f} fy={cam['fy']:.2f}")
    print(f"  tasks: {', '.join(f'{k} {v}' for k, v in sorted(s['tasks'].items())) or '-'}")
    print(f"  environments: {', '.join(f'{k} {v}' for k, v in sorted(s['environments'].items())) or '-'}")
    print(
        f"  target visible in {100 * s['target_visible_fraction']:.1f} % of frames; "
        f"valid depth {100 * s['depth_valid_fraction']:.1f} % of pixels"
    )
    if s["student_fraction"]:
        print(f"  driven by a student policy (not demonstrated): {100 * s['student_fraction']:.1f} % of frames")
    return 0


def add_info(sub) -> None:
    p = sub.add_parser(
        "info", help="summarise a demo file or a checkpoint (.ckpt), or print the layout every demo file must have"
    )
    p.add_argument("file", type=Path, nargs="?", help="demo file (HDF5), or a checkpoint (.ckpt): what trained it")
    p.add_argument("--json", action="store_true", help="print the summary (or the layout) as JSON")
    p.add_argument(
        "--schema", action="store_true", help="print the demo-file layout the reader checks (docs/design.md#demo-file)"
    )
    p.set_defaults(func=cmd_info)


# --- import-bag ---------------------------------------------------------------------------------------------
def cmd_import_bag(args) -> int:
    from viden.data.importers.rosbag import TopicMap, import_bag

    topics = TopicMap(
        depth=None if args.depth_topic in ("", "none") else args.depth_topic,
        odom=args.odom_topic,
        rgb=args.rgb_topic,
        camera_info=args.camera_info_topic,
        detections=args.detections_topic,
        target=args.target_topic,
    )
    resize = tuple(args.resize) if args.resize else None
    check_out(args)
    frames = import_bag(
        args.bag,
        args.out,
        topics,
        append=args.append,
        overwrite=args.force,
        rate_hz=args.rate,
        resize=resize,
        max_duration_s=args.max_duration,
        allow_missing_depth=args.allow_missing_depth,
        environment=args.environment,
        target_label=args.target_label,
    )
    print(f"{args.out}: wrote {frames} frames from {args.bag}")
    return 0


def add_import_bag(sub) -> None:
    from viden.data.importers.rosbag import TopicMap

    d = TopicMap()
    p = sub.add_parser("import-bag", help="import a ROS 1 / ROS 2 bag into a demo file")
    p.add_argument("bag", type=Path, help="ROS 1 .bag file or ROS 2 bag folder")
    p.add_argument("--out", type=Path, required=True, help="demo file to write")
    p.add_argument("--depth-topic", default=d.depth, help=f"depth image topic (default {d.depth}; 'none' for none)")
    p.add_argument("--odom-topic", default=d.odom, help=f"odometry topic (default {d.odom})")
    p.add_argument("--rgb-topic", default=None, help="RGB image topic (optional)")
    p.add_argument("--camera-info-topic", default=None, help="CameraInfo topic of the depth camera")
    p.add_argument("--detections-topic", default=None, help="vision_msgs/Detection2DArray topic (optional)")
    p.add_argument("--target-topic", default=None, help="geometry_msgs/PointStamped target topic (optional)")
    p.add_argument("--target-label", default=None, help="keep only detections with this label")
    p.add_argument("--rate", type=float, default=10.0, help="output frame rate in Hz (default 10)")
    p.add_argument("--resize", type=int, nargs=2, metavar=("W", "H"), help="resize depth to W x H")
    p.add_argument("--max-duration", type=float, default=None, help="split into demos of at most this many s")
    p.add_argument("--environment", default="unknown", help="environment attribute of the demos")
    p.add_argument("--append", action="store_true", help="add to an existing demo file")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--allow-missing-depth", action="store_true", help="import odometry only (zero depth)")
    p.set_defaults(func=cmd_import_bag)


# --- import-folder ------------------------------------------------------------------------------------------
def cmd_import_folder(args) -> int:
    from viden.data.importers.viden_folder import import_folder

    check_out(args)
    frames = import_folder(
        args.dir,
        args.out,
        append=args.append,
        overwrite=args.force,
        allow_missing_depth=args.allow_missing_depth,
        rgb=args.rgb,
        environment=args.environment,
        rate_hz=args.rate,
    )
    print(f"{args.out}: wrote {frames} frames from {args.dir}")
    return 0


def add_import_folder(sub) -> None:
    p = sub.add_parser(
        "import-folder", help="import a ViDEN dataset folder or a GNM / ViNT trajectory folder (or a parent of several)"
    )
    p.add_argument("dir", type=Path, help="demo or trajectory folder, or a folder of them")
    p.add_argument("--out", type=Path, required=True, help="demo file to write")
    p.add_argument("--rgb", action="store_true", help="also store the RGB frames")
    p.add_argument("--environment", default="unknown", help="environment attribute of the demos")
    p.add_argument("--append", action="store_true", help="add to an existing demo file")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--allow-missing-depth", action="store_true", help="import RGB-only folders with zero depth")
    p.add_argument(
        "--rate", type=float, default=None, help="frame rate in Hz of GNM trajectories without viden.json (none stored)"
    )
    p.set_defaults(func=cmd_import_folder)


# --- import-lerobot -----------------------------------------------------------------------------------------
def cmd_import_lerobot(args) -> int:
    from viden.data.importers.lerobot import import_lerobot

    check_out(args)
    frames = import_lerobot(args.dir, args.out, append=args.append, overwrite=args.force, rgb=args.rgb)
    print(f"{args.out}: wrote {frames} frames from {args.dir}")
    return 0


def add_import_lerobot(sub) -> None:
    p = sub.add_parser("import-lerobot", help="import a LeRobotDataset v3.0 folder (as `viden export` writes it)")
    p.add_argument("dir", type=Path, help="dataset folder (holding meta/info.json and data/)")
    p.add_argument("--out", type=Path, required=True, help="demo file to write")
    p.add_argument("--rgb", action="store_true", help="also store the RGB frames, when the dataset has them")
    p.add_argument("--append", action="store_true", help="add to an existing demo file")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=cmd_import_lerobot)


# --- export -------------------------------------------------------------------------------------------------
def cmd_export(args) -> int:
    from viden.data.exporters.gnm import export_gnm
    from viden.data.exporters.lerobot import export_lerobot

    if args.format == "lerobot":
        episodes, frames = export_lerobot(args.file, args.out, overwrite=args.force)
        print(f"{args.out}: wrote {episodes} episodes, {frames} frames (LeRobotDataset v3.0) from {args.file}")
    else:
        trajectories, frames, spacing = export_gnm(args.file, args.out, overwrite=args.force)
        print(
            f"{args.out}: wrote {trajectories} trajectories, {frames} frames (GNM / ViNT) from {args.file}; "
            f"metric_waypoint_spacing {spacing:.3f} m"
        )
    return 0


def add_export(sub) -> None:
    p = sub.add_parser("export", help="write a demo file as a LeRobotDataset v3.0 or as GNM / ViNT trajectories")
    p.add_argument("file", type=Path, help="demo file (HDF5)")
    p.add_argument("--format", choices=("lerobot", "gnm"), required=True, help="the dataset layout to write")
    p.add_argument("--out", type=Path, required=True, help="folder to write (new or empty, or --force)")
    p.add_argument("--force", action="store_true", help="replace an existing --out dataset of that format")
    p.set_defaults(func=cmd_export)


# --- synth --------------------------------------------------------------------------------------------------
MIN_SIZE, MAX_SIZE = 8, 1024  # depth image side in pixels; 1024 x 1024 uint16 frames are 2 MiB each


def cmd_synth(args) -> int:
    from viden.demos.synth import synthesize

    if not 0.0 <= args.explore_fraction <= 1.0:
        raise UserError(f"--explore-fraction must be in [0, 1], got {args.explore_fraction}")
    for flag, value in (("--scene-start-prob", args.scene_start_prob), ("--passage-prob", args.passage_prob)):
        if not 0.0 <= value <= 1.0:
            raise UserError(f"{flag} must be in [0, 1], got {value}")
    if args.passage_prob and args.env != "outdoor":
        raise UserError(
            f"--passage-prob {args.passage_prob:g}: passage scenes are drawn in the outdoor park, not --env {args.env}"
        )
    if not args.look_away_rate >= 0:
        raise UserError(f"--look-away-rate must be >= 0 per second, got {args.look_away_rate}")
    if args.look_away_rate and args.operator != "reactive":
        raise UserError(
            f"--look-away-rate {args.look_away_rate:g}: only the reactive operator looks away, not --operator "
            f"{args.operator}"
        )
    if args.student is not None and args.operator != "reactive":
        raise UserError(
            f"--student {args.student}: only the reactive operator takes a student, not --operator {args.operator}"
        )
    if args.demos < 1 or args.workers < 1:
        raise UserError(f"need --demos and --workers >= 1; got {args.demos}, {args.workers}")
    if not MIN_SIZE <= args.size <= MAX_SIZE:
        raise UserError(f"--size {args.size}: expected {MIN_SIZE} to {MAX_SIZE} pixels (the paper uses 96)")
    check_out(args)
    synthesize(
        args.out,
        args.demos,
        seed=args.seed,
        explore_fraction=args.explore_fraction,
        env=args.env,
        scene_start_prob=args.scene_start_prob,
        passage_prob=args.passage_prob,
        look_away_rate=args.look_away_rate,
        operator=args.operator,
        workers=args.workers,
        image_size=(args.size, args.size),
        student=None if args.student is None else {"checkpoint": str(args.student)},
        progress=True,
        overwrite=args.force,
    )
    s = summarize(args.out)
    tasks = ", ".join(f"{k} {v}" for k, v in sorted(s["tasks"].items()))
    print(
        f"{args.out}: {s['demos']} demos ({tasks}), {s['frames']} frames, {s['minutes']:.2f} min; "
        f"target visible in {100 * s['target_visible_fraction']:.1f} % of frames"
        + (f"; the student drove {100 * s['student_fraction']:.1f} %" if s["student_fraction"] else "")
    )
    return 0


def add_synth(sub) -> None:
    p = sub.add_parser("synth", help="synthesize hand-held demonstrations in the simulator")
    p.add_argument("--out", type=Path, required=True, help="demo file to write (a new one, or --force)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--demos", type=int, required=True, help="number of demos (the paper: 120)")
    p.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    p.add_argument("--explore-fraction", type=float, default=0.2, help="share of task-agnostic demos (default 0.2)")
    p.add_argument("--env", choices=("outdoor", "indoor"), default="outdoor", help="scene generator (default outdoor)")
    p.add_argument(
        "--scene-start-prob",
        type=float,
        default=0.0,
        help="share of walks to the human that start where the scene's robot starts, facing the human (default 0; "
        "train.py's data.synth.scene_start_prob)",
    )
    p.add_argument(
        "--passage-prob",
        type=float,
        default=0.0,
        help="share of outdoor scenes drawn as the hard level's passage scenes (default 0; data.synth.passage_prob)",
    )
    p.add_argument(
        "--look-away-rate",
        type=float,
        default=0.0,
        help="per second while the reactive operator heads for a person it remembers out of view, the chance that it "
        "looks away and turns back (default 0; data.synth.look_away_rate)",
    )
    p.add_argument(
        "--operator",
        choices=("reactive", "planner"),
        default="reactive",
        help="who walks: the realisable operator by what its camera sees (default), or the planner on the whole map "
        "(data.synth.operator)",
    )
    p.add_argument("--workers", type=int, default=1, help="processes (the output is the same for any count)")
    p.add_argument("--size", type=int, default=96, help="depth image width and height in pixels (default 96)")
    p.add_argument(
        "--student",
        type=Path,
        help="a trained checkpoint that drives parts of the walks, the operator taking over (viden.demos.student)",
    )
    p.set_defaults(func=cmd_synth)


# --- show ---------------------------------------------------------------------------------------------------
def cmd_show(args) -> int:
    from viden.demofile.file import DemoFileError

    if args.save is not None and not args.rerun:
        raise UserError("--save writes a rerun recording: give --rerun with it")
    if args.rerun and args.out is not None:
        raise UserError("--out writes a picture and --rerun a recording: give one of them")
    try:
        out = _show_rerun(args) if args.rerun else f"{_show_picture(args)}: demo {args.demo} of {args.file}"
    except KeyError as e:
        raise UserError(e.args[0]) from e
    except DemoFileError:
        raise
    except ValueError as e:  # an image type it cannot write, a recording not ending in .rrd
        raise UserError(str(e)) from e
    print(out)
    return 0


def _show_picture(args) -> Path:
    from viden.demos.show import show_demo

    return show_demo(args.file, args.demo, args.out, overwrite=args.force)


def _show_rerun(args) -> str:
    """Logs the demo into a rerun recording (``viden.data.viewer``), saved to ``--save`` or else streamed to a viewer
    spawned for it; returns the line to print."""
    from viden.data.viewer import log_demo
    from viden.demofile.file import DemoFile
    from viden.demos.show import check_picture_path, resolve_demo_id
    from viden.viewer import recording

    if args.save is not None and Path(args.save).suffix != ".rrd":
        raise ValueError(f"--save {args.save}: a rerun recording is written to a file ending in .rrd")
    if args.save is not None:
        check_picture_path(Path(args.save), args.force, "recording")
    with DemoFile(args.file) as f:
        demo, camera = f[resolve_demo_id(f, str(args.demo))], f.camera
    with recording("viden-demo", True, args.save) as rec:
        frames = log_demo(rec, demo, camera, seed=args.seed, camera_height=args.camera_height)
    shown = f"demo {args.demo} of {args.file}, {frames} frames"
    return f"{args.save}: {shown} (open it with `rerun {args.save}`)" if args.save else f"rerun viewer: {shown}"


def add_show(sub) -> None:
    from viden.data.viewer import HANDHELD_HEIGHT

    p = sub.add_parser(
        "show",
        help="draw a demo (top-down path and target track + depth frames: PNG or GIF) or step through it in rerun",
    )
    p.add_argument("file", type=Path, help="demo file (HDF5)")
    p.add_argument("--demo", required=True, help="demo id or 0-based index")
    p.add_argument("--out", type=Path, default=None, help="image to write (.png or .gif; default beside the file)")
    p.add_argument("--force", action="store_true", help="replace an existing picture (or --save recording)")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="every frame in the rerun viewer, with its window's labels, goal and memory",
    )
    p.add_argument("--save", type=Path, default=None, help="with --rerun: write this .rrd instead of spawning a viewer")
    p.add_argument("--seed", type=int, default=0, help="with --rerun: seed of the windows' goal times (default 0)")
    p.add_argument(
        "--camera-height",
        type=float,
        default=HANDHELD_HEIGHT,
        help=f"with --rerun: the camera's height above the floor in m (default {HANDHELD_HEIGHT})",
    )
    p.set_defaults(func=cmd_show)


# --- results ------------------------------------------------------------------------------------------------
def cmd_results_add(args) -> int:
    from viden.evaluation.results import add_row

    fields = {k: getattr(args, k) for k in ("model", "label", "paper", "date", "machine", "group")}
    path = add_row(args.results, args.out, args.row, args.command, force=args.force, **fields)
    print(f"{path}: written; `viden results collect {args.out}` rewrites the tables from it")
    return 0


def cmd_results_collect(args) -> int:
    from viden.evaluation.results import collect

    changed = collect(args.root, args.pages)
    if args.check:
        for page in changed:
            print(f"{page}: its results tables differ from {args.root}")
        if changed:
            print(f"run `viden results collect {args.root}` to rewrite them", file=sys.stderr)
        return 1 if changed else 0
    for page, text in changed.items():
        page.write_text(text, encoding="utf-8")
        print(f"{page}: tables rewritten")
    if not changed:
        print(f"every results table agrees with {args.root}")
    return 0


def add_results(sub) -> None:
    p = sub.add_parser("results", help="measured rows as small files, and the tables written from them")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="VERB")
    a = verbs.add_parser("add", help="write one row of an evaluation's results.json as docs/results/<suite>/<row>.json")
    a.add_argument("results", type=Path, help="the results.json an eval.py run wrote")
    a.add_argument("--row", required=True, help="the row's file name: lower case, digits, '_', '.', '-'")
    a.add_argument("--command", required=True, help="the command that produced the results, as typed")
    a.add_argument("--model", default=None, help="the row's label in results.json (needed when it holds several)")
    a.add_argument("--label", default=None, help="the row's label in the tables (default: --model's)")
    a.add_argument(
        "--paper", default=None, help="the paper's row it is compared with (default: its model name if published)"
    )
    a.add_argument("--date", default=None, help="YYYY-MM-DD it ran (default: the day results.json was written)")
    a.add_argument("--machine", default=None, help="what it ran on, in words (default: not recorded)")
    a.add_argument(
        "--group",
        default=None,
        help="a study's group (an ablation): its row shows only in blocks marked +<group> or +all (default: none)",
    )
    a.add_argument("--out", type=Path, default=Path("docs/results"), help="summaries folder (default docs/results)")
    a.add_argument("--force", action="store_true", help="replace an existing summary of that row")
    a.set_defaults(func=cmd_results_add)
    c = verbs.add_parser("collect", help="rewrite the generated results tables of README.md and docs/ from files")
    c.add_argument("root", type=Path, nargs="?", default=Path("docs/results"), help="summaries folder")
    c.add_argument(
        "--pages", type=Path, nargs="+", default=[Path("README.md"), Path("docs")], help="pages or folders of pages"
    )
    c.add_argument("--check", action="store_true", help="write nothing; exit 1 when a table would change")
    c.set_defaults(func=cmd_results_collect)


# --- routes -------------------------------------------------------------------------------------------------
def cmd_routes(args) -> int:
    from viden.evaluation.routes import (
        LOST_EARLY_S,
        RoutesError,
        collision_counts,
        collisions_table,
        levels_with_routes,
        route_counts,
        routes_table,
        sight_counts,
        sights_table,
    )

    levels = levels_with_routes(args.folder)
    if not levels:
        raise RoutesError(f"{args.folder / 'results.json'}: the evaluation has no hard or indoor level")
    for i, level in enumerate(levels):
        print(("\n" if i else "") + f"{level}:\n")
        print(routes_table(route_counts(args.folder, level)))
        hits = collision_counts(args.folder, level)
        if any(hits.values()):
            print("\nCollisions by what was hit (the part of the scene nearest to where the trial ended):\n")
            print(collisions_table(hits))
        sights = sight_counts(args.folder, level)
        if any(c["counts"] for c in sights.values()):
            print(
                "\nFailed trials by when the person was last in view (the detector's rule, misses aside; early: in "
                f"the first {LOST_EARLY_S:g} s, at the end: in the last second):\n"
            )
            print(sights_table(sights))
    return 0


def add_routes(sub) -> None:
    p = sub.add_parser(
        "routes",
        help="which way an evaluation's hard trials went (corridor / round the wings) and its indoor trials (through "
        "the hallway / into it / neither), their outcomes, what the collisions hit and when the failed trials last "
        "saw the person",
    )
    p.add_argument("folder", type=Path, help="the run folder of a finished eval.py run (results.json, trials.jsonl)")
    p.set_defaults(func=cmd_routes)


COMMANDS = [
    add_info,
    add_import_bag,
    add_import_folder,
    add_import_lerobot,
    add_export,
    add_synth,
    add_show,
    add_results,
    add_routes,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="viden", description="ViDEN data tools")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from viden.data.exporters.output import ExportError
    from viden.data.imagefiles import ImageFileError
    from viden.data.importers.gnm import GnmImportError
    from viden.data.importers.lerobot import LeRobotImportError
    from viden.data.importers.rosbag import BagImportError
    from viden.data.importers.rosmsg import MessageError
    from viden.data.importers.viden_folder import FolderImportError
    from viden.demofile.file import DemoFileError
    from viden.evaluation.results import ResultsError
    from viden.evaluation.routes import RoutesError

    return (
        UserError,
        ResultsError,
        RoutesError,
        DemoFileError,
        BagImportError,
        MessageError,
        FolderImportError,
        GnmImportError,
        LeRobotImportError,
        ImageFileError,
        ExportError,
        FileNotFoundError,
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``viden`` console script; returns the exit code (0 ok, 2 user error)."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    try:
        return args.func(args)
    except _user_errors() as e:
        print(f"viden {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of the output went away (`viden routes ... | head`): nothing left to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when Python flushes it
        return 0


if __name__ == "__main__":
    sys.exit(main())
