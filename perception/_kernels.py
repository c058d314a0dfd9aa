"""Compiled inner loops of the perception pipeline (numba ``njit``, cached on disk).

Each kernel replaces a chain of small numpy calls whose per-call overhead (1–10 µs each,
~60 of them a frame) was most of the pipeline's cost: the ROI crop and deprojection,
RANSAC hypothesis scoring, plane moments and the closed-form 3×3 eigenproblem, the
trimmed refit, 8-connected components and the grasp edge search. The public functions
in :mod:`perception.aoi`, :mod:`perception.ransac`, :mod:`perception.segment` and
:mod:`perception.grasp` keep their signatures and call these.

Rules kept by every kernel: no randomness (the caller's seeded generator draws the
RANSAC samples and passes them in), no ``fastmath`` (IEEE arithmetic, so a seed gives
the same result on every run), single-threaded (the episode workers are the parallelism).
Compiled code is cached next to this file (``__pycache__``), so only the first import on
a machine pays the compile (~10 s); set ``NUMBA_DISABLE_JIT=1`` to run them as Python
(slow, for debugging).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_jit = njit(cache=True, nogil=True, error_model="numpy")


@_jit
def crop_window(
    sub: np.ndarray,
    mask: np.ndarray,
    use_mask: bool,
    r0: int,
    c0: int,
    intr: np.ndarray,
    wfc: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    z_lo: float,
    z_hi: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deproject the window ``sub`` (h, w) z-depths [m] whose top-left pixel is (r0, c0).

    ``intr`` = (fx, fy, cx, cy); ``wfc`` the (4, 4) world_from_camera; pixels outside
    [z_lo, z_hi] (NaN, inf, 0 included) or True in ``mask`` (when ``use_mask``) are dropped,
    then world points outside the box [lo, hi]. Returns (points (M, 3), rows (M,), cols (M,))
    in row-major pixel order, rows/cols within the window.
    """
    h, w = sub.shape
    inv_fx = 1.0 / intr[0]
    inv_fy = 1.0 / intr[1]
    cx, cy = intr[2], intr[3]
    pts = np.empty((h * w, 3))
    rows = np.empty(h * w, np.int64)
    cols = np.empty(h * w, np.int64)
    # The transform and bounds as scalars: stores into the outputs could alias arrays,
    # so array entries would be reloaded on every pixel.
    r00, r01, r02, t0 = wfc[0, 0], wfc[0, 1], wfc[0, 2], wfc[0, 3]
    r10, r11, r12, t1 = wfc[1, 0], wfc[1, 1], wfc[1, 2], wfc[1, 3]
    r20, r21, r22, t2 = wfc[2, 0], wfc[2, 1], wfc[2, 2], wfc[2, 3]
    lo0, lo1, lo2 = lo[0], lo[1], lo[2]
    hi0, hi1, hi2 = hi[0], hi[1], hi[2]
    m = 0
    for r in range(h):
        yv = (r + r0 - cy) * inv_fy
        for c in range(w):
            z = np.float64(sub[r, c])
            if not (z >= z_lo and z <= z_hi):  # NaN fails both, inf the upper, 0 the lower
                continue
            if use_mask and mask[r, c]:
                continue
            xc = (c + c0 - cx) * inv_fx * z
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
            rows[m] = r
            cols[m] = c
            m += 1
    return pts[:m].copy(), rows[:m].copy(), cols[:m].copy()


@_jit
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
    outward."""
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
        u = xc * (intr[0] / zc)
        v = yc * (intr[1] / zc)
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
    c0 = max(math.floor(min(max(u_min + intr[2] + 0.5, -1.0), width + 1.0)), 0)
    c1 = min(math.floor(min(max(u_max + intr[2] + 0.5, -1.0), width + 1.0)) + 1, width)
    r0 = max(math.floor(min(max(v_min + intr[3] + 0.5, -1.0), height + 1.0)), 0)
    r1 = min(math.floor(min(max(v_max + intr[3] + 0.5, -1.0), height + 1.0)) + 1, height)
    if c0 >= c1 or r0 >= r1:
        return False, 0, 0, 0, 0, 0.0, 0.0
    return True, r0, r1, c0, c1, z_min, z_max


@_jit
def score_hypotheses(
    points: np.ndarray, idx: np.ndarray, stride: int, threshold: float
) -> tuple[int, np.ndarray, float]:
    """Best of the triplet hypotheses ``idx`` (3, m) over ``points`` (N, 3).

    Each triplet's plane (normalised cross product; degenerate ones, norm <= 1e-12, are
    skipped) is scored by its inlier count ``|n·p + d| < threshold`` over every
    ``stride``-th point. Returns (best count, normal (3,), offset); count -1 when every
    triplet was degenerate. Ties keep the first.
    """
    n_pts = points.shape[0]
    best = -1
    best_n = np.zeros(3)
    best_d = 0.0
    for j in range(idx.shape[1]):
        a, b, c = idx[0, j], idx[1, j], idx[2, j]
        ux = points[b, 0] - points[a, 0]
        uy = points[b, 1] - points[a, 1]
        uz = points[b, 2] - points[a, 2]
        vx = points[c, 0] - points[a, 0]
        vy = points[c, 1] - points[a, 1]
        vz = points[c, 2] - points[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not norm > 1e-12:
            continue
        nx /= norm
        ny /= norm
        nz /= norm
        d = -(nx * points[a, 0] + ny * points[a, 1] + nz * points[a, 2])
        count = 0
        for i in range(0, n_pts, stride):
            if abs(nx * points[i, 0] + ny * points[i, 1] + nz * points[i, 2] + d) < threshold:
                count += 1
        if count > best:
            best = count
            best_n[0], best_n[1], best_n[2] = nx, ny, nz
            best_d = d
    return best, best_n, best_d


@_jit
def plane_inliers(
    points: np.ndarray, normal: np.ndarray, offset: float, threshold: float
) -> tuple[np.ndarray, int]:
    """(N,) mask of ``|normal·p + offset| < threshold`` and its count."""
    n = points.shape[0]
    out = np.empty(n, np.bool_)
    count = 0
    for i in range(n):
        dist = normal[0] * points[i, 0] + normal[1] * points[i, 1] + normal[2] * points[i, 2]
        inside = abs(dist + offset) < threshold
        out[i] = inside
        count += inside
    return out, count


@_jit
def moments(
    points: np.ndarray, mask: np.ndarray, use_mask: bool
) -> tuple[int, np.ndarray, np.ndarray]:
    """(count, centroid (3,), centred scatter (3, 3)) of the points (of ``mask``), two-pass."""
    n = points.shape[0]
    count = 0
    sx = sy = sz = 0.0
    for i in range(n):
        if use_mask and not mask[i]:
            continue
        sx += points[i, 0]
        sy += points[i, 1]
        sz += points[i, 2]
        count += 1
    centroid = np.zeros(3)
    scatter = np.zeros((3, 3))
    if count == 0:
        return 0, centroid, scatter
    centroid[0], centroid[1], centroid[2] = sx / count, sy / count, sz / count
    xx = xy = xz = yy = yz = zz = 0.0
    for i in range(n):
        if use_mask and not mask[i]:
            continue
        x = points[i, 0] - centroid[0]
        y = points[i, 1] - centroid[1]
        z = points[i, 2] - centroid[2]
        xx += x * x
        xy += x * y
        xz += x * z
        yy += y * y
        yz += y * z
        zz += z * z
    scatter[0, 0], scatter[0, 1], scatter[0, 2] = xx, xy, xz
    scatter[1, 0], scatter[1, 1], scatter[1, 2] = xy, yy, yz
    scatter[2, 0], scatter[2, 1], scatter[2, 2] = xz, yz, zz
    return count, centroid, scatter


@_jit
def _null_vector(s: np.ndarray, lam: float) -> tuple[float, float, float, float]:
    """Largest cross product of two rows of ``s − λ I`` (∝ its null vector when λ is a
    simple eigenvalue) and its squared norm."""
    best = (0.0, 0.0, 0.0)
    best_sq = -1.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        a0, a1, a2 = s[i, 0], s[i, 1], s[i, 2]
        b0, b1, b2 = s[j, 0], s[j, 1], s[j, 2]
        if i == 0:
            a0 -= lam
        elif i == 1:
            a1 -= lam
        if j == 1:
            b1 -= lam
        else:
            b2 -= lam
        u = (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)
        sq = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        if sq > best_sq:
            best = u
            best_sq = sq
    return best[0], best[1], best[2], best_sq


@_jit
def eigh3(s: np.ndarray) -> tuple[bool, np.ndarray]:
    """Eigenvectors (3, 3) of a symmetric 3×3 matrix, columns by ascending eigenvalue, in
    closed form (trigonometric eigenvalues, eigenvectors from cross products of the rows
    of ``s − λ I``). ``ok`` is False when the smallest eigenvalue is not clearly separated
    (the caller falls back to LAPACK); the in-plane pair may be degenerate (any
    orthonormal pair is then as good as LAPACK's)."""
    vecs = np.zeros((3, 3))
    a, b, c = s[0, 0], s[0, 1], s[0, 2]
    d, e, f = s[1, 1], s[1, 2], s[2, 2]
    q = (a + d + f) / 3.0
    p1 = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    if not (p2 > 0.0 and math.isfinite(p2)):
        return False, vecs
    p = math.sqrt(p2 / 6.0)
    ia, id_, if_ = (a - q) / p, (d - q) / p, (f - q) / p
    bb, cc, ee = b / p, c / p, e / p
    r = 0.5 * (ia * (id_ * if_ - ee * ee) - bb * (bb * if_ - ee * cc) + cc * (bb * ee - id_ * cc))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    lam_max = q + 2.0 * p * math.cos(phi)
    lam_min = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    lam_mid = 3.0 * q - lam_max - lam_min
    if not lam_mid - lam_min > 1e-9 * (lam_max - lam_min):
        return False, vecs
    n0, n1, n2, n_sq = _null_vector(s, lam_min)
    if not n_sq > 0.0:
        return False, vecs
    k = 1.0 / math.sqrt(n_sq)
    n0, n1, n2 = n0 * k, n1 * k, n2 * k
    u0, u1, u2, _ = _null_vector(s, lam_max)
    k = u0 * n0 + u1 * n1 + u2 * n2  # Gram–Schmidt against n
    u0, u1, u2 = u0 - k * n0, u1 - k * n1, u2 - k * n2
    u_sq = u0 * u0 + u1 * u1 + u2 * u2
    if not u_sq > 1e-24 * n_sq:  # degenerate in-plane pair: any perpendicular
        if abs(n0) < 0.9:  # n × (1, 0, 0)
            u0, u1, u2 = 0.0, n2, -n1
        else:  # n × (0, 1, 0)
            u0, u1, u2 = -n2, 0.0, n0
        u_sq = u0 * u0 + u1 * u1 + u2 * u2
    k = 1.0 / math.sqrt(u_sq)
    u0, u1, u2 = u0 * k, u1 * k, u2 * k
    vecs[0, 0], vecs[1, 0], vecs[2, 0] = n0, n1, n2
    vecs[0, 1], vecs[1, 1], vecs[2, 1] = u1 * n2 - u2 * n1, u2 * n0 - u0 * n2, u0 * n1 - u1 * n0
    vecs[0, 2], vecs[1, 2], vecs[2, 2] = u0, u1, u2
    return True, vecs


@_jit
def principal(
    points: np.ndarray, mask: np.ndarray, use_mask: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and scatter eigenvectors (3, 3), ascending, of the (masked) points."""
    _, centroid, scatter = moments(points, mask, use_mask)
    ok, vecs = eigh3(scatter)
    if not ok:
        _, vecs = np.linalg.eigh(scatter)
    return centroid, vecs


@_jit
def trimmed_fit(
    points: np.ndarray, mask: np.ndarray, use_mask: bool, iterations: int, k_sigma: float
) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane of the (masked, ≥ 3) points refit ``iterations`` times on those
    within ``k_sigma`` robust sigmas (1.4826 · MAD of the residuals) of the previous fit.
    Returns (unit normal (3,), offset, in-plane axes (3, 2))."""
    n = points.shape[0]
    sel = np.empty(n, np.int64)  # indices of the points fitted
    m = 0
    for i in range(n):
        if not use_mask or mask[i]:
            sel[m] = i
            m += 1
    centroid, vecs = principal(points, mask, use_mask)
    resid = np.empty(m)
    keep = np.zeros(n, np.bool_)
    for _ in range(iterations):
        nx, ny, nz = vecs[0, 0], vecs[1, 0], vecs[2, 0]
        d = nx * centroid[0] + ny * centroid[1] + nz * centroid[2]
        for k in range(m):
            i = sel[k]
            resid[k] = abs(nx * points[i, 0] + ny * points[i, 1] + nz * points[i, 2] - d)
        cut = k_sigma * 1.4826 * np.median(resid) + 1e-9
        kept = 0
        keep[:] = False
        for k in range(m):
            if resid[k] <= cut:
                keep[sel[k]] = True
                kept += 1
        if kept < 3 or kept == m:
            break
        centroid, vecs = principal(points, keep, True)
    normal = vecs[:, 0].copy()
    offset = -(normal[0] * centroid[0] + normal[1] * centroid[1] + normal[2] * centroid[2])
    return normal, offset, vecs[:, 1:].copy()


@_jit
def _root(parent: np.ndarray, label: int) -> int:
    while parent[label] != label:
        parent[label] = parent[parent[label]]  # path halving
        label = parent[label]
    return label


@_jit
def largest_component(rows: np.ndarray, cols: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(N,) mask of the kept points in the largest 8-connected component of their pixels.

    One raster scan of the kept pixels' bounding box with provisional labels and
    union–find (the decision tree of Wu, Otoo & Suzuki 2009: a pixel whose upper
    neighbour is set takes its label without a union, since its other scanned neighbours
    already touch that one). A component's root is its first label, so of equal
    components the one starting first in raster order wins (as with
    ``scipy.ndimage.label`` + ``argmax`` of the sizes, which the tests compare against).
    """
    n = rows.shape[0]
    out = np.zeros(n, np.bool_)
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    n_kept = 0
    for i in range(n):
        if keep[i]:
            r_lo = min(r_lo, rows[i])
            r_hi = max(r_hi, rows[i])
            c_lo = min(c_lo, cols[i])
            c_hi = max(c_hi, cols[i])
            n_kept += 1
    if n_kept == 0:
        return out
    h = r_hi - r_lo + 1
    w = c_hi - c_lo + 1
    grid = np.full(h * w, -1, np.int32)  # -1 empty, -2 kept and unlabelled, else a label
    for i in range(n):
        if keep[i]:
            grid[(rows[i] - r_lo) * w + cols[i] - c_lo] = -2
    parent = np.empty(n_kept, np.int32)
    labels = 0
    for r in range(h):
        for c in range(w):
            p = r * w + c
            if grid[p] == -1:
                continue
            up = grid[p - w] if r > 0 else -1
            if up >= 0:
                grid[p] = up
                continue
            left = grid[p - 1] if c > 0 else -1
            if left < 0 and r > 0 and c > 0:
                left = grid[p - w - 1]  # up-left; it touches left, so either one will do
            right = grid[p - w + 1] if r > 0 and c + 1 < w else -1  # up-right
            if left >= 0 and right >= 0:
                a = _root(parent, left)
                b = _root(parent, right)
                if a < b:
                    parent[b] = a
                elif b < a:
                    parent[a] = b
                grid[p] = left
            elif left >= 0:
                grid[p] = left
            elif right >= 0:
                grid[p] = right
            else:
                parent[labels] = labels
                grid[p] = labels
                labels += 1
    for label in range(labels):  # parents precede children: one pass flattens
        parent[label] = parent[parent[label]]
    size = np.zeros(labels, np.int64)
    for i in range(n):
        if keep[i]:
            size[parent[grid[(rows[i] - r_lo) * w + cols[i] - c_lo]]] += 1
    best = 0
    for label in range(labels):
        if size[label] > size[best]:
            best = label
    for i in range(n):
        if keep[i]:
            out[i] = parent[grid[(rows[i] - r_lo) * w + cols[i] - c_lo]] == best
    return out


@_jit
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


@_jit
def required_iterations(inlier_ratio: float, confidence: float) -> float:
    """Fischler–Bolles bound: hypotheses needed to draw one all-inlier triplet with
    probability ``confidence`` at inlier ratio ``inlier_ratio``."""
    w3 = inlier_ratio**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return math.inf
    return math.log(1.0 - confidence) / math.log(1.0 - w3)


@_jit
def ransac_fit(
    points: np.ndarray,
    triplets: np.ndarray,
    stride: int,
    threshold: float,
    confidence: float,
    batch: int,
) -> tuple[bool, np.ndarray, float, np.ndarray, int]:
    """RANSAC over the pre-drawn ``triplets`` (3, K) with adaptive termination after each
    ``batch`` of hypotheses, then the least-squares refit on the best one's inliers (kept
    when it has at least as many). Returns (found, normal, offset, inliers (N,), count);
    found is False when every triplet was degenerate."""
    n_score = -(-points.shape[0] // stride)
    total = triplets.shape[1]
    best = -1
    normal = np.zeros(3)
    offset = 0.0
    scored = 0
    while scored < total:
        m = min(batch, total - scored)
        count, nrm, off = score_hypotheses(
            points, triplets[:, scored : scored + m], stride, threshold
        )
        scored += m
        if count > best:
            best, normal, offset = count, nrm, off
        if best >= 0 and scored >= required_iterations(best / n_score, confidence):
            break
    if best < 0:
        return False, normal, offset, np.zeros(points.shape[0], np.bool_), 0
    inliers, n_in = plane_inliers(points, normal, offset, threshold)
    if n_in >= 3:
        centroid, vecs = principal(points, inliers, True)
        refit_n = vecs[:, 0].copy()
        refit_d = -(refit_n[0] * centroid[0] + refit_n[1] * centroid[1] + refit_n[2] * centroid[2])
        refit, n_refit = plane_inliers(points, refit_n, refit_d, threshold)
        if n_refit >= n_in:
            return True, refit_n, refit_d, refit, n_refit
    return True, normal, offset, inliers, n_in


@_jit
def grow_board(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    inliers: np.ndarray,
    threshold: float,
    min_points: int,
    rounds: int,
) -> tuple[np.ndarray, int, np.ndarray, float, np.ndarray]:
    """The board from the plane ``inliers``: their largest 8-connected component, its
    trimmed refit, then up to ``rounds`` of LO-RANSAC re-selection (the slab of the refit
    plane, its largest component) while the board grows. Returns (board (N,), count,
    normal, offset, in-plane axes (3, 2)); when the first component has fewer than
    ``min_points`` points only the mask and count are meaningful."""
    board = largest_component(rows, cols, inliers)
    n_board = 0
    for i in range(board.shape[0]):
        n_board += board[i]
    if n_board < max(min_points, 3):
        return board, n_board, np.zeros(3), 0.0, np.zeros((3, 2))
    normal, offset, in_plane = trimmed_fit(points, board, True, 1, 2.5)
    for _ in range(rounds):
        again, n_again = plane_inliers(points, normal, offset, threshold)
        if n_again <= n_board:  # its largest component cannot be larger
            break
        grown = largest_component(rows, cols, again)
        n_grown = 0
        for i in range(grown.shape[0]):
            n_grown += grown[i]
        if n_grown <= n_board:
            break
        board, n_board = grown, n_grown
        normal, offset, in_plane = trimmed_fit(points, board, True, 1, 2.5)
    return board, n_board, normal, offset, in_plane


@_jit
def planar_extent(points: np.ndarray, axes: np.ndarray) -> float:
    """Largest (max − min) extent of the points (N ≥ 1, 3) along the columns of ``axes``
    (3, k)."""
    best = 0.0
    for j in range(axes.shape[1]):
        lo = math.inf
        hi = -math.inf
        for i in range(points.shape[0]):
            v = points[i, 0] * axes[0, j] + points[i, 1] * axes[1, j] + points[i, 2] * axes[2, j]
            lo = min(lo, v)
            hi = max(hi, v)
        best = max(best, hi - lo)
    return best


@_jit
def _unit3(x: float, y: float, z: float) -> tuple[float, float, float]:
    k = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * k, y * k, z * k


@_jit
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
        if math.sqrt(z0 * z0 + z1 * z1 + z2 * z2) < 1e-9:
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


@_jit
def _project(p: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    d = p[0] * normal[0] + p[1] * normal[1] + p[2] * normal[2] + offset
    return p - d * normal


@_jit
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


@_jit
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


@_jit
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
    mean = np.zeros(3)
    count = 0
    for i in range(n):
        if dist[i] <= cut:
            mean += pts[i]
            count += 1
    mean /= count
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


@_jit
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
