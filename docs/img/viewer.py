"""Draws ``docs/img/viewer.png``: one closed-loop trial (the reactive row on Table I moderate) in the rerun viewer.

``python docs/img/viewer.py docs/img/viewer.png``: runs the trial with a trace, logs it as ``eval.py viewer=rerun``
does, opens it in a headless viewer (``rerun --headless``; without a GPU it needs a software Vulkan driver such as
Mesa's lavapipe) and saves a screenshot at ``FRAME``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import rerun as rr

from viden.evaluation.closed_loop import run_trial
from viden.evaluation.reference import reference_policy
from viden.evaluation.suites import Trial, trial_seed
from viden.evaluation.viewer import TraceRecorder, log_result, send_layout
from viden.sim.robots import get_robot
from viden.sim.suites import moderate
from viden.viewer import recording, viewer_executable

FRAME = 50


def main(out: str) -> None:
    robot, scene = get_robot("go2"), moderate(0)[1]
    policy = reference_policy("reactive", robot)
    trace = TraceRecorder(policy.settings.camera, policy.settings.max_depth)
    r = run_trial(policy, Trial(0, scene.level, scene, 0, trial_seed(0, scene.name, 0)), robot, trace=trace)
    rrd = Path(tempfile.mkdtemp()) / "trial.rrd"
    with recording("viden-eval", True, rrd) as rec:
        log_result(rec, r, scene, robot)
        send_layout(rec, [(r.model, r.level, r.scene, r.run)], ["reactive"])
    args = ["--renderer", "vulkan", "--window-size", "1200x680"]
    viewer = rr.Viewer.spawn(
        headless=True, hide_welcome_screen=True, executable_path=viewer_executable(), extra_args=args
    )
    try:
        viewer.open(str(rrd))
        time.sleep(6)  # a software rasterizer takes its time
        viewer.set_time("frame", sequence=FRAME, play_state="paused")
        time.sleep(15)
        viewer.save_screenshot(str(Path(out).resolve()))
    finally:
        viewer.quit()
    print(f"{scene.name}: {r.outcome} after {r.frames} frames, frame {FRAME} -> {out}")


if __name__ == "__main__":
    main(sys.argv[1])
