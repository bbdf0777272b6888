"""The window dataset on demo files written to tmp_path: keys, shapes, known answers, no demo mixing."""

import math

import numpy as np
import pytest
import torch

from viden import keys
from viden.camera import Intrinsics
from viden.data.augment import Augment
from viden.data.dataset import WindowDataset
from viden.data.depth import normalize_depth, resize_depth
from viden.data.windows import WindowConfig
from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile, write_demos
from viden.geometry import to_body

SIZE = 16


def coded_demo(d: int, T: int = 50, step=0.1, visible=None, target_world=(30.0, 0.0), task="target", size=SIZE):
    """Walks along x; the depth of frame k of demo d is 1 + 0.1 d + 0.001 k metres, so a sample's frames are known."""
    pose = np.stack([np.arange(T) * step, np.zeros(T), np.zeros(T)], -1)
    target = to_body(pose, np.asarray(target_world, float)).astype(np.float32)
    vis = np.ones(T, bool) if visible is None else visible
    target[~vis] = np.nan
    depth = (1.0 + 0.1 * d + 0.001 * np.arange(T, dtype=np.float32))[:, None, None] * np.ones(
        (1, size, size), np.float32
    )
    return Demo(f"d{d}", depth, pose, target, vis, np.arange(T) / 10.0, task=task, environment="test", source="test")


def frame_codes(depth: torch.Tensor, max_depth: float = 10.0) -> np.ndarray:
    """Depth (..., H, W) normalised -> the (demo, frame) code 100 d + k of each image (all pixels must agree)."""
    mm = np.rint(depth.numpy() * max_depth * 1000.0).astype(int) - 1000
    flat = mm.reshape(*mm.shape[:-2], -1)
    assert (flat == flat[..., :1]).all()
    return flat[..., 0]


@pytest.fixture
def coded_file(tmp_path):
    vis = np.ones(50, bool)
    vis[20:] = False  # demo 1 loses the target at frame 20
    demos = [coded_demo(0), coded_demo(1, visible=vis), coded_demo(2, T=40, task="explore", visible=np.zeros(40, bool))]
    path = tmp_path / "coded.h5"
    write_demos(path, demos, Intrinsics.zed_mini(SIZE, SIZE), 10.0, "test")
    return path


def test_sample_has_exactly_the_keys_shapes_and_dtypes_of_viden_keys(coded_file):
    ds = WindowDataset([coded_file], window=WindowConfig(context=4, horizon=32), image_size=(SIZE, SIZE))
    s = ds[0]
    shapes = {
        keys.DEPTH: (5, 1, SIZE, SIZE),
        keys.TARGET: (5, 2),
        keys.TARGET_SEEN: (5,),
        keys.GOAL: (2,),
        keys.GOAL_MASK: (),
        keys.MEMORY_DEPTH: (1, SIZE, SIZE),
        keys.MEMORY_TARGET: (2,),
        keys.MEMORY_AGE: (),
        keys.MEMORY_VALID: (),
        keys.WAYPOINTS: (32, 3),
        keys.WAYPOINTS_MASK: (32,),
    }
    assert set(s) == set(shapes)
    for k, shape in shapes.items():
        assert tuple(s[k].shape) == shape, k
        assert s[k].dtype == torch.float32, k
    batch = torch.utils.data.default_collate([ds[0], ds[1]])
    assert batch[keys.DEPTH].shape == (2, 5, 1, SIZE, SIZE)


def test_no_sample_mixes_two_demos_and_depth_is_the_stored_context(coded_file):
    ds = WindowDataset([coded_file], window=WindowConfig(context=4, spacing=2), image_size=(SIZE, SIZE))
    assert len(ds) == (50 - 8) + (50 - 8) + (40 - 8)
    for i in range(len(ds)):
        (_, did), t = ds.sample_ref(i)
        d = int(did[1:])
        s = ds[i]
        codes = frame_codes(s[keys.DEPTH][:, 0])
        np.testing.assert_array_equal(codes, 100 * d + np.maximum(t - np.array([8, 6, 4, 2, 0]), 0))
        n_real = int(s[keys.WAYPOINTS_MASK].sum())
        np.testing.assert_allclose(s[keys.WAYPOINTS][:n_real, 0], 0.1 * np.arange(1, n_real + 1), atol=1e-5)
        if s[keys.MEMORY_VALID] > 0:
            assert frame_codes(s[keys.MEMORY_DEPTH][0]) // 100 == d


def test_memory_is_the_last_seen_frame_with_its_depth_and_age(coded_file):
    ds = WindowDataset([coded_file], image_size=(SIZE, SIZE))
    refs = [ds.sample_ref(i) for i in range(len(ds))]
    i = refs.index(((0, "d1"), 25))
    s = ds[i]
    assert s[keys.MEMORY_VALID] == 1.0
    assert frame_codes(s[keys.MEMORY_DEPTH][0]) == 100 + 19
    assert float(s[keys.MEMORY_AGE]) == pytest.approx(0.6)
    np.testing.assert_allclose(s[keys.MEMORY_TARGET], [30.0 - 2.5, 0.0], atol=1e-4)  # target at world x = 30
    assert s[keys.TARGET_SEEN].sum() == 0 and s[keys.TARGET].abs().sum() == 0
    assert s[keys.GOAL_MASK] == 1.0 and s[keys.GOAL].abs().sum() == 0  # never seen again after t


def test_static_target_goal_equals_deployment_goal(coded_file):
    from viden.geometry import place_goal

    ds = WindowDataset([coded_file], image_size=(SIZE, SIZE))
    for i in range(0, 40, 7):  # demo d0: always seen
        s = ds[i]
        assert s[keys.GOAL_MASK] == 0.0
        np.testing.assert_allclose(s[keys.GOAL], place_goal(s[keys.TARGET][-1], 2.5), atol=1e-5)


def test_explore_demo_has_no_goal_and_no_memory(coded_file):
    ds = WindowDataset([coded_file], demos=[(0, "d2")], image_size=(SIZE, SIZE))
    s = ds[5]
    assert s[keys.GOAL_MASK] == 1.0 and s[keys.MEMORY_VALID] == 0.0
    assert s[keys.MEMORY_DEPTH].abs().sum() == 0


def test_validation_samples_are_the_same_every_time(coded_file):
    ds = WindowDataset([coded_file], image_size=(SIZE, SIZE), deterministic=True, seed=3)
    a, b = ds[4], ds[4]
    for k in a:
        torch.testing.assert_close(a[k], b[k])


def test_augmentation_off_returns_the_stored_depth_and_on_keeps_shapes_and_range(coded_file):
    plain = WindowDataset([coded_file], image_size=(SIZE, SIZE))
    with DemoFile(coded_file) as f:
        for i in (3, 30):
            (_, did), t = plain.sample_ref(i)
            stored = f.depth_frames(did, np.maximum(t - np.arange(4, -1, -1), 0))  # metres
            np.testing.assert_array_equal(plain[i][keys.DEPTH][:, 0].numpy(), normalize_depth(stored, 10.0))
    strong = Augment(rotate_p=1, crop_p=1, blur_p=1, rect_p=1, dropout_p=1, jitter_p=1)
    aug = WindowDataset([coded_file], image_size=(SIZE, SIZE), augment=strong)
    torch.manual_seed(0)
    for i in (0, 10, 60):
        a, p = aug[i], plain[i]
        for k in a:
            assert a[k].shape == p[k].shape and a[k].dtype == p[k].dtype
        assert float(a[keys.DEPTH].min()) >= 0.0 and float(a[keys.DEPTH].max()) <= 1.0
        torch.testing.assert_close(a[keys.WAYPOINTS], p[keys.WAYPOINTS])  # labels untouched


def test_cache_gives_the_same_samples(coded_file):
    a = WindowDataset([coded_file], image_size=(SIZE, SIZE), deterministic=True)
    b = WindowDataset([coded_file], image_size=(SIZE, SIZE), deterministic=True, cache=True)
    b.load_cache()
    for i in (0, 45, 100):
        for k in a[i]:
            torch.testing.assert_close(a[i][k], b[i][k])


def test_other_file_resolution_is_resized(tmp_path):
    demo = coded_demo(0, T=20, size=40)
    demo.depth[:, :20, :] = 0.0  # top half invalid
    path = tmp_path / "big.h5"
    write_demos(path, [demo], Intrinsics.zed_mini(40, 40), 10.0, "test")
    s = WindowDataset([path], image_size=(10, 20), window=WindowConfig(min_future=4))[0]
    img = s[keys.DEPTH][-1, 0].numpy()
    assert img.shape == (10, 20)
    assert np.all(img[:5] == 0.0)  # invalid stays invalid, not averaged with valid
    np.testing.assert_allclose(img[5:], 0.1, atol=1e-6)


def test_resize_of_a_real_640x480_depth_frame_keeps_holes_and_range(realdata):
    cv2 = pytest.importorskip("cv2")
    files = sorted((realdata / "person_depth_corridor").rglob("*.png"))
    if not files:
        pytest.skip("no depth PNG in person_depth_corridor")
    mm = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
    if mm is None or mm.dtype != np.uint16:
        pytest.skip(f"{files[0]} is not a uint16 depth image")
    d = mm.astype(np.float32) / 1000.0
    small = resize_depth(d, (96, 96))
    assert small.shape == (96, 96)
    valid = d[d > 0]
    assert small.max() <= valid.max() + 1e-5 and small[small > 0].min() >= valid.min() - 1e-5
    assert not math.isnan(float(small.sum()))


def test_quarter_turn_from_a_file_ends_heading_plus_half_pi(tmp_path):
    T = 33
    a = np.linspace(0.0, math.pi / 2, T)
    demo = coded_demo(0, T=T)
    demo.pose = np.stack([2.0 * np.sin(a), 2.0 * (1 - np.cos(a)), a], -1)
    path = tmp_path / "turn.h5"
    write_demos(path, [demo], Intrinsics.zed_mini(SIZE, SIZE), 10.0, "test")
    s = WindowDataset([path], image_size=(SIZE, SIZE))[0]
    assert float(s[keys.WAYPOINTS][-1, 2]) == pytest.approx(math.pi / 2, abs=1e-5)
    np.testing.assert_allclose(s[keys.WAYPOINTS][-1, :2], [2.0, 2.0], atol=1e-5)
    assert s[keys.WAYPOINTS_MASK].sum() == 32


def test_mirror_is_the_same_sample_in_the_mirrored_world(tmp_path):
    """A walk turning left towards a target on the left, depth growing to the right: mirrored, the walk turns
    right towards a target on the right, and the depth grows to the left; nothing else changes."""
    T = 60
    theta = np.arange(T) * 0.02  # a left arc of radius 2 m
    pose = np.stack([2.0 * np.sin(theta), 2.0 * (1.0 - np.cos(theta)), theta], -1)
    target = to_body(pose, np.array([6.0, 3.0])).astype(np.float32)
    depth = np.broadcast_to((1.0 + 0.1 * np.arange(SIZE, dtype=np.float32))[None, None], (T, SIZE, SIZE)).copy()
    demo = Demo("arc", depth, pose, target, np.ones(T, bool), np.arange(T) / 10.0, environment="test", source="test")
    path = tmp_path / "arc.h5"
    write_demos(path, [demo], Intrinsics.zed_mini(SIZE, SIZE), 10.0, "test")
    off = dict(rotate_p=0, crop_p=0, blur_p=0, rect_p=0, dropout_p=0, jitter_p=0)
    plain = WindowDataset([path], image_size=(SIZE, SIZE), augment=Augment(**off))
    mirrored = WindowDataset([path], image_size=(SIZE, SIZE), augment=Augment(**off, mirror_p=1.0))
    i = 10
    a, m = plain[i], mirrored[i]
    assert float(a[keys.WAYPOINTS][-1, 1]) > 0.3 and float(a[keys.TARGET][-1, 1]) > 0.5  # left turn, target left
    torch.testing.assert_close(m[keys.DEPTH], torch.flip(a[keys.DEPTH], dims=[-1]))
    assert float(m[keys.DEPTH][0, 0, 0, 0]) > float(m[keys.DEPTH][0, 0, 0, -1])  # deeper on the left now
    torch.testing.assert_close(m[keys.MEMORY_DEPTH], torch.flip(a[keys.MEMORY_DEPTH], dims=[-1]))
    flip = torch.tensor([1.0, -1.0])
    for k in (keys.TARGET, keys.GOAL, keys.MEMORY_TARGET):
        torch.testing.assert_close(m[k], a[k] * flip)
    torch.testing.assert_close(m[keys.WAYPOINTS], a[keys.WAYPOINTS] * torch.tensor([1.0, -1.0, -1.0]))
    for k in (keys.TARGET_SEEN, keys.GOAL_MASK, keys.MEMORY_AGE, keys.MEMORY_VALID, keys.WAYPOINTS_MASK):
        torch.testing.assert_close(m[k], a[k])


def test_a_student_driven_demo_gives_windows_only_where_the_operator_drove(tmp_path):
    """Demo d1's frames 20-29 were driven by a policy (``demonstrated`` False): with horizon 32 and min_future 8 its
    windows start at 0-12 and 30-41, labels stop at frame 20, and d0 (no such dataset) keeps every window."""
    cam = Intrinsics.zed_mini(SIZE, SIZE)
    driven = coded_demo(1)
    driven.demonstrated = np.ones(50, bool)
    driven.demonstrated[20:30] = False
    path = tmp_path / "student.h5"
    write_demos(path, [coded_demo(0), driven], cam, 10.0, "test")
    with DemoFile(path) as f:
        assert "demonstrated" not in f.arrays("d0") and f.arrays("d1")["demonstrated"].sum() == 40
    ds = WindowDataset([path], window=WindowConfig(context=2, horizon=32, min_future=8), image_size=(SIZE, SIZE))
    refs = [ds.sample_ref(i) for i in range(len(ds))]
    assert [t for (_, d), t in refs if d == "d0"] == list(range(42))
    assert [t for (_, d), t in refs if d == "d1"] == [*range(13), *range(30, 42)]
    i = refs.index(((0, "d1"), 5))
    sample = ds[i]
    np.testing.assert_array_equal(sample[keys.WAYPOINTS_MASK].numpy(), [1.0] * 15 + [0.0] * 17)
    np.testing.assert_allclose(sample[keys.WAYPOINTS][14:, 0].numpy(), 1.5, atol=1e-5)  # frame 20's pose, held
    _, mask = ds.labels()
    assert mask.shape == (len(ds), 32) and float(mask[i].sum()) == 15.0
