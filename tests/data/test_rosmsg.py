"""Decoding of depth / RGB messages and raw header stamps (messages stubbed with SimpleNamespace)."""

from __future__ import annotations

import struct
from types import SimpleNamespace as NS

import cv2
import numpy as np
import pytest

from viden.data.importers.rosmsg import MessageError, depth_mm, raw_header_stamp_s, rgb_image, yaw_of

MM = np.array([[0, 500, 1234], [9999, 12000, 65535]], np.uint16)


def _img(arr, encoding, pad=0):
    raw = np.ascontiguousarray(arr).view(np.uint8).reshape(arr.shape[0], -1)
    raw = np.pad(raw, ((0, 0), (0, pad)))
    return NS(
        height=arr.shape[0], width=arr.shape[1], step=raw.shape[1], encoding=encoding, is_bigendian=0, data=raw.ravel()
    )


def test_depth_encodings():
    np.testing.assert_array_equal(depth_mm(_img(MM, "16UC1", pad=4), 80.0), MM)  # row padding skipped
    metres = np.array([[np.nan, 0.5, 1.234], [9.999, np.inf, -1.0]], np.float32)
    np.testing.assert_array_equal(depth_mm(_img(metres, "32FC1"), 10.0), [[0, 500, 1234], [9999, 0, 0]])
    png = cv2.imencode(".png", MM)[1].tobytes()
    np.testing.assert_array_equal(depth_mm(NS(format="png", data=np.frombuffer(png, np.uint8)), 80.0), MM)
    hdr = struct.pack("<iff", 0, 0.0, 0.0)
    msg = NS(format="16UC1; compressedDepth png", data=np.frombuffer(hdr + png, np.uint8))
    np.testing.assert_array_equal(depth_mm(msg, 80.0), MM)
    # 32FC1 compressedDepth: inverse depth quantised as v = A / d + B
    qa, qb = 1000.0, -10.0
    d = np.array([[2.0, 4.0]])
    v = np.rint(qa / d + qb).astype(np.uint16)
    msg = NS(
        format="32FC1; compressedDepth png",
        data=np.frombuffer(struct.pack("<iff", 0, qa, qb) + cv2.imencode(".png", v)[1].tobytes(), np.uint8),
    )
    np.testing.assert_array_equal(depth_mm(msg, 10.0), [[2000, 4000]])
    with pytest.raises(MessageError, match="'8UC1'"):
        depth_mm(_img(MM.astype(np.uint8), "8UC1"), 10.0)


def test_rgb_and_stamps_and_yaw():
    bgr = np.zeros((2, 3, 3), np.uint8)
    bgr[..., 0] = 255  # blue in BGR
    np.testing.assert_array_equal(rgb_image(_img(bgr, "bgr8"))[0, 0], [0, 0, 255])
    ros1 = struct.pack("<III", 7, 100, 500_000_000) + b"rest"
    assert raw_header_stamp_s(ros1, False, 0) == pytest.approx(100.5)
    cdr = b"\x00\x01\x00\x00" + struct.pack("<iI", 100, 250_000_000)
    assert raw_header_stamp_s(cdr, True, 0) == pytest.approx(100.25)
    assert raw_header_stamp_s(b"\x00\x01\x00\x00" + bytes(8), True, 3_000_000_000) == 3.0  # unset stamp
    q = NS(x=0.0, y=0.0, z=np.sin(0.4) * 2, w=np.cos(0.4) * 2)  # yaw 0.8 rad, not unit length
    assert yaw_of(q) == pytest.approx(0.8)
