"""Compiled loops of the AoI stage (:mod:`perception.aoi`); see :mod:`perception._jit`.

* :func:`aoi_window` – the pixel window an AoI box projects to, and its depth span;
* :func:`crop_window` – that window's deprojection, depth-range, self-mask and cube test
  in one pass (replaces a valid-depth mask, ``flatnonzero``, deprojection, the rigid
  transform and the cube test);
* :func:`crop_box` – both in one call (:func:`perception.aoi.crop_aoi_unchecked`'s; a
  compiled call's dispatch costs microseconds on a cold cache).

No input checks: :func:`perception.aoi.crop_aoi` checks, then calls these.
"""

from __future__ import annotations

import math

import numpy as np

from perception._jit import jit

_BLOCK = 32  # pixels of a row tested together before any is listed (crop_window)


@jit
def crop_window(
    depth: np.ndarray,
    mask: np.ndarray,
    use_mask: bool,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    wfc: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    z_lo: float,
    z_hi: float,
    stride: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deproject the window rows ``r0:r1``, columns ``c0:c1`` of the z-depth image
    ``depth`` (H, W) [m].

    ``fx``, ``fy``, ``cx``, ``cy``: the intrinsics; ``wfc`` the (4, 4) world_from_camera; pixels outside
    [z_lo, z_hi] (NaN, inf, 0 included) or True in ``mask`` (H, W) (when ``use_mask``)
    are dropped, then world points outside the box [lo, hi]. Only the image pixels whose
    row and column are multiples of ``stride`` (≥ 1) are read: the sample grid, aligned to
    the image, so a window that moves by a pixel samples the same pixels. Returns (points
    (M, 3), rows (M,), cols (M,)) in row-major order, rows/cols the sample-grid indices
    within the window (the window's first sampled row and column are 0; with ``stride`` 1,
    the window's pixels).

    Each row's sampled columns in the depth range are listed first by a branch-free pass
    (most of a window is background outside it; with ``stride`` 1 a block of
    ``_BLOCK`` pixels none of which is in the range is passed over after one vectorised
    test), then deprojected; each column's ray direction is computed once. The image is
    read in place (its rows are contiguous when it is), not as a copied window.
    """
    h, w = r1 - r0, c1 - c0
    dr = (-r0) % stride  # window offset of the first sampled row / column
    dc = (-c0) % stride
    n_rows = -(-(h - dr) // stride)  # sampled rows / columns of the window
    n_cols = -(-(w - dc) // stride)
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    cap = n_rows * n_cols
    pts = np.empty((cap, 3))
    rows = np.empty(cap, np.int64)
    cols = np.empty(cap, np.int64)
    # The transform and bounds as scalars: stores into the outputs could alias arrays,
    # so array entries would be reloaded on every pixel.
    r00, r01, r02, t0 = wfc[0, 0], wfc[0, 1], wfc[0, 2], wfc[0, 3]
    r10, r11, r12, t1 = wfc[1, 0], wfc[1, 1], wfc[1, 2], wfc[1, 3]
    r20, r21, r22, t2 = wfc[2, 0], wfc[2, 1], wfc[2, 2], wfc[2, 3]
    lo0, lo1, lo2 = lo[0], lo[1], lo[2]
    hi0, hi1, hi2 = hi[0], hi[1], hi[2]
    col0 = c0 + dc  # the image column of sample column 0
    xs = np.empty(n_cols)  # each sampled column's (c - cx) / fx, the x of its ray at z = 1
    for j in range(n_cols):
        xs[j] = (col0 + j * stride - cx) * inv_fx
    cand = np.empty(n_cols, np.int64)  # a row's sample columns in the depth range
    m = 0
    for i in range(n_rows):
        r = r0 + dr + i * stride  # the image row
        yv = (r - cy) * inv_fy
        row = depth[r]
        # the row's sampled columns in the depth range, listed without a branch; NaN fails
        # both tests, inf the upper, 0 the lower
        k = 0
        if stride == 1:
            for b in range(0, n_cols, _BLOCK):
                blk = row[col0 + b : col0 + min(b + _BLOCK, n_cols)]
                hit = 0
                for t in range(blk.shape[0]):
                    z = blk[t]
                    hit += (z >= z_lo) & (z <= z_hi)
                if hit == 0:
                    continue
                for t in range(blk.shape[0]):
                    z = blk[t]
                    cand[k] = b + t
                    k += (z >= z_lo) & (z <= z_hi)
        else:
            for j in range(n_cols):
                z = row[col0 + j * stride]
                cand[k] = j
                k += (z >= z_lo) & (z <= z_hi)
        for t in range(k):
            j = cand[t]
            c = col0 + j * stride
            z = np.float64(row[c])
            if use_mask and mask[r, c]:
                continue
            xc = xs[j] * z
            yc = yv * z
            px = r00 * xc + r01 * yc + r02 * z + t0
            if px < lo0 or px > hi0:
                continue
            py = r10 * xc + r11 * yc + r12 * z + t1
            if py < lo1 or py > hi1:
                continue
            pz = r20 * xc + r21 * yc + r22 * z + t2
            if pz < lo2 or pz > hi2:
                continue
            pts[m, 0] = px
            pts[m, 1] = py
            pts[m, 2] = pz
            rows[m] = i
            cols[m] = j
            m += 1
    return pts[:m].copy(), rows[:m].copy(), cols[:m].copy()


@jit
def _window_of(
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    wfc: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    min_z: float,
) -> tuple[bool, int, int, int, int, float, float]:
    """:func:`aoi_window` with the intrinsics as scalars."""
    z_min = math.inf
    z_max = -math.inf
    u_min = v_min = math.inf
    u_max = v_max = -math.inf
    for i in range(8):
        x = box_hi[0] if i & 1 else box_lo[0]
        y = box_hi[1] if i & 2 else box_lo[1]
        z = box_hi[2] if i & 4 else box_lo[2]
        dx, dy, dz = x - wfc[0, 3], y - wfc[1, 3], z - wfc[2, 3]
        # p_c = Rᵀ (p_w − t)
        xc = wfc[0, 0] * dx + wfc[1, 0] * dy + wfc[2, 0] * dz
        yc = wfc[0, 1] * dx + wfc[1, 1] * dy + wfc[2, 1] * dz
        zc = wfc[0, 2] * dx + wfc[1, 2] * dy + wfc[2, 2] * dz
        if not zc > min_z:  # also catches NaN
            return False, 0, 0, 0, 0, 0.0, 0.0
        z_min = min(z_min, zc)
        z_max = max(z_max, zc)
        u = xc * (fx / zc)
        v = yc * (fy / zc)
        u_min, u_max = min(u_min, u), max(u_max, u)
        v_min, v_max = min(v_min, v), max(v_max, v)
    if not (
        math.isfinite(u_min)
        and math.isfinite(u_max)
        and math.isfinite(v_min)
        and math.isfinite(v_max)
    ):
        return False, 0, 0, 0, 0, 0.0, 0.0
    # clamped in floating point first, so a corner far outside cannot overflow the ints
    c0 = max(math.floor(min(max(u_min + cx + 0.5, -1.0), width + 1.0)), 0)
    c1 = min(math.floor(min(max(u_max + cx + 0.5, -1.0), width + 1.0)) + 1, width)
    r0 = max(math.floor(min(max(v_min + cy + 0.5, -1.0), height + 1.0)), 0)
    r1 = min(math.floor(min(max(v_max + cy + 0.5, -1.0), height + 1.0)) + 1, height)
    if c0 >= c1 or r0 >= r1:
        return False, 0, 0, 0, 0, 0.0, 0.0
    return True, r0, r1, c0, c1, z_min, z_max


@jit
def aoi_window(
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    wfc: np.ndarray,
    intr: np.ndarray,
    width: int,
    height: int,
    min_z: float,
) -> tuple[bool, int, int, int, int, float, float]:
    """The pixel window (r0, r1, c0, c1) the box [box_lo, box_hi] (world) projects to,
    clipped to the image, and the optical-depth span (z_min, z_max) of its corners.
    ``ok`` is False when a corner is at or behind ``min_z`` (or NaN) or the window misses
    the image. A pixel (r, c) covers [c − 0.5, c + 0.5), so the corner span is rounded
    outward. ``intr`` = (fx, fy, cx, cy)."""
    return _window_of(box_lo, box_hi, wfc, intr[0], intr[1], intr[2], intr[3], width, height, min_z)


@jit
def crop_box(
    depth: np.ndarray,
    mask: np.ndarray,
    use_mask: bool,
    center: np.ndarray,
    half_size: np.ndarray,
    wfc: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    min_z: float,
    depth_min: float,
    depth_max: float,
    stride: int,
) -> tuple[bool, int, int, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """The AoI crop in one call: the window of the box ``center`` ± ``half_size``
    (:func:`aoi_window`, ``ok`` False: out of view) and its points (:func:`crop_window`)
    with the depths its corners span within [``depth_min``, ``depth_max``]. Returns (ok,
    r0, r1, c0, c1, points, rows, cols)."""
    lo = center - half_size
    hi = center + half_size
    ok, r0, r1, c0, c1, z_min, z_max = _window_of(lo, hi, wfc, fx, fy, cx, cy, width, height, min_z)
    if not ok:
        empty = np.empty(0, np.int64)
        return False, 0, 0, 0, 0, np.empty((0, 3)), empty, empty.copy()
    # only depths the cube can have pass (as Python's max and min pick them)
    z_lo = z_min if z_min > depth_min else depth_min
    z_hi = z_max if z_max < depth_max else depth_max
    pts, rows, cols = crop_window(
        depth, mask, use_mask, r0, r1, c0, c1, fx, fy, cx, cy, wfc, lo, hi, z_lo, z_hi, stride
    )
    return True, r0, r1, c0, c1, pts, rows, cols


@jit
def nearer_share(
    depth: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    wfc: np.ndarray,
    intr: np.ndarray,
    width: int,
    height: int,
    min_z: float,
) -> float:
    """The share (0-1) of the pixel window of the box [box_lo, box_hi] (:func:`aoi_window`)
    whose depth is valid (> 0) and nearer than the nearest of the box's corners: something
    in front of the box. 0 when the window is out of view or empty. Every pixel counts (no
    stride). ``intr`` = (fx, fy, cx, cy)."""
    ok, r0, r1, c0, c1, z_near, _ = aoi_window(box_lo, box_hi, wfc, intr, width, height, min_z)
    area = (r1 - r0) * (c1 - c0)
    if not ok or area <= 0:
        return 0.0
    near = depth.dtype.type(z_near)  # compared in the depth's precision, as numpy does
    n = 0
    zero = depth.dtype.type(0.0)
    for r in range(r0, r1):
        row = depth[r]
        for c in range(c0, c1):
            z = row[c]
            n += (z > zero) & (z < near)  # no branch: the loop vectorizes
    return n / area
