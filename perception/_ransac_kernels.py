"""Compiled loops of the RANSAC stage (:mod:`perception.ransac`); see :mod:`perception._jit`.

* :func:`score_hypotheses`, :func:`plane_inliers`, :func:`required_iterations`,
  :func:`ransac_fit` – triplet planes, their scoring on a strided subset, the adaptive
  stop, the inliers and the least-squares refit (replaces the (batch, S) scoring product);
  (a hypothesis stops being scored once it cannot beat the best so far, :func:`_score_range`);
* :func:`moments`, :func:`eigh3`, :func:`principal` – centroid, centred scatter and its
  closed-form 3×3 eigenvectors (LAPACK fallback); :func:`_principal_of` the same of an
  index list;
* :func:`median_inplace` – numba's ``np.median`` quickselect, in place on a scratch buffer;
* :func:`trimmed_fit` – the MAD-trimmed least-squares refit.

No input checks: the public functions of :mod:`perception.ransac` check, then call these.
:func:`plane_inliers` and :func:`trimmed_fit` are also called by
:func:`perception._segment_kernels.grow_board` (segmentation is the stage above).
"""

from __future__ import annotations

import math

import numpy as np

from perception._jit import jit

_SCORE_BLOCK = 128  # points scored between checks that a hypothesis can still win


@jit
def _scored_coords(points: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ``stride``-th point's x, y and z as three contiguous arrays: the scoring loop
    over them is branch-free and LLVM vectorises it (the same arithmetic per point, so
    the same counts)."""
    n_score = -(-points.shape[0] // stride)
    xs = np.empty(n_score)
    ys = np.empty(n_score)
    zs = np.empty(n_score)
    for k in range(n_score):
        i = k * stride
        xs[k], ys[k], zs[k] = points[i, 0], points[i, 1], points[i, 2]
    return xs, ys, zs


@jit
def _score_range(
    points: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    zs: np.ndarray,
    idx: np.ndarray,
    start: int,
    stop: int,
    threshold: float,
    bar: int,
) -> tuple[int, np.ndarray, float]:
    """The best of the triplet hypotheses ``idx[:, start:stop]`` (non-negative, taken
    modulo N = ``points.shape[0]``) that score more than ``bar`` inliers
    ``|n·p + d| < threshold`` among the scored points ``xs``, ``ys``, ``zs``
    (:func:`_scored_coords`). Returns (its count, normal (3,), offset), or (``bar``,
    zeros, 0) when none does. Ties keep the first; degenerate triplets (normalised cross
    product norm <= 1e-12) are skipped.

    A hypothesis stops being scored once it cannot score more than the best so far (its
    count plus the points left to score is at most that): it could not be chosen, and
    the chosen one's count is the full count, so the result is the full scoring's.
    """
    n_score = xs.shape[0]
    n = points.shape[0]
    best = bar
    best_n = np.zeros(3)
    best_d = 0.0
    for j in range(start, stop):
        # a triplet's indices modulo the points (the identity on indices below N): raw
        # draws are reduced only for the hypotheses scored
        a, b, c = idx[0, j] % n, idx[1, j] % n, idx[2, j] % n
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
        for k in range(0, n_score, _SCORE_BLOCK):
            # a block as slices: LLVM vectorises the count over them (over a range of
            # indices it does not)
            xb, yb, zb = (
                xs[k : k + _SCORE_BLOCK],
                ys[k : k + _SCORE_BLOCK],
                zs[k : k + _SCORE_BLOCK],
            )
            c = 0
            for t in range(xb.shape[0]):
                c += abs(nx * xb[t] + ny * yb[t] + nz * zb[t] + d) < threshold
            count += c
            if count + (n_score - k - xb.shape[0]) <= best:  # it cannot win any more
                break
        if count > best:
            best = count
            best_n[0], best_n[1], best_n[2] = nx, ny, nz
            best_d = d
    return best, best_n, best_d


@jit
def score_hypotheses(
    points: np.ndarray, idx: np.ndarray, stride: int, threshold: float
) -> tuple[int, np.ndarray, float]:
    """Best of the triplet hypotheses ``idx`` (3, m) over ``points`` (N, 3).

    Each triplet's plane (normalised cross product; degenerate ones, norm <= 1e-12, are
    skipped) is scored by its inlier count ``|n·p + d| < threshold`` over every
    ``stride``-th point. Returns (best count, normal (3,), offset); count -1 when every
    triplet was degenerate. Ties keep the first.
    """
    xs, ys, zs = _scored_coords(points, stride)
    return _score_range(points, xs, ys, zs, idx, 0, idx.shape[1], threshold, -1)


@jit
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


@jit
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


@jit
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


@jit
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


@jit
def principal(
    points: np.ndarray, mask: np.ndarray, use_mask: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and scatter eigenvectors (3, 3), ascending, of the (masked) points."""
    _, centroid, scatter = moments(points, mask, use_mask)
    ok, vecs = eigh3(scatter)
    if not ok:
        _, vecs = np.linalg.eigh(scatter)
    return centroid, vecs


@jit
def _moments_of(points: np.ndarray, idx: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(centroid (3,), centred scatter (3, 3)) of the points ``idx[:m]`` (m ≥ 1, increasing),
    two-pass: the same sums in the same order as :func:`moments` of their mask."""
    sx = sy = sz = 0.0
    for k in range(m):
        i = idx[k]
        sx += points[i, 0]
        sy += points[i, 1]
        sz += points[i, 2]
    centroid = np.empty(3)
    centroid[0], centroid[1], centroid[2] = sx / m, sy / m, sz / m
    xx = xy = xz = yy = yz = zz = 0.0
    for k in range(m):
        i = idx[k]
        x = points[i, 0] - centroid[0]
        y = points[i, 1] - centroid[1]
        z = points[i, 2] - centroid[2]
        xx += x * x
        xy += x * y
        xz += x * z
        yy += y * y
        yz += y * z
        zz += z * z
    scatter = np.empty((3, 3))
    scatter[0, 0], scatter[0, 1], scatter[0, 2] = xx, xy, xz
    scatter[1, 0], scatter[1, 1], scatter[1, 2] = xy, yy, yz
    scatter[2, 0], scatter[2, 1], scatter[2, 2] = xz, yz, zz
    return centroid, scatter


@jit
def _principal_of(points: np.ndarray, idx: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`principal` of the points ``idx[:m]`` (m ≥ 1, increasing): the same result as
    of their mask, without the passes over the points left out."""
    centroid, scatter = _moments_of(points, idx, m)
    ok, vecs = eigh3(scatter)
    if not ok:
        _, vecs = np.linalg.eigh(scatter)
    return centroid, vecs


@jit
def _partition(a: np.ndarray, low: int, high: int) -> int:
    """Partition ``a[low:high + 1]`` in place around the median of its first, middle and
    last entries; returns the pivot's final index (numba's ``np.median`` step, the same
    swaps, so the same order statistics come out, NaN included)."""
    mid = (low + high) >> 1
    if a[mid] < a[low]:
        a[low], a[mid] = a[mid], a[low]
    if a[high] < a[mid]:
        a[high], a[mid] = a[mid], a[high]
    if a[mid] < a[low]:
        a[low], a[mid] = a[mid], a[low]
    pivot = a[mid]
    a[high], a[mid] = a[mid], a[high]
    i = low
    j = high - 1
    while True:
        while i < high and a[i] < pivot:
            i += 1
        while j >= low and pivot < a[j]:
            j -= 1
        if i >= j:
            break
        a[i], a[j] = a[j], a[i]
        i += 1
        j -= 1
    a[i], a[high] = a[high], a[i]
    return i


@jit
def _select(a: np.ndarray, k: int, low: int, high: int) -> float:
    """The ``k``-th smallest entry of ``a[low:high + 1]``, partitioning it in place."""
    i = _partition(a, low, high)
    while i != k:
        if i < k:
            low = i + 1
        else:
            high = i - 1
        i = _partition(a, low, high)
    return a[k]


@jit
def median_inplace(a: np.ndarray, n: int) -> float:
    """``np.median(a[:n])`` computed in place (``a[:n]`` is reordered): quickselect of the
    middle entry, or the mean of the middle two, as numba's ``np.median`` does on its copy
    (the same values; NaN for n = 0)."""
    if n == 0:
        return np.nan
    half = n >> 1
    if n & 1:
        return _select(a, half, 0, n - 1)
    k, low, high = half - 1, 0, n - 1
    while True:  # the k-th and (k + 1)-th together
        i = _partition(a, low, high)
        if i < k:
            low = i + 1
        elif i > k + 1:
            high = i - 1
        elif i == k:
            _select(a, k + 1, i + 1, high)
            break
        else:
            _select(a, k, low, i - 1)
            break
    return (a[k] + a[k + 1]) / 2


@jit
def trimmed_fit(
    points: np.ndarray, mask: np.ndarray, use_mask: bool, iterations: int, k_sigma: float
) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane of the (masked, ≥ 3) points refit ``iterations`` times on those
    within ``k_sigma`` robust sigmas (1.4826 · MAD of the residuals) of the previous fit.
    Returns (unit normal (3,), offset, in-plane axes (3, 2)).

    The fitted points travel as index lists (each fit reads only them) and the median is
    taken in place on a scratch copy of the residuals (:func:`median_inplace`): the
    arithmetic of the masked moments and of ``np.median``, without their passes and copy.
    """
    n = points.shape[0]
    sel = np.empty(n, np.int64)  # indices of the points fitted
    m = 0
    for i in range(n):
        if not use_mask or mask[i]:
            sel[m] = i
            m += 1
    if m == 0:
        centroid, vecs = principal(points, mask, use_mask)
    else:
        centroid, vecs = _principal_of(points, sel, m)
    resid = np.empty(m)
    scratch = np.empty(m)
    keep = np.empty(m, np.int64)  # indices of the points kept, increasing
    for _ in range(iterations):
        nx, ny, nz = vecs[0, 0], vecs[1, 0], vecs[2, 0]
        d = nx * centroid[0] + ny * centroid[1] + nz * centroid[2]
        for k in range(m):
            i = sel[k]
            r = abs(nx * points[i, 0] + ny * points[i, 1] + nz * points[i, 2] - d)
            resid[k] = r
            scratch[k] = r
        cut = k_sigma * 1.4826 * median_inplace(scratch, m) + 1e-9
        kept = 0
        for k in range(m):
            if resid[k] <= cut:
                keep[kept] = sel[k]
                kept += 1
        if kept < 3 or kept == m:
            break
        centroid, vecs = _principal_of(points, keep, kept)
    normal = vecs[:, 0].copy()
    offset = -(normal[0] * centroid[0] + normal[1] * centroid[1] + normal[2] * centroid[2])
    return normal, offset, vecs[:, 1:].copy()


@jit
def required_iterations(inlier_ratio: float, confidence: float) -> float:
    """Fischler–Bolles bound: hypotheses needed to draw one all-inlier triplet with
    probability ``confidence`` at inlier ratio ``inlier_ratio``."""
    w3 = inlier_ratio**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return math.inf
    return math.log(1.0 - confidence) / math.log(1.0 - w3)


@jit
def ransac_fit(
    points: np.ndarray,
    triplets: np.ndarray,
    stride: int,
    threshold: float,
    confidence: float,
    batch: int,
) -> tuple[bool, np.ndarray, float, np.ndarray, int]:
    """RANSAC over the pre-drawn ``triplets`` (3, K) (non-negative point indices, taken
    modulo N: a caller passes raw draws, only the hypotheses scored are reduced) with
    adaptive termination after each ``batch`` of hypotheses, then the least-squares refit
    on the best one's inliers (kept when it has at least as many). Returns (found,
    normal, offset, inliers (N,), count); found is False when every triplet was
    degenerate."""
    xs, ys, zs = _scored_coords(points, stride)  # once for every batch
    n_score = xs.shape[0]
    total = triplets.shape[1]
    best = -1
    normal = np.zeros(3)
    offset = 0.0
    scored = 0
    while scored < total:
        m = min(batch, total - scored)
        # only a hypothesis beating the best so far can change the result
        count, nrm, off = _score_range(
            points, xs, ys, zs, triplets, scored, scored + m, threshold, best
        )
        scored += m
        if count > best:
            best, normal, offset = count, nrm, off
        if best >= 0 and scored >= required_iterations(best / n_score, confidence):
            break
    n = points.shape[0]
    if best < 0:
        return False, normal, offset, np.zeros(n, np.bool_), 0
    # the best plane's inliers as an index list (the refit reads only them); as a mask
    # only when they are the answer
    idx = np.empty(n, np.int64)
    n_in = 0
    for i in range(n):
        dist = normal[0] * points[i, 0] + normal[1] * points[i, 1] + normal[2] * points[i, 2]
        idx[n_in] = i
        n_in += abs(dist + offset) < threshold
    if n_in >= 3:
        centroid, vecs = _principal_of(points, idx, n_in)
        refit_n = vecs[:, 0].copy()
        refit_d = -(refit_n[0] * centroid[0] + refit_n[1] * centroid[1] + refit_n[2] * centroid[2])
        refit, n_refit = plane_inliers(points, refit_n, refit_d, threshold)
        if n_refit >= n_in:
            return True, refit_n, refit_d, refit, n_refit
    inliers = np.zeros(n, np.bool_)
    for k in range(n_in):
        inliers[idx[k]] = True
    return True, normal, offset, inliers, n_in
