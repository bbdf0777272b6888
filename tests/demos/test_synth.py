"""Synthesis of the dataset: valid file, requested counts and task mix, determinism across worker counts,
collision-free walks that end at the human, and recorded targets that agree with the ground truth."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
import yaml

from viden.camera import Intrinsics
from viden.demofile.file import DemoFile
from viden.demos.operator import OperatorParams
from viden.demos.synth import (
    SCENE_SEED_BASE,
    SYNTH_SOURCE,
    SynthSettings,
    demo_tasks,
    make_demo,
    synth_source,
    synthesize,
)
from viden.geometry import to_body
from viden.sim.detector import DetectorParams
from viden.sim.suites import is_passage
from viden.sim.world import World

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def synth_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("synth") / "demos.h5"
    return synthesize(path, 5, seed=7, explore_fraction=0.4, image_size=(32, 32), progress=False)


def test_file_validates_with_requested_counts_and_mix(synth_file):
    with DemoFile(synth_file) as f:
        assert len(f) == 5 and f.source == SYNTH_SOURCE == "sim (viden synth v6)" and f.rate_hz == 10.0
        assert (f.camera.width, f.camera.height) == (32, 32)
        metas = [f.meta(d) for d in f.demo_ids]
        assert [m["task"] for m in metas].count("explore") == 2
        assert {m["environment"] for m in metas} == {"outdoor"}
        for did in f.demo_ids:
            d = f[did]
            assert 5.0 <= d.duration_s <= 60.0
            assert np.allclose(np.diff(d.stamp), 0.1)
            assert np.array_equal(d.pose[0], np.zeros(3))
            assert d.attrs["scene_seed"] >= SCENE_SEED_BASE  # disjoint from the evaluation suites' seeds
            assert np.array_equal(np.isfinite(d.target[:, 0]), d.target_visible)
            assert np.array_equal(np.isfinite(d.bbox[:, 0]), d.target_visible)
            if d.task == "explore":
                assert not d.target_visible.any()
            else:
                assert d.target_visible.mean() > 0.1


def test_the_source_names_a_detector_other_than_the_default():
    assert synth_source() == synth_source(DetectorParams()) == SYNTH_SOURCE
    other = synth_source(DetectorParams(miss_prob=0.2), scene_start_prob=0.5)
    assert other.startswith('sim (viden synth v6; {"detector": {') and '"miss_prob": 0.2' in other
    assert '"scene_start_prob": 0.5' in other and other.endswith("})")
    assert synth_source(look_s=4.0) == SYNTH_SOURCE and synth_source(look_s=0.0).endswith('{"look_s": 0.0})')
    assert synth_source(hedge_prob=0.35) == SYNTH_SOURCE
    assert synth_source(hedge_prob=0.7).endswith('{"hedge_prob": 0.7})')
    assert synth_source(search="kept") == SYNTH_SOURCE
    assert synth_source(passage_prob=0.0) == SYNTH_SOURCE
    assert synth_source(passage_prob=0.25).endswith('{"passage_prob": 0.25})')
    assert synth_source(search="farthest").endswith('{"search": "farthest"})')
    with pytest.raises(ValueError, match=r"OperatorParams\.search must be one of"):
        OperatorParams(search="memory")


@pytest.mark.slow
def test_an_explore_walk_without_looking_around_never_turns_on_the_spot(tmp_path):
    """look_s = 0: the operator walks on from search point to search point; with the default it stands turning."""
    spot_turns = {}
    for look_s in (4.0, 0.0):
        path = synthesize(
            tmp_path / f"look{look_s}.h5",
            2,
            seed=3,
            explore_fraction=1.0,
            image_size=(32, 32),
            look_s=look_s,
            progress=False,
        )
        with DemoFile(path) as f:
            assert ("look_s" in f.source) == (look_s == 0.0)
            pose = np.concatenate([f[d].pose for d in f.demo_ids])
        step = np.hypot(*np.diff(pose[:, :2], axis=0).T)
        turn = np.abs(np.angle(np.exp(1j * np.diff(pose[:, 2]))))
        spot_turns[look_s] = int(((step < 0.015) & (turn > 0.04)).sum())  # < 0.15 m/s while turning > 0.4 rad/s
    assert spot_turns[4.0] > 20 and spot_turns[0.0] < spot_turns[4.0] / 4


def test_same_file_for_any_worker_count(synth_file, tmp_path):
    other = synthesize(
        tmp_path / "w2.h5", 5, seed=7, explore_fraction=0.4, image_size=(32, 32), workers=2, progress=False
    )
    with DemoFile(synth_file) as a, DemoFile(other) as b:
        assert a.demo_ids == b.demo_ids
        for did in a.demo_ids:
            da, db = a[did], b[did]
            assert da.attrs == db.attrs and da.task == db.task
            for key in ("depth", "pose", "target", "target_visible", "stamp", "bbox"):
                assert np.array_equal(getattr(da, key), getattr(db, key), equal_nan=key != "target_visible")


def test_task_mix_is_exact_and_seeded():
    tasks = demo_tasks(120, 0.2, seed=0)
    assert tasks.count("explore") == 24
    assert tasks == demo_tasks(120, 0.2, seed=0) and tasks != demo_tasks(120, 0.2, seed=1)


@pytest.mark.parametrize("index", [1, 2, 3])
def test_target_demo_is_collision_free_ends_at_human_and_targets_agree(index):
    settings = SynthSettings(camera=Intrinsics.zed_mini(48, 48))
    demo, gt = make_demo(11, index, "target", settings)
    world = World(gt.scene)
    walk = gt.walk
    for t, xy in zip(walk.stamp, walk.pose[:, :2]):
        world.step(float(t))
        assert world.clearance(xy) > 0.2  # camera carrier ~0.2 m, human included
    assert np.hypot(*(walk.human[-1] - walk.pose[-1, :2])) <= gt.scene.goal_radius
    # recorded s_t vs the truth, where the human is nearer than 6 m
    near = np.hypot(*gt.target_true.T) < 6.0
    seen = demo.target_visible & near
    assert seen.sum() >= 10
    surface_err = np.hypot(*(demo.target[seen] - gt.target_true[seen]).T)
    centre_err = np.hypot(*(demo.target[seen] - to_body(walk.pose, walk.human)[seen]).T)
    assert np.median(surface_err) < 0.1  # box on depth measures the body's front surface ...
    assert np.median(centre_err) < 0.3  # ... 0.25 m (its radius) in front of its centre


def test_explore_demo_has_no_human_in_range():
    demo, gt = make_demo(11, 0, "explore", SynthSettings(camera=Intrinsics.zed_mini(32, 32)))
    assert demo.task == "explore" and not demo.target_visible.any()
    far = np.hypot(*(np.array(gt.scene.target.start) - gt.walk.pose[:, :2]).T)
    assert far.min() > 100.0
    world = World(gt.scene)
    assert (world.clearance(gt.walk.pose[:, :2]) > 0.2).all()


@pytest.mark.slow
def test_indoor_demo():
    demo, gt = make_demo(0, 0, "target", SynthSettings(env="indoor", camera=Intrinsics.zed_mini(32, 32)))
    assert demo.environment == "indoor" and gt.scene.environment == "indoor"


def test_data_sim_config_matches_the_signature(tmp_path):
    synth = yaml.safe_load((REPO / "conf" / "data" / "sim.yaml").read_text())["synth"]
    inspect.signature(synthesize).bind(path=tmp_path / "x.h5", **synth)  # raises on an unknown or missing key


def test_scene_start_walks_start_at_the_robot_start_facing_the_human():
    settings = SynthSettings(camera=Intrinsics.zed_mini(32, 32), scene_start_prob=1.0)
    for index in (0, 1):
        _, gt = make_demo(3, index, "target", settings)
        start = gt.walk.pose[0]
        np.testing.assert_allclose(start[:2], gt.scene.robot_start[:2])
        to_human = gt.walk.human[0] - start[:2]
        off = abs((np.arctan2(to_human[1], to_human[0]) - start[2] + np.pi) % (2 * np.pi) - np.pi)
        assert off < np.radians(60)  # 15 deg start noise + 2 deg hand jitter: 3.5 sigma
    with pytest.raises(ValueError, match="scene_start_prob"):
        SynthSettings(scene_start_prob=1.5)


def test_a_walk_in_a_passage_scene_starts_at_its_robot_start_and_reaches_the_walking_human():
    settings = SynthSettings(camera=Intrinsics.zed_mini(32, 32), passage_prob=1.0)
    demo, gt = make_demo(3, 0, "target", settings)
    assert demo.attrs["scene"].startswith("passage_") and is_passage(gt.scene)
    np.testing.assert_allclose(gt.walk.pose[0, :2], gt.scene.robot_start[:2])
    world, walk = World(gt.scene), gt.walk
    for t, xy in zip(walk.stamp, walk.pose[:, :2]):
        world.step(float(t))
        assert world.clearance(xy) > 0.35  # the operator's berth: a Go2's footprint
    assert np.hypot(*(walk.human[-1] - walk.human[0])) >= 2.0  # the hard level's human walks 2 m or more
    assert np.hypot(*(walk.human[-1] - walk.pose[-1, :2])) <= gt.scene.goal_radius
    with pytest.raises(ValueError, match="passage_prob"):
        SynthSettings(passage_prob=2.0)


def test_an_operator_that_looks_away_from_a_remembered_human_turns_back_and_still_reaches_it():
    """With look_away_rate so high that a look-away begins on the first frame the human is remembered out of view,
    the walk is the operator's own up to that frame, then turns one way at 1.0-1.5 rad/s for 0.9 s or more (0.9
    rad at least, whatever the controller would), and still reaches the human with its berth kept."""
    camera = Intrinsics.zed_mini(32, 32)
    plain = make_demo(3, 0, "target", SynthSettings(camera=camera, passage_prob=1.0))
    looks = OperatorParams(look_away_rate=1000.0)
    _, gt = make_demo(3, 0, "target", SynthSettings(camera=camera, passage_prob=1.0, operator_params=looks))
    seen = plain[0].target_visible
    k = next(i for i in range(1, len(seen)) if seen[i - 1] and not seen[i])  # the first frame it is remembered
    a, b = plain[1].walk.pose, gt.walk.pose
    np.testing.assert_array_equal(a[: k + 1], b[: k + 1])
    assert np.abs(a[k + 1] - b[k + 1]).max() > 1e-6
    yaw = np.unwrap(b[:, 2])
    steps = np.diff(yaw[k : k + 10])  # the camera's yaw per frame: the turn plus the hand's smooth jitter
    assert abs(yaw[k + 9] - yaw[k]) >= 0.8 and (np.sign(steps) == np.sign(steps.sum())).all()
    world = World(gt.scene)
    for t, xy in zip(gt.walk.stamp, b[:, :2]):
        world.step(float(t))
        assert world.clearance(xy) > 0.35
    assert np.hypot(*(gt.walk.human[-1] - b[-1, :2])) <= gt.scene.goal_radius
    assert '"look_away_rate": 0.5' in synth_source(look_away_rate=0.5)
    with pytest.raises(ValueError, match="look_away_rate"):
        OperatorParams(look_away_rate=-1.0)
