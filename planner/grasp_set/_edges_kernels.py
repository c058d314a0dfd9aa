"""Compiled loops of the grasp set's board edges (:mod:`planner.grasp_set.edges`).

* :func:`plane_coords` – the board points in the plane, the gripper's own dropped;
* :func:`obstacle_coords` – the other perceived points off the plane (fingers on the board);
* :func:`between_pads` – obstacle points where a pinch's pads close;
* :func:`edge_pinch` – a member's position on the edge facing its approach, or none.

As perception's kernels (:mod:`perception._jit`): no input checks (``BoardEdges`` makes their
inputs), no randomness, no ``fastmath``, single-threaded, cached on disk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["between_pads", "edge_pinch", "obstacle_coords", "plane_coords"]


@njit(cache=True, nogil=True, error_model="numpy")
def plane_coords(
    points: np.ndarray,
    origin: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    tip: np.ndarray,
    back: np.ndarray,
    length: float,
    radius2: float,
) -> np.ndarray:
    """(K, 2) coordinates along ``y0``, ``z0`` from ``origin`` of the ``points`` (M, 3) that
    lie farther than sqrt(``radius2``) from the segment ``tip`` + [0, ``length``] ``back``
    (all of them when ``radius2`` < 0)."""
    n = points.shape[0]
    out = np.empty((n, 2))
    k = 0
    for i in range(n):
        if radius2 >= 0.0:
            rx, ry, rz = points[i, 0] - tip[0], points[i, 1] - tip[1], points[i, 2] - tip[2]
            a = min(max(rx * back[0] + ry * back[1] + rz * back[2], 0.0), length)
            dx, dy, dz = rx - a * back[0], ry - a * back[1], rz - a * back[2]
            if dx * dx + dy * dy + dz * dz <= radius2:
                continue
        px, py, pz = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        out[k, 0] = px * y0[0] + py * y0[1] + pz * y0[2]
        out[k, 1] = px * z0[0] + py * z0[1] + pz * z0[2]
        k += 1
    return out[:k]


@njit(cache=True, nogil=True, error_model="numpy")
def obstacle_coords(
    points: np.ndarray,
    origin: np.ndarray,
    x: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    tip: np.ndarray,
    back: np.ndarray,
    length: float,
    radius2: float,
    h_min: float,
    h_max: float,
) -> np.ndarray:
    """(K, 3) coordinates (along ``y0``, ``z0``, height along ``x``) from ``origin`` of the
    ``points`` (M, 3) between ``h_min`` and ``h_max`` off the plane (either side), dropping
    those within sqrt(``radius2``) of the gripper segment as :func:`plane_coords` does."""
    n = points.shape[0]
    out = np.empty((n, 3))
    k = 0
    for i in range(n):
        px, py, pz = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        h = px * x[0] + py * x[1] + pz * x[2]
        if not h_min <= abs(h) <= h_max:
            continue
        if radius2 >= 0.0:
            rx, ry, rz = points[i, 0] - tip[0], points[i, 1] - tip[1], points[i, 2] - tip[2]
            a = min(max(rx * back[0] + ry * back[1] + rz * back[2], 0.0), length)
            dx, dy, dz = rx - a * back[0], ry - a * back[1], rz - a * back[2]
            if dx * dx + dy * dy + dz * dz <= radius2:
                continue
        out[k, 0] = px * y0[0] + py * y0[1] + pz * y0[2]
        out[k, 1] = px * z0[0] + py * z0[1] + pz * z0[2]
        out[k, 2] = h
        k += 1
    return out[:k]


@njit(cache=True, nogil=True, error_model="numpy")
def between_pads(
    uvh: np.ndarray,
    angle: float,
    u_c: float,
    edge_v: float,
    half_width: float,
    depth: float,
    beyond: float,
    min_points: int,
) -> bool:
    """True when ``min_points`` of the obstacle points ``uvh`` (K, 3) lie over the pads'
    footprint of a pinch turned by ``angle`` at ``u_c`` on the edge ``edge_v``: within
    ``half_width`` of ``u_c`` along the edge, from ``depth`` inside the edge to ``beyond``
    past it (their heights were checked when they were made)."""
    c, s = math.cos(angle), math.sin(angle)
    count = 0
    for i in range(uvh.shape[0]):
        u = c * uvh[i, 0] - s * uvh[i, 1]
        if abs(u - u_c) > half_width:
            continue
        v = s * uvh[i, 0] + c * uvh[i, 1]
        if edge_v - depth <= v <= edge_v + beyond:
            count += 1
            if count >= min_points:
                return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def edge_pinch(
    uv: np.ndarray,
    angle: float,
    offset: float,
    w: float,
    depth: float,
    recess: float,
    min_points: int,
    rank: int,
    bins: int,
) -> tuple[float, float]:
    """(lateral position u_c, edge position v) [m] of a pinch in the frame turned by
    ``angle`` (u along the edge, v toward d), or (nan, nan) when it is no valid pinch; see
    :meth:`planner.grasp_set.BoardEdges.frame`. ``uv`` (M, 2): in-plane coordinates of the
    board points."""
    c, s = math.cos(angle), math.sin(angle)
    n = uv.shape[0]
    vmax = -math.inf
    for i in range(n):
        v = s * uv[i, 0] + c * uv[i, 1]
        vmax = max(vmax, v)
    lo, hi = math.inf, -math.inf
    for i in range(n):
        v = s * uv[i, 0] + c * uv[i, 1]
        if v >= vmax - depth:
            u = c * uv[i, 0] - s * uv[i, 1]
            lo, hi = min(lo, u), max(hi, u)
    half = 0.5 * (hi - lo) - w
    if half < 0.0:
        return math.nan, math.nan  # the edge facing d is narrower than the pads
    u_c = 0.5 * (lo + hi) + offset * half
    top = np.full(rank, -math.inf)  # the rank outermost v in the band, descending
    binmax = np.full(bins, -math.inf)
    count = 0
    for i in range(n):
        u = c * uv[i, 0] - s * uv[i, 1]
        if abs(u - u_c) > w:
            continue
        v = s * uv[i, 0] + c * uv[i, 1]
        count += 1
        k = min(int((u - (u_c - w)) / (2.0 * w) * bins), bins - 1)
        binmax[k] = max(binmax[k], v)
        if v > top[rank - 1]:
            j = rank - 1
            while j > 0 and top[j - 1] < v:
                top[j] = top[j - 1]
                j -= 1
            top[j] = v
    if count < min_points:
        return math.nan, math.nan
    edge_v = top[min(rank, count) - 1]
    for k in range(bins):
        if binmax[k] < edge_v - recess:
            return math.nan, math.nan  # no board under part of the pad
    return u_c, edge_v
