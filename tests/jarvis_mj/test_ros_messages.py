"""ROS 2 message conversions (jarvis_mj.ros.messages): depth encodings, camera info, transforms,
stamps and the optical-frame convention."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jarvis_mj.ros.messages import (
    LINK_FROM_OPTICAL,
    BagError,
    camera_info_msg,
    depth_from_image,
    image_msg,
    intrinsics_from_camera_info,
    matrix_from_transform,
    ns_from_stamp,
    stamp_from_ns,
    transform_msg,
    typestore,
)
from perception import CameraIntrinsics


def _depth(rng: np.random.Generator, h: int = 6, w: int = 5) -> np.ndarray:
    d = rng.uniform(0.4, 4.0, (h, w)).astype(np.float32)
    d[0, 0], d[1, 2], d[2, 1], d[3, 3] = np.nan, 0.0, np.inf, -1.0  # four kinds of no return
    return d


def _roundtrip(msg):  # type: ignore[no-untyped-def]
    """The message as a bag stores it: CDR bytes and back."""
    ts = typestore()
    return ts.deserialize_cdr(ts.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def test_32fc1_keeps_float32_metres_bit_for_bit() -> None:
    d = _depth(np.random.default_rng(0))
    back = depth_from_image(_roundtrip(image_msg(d, 5, "cam", "32FC1")))
    valid = np.isfinite(d) & (d > 0)
    assert back.dtype == np.float32 and back.shape == d.shape
    assert np.array_equal(back[valid], d[valid])
    assert np.all(np.isnan(back[~valid]))  # every kind of no return reads as NaN


def test_16uc1_is_whole_millimetres_and_zero_is_no_return() -> None:
    d = _depth(np.random.default_rng(1))
    msg = _roundtrip(image_msg(d, 5, "cam", "16UC1"))
    assert msg.encoding == "16UC1" and msg.step == 2 * d.shape[1]
    raw = np.frombuffer(bytes(msg.data), dtype="<u2").reshape(d.shape)
    valid = np.isfinite(d) & (d > 0)
    assert np.all(raw[~valid] == 0)
    back = depth_from_image(msg)
    assert np.all(np.abs(back[valid] - d[valid]) <= 0.0005 + 1e-6)
    assert np.all(np.isnan(back[~valid]))


def _raw_image(values: np.ndarray, encoding: str, bigendian: bool, pad: int = 0):  # type: ignore[no-untyped-def]
    h, w = values.shape
    rows = values.tobytes()
    step = w * values.itemsize + pad
    data = b"".join(
        rows[r * w * values.itemsize : (r + 1) * w * values.itemsize] + b"\0" * pad
        for r in range(h)
    )
    t = typestore().types
    return t["sensor_msgs/msg/Image"](
        header=t["std_msgs/msg/Header"](stamp=stamp_from_ns(0), frame_id="cam"),
        height=h, width=w, encoding=encoding, is_bigendian=int(bigendian), step=step,
        data=np.frombuffer(data, dtype=np.uint8),
    )  # fmt: skip


@pytest.mark.parametrize("bigendian", [False, True])
@pytest.mark.parametrize("pad", [0, 6])
def test_byte_order_and_padded_rows(bigendian: bool, pad: int) -> None:
    order = ">" if bigendian else "<"
    mm = np.array([[1000, 0, 1500], [2047, 65535, 1]], dtype=f"{order}u2")
    got = depth_from_image(_raw_image(mm, "16UC1", bigendian, pad))
    want = np.array([[1.0, np.nan, 1.5], [2.047, 65.535, 0.001]], dtype=np.float32)
    assert np.allclose(got, want, equal_nan=True, atol=1e-6)
    m = np.array([[1.25, np.nan], [0.5, 3.0]], dtype=f"{order}f4")
    got = depth_from_image(_raw_image(m, "32FC1", bigendian, pad))
    assert np.array_equal(got, m.astype(np.float32), equal_nan=True)
    mono = depth_from_image(_raw_image(mm, "mono16", bigendian, pad))
    assert np.allclose(mono, want, equal_nan=True, atol=1e-6)


def test_unknown_encodings_and_short_data_name_what_is_accepted() -> None:
    rgb = _raw_image(np.zeros((2, 2, 3), dtype=np.uint8).reshape(2, 6), "rgb8", False)
    with pytest.raises(BagError, match=r"/cam/depth: image encoding 'rgb8'.*16UC1.*32FC1"):
        depth_from_image(rgb, "/cam/depth")
    short = _raw_image(np.zeros((2, 3), dtype="<u2"), "16UC1", False)
    short.data = short.data[:5]
    with pytest.raises(BagError, match="needs step >= 6 bytes"):
        depth_from_image(short)
    with pytest.raises(ValueError, match="depth encoding must be one of"):
        image_msg(np.ones((2, 2), np.float32), 0, "cam", "8UC1")


def test_camera_info_round_trip_binning_and_roi() -> None:
    k = CameraIntrinsics(fx=525.0, fy=526.0, cx=319.5, cy=239.5, width=640, height=480)
    info = _roundtrip(camera_info_msg(k, 7, "cam"))
    assert intrinsics_from_camera_info(info) == k
    info.binning_x = info.binning_y = 2
    half = intrinsics_from_camera_info(info)
    assert (half.fx, half.fy, half.cx, half.cy, half.width, half.height) == (
        262.5, 263.0, 159.75, 119.75, 320, 240,
    )  # fmt: skip
    info.binning_x = info.binning_y = 0
    info.roi.x_offset, info.roi.y_offset, info.roi.width, info.roi.height = 100, 50, 200, 100
    crop = intrinsics_from_camera_info(info)
    assert (crop.cx, crop.cy, crop.width, crop.height) == (219.5, 189.5, 200, 100)
    info.k = np.zeros(9)
    with pytest.raises(BagError, match="no pinhole calibration"):
        intrinsics_from_camera_info(info, "/cam/info")


def test_transforms_round_trip_and_stamps() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        m = np.eye(4)
        m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        m[:3, 3] = rng.normal(size=3)
        ns = int(rng.integers(0, 2**31 * 10**9))
        msg = _roundtrip(transform_msg("a", "b", m, ns))
        assert msg.header.frame_id == "a" and msg.child_frame_id == "b"
        assert ns_from_stamp(msg.header.stamp) == ns
        assert np.allclose(matrix_from_transform(msg.transform), m, atol=1e-12)
    for bad in (-1, 2**31 * 10**9):
        with pytest.raises(ValueError, match="sec is int32"):
            stamp_from_ns(bad)


def test_the_optical_frame_is_the_camera_link_turned_as_ros_drivers_publish_it() -> None:
    r = LINK_FROM_OPTICAL
    assert np.allclose(r.T @ r, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    # Optical z (forward) is the link's x; optical x (right) the link's -y; optical y (down) -z.
    assert np.array_equal(r @ [0, 0, 1], [1, 0, 0])
    assert np.array_equal(r @ [1, 0, 0], [0, -1, 0])
    assert np.array_equal(r @ [0, 1, 0], [0, 0, -1])
    # The drivers' static transform: rpy = (-pi/2, 0, -pi/2).
    assert np.allclose(Rotation.from_euler("xyz", [-np.pi / 2, 0, -np.pi / 2]).as_matrix(), r)
