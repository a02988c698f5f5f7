"""Depth images and camera info from message fields (numpy only, no ROS 2 needed)."""

from __future__ import annotations

import struct

import cv2
import hypothesis.extra.numpy as hnp
import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

from gh_bt.errors import ImageError
from gh_bt.ros2.images import (
    depth_from_compressed,
    depth_from_image,
    intrinsics_difference,
    intrinsics_from_camera_info,
    rvl_decode,
)

RNG = np.random.default_rng(3)


def _depth(h: int = 24, w: int = 32) -> np.ndarray:
    d = RNG.integers(300, 9000, size=(h, w)).astype(np.uint16)
    d[RNG.random((h, w)) < 0.2] = 0  # invalid pixels, in runs and alone
    d[3, 5:20] = 0
    return d


def test_16uc1_with_row_padding_and_either_byte_order():
    d = _depth()
    padded = np.zeros((d.shape[0], d.shape[1] + 3), "<u2")
    padded[:, : d.shape[1]] = d
    out = depth_from_image(
        "16UC1", d.shape[0], d.shape[1], padded.shape[1] * 2, 0, padded.tobytes()
    )
    assert np.array_equal(out, d) and out.dtype == np.uint16
    big = d.astype(">u2").tobytes()
    assert np.array_equal(depth_from_image("16UC1", *d.shape, d.shape[1] * 2, 1, big), d)


def test_32fc1_metres_to_millimetres_with_invalid_values():
    z = np.array([[1.2345, np.nan, np.inf], [-1.0, 0.0, 70.0]], np.float32)
    out = depth_from_image("32FC1", 2, 3, 12, 0, z.astype("<f4").tobytes())
    assert out.tolist() == [[1234, 0, 0], [0, 0, 0]] or out.tolist() == [[1235, 0, 0], [0, 0, 0]]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("rgb8", 2, 2, 6, 0, bytes(12)), "not a depth encoding"),
        (("16UC1", 2, 2, 4, 0, bytes(6)), "expected 8"),
        (("16UC1", 2, 2, 2, 0, bytes(8)), "bad image geometry"),
    ],
)
def test_bad_images_are_refused(args, needle):
    with pytest.raises(ImageError, match=needle):
        depth_from_image(*args)


def _png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


@pytest.mark.parametrize("fmt", ["16UC1; compressedDepth png", "16UC1; compressedDepth"])
def test_compressed_depth_16uc1_png_is_exact(fmt):
    d = _depth()
    data = struct.pack("<iff", 0, 0.0, 0.0) + _png(d)
    assert np.array_equal(depth_from_compressed(fmt, data), d)


def test_compressed_depth_32fc1_is_inverse_depth():
    """compressed_depth_image_transport's quantisation (depth_max 10 m, quantisation 100)."""

    d = _depth()
    z = d.astype(np.float32) / 1000.0
    a = np.float32(100.0 * 101.0)
    b = np.float32(1.0 - a / 10.0)
    with np.errstate(divide="ignore"):
        q = np.where(d > 0, a / z + b, 0).astype(np.uint16)
    data = struct.pack("<iff", 0, float(a), float(b)) + _png(q)
    out = depth_from_compressed("32FC1; compressedDepth png", data)
    assert np.array_equal(out == 0, d == 0)
    assert np.max(np.abs(out.astype(int) - d.astype(int))) <= 8  # the quantisation at 9 m


def _rvl_encode(values: np.ndarray) -> bytes:
    """compressed_depth_image_transport's RVL encoder, written out for the test."""

    words: list[int] = []
    state = {"word": 0, "n": 0}

    def vle(v: int) -> None:
        while True:
            nibble = v & 0x7
            v >>= 3
            if v:
                nibble |= 0x8
            state["word"] = ((state["word"] << 4) | nibble) & 0xFFFFFFFF
            state["n"] += 1
            if state["n"] == 8:
                words.append(state["word"])
                state["word"], state["n"] = 0, 0
            if not v:
                break

    flat = [int(v) for v in values.ravel()]
    i, previous = 0, 0
    while i < len(flat):
        zeros = 0
        while i < len(flat) and flat[i] == 0:
            zeros, i = zeros + 1, i + 1
        vle(zeros)
        nonzeros = 0
        while i + nonzeros < len(flat) and flat[i + nonzeros]:
            nonzeros += 1
        vle(nonzeros)
        for _ in range(nonzeros):
            delta = flat[i] - previous
            vle(((delta << 1) ^ (delta >> 31)) & 0xFFFFFFFF)
            previous = flat[i]
            i += 1
    if state["n"]:
        words.append((state["word"] << (4 * (8 - state["n"]))) & 0xFFFFFFFF)
    return struct.pack(f"<{len(words)}I", *words)


def test_rvl_decodes_what_the_transport_encodes():
    d = _depth()
    body = struct.pack("<II", d.shape[1], d.shape[0]) + _rvl_encode(d)
    assert np.array_equal(rvl_decode(body[8:], d.size), d.ravel())
    data = struct.pack("<iff", 0, 0.0, 0.0) + body
    assert np.array_equal(depth_from_compressed("16UC1; compressedDepth rvl", data), d)
    with pytest.raises(ImageError, match="ends"):
        rvl_decode(body[8:40], d.size)


def test_a_plain_compressed_16_bit_png_and_what_is_not_depth():
    d = _depth()
    assert np.array_equal(depth_from_compressed("16UC1; png compressed 16UC1", _png(d)), d)
    with pytest.raises(ImageError, match="not a 16-bit depth image"):
        depth_from_compressed("bgr8; jpeg compressed bgr8", _png(np.zeros((4, 4, 3), np.uint8)))
    with pytest.raises(ImageError, match="no image after its header"):
        depth_from_compressed("16UC1; compressedDepth png", bytes(12))


K = [426.0, 0.0, 424.0, 0.0, 427.0, 240.0, 0.0, 0.0, 1.0]


def test_camera_info_models():
    intr = intrinsics_from_camera_info(848, 480, K, [0.0] * 5, "plumb_bob")
    assert (intr.fx, intr.fy, intr.ppx, intr.ppy) == (426.0, 427.0, 424.0, 240.0)
    assert not intr.has_distortion
    bc = intrinsics_from_camera_info(848, 480, K, [0.1, 0.01, 0.0, 0.0, 0.001], "plumb_bob")
    assert bc.model == "brown_conrady" and bc.coeffs[0] == 0.1
    kb = intrinsics_from_camera_info(848, 480, K, [0.1, 0.01, 0.001, 0.0001], "equidistant")
    assert kb.model == "kannala_brandt4" and kb.coeffs == (0.1, 0.01, 0.001, 0.0001, 0.0)
    rs = intrinsics_from_camera_info(848, 480, K, [0.1, 0, 0, 0, 0], "inverse_brown_conrady")
    assert rs.model == "inverse_brown_conrady"
    assert intrinsics_from_camera_info(848, 480, K, [], "").model == "none"
    with pytest.raises(ImageError, match="at most 5"):
        intrinsics_from_camera_info(848, 480, K, [0.1] * 8, "rational_polynomial")
    with pytest.raises(ImageError, match="not supported"):
        intrinsics_from_camera_info(848, 480, K, [0.1] * 5, "fisheye_magic")
    with pytest.raises(ImageError, match="camera matrix"):
        intrinsics_from_camera_info(848, 480, [0.0] * 9, [], "plumb_bob")
    assert intrinsics_difference(intr, intr) is None
    assert "fx 426 vs 430" in intrinsics_difference(
        intr, intr.__class__(848, 480, 430.0, 427.0, 424.0, 240.0)
    )


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(
        np.uint16,
        st.tuples(st.integers(1, 12), st.integers(1, 12)),
        elements=st.one_of(st.just(0), st.integers(0, 65535)),
    )
)
def test_rvl_and_raw_images_round_trip_any_depth(d):
    body = _rvl_encode(d)
    assert np.array_equal(rvl_decode(body, d.size), d.ravel())
    raw = depth_from_image(
        "16UC1", d.shape[0], d.shape[1], d.shape[1] * 2, 0, d.astype("<u2").tobytes()
    )
    assert np.array_equal(raw, d)
