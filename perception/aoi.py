"""Area of interest and ROI crop/deprojection (paper §4.1).

* :func:`aoi_box` – the paper's "0.2 m cube that centers on a target point extended from
  the hand along the elbow-hand line", made exact: centre
  ``hand + offset_m · unit(hand − elbow)``, side ``size_m``, axis-aligned in the world frame.
* :func:`crop_aoi` – departure in *how*, not *what*: instead of building the full-frame
  point cloud and cropping it (the PCL/Open3D way), the 8 AoI corners are projected into
  the image, the pixel window they span is clipped to the image and only that window is
  deprojected. Pixels without a return (0, NaN, inf, negative or outside the depth range)
  and pixels of the robot's own body (``self_mask``) are dropped, then points outside the
  cube. The window's pixel indices are kept so segmentation can use image-grid
  connectivity. The result is identical to crop-after-deprojection; the cost is the
  window's, not the frame's (one compiled pass, :func:`perception._aoi_kernels.crop_window`).
* :func:`sample_stride` – how many pixels apart the crop samples the window: near the
  camera the AoI covers more pixels than the board needs (a voxel-grid downsampling, done
  on the image grid so connectivity stays a pixel neighbourhood).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception import _aoi_kernels
from perception.errors import PerceptionError
from perception.types import Box, CameraIntrinsics, DepthFrame

__all__ = [
    "AoiCloud",
    "aoi_box",
    "aoi_pixel_window",
    "camera_from_world",
    "check_self_mask",
    "crop_aoi",
    "crop_aoi_unchecked",
    "crop_near_unchecked",
    "occlusion_unchecked",
    "project_points",
    "sample_stride",
]

_MIN_Z_M = 1e-6  # a corner at or behind this z [m] in the optical frame is "behind"
_HALF_MAX = 2.0**1023  # |c| below this: c + c does not overflow
_NO_MASK = np.zeros((1, 1), dtype=bool)


def aoi_box(
    elbow: np.ndarray,
    hand: np.ndarray,
    size_m: float,
    offset_m: float,
    up: np.ndarray | None = None,
    max_vertical_m: float = math.inf,
) -> Box:
    """AoI box: the cube of side ``size_m`` [m] centred ``offset_m`` [m] beyond ``hand``
    along elbow→hand (the paper); with ``up`` (3,) (the world's unit up vector) and a vertical
    part of that move beyond ``max_vertical_m`` [m], the box that also holds the cube whose
    move has its vertical part capped there (ours): taller than a cube by the excess.

    A board's plane passes within ~0.4 hand lengths of the hand point, above or below it,
    whatever the forearm's pitch. A low offer by a standing person points the forearm
    50–60° down: the paper's cube sank 6 cm and left a board held flat above the palm
    outside its top face, while a board that does extend along a pitched forearm needs the
    paper's bottom face. ``elbow`` and ``hand`` (3,) [m] must not coincide."""
    hand = np.asarray(hand, float)
    v = hand - np.asarray(elbow, float)
    move = (offset_m / math.sqrt(v @ v)) * v
    half = np.full(3, size_m / 2)
    lo = hi = centre = hand + move
    if up is not None:
        rise = float(move @ up)
        capped = min(max(rise, -max_vertical_m), max_vertical_m)
        if capped != rise:
            other = centre + (capped - rise) * up
            lo, hi = np.minimum(lo, other), np.maximum(hi, other)
            return Box(center=0.5 * (lo + hi), half_size=half + 0.5 * (hi - lo))
    x, y, z = centre.tolist()
    if abs(x) < _HALF_MAX and abs(y) < _HALF_MAX and abs(z) < _HALF_MAX and size_m != 0.0:
        # the cube itself: 0.5 (c + c) is c and half + 0.5 (c - c) is half, bit for bit,
        # for every c whose double does not overflow (not NaN, not inf) and every half but
        # -0.0 (which + 0.0 makes 0.0)
        return Box(center=centre, half_size=half)
    return Box(center=0.5 * (lo + hi), half_size=half + 0.5 * (hi - lo))


def camera_from_world(world_from_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of a rigid (4, 4) transform as (R (3, 3), t (3,)): ``p_c = R p_w + t``."""
    rot = world_from_camera[:3, :3].T
    return rot, -rot @ world_from_camera[:3, 3]


def project_points(frame: DepthFrame, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) world points [m]; returns (uv (N, 2) [px], z (N,) [m] optical depth)."""
    rot, t = camera_from_world(frame.world_from_camera)
    pc = points_world @ rot.T + t
    k = frame.intrinsics
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([k.fx * pc[:, 0] / z + k.cx, k.fy * pc[:, 1] / z + k.cy], axis=1)
    return uv, z


@dataclass(frozen=True, eq=False)
class AoiCloud:
    """Valid world points inside the AoI with their pixel coordinates.

    Attributes:
        points: (N, 3) world points [m].
        rows, cols: (N,) int indices of the sample grid *within the window* (row-major
            order): with ``stride`` 1 the window's pixels; with ``stride`` s the image pixels
            whose row and column are multiples of s, numbered from the window's first such
            row and column (:meth:`pixels` gives the image pixels).
        window: (row0, row1, col0, col1) image slice the window covers [px].
        stride: pixels between samples (:func:`sample_stride`).
    """

    points: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    window: tuple[int, int, int, int]
    stride: int = 1

    def pixels(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) (N,) image pixel indices of the points."""
        r0, _, c0, _ = self.window
        s = self.stride
        return (self.rows + -(-r0 // s)) * s, (self.cols + -(-c0 // s)) * s

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the window [px]."""
        r0, r1, c0, c1 = self.window
        return r1 - r0, c1 - c0


def crop_aoi(
    frame: DepthFrame,
    box: Box,
    depth_min_m: float,
    depth_max_m: float,
    self_mask: np.ndarray | None = None,
    sample_spacing_m: float = 0.0,
) -> AoiCloud | None:
    """Deproject only the pixel window the AoI ``box`` projects to.

    Args:
        frame: depth frame (z-depth [m]).
        box: AoI box, world frame.
        depth_min_m, depth_max_m: accepted z-depth range [m]; anything else is no return.
        self_mask: optional (H, W) bool, True on the robot's own pixels (ignored).
        sample_spacing_m: the spacing the samples should have at the AoI's depth [m]
            (:func:`sample_stride`); 0 reads every pixel.

    Returns:
        The AoI cloud (possibly with zero points), or None when any AoI corner is behind
        the camera or the window misses the image (AOI_OUT_OF_VIEW).
    """
    check_self_mask(self_mask, frame.depth_m.shape)
    spacing = float(sample_spacing_m)
    if not (math.isfinite(spacing) and spacing >= 0.0):
        raise PerceptionError(
            f"sample_spacing_m must be finite and >= 0 [m]; got {sample_spacing_m!r}"
        )
    return crop_aoi_unchecked(frame, box, depth_min_m, depth_max_m, self_mask, spacing)


def sample_stride(depth_m: float, intrinsics: CameraIntrinsics, spacing_m: float) -> int:
    """Pixels between the AoI crop's samples: the integer stride (≥ 1) whose footprint at
    optical depth ``depth_m`` (``stride · depth / f``, f the geometric mean of fx and fy)
    is nearest ``spacing_m``; 1 when ``spacing_m`` is 0 or the depth is not positive.

    With the Kinect-like camera (f = 525 px) and 3 mm: every pixel beyond 1.05 m (2.0 mm
    footprint there, 2.9 mm at 1.5 m), every other one from 1.05 m to 0.63 m (4.0–2.4 mm).
    """
    if not (spacing_m > 0.0 and depth_m > 0.0):
        return 1
    focal = math.sqrt(intrinsics.fx * intrinsics.fy)
    return max(1, math.floor(spacing_m * focal / depth_m + 0.5))


def aoi_pixel_window(
    box: Box, intrinsics: CameraIntrinsics, world_from_camera: np.ndarray, margin_px: int = 0
) -> tuple[int, int, int, int] | None:
    """The pixel window (row0, row1, col0, col1) that :func:`crop_aoi` reads for ``box`` in
    a camera with ``intrinsics`` at ``world_from_camera`` (4, 4), grown by ``margin_px`` on
    every side and clipped to the image; None when the crop would read nothing (a corner
    behind the camera, or the window off the image)."""
    if not isinstance(box, Box):
        raise PerceptionError(f"box must be a Box; got {type(box).__name__}")
    if not isinstance(intrinsics, CameraIntrinsics):
        raise PerceptionError(
            f"intrinsics must be a CameraIntrinsics; got {type(intrinsics).__name__}"
        )
    wfc = np.ascontiguousarray(world_from_camera, dtype=np.float64)
    if wfc.shape != (4, 4) or not np.all(np.isfinite(wfc)):
        raise PerceptionError(f"world_from_camera must be a finite (4, 4) array; got {wfc.shape}")
    if isinstance(margin_px, bool) or not isinstance(margin_px, int | np.integer) or margin_px < 0:
        raise PerceptionError(f"margin_px must be an integer >= 0; got {margin_px!r}")
    k = intrinsics
    intr = np.array((k.fx, k.fy, k.cx, k.cy))
    ok, r0, r1, c0, c1, _, _ = _aoi_kernels.aoi_window(
        box.center - box.half_size,
        box.center + box.half_size,
        wfc,
        intr,
        k.width,
        k.height,
        _MIN_Z_M,
    )
    if not ok:
        return None
    m = int(margin_px)
    return max(r0 - m, 0), min(r1 + m, k.height), max(c0 - m, 0), min(c1 + m, k.width)


def occlusion_unchecked(frame: DepthFrame, box: Box) -> float:
    """The share (0-1) of ``box``'s pixel window (:func:`aoi_pixel_window`) whose depth is
    nearer the camera than any point of the box: something in front of the AoI, hiding
    what is in it. 0 when the window is empty or out of view. No input checks
    (:meth:`perception.Perceiver.update` made them)."""
    k = frame.intrinsics
    return float(
        _aoi_kernels.nearer_share(
            frame.depth_m,
            box.center - box.half_size,
            box.center + box.half_size,
            np.ascontiguousarray(frame.world_from_camera, dtype=np.float64),
            np.array((k.fx, k.fy, k.cx, k.cy)),
            k.width,
            k.height,
            _MIN_Z_M,
        )
    )


def check_self_mask(self_mask: np.ndarray | None, shape: tuple[int, ...]) -> None:
    """Raise PerceptionError unless ``self_mask`` is None or a bool array of ``shape``."""
    if self_mask is not None and not (
        isinstance(self_mask, np.ndarray)
        and self_mask.dtype == np.bool_
        and self_mask.shape == shape
    ):
        raise PerceptionError(
            f"self_mask must be a {shape} bool array matching depth_m; "
            f"got {getattr(self_mask, 'shape', None)} {getattr(self_mask, 'dtype', None)}"
        )


def crop_aoi_unchecked(
    frame: DepthFrame,
    box: Box,
    depth_min_m: float,
    depth_max_m: float,
    self_mask: np.ndarray | None,
    sample_spacing_m: float = 0.0,
) -> AoiCloud | None:
    """Fast path of :func:`crop_aoi` (same arguments and result) that skips the input check.

    The stride comes from the AoI centre's optical depth (:func:`sample_stride`).

    The caller guarantees that ``self_mask`` is None or an (H, W) bool array matching
    ``frame.depth_m`` (:func:`check_self_mask`; the Perceiver checks it once per frame). A
    wrong one is not caught here and may crash the compiled crop.
    """
    wfc = frame.world_from_camera
    k = frame.intrinsics
    stride = 1
    if sample_spacing_m > 0.0:
        c = box.center - wfc[:3, 3]
        stride = sample_stride(float(c @ wfc[:3, 2]), k, sample_spacing_m)
    # One compiled call: the window (aoi_window), then only depths the cube can have pass
    # (this drops the background before any arithmetic; NaN fails both comparisons, inf
    # the upper one, 0 and negatives the lower), then the crop (crop_window).
    ok, r0, r1, c0, c1, pts, rows, cols = _aoi_kernels.crop_box(
        frame.depth_m,
        _NO_MASK if self_mask is None else self_mask,
        self_mask is not None,
        box.center,
        box.half_size,
        wfc,
        float(k.fx),
        float(k.fy),
        float(k.cx),
        float(k.cy),
        k.width,
        k.height,
        _MIN_Z_M,
        float(depth_min_m),
        float(depth_max_m),
        stride,
    )
    if not ok:
        return None
    return AoiCloud(points=pts, rows=rows, cols=cols, window=(r0, r1, c0, c1), stride=stride)


def crop_near_unchecked(
    frame: DepthFrame,
    box: Box,
    point: np.ndarray,
    radius_m: float,
    depth_min_m: float,
    depth_max_m: float,
    self_mask: np.ndarray | None,
) -> np.ndarray:
    """Every pixel's world point (N, 3) [m] inside ``box`` and within ``radius_m`` of
    ``point`` (3,) [m] along each world axis (the box cut down to that cube), read from the
    pixel window the cut box projects to: the full-resolution neighbourhood of a point
    found on a strided crop (:func:`crop_aoi_unchecked` with a sample spacing). Empty when
    the cut box is empty or out of view. Inputs unchecked, as :func:`crop_aoi_unchecked`.
    """
    p = np.asarray(point, dtype=np.float64)
    lo = np.maximum(box.center - box.half_size, p - radius_m)
    hi = np.minimum(box.center + box.half_size, p + radius_m)
    if not bool(np.all(lo < hi)):
        return np.zeros((0, 3))
    cut = Box(center=0.5 * (lo + hi), half_size=0.5 * (hi - lo))
    cloud = crop_aoi_unchecked(frame, cut, depth_min_m, depth_max_m, self_mask)
    return np.zeros((0, 3)) if cloud is None else cloud.points
