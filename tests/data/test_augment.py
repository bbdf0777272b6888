"""Depth augmentations and temporal jitter: identity when off, shapes/dtypes/range when on."""

import numpy as np
import pytest

from viden.data.augment import Augment

OFF = Augment(rotate_p=0, crop_p=0, blur_p=0, rect_p=0, dropout_p=0, jitter_p=0)
ALL = Augment(rotate_p=1, crop_p=1, blur_p=1, rect_p=1, dropout_p=1, jitter_p=1)


def frames(n=6, h=24, w=32, seed=0):
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.05, 1.0, (n, h, w)).astype(np.float32)
    f[:, :3, :3] = 0.0
    return f


def test_all_probabilities_zero_is_the_identity():
    f = frames()
    out = OFF.depth(f, np.random.default_rng(0))
    np.testing.assert_array_equal(out, f)
    assert out is not f
    np.testing.assert_array_equal(OFF.gaps(np.array([1, 1, 2]), np.random.default_rng(0)), [1, 1, 2])


def test_all_on_keeps_shape_dtype_range_and_makes_holes():
    f = frames()
    rng = np.random.default_rng(1)
    for _ in range(20):
        out = ALL.depth(f, rng)
        assert out.shape == f.shape and out.dtype == np.float32
        assert out.min() >= 0.0 and out.max() <= 1.0
        assert (out == 0).mean() > (f == 0).mean()  # masking / dropout add invalid pixels
    np.testing.assert_array_equal(f, frames())  # input untouched


def test_rotation_and_crop_never_invent_depth_values():
    """Nearest-neighbour sampling: every output value is one of the input's values (or 0)."""
    f = frames(n=2)
    geo = Augment(rotate_p=1, rotate_deg=10, crop_p=1, blur_p=0, rect_p=0, dropout_p=0)
    out = geo.depth(f, np.random.default_rng(2))
    for i in range(2):
        assert np.isin(out[i][out[i] > 0], f[i]).all()


def test_blur_keeps_holes_and_a_constant_image():
    f = np.full((1, 16, 16), 0.4, np.float32)
    f[0, 5:8, 5:8] = 0.0
    out = Augment(rotate_p=0, crop_p=0, blur_p=1, blur_sigma=2.0, rect_p=0, dropout_p=0).depth(
        f, np.random.default_rng(0)
    )
    np.testing.assert_array_equal(out == 0, f == 0)
    np.testing.assert_allclose(out[f > 0], 0.4, atol=1e-6)


def test_temporal_jitter_moves_gaps_by_one_and_never_below_zero():
    rng = np.random.default_rng(0)
    g = np.array([1, 1, 1, 1])
    seen = np.concatenate([ALL.gaps(g, rng) for _ in range(200)])
    assert set(seen.tolist()) == {0, 2}  # always changed: 1 - 1 = 0 (a repeated frame) or 1 + 1
    assert Augment(jitter_p=0.5).gaps(np.zeros(0, np.int64), rng).shape == (0,)


def test_invalid_settings_are_refused():
    with pytest.raises(ValueError, match="rotate_p"):
        Augment(rotate_p=1.5)
    with pytest.raises(ValueError, match="crop_min_scale"):
        Augment(crop_min_scale=0.0)


def test_mirror_sample_flips_depth_and_negates_lateral_coordinates_without_touching_its_input():
    from viden import keys
    from viden.data.augment import mirror_sample

    depth = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 1, 3, 4)
    sample = {
        keys.DEPTH: depth,
        keys.TARGET: np.array([[3.0, 1.0], [2.5, -0.5]], np.float32),
        keys.GOAL: np.array([2.0, 0.7], np.float32),
        keys.WAYPOINTS: np.array([[0.1, 0.02, 0.2], [0.2, 0.05, 0.3]], np.float32),
        keys.MEMORY_AGE: np.float32(1.5),
    }
    out = mirror_sample(sample)
    np.testing.assert_array_equal(out[keys.DEPTH][0, 0, 0], [3.0, 2.0, 1.0, 0.0])
    np.testing.assert_array_equal(out[keys.TARGET], np.float32([[3.0, -1.0], [2.5, 0.5]]))
    np.testing.assert_array_equal(out[keys.GOAL], np.float32([2.0, -0.7]))
    np.testing.assert_array_equal(out[keys.WAYPOINTS], np.float32([[0.1, -0.02, -0.2], [0.2, -0.05, -0.3]]))
    assert out[keys.MEMORY_AGE] == 1.5
    assert sample[keys.GOAL][1] == np.float32(0.7) and sample[keys.DEPTH][0, 0, 0, 0] == 0.0  # input untouched
    for k in (keys.DEPTH, keys.TARGET, keys.GOAL, keys.WAYPOINTS):  # mirroring twice is the identity
        np.testing.assert_array_equal(mirror_sample(out)[k], sample[k])
