"""The DataModule: split by demo, kappa mixing, the fitted normaliser, missing data, Hydra configs, loaders."""

import sys
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from viden import keys
from viden.camera import Intrinsics
from viden.data.datamodule import DemoDataModule, mix_explore, split_demos
from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile, write_demos
from viden.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
CAMERA = Intrinsics.zed_mini(8, 8)


def demo(k: int, task: str, T: int = 24) -> Demo:
    """Walks along x at 0.05 + 0.01 k metres per frame; depth 1 + k metres; target seen in every frame or none."""
    pose = np.stack([np.arange(T) * (0.05 + 0.01 * k), np.zeros(T), np.zeros(T)], -1)
    seen = task == "target"
    target = np.tile(np.float32([[3.0, 0.5]]), (T, 1)) if seen else np.full((T, 2), np.nan, np.float32)
    depth = np.full((T, 8, 8), 1.0 + k, np.float32)
    return Demo(f"{task}{k:02d}", depth, pose, target, np.full(T, seen), np.arange(T) / 10.0, task=task)


@pytest.fixture
def mixed_file(tmp_path):
    demos = [demo(k, "target") for k in range(10)] + [demo(10 + k, "explore") for k in range(4)]
    path = tmp_path / "mixed.h5"
    write_demos(path, demos, CAMERA, 10.0, "test")
    return path


def module(path, **kw) -> DemoDataModule:
    kw = {"image_size": (8, 8), "horizon": 8, "min_future": 4, "batch_size": 4, **kw}
    return DemoDataModule(path, **kw)


def test_train_and_val_share_no_demo_and_split_is_seeded(mixed_file):
    dm = module(mixed_file, val_fraction=0.2, explore_fraction=None, seed=1)
    dm.setup("fit")
    assert set(dm.train_demos).isdisjoint(dm.val_demos)
    assert len(dm.train_demos) + len(dm.val_demos) == 14
    assert {d[1][:3] for d in dm.val_demos} == {"tar", "exp"}  # stratified: both tasks validated
    for ds, demos in ((dm.train_set, dm.train_demos), (dm.val_set, dm.val_demos)):
        assert {ds.sample_ref(i)[0] for i in range(len(ds))} == set(demos)  # whole demos, never frames
    again = module(mixed_file, val_fraction=0.2, explore_fraction=None, seed=1)
    again.setup("fit")
    assert again.val_demos == dm.val_demos


def test_split_keeps_a_val_demo_for_tiny_datasets_and_a_train_demo_per_task():
    demos = [(0, "a"), (0, "b"), (0, "c")]
    train, val = split_demos(demos, ["target"] * 3, 0.1, seed=0)
    assert len(val) == 1 and len(train) == 2
    train, val = split_demos([(0, "a"), (0, "x")], ["target", "explore"], 0.5, seed=0)
    assert len(train) == 2 and val == []


def test_explore_fraction_mixes_task_agnostic_demos():
    demos = [(0, f"t{k}") for k in range(8)] + [(0, f"e{k}") for k in range(6)]
    tasks = ["target"] * 8 + ["explore"] * 6
    assert all(d[1][0] == "t" for d in mix_explore(demos, tasks, 0.0, 0))
    kept = mix_explore(demos, tasks, 0.2, 0)
    assert sum(d[1][0] == "e" for d in kept) == 2 and len(kept) == 10  # 2 / 10 = kappa
    assert len(mix_explore(demos, tasks, None, 0)) == 14
    assert sum(d[1][0] == "e" for d in mix_explore(demos, tasks, 0.9, 0)) == 6  # capped by what exists
    with pytest.raises(ValueError, match="explore_fraction"):
        mix_explore(demos, tasks, 1.0, 0)


def test_normalizer_is_fitted_on_training_labels_and_round_trips(mixed_file):
    dm = module(mixed_file, val_fraction=0.2, explore_fraction=0.0)
    dm.setup("fit")
    steps = [0.05 + 0.01 * int(d[1][-2:]) for d in dm.train_demos]  # per-frame speed of each training demo
    assert float(dm.normalizer.beta_max[0]) == pytest.approx(max(steps) + 1e-3, abs=1e-5)
    assert float(dm.normalizer.beta_min[0]) == pytest.approx(min(steps) - 1e-3, abs=1e-5)  # padding (0 motion) masked
    batch = next(iter(dm.train_dataloader()))
    wp = batch[keys.WAYPOINTS]
    back = dm.normalizer.unnormalize(dm.normalizer.normalize(wp))
    torch.testing.assert_close(back, wp, atol=1e-5, rtol=0)
    real = batch[keys.WAYPOINTS_MASK] > 0
    assert dm.normalizer.normalize(wp)[..., :2][real].abs().max() <= 1.0 + 1e-5  # padded steps may fall outside


def test_missing_file_explains_how_to_make_it(tmp_path, monkeypatch):
    missing = tmp_path / "none.h5"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        module(missing).prepare_data()
    monkeypatch.setitem(sys.modules, "viden.demos.synth", None)  # the synthesizer is not there
    with pytest.raises(FileNotFoundError, match="synthesizer"):
        module(missing, synth={"n_demos": 2}, synthesize=True).prepare_data()


def test_missing_file_is_synthesized_when_synthesize_is_set(tmp_path, monkeypatch):
    calls = []

    def synthesize(path, n_demos, seed, explore_fraction, env, workers):
        calls.append((Path(path), n_demos, env))
        write_demos(path, [demo(k, "target") for k in range(n_demos)], CAMERA, 10.0, "fake-synth")

    monkeypatch.setitem(sys.modules, "viden.demos.synth", types.SimpleNamespace(synthesize=synthesize))
    path = tmp_path / "sim" / "x.h5"
    path.parent.mkdir()
    synth = {"n_demos": 3, "seed": 0, "explore_fraction": 0.0, "env": "outdoor", "workers": 1}
    dm = module(path, synth=synth, synthesize=True)
    dm.prepare_data()
    dm.prepare_data()  # exists now: not made again
    assert calls == [(path, 3, "outdoor")]
    dm.setup("fit")
    assert len(dm.train_demos) == 2 and len(dm.val_demos) == 1


@pytest.mark.parametrize("name", ["h5", "sim"])
def test_hydra_data_configs_build_the_datamodule(name, mixed_file):
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        overrides = [f"+data={name}", "+paths=default", "+detector=sim", "+seed=0", f"data.path={mixed_file}"]
        overrides += ["data.image_size=[8,8]", "data.horizon=8", "data.min_future=4", "data.batch_size=3"]
        cfg = compose(overrides=[*overrides, "data.num_workers=1"])
    dm = instantiate(cfg.data)
    assert isinstance(dm, DemoDataModule) and dm.augment is not None and dm.window.horizon == 8
    assert (dm.synth is not None) == dm.synthesize == (name == "sim")
    dm.prepare_data()
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))  # one worker process opens the file itself
    assert batch[keys.DEPTH].shape == (3, 5, 1, 8, 8) and batch[keys.WAYPOINTS].shape == (3, 8, 3)
    assert len(list(dm.val_dataloader())) >= 1


def test_sim_config_names_the_file_after_its_synthesis_parameters():
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(overrides=["+data=sim", "+paths=default", "+detector=sim", "+seed=0", "data.synth.n_demos=7"])
    assert Path(cfg.data.path).as_posix().endswith("data/sim/outdoor_n7_k0.2_s0.h5")


def test_a_file_from_another_synthesizer_version_is_made_again(tmp_path, monkeypatch):
    calls = []

    def synthesize(path, n_demos, seed, explore_fraction, env, workers):
        calls.append(Path(path))
        write_demos(path, [demo(k, "target") for k in range(n_demos)], CAMERA, 10.0, "sim (viden synth v9)")

    fake = types.SimpleNamespace(synthesize=synthesize, synth_source=lambda *a: "sim (viden synth v9)")
    monkeypatch.setitem(sys.modules, "viden.demos.synth", fake)
    synth = {"n_demos": 3, "seed": 0, "explore_fraction": 0.0, "env": "outdoor", "workers": 1}
    old, imported = tmp_path / "old.h5", tmp_path / "imported.h5"
    write_demos(old, [demo(k, "target") for k in range(2)], CAMERA, 10.0, "sim")  # an older synthesizer's
    write_demos(imported, [demo(k, "target") for k in range(2)], CAMERA, 10.0, "rosbag: run1.bag")
    module(old, synth=synth, synthesize=True).prepare_data()
    assert calls == [old] and DemoFile(old).source == "sim (viden synth v9)" and len(DemoFile(old)) == 3
    module(old, synth=synth, synthesize=True).prepare_data()  # current now: kept
    module(imported, synth=synth, synthesize=True).prepare_data()  # not a synthesized file: never replaced
    assert calls == [old] and DemoFile(imported).source == "rosbag: run1.bag"


def test_a_file_synthesized_with_other_options_is_refused_and_kept(tmp_path, monkeypatch):
    calls = []
    fake = types.SimpleNamespace(
        synthesize=lambda path, **kw: calls.append(path), synth_source=lambda *a: "sim (viden synth v9)"
    )
    monkeypatch.setitem(sys.modules, "viden.demos.synth", fake)
    synth = {"n_demos": 3, "seed": 0, "explore_fraction": 0.0, "env": "outdoor", "workers": 1}
    other = tmp_path / "outdoor_n3_k0.0_s0.h5"  # the same version, made with hedge_prob 0.7
    write_demos(other, [demo(k, "target") for k in range(2)], CAMERA, 10.0, 'sim (viden synth v9; {"hedge_prob": 0.7})')
    before = other.read_bytes()
    refused = r"outdoor_n3_k0\.0_s0\.h5: synthesized with other options .*hedge_prob.*\(viden synth v9\)'\)"
    with pytest.raises(ConfigError, match=refused + r"; it is not replaced: give this run a data\.path of its own"):
        module(other, synth=synth, synthesize=True).prepare_data()
    assert calls == [] and other.read_bytes() == before


def test_synthesize_with_several_files_is_refused_before_any_file_is_touched(tmp_path):
    """One data.synth makes one file: with two synthesized files in data.path (an outdoor and an indoor one, as a
    fine-tuning with replay lists them) it would remake the one made with other options."""
    outdoor, indoor = tmp_path / "outdoor.h5", tmp_path / "indoor.h5"
    for path, n in ((outdoor, 3), (indoor, 2)):
        write_demos(path, [demo(k, "target") for k in range(n)], CAMERA, 10.0, "sim (viden synth v6)")
    synth = {"n_demos": 2, "seed": 1, "explore_fraction": 0.0, "env": "indoor", "workers": 1}
    with pytest.raises(ValueError, match=r"data\.synthesize=false"):
        module([outdoor, indoor], synth=synth, synthesize=True)
    assert len(DemoFile(outdoor)) == 3 and len(DemoFile(indoor)) == 2  # untouched
    module([outdoor, indoor], synth=synth, synthesize=False).prepare_data()  # both are read as they are


@pytest.fixture
def fake_synth(monkeypatch):
    """A stand-in synthesizer that records its calls (and would write 8 demos, as experiment=tiny asks)."""
    calls = []

    def synthesize(path, **kw):
        calls.append(Path(path))
        write_demos(path, [demo(k, "target") for k in range(kw["n_demos"])], CAMERA, 10.0, "sim (viden synth v9)")

    fake = types.SimpleNamespace(synthesize=synthesize, synth_source=lambda *a: "sim (viden synth v9)")
    monkeypatch.setitem(sys.modules, "viden.demos.synth", fake)
    return calls


@pytest.mark.parametrize("experiment", ["tiny", "quick", "paper"])
def test_data_h5_with_an_experiment_never_writes_the_file_it_names(experiment, tmp_path, fake_synth):
    from hydra.utils import instantiate

    from tests.conftest import compose_config

    older = tmp_path / "imported.h5"  # a file an older synthesizer wrote, then given as data=h5
    write_demos(older, [demo(k, "target") for k in range(3)], CAMERA, 10.0, "sim (viden synth v1)")
    before = older.read_bytes()
    missing = tmp_path / "typo.h5"
    for path in (older, missing):
        cfg = compose_config("train", [f"experiment={experiment}", "data=h5", f"data.path={path}"], tmp_path / "run")
        assert cfg.data.synth.n_demos > 0 and cfg.data.synthesize is False  # the experiment sets data.synth
        dm = instantiate(cfg.data, _convert_="all")
        if path == missing:
            with pytest.raises(FileNotFoundError) as e:
                dm.prepare_data()
            assert str(e.value).startswith(f"demo file {missing} (data.path) does not exist; training never writes")
        else:
            dm.prepare_data()
    assert fake_synth == [] and not missing.exists() and older.read_bytes() == before


def test_turning_windows_are_drawn_more_often(tmp_path):
    """A straight demo and one that swerves 1 m sideways: only windows whose step 8 lies > 0.3 m aside weigh more."""
    T = 30
    straight = demo(0, "target", T)
    x = np.arange(T) * 0.1
    y = np.where(np.arange(T) >= 10, 1.0, 0.0)  # a 1 m jump aside at frame 10 (a sharp swerve)
    swerve = Demo("swerve", straight.depth, np.stack([x, y, np.zeros(T)], -1), straight.target,
                  straight.target_visible, straight.stamp)  # fmt: skip
    path = tmp_path / "turns.h5"
    write_demos(path, [straight, swerve], CAMERA, 10.0, "test")
    dm = module(path, val_fraction=0.0, explore_fraction=None, turn_weight=3.0, turn_threshold=0.3)
    dm.setup("fit")
    w = dm.turn_weights()
    t = np.array([dm.train_set.sample_ref(i)[1] for i in range(len(dm.train_set))])
    in_swerve = np.array([dm.train_set.sample_ref(i)[0][1] == "swerve" for i in range(len(dm.train_set))])
    # horizon 8: the window at t has its 8th step at t + 8; it lies 1 m aside when t < 10 <= t + 8
    expected = np.where(in_swerve & (t < 10) & (t + 8 >= 10), 4.0, 1.0)
    np.testing.assert_allclose(w.numpy(), expected)
    drawn = torch.cat([b[keys.WAYPOINTS][:, -1, 1].abs() for b in dm.train_dataloader()])
    assert len(drawn) == len(w)  # an epoch still has one draw per window
    with pytest.raises(ValueError, match="turn_weight"):
        module(path, turn_weight=-1.0)


def test_windows_passing_near_an_obstacle_are_drawn_more_often(tmp_path):
    """A demo walking at 0.05 m per frame towards a wall 1 m ahead (constant depth: a fronto-parallel plane) and
    one walking at 0.09 m per frame with the wall 5 m ahead. The label path of the window at t ends n = min(8,
    23 - t) steps on; its clearance is the distance from that end to the nearest scan point, the wall point of the
    column nearest the axis: (d - n v) ahead and 0.5 d / fx = d / 8 aside."""
    path = tmp_path / "walls.h5"
    write_demos(path, [demo(0, "target"), demo(4, "target")], CAMERA, 10.0, "test")
    dm = module(path, val_fraction=0.0, explore_fraction=None, near_weight=2.0, near_clearance=0.7)
    dm.setup("fit")
    refs = [dm.train_set.sample_ref(i) for i in range(len(dm.train_set))]
    t = np.array([r[1] for r in refs])
    wall = np.array([1.0 if r[0][1] == "target00" else 5.0 for r in refs])
    speed = np.where(wall == 1.0, 0.05, 0.09)
    n = np.minimum(8, 23 - t)
    expected = np.hypot(wall - n * speed, wall / 8)
    np.testing.assert_allclose(dm.train_set.clearances(camera_height=0.4), expected, atol=1e-6)
    weights = dm.sample_weights().numpy()
    np.testing.assert_allclose(weights, np.where(expected < 0.7, 3.0, 1.0))
    assert 0 < (weights > 1).sum() < (wall == 1.0).sum()  # the near wall's late windows stop short of 0.7 m
    drawn = sum(len(b[keys.WAYPOINTS]) for b in dm.train_dataloader())
    assert drawn == len(weights)  # an epoch still has one draw per window
    with pytest.raises(ValueError, match="near_clearance"):
        module(path, near_clearance=-0.1)


def test_windows_that_stand_still_on_the_way_can_be_left_out(tmp_path):
    """A walk at 0.2 m per frame that stands on frames 10-19, walks on over frames 20-29 and stands at its end
    (30-35), and a walk that turns on the spot (0.1 rad per frame) over the same frames. Horizon 8: the label of
    the window at t is frames t+1 .. t+8, so the first walk's windows at t = 10 and 11 stand still on the way; its
    final stand never moves on and the turn on the spot turns 0.8 rad, so neither counts."""
    T = 36
    hold = np.r_[np.arange(10) * 0.2, np.full(10, 2.0), 2.0 + np.arange(1, 11) * 0.2, np.full(6, 4.0)]
    walk = demo(0, "target", T)
    stuck = Demo("stuck", walk.depth, np.stack([hold, np.zeros(T), np.zeros(T)], -1), walk.target,
                 walk.target_visible, walk.stamp)  # fmt: skip
    yaw = np.where((np.arange(T) >= 10) & (np.arange(T) < 20), np.arange(T) - 9, 0) * 0.1
    yaw = np.where(np.arange(T) >= 20, 1.0, yaw)
    turns = Demo("turns", walk.depth, np.stack([hold, np.zeros(T), yaw], -1), walk.target, walk.target_visible,
                 walk.stamp)  # fmt: skip
    path = tmp_path / "stands.h5"
    write_demos(path, [stuck, turns], CAMERA, 10.0, "test")
    dm = module(path, val_fraction=0.0, explore_fraction=None, still_weight=0.0)
    dm.setup("fit")
    refs = [dm.train_set.sample_ref(i) for i in range(len(dm.train_set))]
    expected = np.array([r[0][1] == "stuck" and r[1] in (10, 11) for r in refs])
    np.testing.assert_array_equal(dm.train_set.standing(), expected)
    weights = dm.sample_weights().numpy()
    np.testing.assert_array_equal(weights, np.where(expected, 0.0, 1.0))
    drawn = list(iter(dm.train_dataloader().sampler))
    assert len(drawn) == len(weights) and not expected[drawn].any()  # an epoch as long, none of them drawn
    plain = module(path, val_fraction=0.0, explore_fraction=None)  # still_weight 1: plain shuffling, no weights
    plain.setup("fit")
    assert not isinstance(plain.train_dataloader().sampler, torch.utils.data.WeightedRandomSampler)
    with pytest.raises(ValueError, match="still_weight"):
        module(path, still_weight=-1.0)


def test_the_persons_own_body_is_not_an_obstacle_of_the_clearance(tmp_path):
    """The same 1 m wall, now with the person detected on it at (1, 0): the scan points within 0.6 m of the person
    (the four middle columns, |y| = 0.125 and 0.375) are its body, and the nearest obstacle left is at |y| = 0.625."""
    walk = demo(0, "target")
    on_wall = Demo("person", walk.depth, walk.pose, np.tile(np.float32([[1.0, 0.0]]), (24, 1)), walk.target_visible,
                   walk.stamp)  # fmt: skip
    path = tmp_path / "person.h5"
    write_demos(path, [on_wall], CAMERA, 10.0, "test")
    dm = module(path, val_fraction=0.0, explore_fraction=None)
    dm.setup("fit")
    t = np.array([dm.train_set.sample_ref(i)[1] for i in range(len(dm.train_set))])
    n = np.minimum(8, 23 - t)
    np.testing.assert_allclose(dm.train_set.clearances(), np.hypot(1.0 - 0.05 * n, 0.625), atol=1e-6)


def test_a_normaliser_that_cannot_be_fitted_names_the_demo_file(tmp_path):
    from tests.conftest import make_tiny_demos
    from viden.data.datamodule import DemoDataModule
    from viden.demofile.file import DemoFileError, write_demos

    camera, demos = make_tiny_demos(n=4, frames=5, size=16)  # 5 frames: no window has 8 future frames to label
    path = tmp_path / "short.h5"
    write_demos(path, demos, camera=camera, rate_hz=10.0, source="fixture")
    dm = DemoDataModule(path, image_size=(16, 16), context=2, horizon=8, val_fraction=0.0, explore_fraction=None)
    with pytest.raises(DemoFileError) as e:
        dm.setup("fit")
    assert str(e.value) == (
        f"{path}: the action normaliser cannot be fitted on the 4 training demos' 0 windows: "
        "Normalizer.fit: no valid (unmasked) waypoint steps to fit on"
    )
