"""Compiled loops of the grasp stage (:mod:`perception.grasp`, eqs. 2–7); see
:mod:`perception._jit`.

* :func:`grasp_axes` – the rotation [x y z] (eqs. 2–4);
* :func:`grasp_query_point` – the extended point projected on the plane (eqs. 5–6);
* :func:`slide_points`, :func:`half_pixel_m`, :func:`grasp_point` – the edge search
  (eq. 7): points slid along their rays onto the plane, the edge band, half a pixel;
* :func:`grasp_frame` – all of the above in one call (the Perceiver's path);
* :func:`nearest_point_grasp` – eq. 7 verbatim (``grasp.rule = "nearest_point"``).

No input checks: :mod:`perception.grasp` checks, then calls these.
"""

from __future__ import annotations

import math

import numpy as np

from perception._jit import jit


@jit
def _unit3(x: float, y: float, z: float) -> tuple[float, float, float]:
    k = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * k, y * k, z * k


@jit
def grasp_axes(
    normal: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    origin: np.ndarray,
    centroid: np.ndarray,
    min_in_plane: float,
) -> np.ndarray:
    """Rotation (3, 3), columns x (normal toward ``origin``), y = z × x, z (elbow→hand
    orthogonalised against x; fallbacks below ``min_in_plane``), see
    :func:`perception.grasp.grasp_axes`."""
    x0, x1, x2 = _unit3(normal[0], normal[1], normal[2])
    if (
        x0 * (origin[0] - centroid[0])
        + x1 * (origin[1] - centroid[1])
        + x2 * (origin[2] - centroid[2])
        < 0.0
    ):
        x0, x1, x2 = -x0, -x1, -x2
    v0, v1, v2 = _unit3(hand[0] - elbow[0], hand[1] - elbow[1], hand[2] - elbow[2])
    k = v0 * x0 + v1 * x1 + v2 * x2
    z0, z1, z2 = v0 - k * x0, v1 - k * x1, v2 - k * x2
    if math.sqrt(z0 * z0 + z1 * z1 + z2 * z2) < min_in_plane:
        z0, z1, z2 = centroid[0] - hand[0], centroid[1] - hand[1], centroid[2] - hand[2]
        k = z0 * x0 + z1 * x1 + z2 * x2
        z0, z1, z2 = z0 - k * x0, z1 - k * x1, z2 - k * x2
        # below a micron the projection is mostly rounding (its error ~1e-16 of |centroid -
        # hand|): normalising it would leave z off orthogonal by up to ~1e-8
        if math.sqrt(z0 * z0 + z1 * z1 + z2 * z2) < 1e-6:
            ax = np.zeros(3)  # the world axis least aligned with x
            a0, a1, a2 = abs(x0), abs(x1), abs(x2)
            ax[0 if a0 <= a1 and a0 <= a2 else (1 if a1 <= a2 else 2)] = 1.0
            k = ax[0] * x0 + ax[1] * x1 + ax[2] * x2
            z0, z1, z2 = ax[0] - k * x0, ax[1] - k * x1, ax[2] - k * x2
    z0, z1, z2 = _unit3(z0, z1, z2)
    rot = np.empty((3, 3))
    rot[0, 0], rot[1, 0], rot[2, 0] = x0, x1, x2
    rot[0, 1], rot[1, 1], rot[2, 1] = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0
    rot[0, 2], rot[1, 2], rot[2, 2] = z0, z1, z2
    return rot


@jit
def _project(p: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    d = p[0] * normal[0] + p[1] * normal[1] + p[2] * normal[2] + offset
    return p - d * normal


@jit
def grasp_query_point(
    normal: np.ndarray,
    offset: float,
    elbow: np.ndarray,
    hand: np.ndarray,
    z_axis: np.ndarray,
    targets: np.ndarray,
    extension_factor: float,
    margin_m: float,
) -> np.ndarray:
    """Eqs. 5–6 with a guaranteed reach, see :func:`perception.grasp.grasp_query_point`."""
    query = _project(elbow + extension_factor * (hand - elbow), normal, offset)
    far = -math.inf
    for i in range(targets.shape[0]):
        far = max(
            far, targets[i, 0] * z_axis[0] + targets[i, 1] * z_axis[1] + targets[i, 2] * z_axis[2]
        )
    beyond = far - (query[0] * z_axis[0] + query[1] * z_axis[1] + query[2] * z_axis[2])
    if beyond > -margin_m:
        query = query + (beyond + margin_m) * z_axis
    return query


@jit
def slide_points(
    points: np.ndarray, normal: np.ndarray, offset: float, origin: np.ndarray, min_sine: float
) -> np.ndarray:
    """Each point moved along its camera ray (from ``origin``) onto the plane; within
    ``asin(min_sine)`` of edge-on, projected orthogonally instead. (N, 3)."""
    n = points.shape[0]
    out = np.empty((n, 3))
    nx, ny, nz = normal[0], normal[1], normal[2]
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        rx, ry, rz = x - origin[0], y - origin[1], z - origin[2]
        along = rx * nx + ry * ny + rz * nz
        dist = x * nx + y * ny + z * nz + offset
        if abs(along) > min_sine * math.sqrt(rx * rx + ry * ry + rz * rz):
            k = dist / along
            out[i, 0], out[i, 1], out[i, 2] = x - k * rx, y - k * ry, z - k * rz
        else:
            out[i, 0], out[i, 1], out[i, 2] = x - dist * nx, y - dist * ny, z - dist * nz
    return out


@jit
def half_pixel_m(
    point: np.ndarray, direction: np.ndarray, wfc: np.ndarray, fx: float, fy: float
) -> float:
    """Half the pixel-lattice spacing [m] across an edge, see
    :func:`perception.grasp.half_pixel_m`."""
    d0, d1, d2 = point[0] - wfc[0, 3], point[1] - wfc[1, 3], point[2] - wfc[2, 3]
    x = d0 * wfc[0, 0] + d1 * wfc[1, 0] + d2 * wfc[2, 0]
    y = d0 * wfc[0, 1] + d1 * wfc[1, 1] + d2 * wfc[2, 1]
    z = d0 * wfc[0, 2] + d1 * wfc[1, 2] + d2 * wfc[2, 2]
    gx = direction[0] * wfc[0, 0] + direction[1] * wfc[1, 0] + direction[2] * wfc[2, 0]
    gy = direction[0] * wfc[0, 1] + direction[1] * wfc[1, 1] + direction[2] * wfc[2, 1]
    gz = direction[0] * wfc[0, 2] + direction[1] * wfc[1, 2] + direction[2] * wfc[2, 2]
    du = fx * (gx * z - x * gz) / (z * z)
    dv = fy * (gy * z - y * gz) / (z * z)
    px_per_m = math.hypot(du, dv)
    if not px_per_m > 0.0:
        return 0.0
    return 0.5 * max(abs(du), abs(dv)) / px_per_m / px_per_m


@jit
def grasp_point(
    normal: np.ndarray,
    offset: float,
    targets: np.ndarray,
    query: np.ndarray,
    wfc: np.ndarray,
    fx: float,
    fy: float,
    band_m: float,
    min_sine: float,
    max_correction_m: float,
) -> np.ndarray:
    """Eq. 7 made well-conditioned, see :func:`perception.grasp.grasp_point`."""
    origin = wfc[:3, 3].copy()
    pts = slide_points(targets, normal, offset, origin, min_sine)
    n = pts.shape[0]
    dist = np.empty(n)
    i0 = 0
    for i in range(n):
        dx = pts[i, 0] - query[0]
        dy = pts[i, 1] - query[1]
        dz = pts[i, 2] - query[2]
        dist[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist[i] < dist[i0]:
            i0 = i
    cut = dist[i0] + band_m
    # the band's mean, summed coordinate by coordinate (the same sums as adding the
    # points as 3-vectors, without an array operation per point)
    mx = my = mz = 0.0
    count = 0
    for i in range(n):
        if dist[i] <= cut:
            mx += pts[i, 0]
            my += pts[i, 1]
            mz += pts[i, 2]
            count += 1
    mean = np.empty(3)
    mean[0], mean[1], mean[2] = mx / count, my / count, mz / count
    p0 = pts[i0].copy()
    outward = query - p0
    norm = math.sqrt(outward[0] ** 2 + outward[1] ** 2 + outward[2] ** 2)
    if not norm > 1e-9:
        return _project(p0, normal, offset)
    g = outward / norm
    k = (p0[0] - mean[0]) * g[0] + (p0[1] - mean[1]) * g[1] + (p0[2] - mean[2]) * g[2]
    # At grazing views a pixel's footprint grows without bound; the correction is for the
    # sub-pixel bias of the outermost sample only, so it is capped.
    half = min(half_pixel_m(p0, g, wfc, fx, fy), max_correction_m)
    return _project(mean + (k + half) * g, normal, offset)


@jit
def grasp_frame(
    normal: np.ndarray,
    offset: float,
    targets: np.ndarray,
    centroid: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    wfc: np.ndarray,
    fx: float,
    fy: float,
    extension_factor: float,
    margin_m: float,
    band_m: float,
    min_in_plane: float,
    min_sine: float,
    max_correction_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Grasp (rotation (3, 3), position (3,)): axes, query point and edge point in one call."""
    origin = wfc[:3, 3].copy()
    rot = grasp_axes(normal, elbow, hand, origin, centroid, min_in_plane)
    z_axis = rot[:, 2].copy()
    query = grasp_query_point(
        normal, offset, elbow, hand, z_axis, targets, extension_factor, margin_m
    )
    position = grasp_point(
        normal, offset, targets, query, wfc, fx, fy, band_m, min_sine, max_correction_m
    )
    return rot, position


@jit
def nearest_point_grasp(
    normal: np.ndarray,
    offset: float,
    targets: np.ndarray,
    centroid: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    wfc: np.ndarray,
    extension_factor: float,
    min_in_plane: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's eq. 7 verbatim: (rotation (3, 3), position (3,)); the position is the
    target point nearest ``elbow + extension_factor (hand − elbow)`` projected on the plane
    (no reach guarantee, no conditioning)."""
    origin = wfc[:3, 3].copy()
    rot = grasp_axes(normal, elbow, hand, origin, centroid, min_in_plane)
    query = _project(elbow + extension_factor * (hand - elbow), normal, offset)
    best = 0
    best_d = math.inf
    for i in range(targets.shape[0]):
        dx = targets[i, 0] - query[0]
        dy = targets[i, 1] - query[1]
        dz = targets[i, 2] - query[2]
        d = dx * dx + dy * dy + dz * dz
        if d < best_d:
            best, best_d = i, d
    return rot, targets[best].copy()
