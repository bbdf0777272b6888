"""Target extraction from a detection box + depth, and the detector interface."""

from __future__ import annotations

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.demos.detect import Detection, Detector, HOGPersonDetector, YOLODetector, best_detection
from viden.demos.target import nearest_cluster_depth, relative_goal, scale_box, target_from_box


def test_person_in_front_of_wall_analytic():
    cam = Intrinsics(fx=100.0, fy=100.0, cx=50.0, cy=40.0, width=100, height=80)
    depth = np.full((80, 100), 6.0, np.float32)  # background wall at 6 m
    depth[20:70, 60:80] = 2.0  # the person: columns 60..79, i.e. centre column u = 70 (box u 60..80)
    depth[25:30, 65:68] = 0.0  # a few holes
    box = np.array([56, 15, 84, 75])  # detector box slightly larger than the person; centre u = 70
    est = target_from_box(box, depth, cam)
    assert est is not None
    assert est.depth == pytest.approx(2.0)
    # y = -(u - cx) * d / fx = -(70 - 50) * 2 / 100 = -0.4 m (to the right)
    np.testing.assert_allclose(est.position, [2.0, -0.4], atol=1e-9)
    # the same box detected in a 200x160 RGB image
    est2 = target_from_box(box * 2, depth, cam, rgb_size=(200, 160))
    np.testing.assert_allclose(est2.position, est.position)
    # a generous box (twice the person's width): the central half still sees the person, not the wall
    wide = target_from_box(np.array([50, 10, 90, 80]), depth, cam)
    assert wide.depth == pytest.approx(2.0)


def test_not_seen_and_degenerate_boxes():
    cam = Intrinsics(100.0, 100.0, 50.0, 40.0, 100, 80)
    depth = np.zeros((80, 100), np.float32)
    assert target_from_box(np.array([10, 10, 40, 40]), depth, cam) is None  # no valid depth
    depth[:] = 3.0
    assert target_from_box(np.array([40, 10, 30, 40]), depth, cam) is None  # inverted
    assert target_from_box(np.array([np.nan, 10, 30, 40]), depth, cam) is None
    assert target_from_box(np.array([200, 10, 260, 40]), depth, cam) is None  # outside the image
    depth[:] = 12.0  # beyond max_depth = 10 m: invalid
    assert target_from_box(np.array([10, 10, 40, 40]), depth, cam) is None


def test_nearest_cluster_ignores_stray_near_pixels():
    rng = np.random.default_rng(0)
    person = rng.normal(3.0, 0.05, 300)
    wall = rng.normal(7.0, 0.05, 500)  # the background is the larger cluster
    strays = np.array([0.6, 0.9, 1.3])  # noise nearer than the person
    d, frac = nearest_cluster_depth(np.concatenate([person, wall, strays]))
    assert d == pytest.approx(3.0, abs=0.02) and frac == pytest.approx(300 / 803, abs=0.01)


def test_person_in_real_corridor(realdata):
    """Two real 640x480 depth frames (nvblox) of a person standing in front of a corridor's far end.

    How the person was found: the pixel-wise difference of the two frames (the person moves, nothing else
    does) outlines a walking silhouette at columns ~125..255, rows ~0..315 (head cut off at the top, feet at
    the floor at row ~310). Ground truth for the person's depth: the median of a 20x30 patch on the torso,
    rows 110..140, columns 180..200: 2.251 m in frame 1, 1.953 m in frame 2 (it stepped closer).
    Behind the person, the corridor's far end (rows 100..140, columns 260..300) is 6.4 / 6.3 m away,
    and the box's plain mean is pulled to 2.60 / 2.45 m by it.
    """
    import cv2

    folder = realdata / "person_depth_corridor"
    K = np.loadtxt(folder / "camera-intrinsics.txt")
    cam = Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], 640, 480)
    for i, box, torso_m in ((1, (140, 0, 256, 310), 2.251), (2, (130, 0, 250, 315), 1.953)):
        depth = cv2.imread(str(folder / f"depth_image_{i}.png"), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16 and depth.shape == (480, 640)
        depth = depth.astype(np.float32) / 1000.0
        assert np.median(depth[110:140, 180:200]) == pytest.approx(torso_m, abs=1e-3)
        background = float(np.median(depth[100:140, 260:300]))
        assert background > torso_m + 3.5
        est = target_from_box(np.array(box), depth, cam)
        assert est is not None and abs(est.depth - torso_m) < 0.1, (i, est)
        u_c = (box[0] + box[2]) / 2
        np.testing.assert_allclose(est.position, [est.depth, -(u_c - cam.cx) * est.depth / cam.fx])
        assert 0.5 < est.position[1] < 0.8  # the person stands left of the optical axis
        # a box that spills well into the far corridor on the right still gives the person
        wide = target_from_box(np.array(box) + np.array([-10, 0, 60, 10]), depth, cam)
        assert abs(wide.depth - torso_m) < 0.1, (i, wide)


def test_relative_goal():
    np.testing.assert_allclose(relative_goal(np.array([3.0, 4.0]), standoff=1.0), [2.4, 3.2])
    np.testing.assert_allclose(relative_goal(np.array([[0.5, 0.0], [2.0, 0.0]])), [[0.0, 0.0], [1.0, 0.0]])
    assert np.isnan(relative_goal(np.array([np.nan, np.nan]))).all()


def test_scale_box():
    np.testing.assert_allclose(scale_box(np.array([10, 20, 30, 40]), (200, 100), (100, 50)), [5, 10, 15, 20])


def test_hog_detector_interface(realdata, monkeypatch):
    import cv2

    det = HOGPersonDetector(score_threshold=0.5)
    assert isinstance(det, Detector)
    assert det.detect(np.zeros((120, 160, 3), np.uint8)) == []
    # a real ViDEN demo frame that shows only the floor: no person
    frame = realdata / "viden_turtlebot_2024-02-20/turtlebot_bag-2024-02-20-14-31-46-data/visual_data/0.jpg"
    rgb = cv2.imread(str(frame))[..., ::-1].copy()
    assert det.detect(rgb) == []
    # boxes come back in the input image's pixels (the detector upscales small images) and are thresholded
    rects = np.array([[20, 40, 64, 128], [100, 0, 64, 128]])

    class FakeHOG:
        def detectMultiScale(self, img, **kw):
            assert img.shape == (256, 400, 3)
            return rects, np.array([1.2, 0.3])

    monkeypatch.setattr(det, "_hog", FakeHOG())
    out = det.detect(np.zeros((128, 200, 3), np.uint8))  # upscaled by 2 to reach min_height 256
    assert len(out) == 1 and out[0].label == "person" and out[0].score == pytest.approx(1.2)
    np.testing.assert_allclose(out[0].box, [10, 20, 42, 84])
    assert best_detection([*out, Detection(np.zeros(4), 2.0, "dog")]) is out[0]


def test_yolo_detector_needs_local_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.pt"):
        YOLODetector(tmp_path / "nope.pt")
    weights = tmp_path / "yolo.pt"
    weights.write_bytes(b"not a model")
    try:
        import ultralytics  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="ultralytics"):
            YOLODetector(weights)
    else:
        pytest.skip("ultralytics is installed; the missing-package path cannot be exercised")
