"""ROS 2 messages to and from perception's types: depth images, camera info, transforms, time.

Conventions (ROS REP 103, REP 105, REP 118):

* a depth image is ``sensor_msgs/Image`` with encoding ``16UC1`` (millimetres, 0 = no return) or
  ``32FC1`` (metres, NaN = no return; REP 118 also allows ±inf for too near / too far, read as
  no return), rows top-down, ``step`` bytes a row (rows may be padded), ``is_bigendian`` the
  byte order of each value;
* the image's ``header.frame_id`` is an *optical* frame (x right, y down, z forward);
  ``camera_link`` (x forward, y left, z up) is the camera's body frame, and the optical frame is
  ``camera_link`` turned by :data:`LINK_FROM_OPTICAL` (rpy = (-π/2, 0, -π/2), as every ROS camera
  driver publishes it);
* ``sensor_msgs/CameraInfo``'s ``k`` is the row-major 3 × 3 pinhole matrix of the full-resolution
  image; ``binning_x``/``binning_y`` and ``roi`` describe how the published image was taken from
  it (``image_geometry.PinholeCameraModel``'s rules);
* a transform message ``parent → child`` carries the pose of ``child`` in ``parent``
  (``parent_from_child``), quaternions in (x, y, z, w) order;
* stamps are integer nanoseconds (``builtin_interfaces/Time``: ``sec``, ``nanosec``).

The message classes come from ``rosbags``' type store of ROS 2 Jazzy (:func:`typestore`): no ROS
installation is needed.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from jarvis_mj.errors import ConfigError
from perception import CameraIntrinsics

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "DEPTH_ENCODINGS",
    "LINK_FROM_OPTICAL",
    "BagError",
    "camera_info_msg",
    "depth_from_image",
    "image_msg",
    "intrinsics_from_camera_info",
    "matrix_from_transform",
    "ns_from_stamp",
    "quat_xyzw",
    "stamp_from_ns",
    "transform_msg",
    "typestore",
]

DEPTH_ENCODINGS = ("16UC1", "32FC1")
"""The depth encodings read and written (``mono16`` is read as ``16UC1``)."""

LINK_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Rotation of a camera's optical frame (x right, y down, z forward) in its ``camera_link``
(x forward, y left, z up): the optical x is the link's -y, optical y the link's -z, optical z the
link's x."""


class BagError(ConfigError):
    """A bag cannot be read as asked; the message names the topic or message and what is
    accepted."""


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Jazzy message types (``rosbags``), for writing and for bags without
    definitions."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _types() -> dict[str, Any]:
    return typestore().types  # type: ignore[no-any-return]


def stamp_from_ns(ns: int) -> Any:
    """``builtin_interfaces/Time`` of an integer nanosecond stamp (0 to 2^31 s: ``sec`` is int32)."""
    ns = int(ns)
    if not 0 <= ns < 2**31 * 1_000_000_000:
        raise ValueError(f"a ROS stamp must be >= 0 ns and < 2^31 s (sec is int32); got {ns} ns")
    return _types()["builtin_interfaces/msg/Time"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def ns_from_stamp(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _header(stamp_ns: int, frame_id: str) -> Any:
    return _types()["std_msgs/msg/Header"](stamp=stamp_from_ns(stamp_ns), frame_id=frame_id)


# -- depth images -----------------------------------------------------------------------------
def image_msg(depth_m: np.ndarray, stamp_ns: int, frame_id: str, encoding: str = "32FC1") -> Any:
    """A ``sensor_msgs/Image`` of a (H, W) depth image [m] (0, NaN, inf or negative: no return).

    ``32FC1`` keeps the float32 metres bit for bit (no return: NaN); ``16UC1`` rounds to whole
    millimetres (no return, and anything beyond 65.535 m: 0). Little-endian, unpadded rows.
    """
    if encoding not in DEPTH_ENCODINGS:
        raise ConfigError(
            f"depth encoding must be one of {list(DEPTH_ENCODINGS)}; got {encoding!r}"
        )
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.ndim != 2:
        raise ConfigError(f"a depth image must be (H, W); got shape {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    if encoding == "32FC1":
        values = np.where(valid, depth, np.float32(np.nan)).astype("<f4")
    else:
        mm = np.rint(np.where(valid, depth, 0.0).astype(np.float64) * 1000.0)
        values = np.where(mm <= 65535, mm, 0).astype("<u2")
    h, w = depth.shape
    return _types()["sensor_msgs/msg/Image"](
        header=_header(stamp_ns, frame_id),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * values.itemsize,
        data=np.frombuffer(values.tobytes(), dtype=np.uint8),
    )


def depth_from_image(msg: Any, topic: str = "the depth topic") -> np.ndarray:
    """(H, W) float32 depth [m] of a ``sensor_msgs/Image`` (NaN: no return).

    Reads ``16UC1``/``mono16`` millimetres and ``32FC1`` metres of either byte order, with padded
    rows; any other encoding is a :class:`BagError` naming it and the accepted ones.
    """
    enc = str(msg.encoding)
    base: np.dtype[Any]
    if enc in ("16UC1", "mono16"):
        base = np.dtype(np.uint16)
    elif enc == "32FC1":
        base = np.dtype(np.float32)
    else:
        raise BagError(
            f"{topic}: image encoding {enc!r} is not a depth encoding; accepted: 16UC1 "
            "(millimetres), mono16, 32FC1 (metres)"
        )
    dtype = base.newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if (
        h <= 0
        or w <= 0
        or step < w * dtype.itemsize
        or data.size < (h - 1) * step + w * dtype.itemsize
    ):
        raise BagError(
            f"{topic}: a {w} x {h} {enc} image needs step >= {w * dtype.itemsize} bytes and "
            f"{h} rows of it; got step {step} and {data.size} bytes"
        )
    if data.size < h * step:  # the last row unpadded
        data = np.concatenate([data, np.zeros(h * step - data.size, dtype=np.uint8)])
    rows = data[: h * step].reshape(h, step)[:, : w * dtype.itemsize]
    values = np.ascontiguousarray(rows).view(dtype).reshape(h, w)
    if base == np.uint16:
        depth = values.astype(np.float32) * np.float32(0.001)
        depth[values == 0] = np.nan
        return depth
    depth = values.astype(np.float32)  # native byte order
    depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
    return depth


# -- camera info ------------------------------------------------------------------------------
def camera_info_msg(intrinsics: CameraIntrinsics, stamp_ns: int, frame_id: str) -> Any:
    """A ``sensor_msgs/CameraInfo`` of pinhole intrinsics (no distortion, no binning, full ROI)."""
    k = intrinsics
    t = _types()
    kmat = np.array([k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0])
    pmat = np.array([k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    return t["sensor_msgs/msg/CameraInfo"](
        header=_header(stamp_ns, frame_id),
        height=k.height,
        width=k.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=kmat,
        r=np.eye(3).ravel(),
        p=pmat,
        binning_x=0,
        binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def intrinsics_from_camera_info(msg: Any, topic: str = "the camera info topic") -> CameraIntrinsics:
    """The pinhole intrinsics of the image a ``sensor_msgs/CameraInfo`` describes.

    ``k`` is taken for the full-resolution sensor; a region of interest shifts the principal
    point and binning divides it and the focal lengths (``image_geometry``'s rules), so the
    intrinsics are those of the image as published. An all-zero ``k`` (an uncalibrated camera) is
    a :class:`BagError`.
    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    if not (np.all(np.isfinite(k)) and k[0, 0] > 0 and k[1, 1] > 0):
        raise BagError(
            f"{topic}: CameraInfo.k holds no pinhole calibration (fx = {k[0, 0]}, fy = {k[1, 1]}); "
            "accepted: k = [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0"
        )
    bx, by = max(int(msg.binning_x), 1), max(int(msg.binning_y), 1)
    roi = msg.roi
    full = int(roi.width) == 0 or int(roi.height) == 0
    x0, y0 = (0, 0) if full else (int(roi.x_offset), int(roi.y_offset))
    width = int(msg.width) if full else int(roi.width)
    height = int(msg.height) if full else int(roi.height)
    return CameraIntrinsics(
        fx=k[0, 0] / bx,
        fy=k[1, 1] / by,
        cx=(k[0, 2] - x0) / bx,
        cy=(k[1, 2] - y0) / by,
        width=width // bx,
        height=height // by,
    )


# -- transforms -------------------------------------------------------------------------------
def transform_msg(parent: str, child: str, parent_from_child: np.ndarray, stamp_ns: int) -> Any:
    """A ``geometry_msgs/TransformStamped`` carrying ``child``'s pose in ``parent``."""
    t = _types()
    m = np.asarray(parent_from_child, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    return t["geometry_msgs/msg/TransformStamped"](
        header=_header(stamp_ns, parent),
        child_frame_id=child,
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](
                x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3])
            ),
            rotation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
    )


def quat_xyzw(transform: Any) -> np.ndarray:
    """(4,) the unit quaternion (x, y, z, w) of a ``geometry_msgs/Transform``."""
    r = transform.rotation
    q = np.array([r.x, r.y, r.z, r.w], dtype=np.float64)
    n = float(np.linalg.norm(q))
    if not (np.isfinite(n) and n > 1e-9):
        raise BagError(f"a transform's quaternion must be non-zero and finite; got {q.tolist()}")
    return q / n


def matrix_from_transform(transform: Any) -> np.ndarray:
    """(4, 4) ``parent_from_child`` of a ``geometry_msgs/Transform``."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(quat_xyzw(transform)).as_matrix()
    tr = transform.translation
    m[:3, 3] = (tr.x, tr.y, tr.z)
    return m
