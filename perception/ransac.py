"""RANSAC plane fit ``a x + b y + c z + d = 0`` (paper §4.2, eq. 1).

The paper fits a plane with RANSAC (PCL) and keeps its inliers. Made exact here:

* minimal samples (point triplets) are drawn a batch at a time from the caller's seeded
  generator and their planes computed with one vectorised cross product per batch
  (written per coordinate on a (3, N) view: ``np.cross`` costs more than the batch);
* hypotheses are scored a batch at a time with one matrix product per batch
  (``|N Pᵀ + d| < threshold`` over a ``(batch, S)`` array), on an evenly strided
  subset of at most ``score_points`` points (departure: preemptive scoring; 512 points
  estimate an inlier ratio to ±2 %, and the final inliers are counted on all points);
* adaptive termination: after each batch, stop once
  ``k ≥ log(1 − confidence) / log(1 − w³)`` hypotheses have been scored, ``w`` being the
  best inlier ratio so far (the standard Fischler–Bolles bound);
* the best hypothesis' inliers are refit by total least squares (the smallest
  eigenvector of their 3×3 scatter matrix, which equals the last right-singular vector
  of the centred points' SVD) and the inliers recomputed once with the refit plane. The
  3×3 eigenproblem is solved in closed form (:func:`_eigh3`, trigonometric eigenvalues,
  cross-product eigenvectors; ``np.linalg.eigh`` only when the smallest eigenvalue is
  not separated), which agrees with LAPACK to ~1e-15 and costs a few µs, not ~10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PlaneFit",
    "fit_plane_lstsq",
    "fit_plane_ransac",
    "fit_plane_trimmed",
    "principal_axes",
]


@dataclass(frozen=True, eq=False)
class PlaneFit:
    """A plane ``normal · p + offset = 0`` and its inlier mask over the input (N,) bool."""

    normal: np.ndarray
    offset: float
    inliers: np.ndarray


def fit_plane_lstsq(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total-least-squares plane through (N ≥ 3, 3) points [m]: (unit normal (3,), offset [m])."""
    centroid, vecs = principal_axes(points)
    normal = vecs[:, 0]
    return normal, float(-normal @ centroid)


def _cross(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: tuple, b: tuple) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _null_vector(
    a: float, b: float, c: float, d: float, e: float, f: float, lam: float
) -> tuple[tuple, float]:
    """Largest cross product of two rows of [[a b c] [b d e] [c e f]] − λ I (∝ its null
    vector when λ is a simple eigenvalue) and its squared norm."""
    r0, r1, r2 = (a - lam, b, c), (b, d - lam, e), (c, e, f - lam)
    best, best_sq = (0.0, 0.0, 0.0), -1.0
    for u in (_cross(r0, r1), _cross(r0, r2), _cross(r1, r2)):
        sq = _dot(u, u)
        if sq > best_sq:
            best, best_sq = u, sq
    return best, best_sq


def _eigh3(scatter: np.ndarray) -> np.ndarray | None:
    """Eigenvectors (3, 3) of a symmetric 3×3 matrix, columns by ascending eigenvalue, in
    closed form (trigonometric eigenvalues, eigenvectors from cross products of the rows
    of ``scatter − λ I``) — a few µs of scalar arithmetic instead of a LAPACK call. Returns
    None when the smallest eigenvalue is not clearly separated (the caller falls back to
    ``np.linalg.eigh``); the in-plane pair may be degenerate (any orthonormal pair is then
    as good as LAPACK's)."""
    (a, b, c), (_, d, e), (_, _, f) = scatter.tolist()
    q = (a + d + f) / 3.0
    p1 = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    if not (p2 > 0.0 and math.isfinite(p2)):
        return None
    p = math.sqrt(p2 / 6.0)
    ia, id_, if_ = (a - q) / p, (d - q) / p, (f - q) / p
    bb, cc, ee = b / p, c / p, e / p
    r = 0.5 * (ia * (id_ * if_ - ee * ee) - bb * (bb * if_ - ee * cc) + cc * (bb * ee - id_ * cc))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    lam_max = q + 2.0 * p * math.cos(phi)
    lam_min = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    lam_mid = 3.0 * q - lam_max - lam_min
    if not lam_mid - lam_min > 1e-9 * (lam_max - lam_min):
        return None

    n, n_sq = _null_vector(a, b, c, d, e, f, lam_min)
    if not n_sq > 0.0:
        return None
    s = 1.0 / math.sqrt(n_sq)
    n = (n[0] * s, n[1] * s, n[2] * s)
    u, _ = _null_vector(a, b, c, d, e, f, lam_max)
    k = _dot(u, n)  # Gram–Schmidt against n (exact when λ_max ≈ λ_mid leaves u arbitrary)
    u = (u[0] - k * n[0], u[1] - k * n[1], u[2] - k * n[2])
    u_sq = _dot(u, u)
    if not u_sq > 1e-24 * n_sq:  # degenerate in-plane pair: any perpendicular
        axis = (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0)
        u = _cross(n, axis)
        u_sq = _dot(u, u)
    s = 1.0 / math.sqrt(u_sq)
    u = (u[0] * s, u[1] * s, u[2] * s)
    v = _cross(u, n)
    return np.array([[n[0], v[0], u[0]], [n[1], v[1], u[1]], [n[2], v[2], u[2]]])


def _centroid(points: np.ndarray) -> np.ndarray:
    # ones @ P is one BLAS call; points.mean(axis=0) is a slow strided reduction.
    return np.ones(points.shape[0]) @ points / points.shape[0]


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) [m] and scatter eigenvectors (3, 3) of (N, 3) points, columns by
    ascending eigenvalue (column 0 is the total-least-squares plane normal)."""
    centroid = _centroid(points)
    centred = points - centroid
    scatter = centred.T @ centred
    vecs = _eigh3(scatter)
    if vecs is None:
        _, vecs = np.linalg.eigh(scatter)
    return centroid, vecs


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D float array via one ``np.partition`` (same value, less overhead)."""
    n = values.shape[0]
    h = n // 2
    if n % 2:
        return float(np.partition(values, h)[h])
    part = np.partition(values, (h - 1, h))
    return 0.5 * (float(part[h - 1]) + float(part[h]))


def fit_plane_trimmed(
    points: np.ndarray, iterations: int = 1, k_sigma: float = 2.5
) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane of (N ≥ 3, 3) points [m], refit ``iterations`` times on the points
    within ``k_sigma`` robust sigmas (1.4826 · MAD of the residuals) of the previous fit.

    Removes the bias of points that touch the plane's slab without belonging to the plane
    (a hand's surface curving through it).

    Returns:
        (unit normal (3,), offset [m], in-plane principal axes (3, 2)).
    """
    centroid, vecs = principal_axes(points)
    for _ in range(iterations):
        normal = vecs[:, 0]
        r = points @ normal
        r -= float(centroid @ normal)
        np.abs(r, out=r)
        keep = r <= k_sigma * 1.4826 * _median(r) + 1e-9
        kept = int(np.count_nonzero(keep))
        if kept < 3 or kept == keep.shape[0]:
            break
        centroid, vecs = principal_axes(points[keep])
    normal = vecs[:, 0]
    return normal, float(-normal @ centroid), vecs[:, 1:]


def _required_iterations(inlier_ratio: float, confidence: float) -> float:
    w3 = inlier_ratio**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return math.inf
    return math.log(1.0 - confidence) / math.log(1.0 - w3)


def fit_plane_ransac(
    points: np.ndarray,
    threshold_m: float,
    max_iterations: int,
    confidence: float,
    rng: np.random.Generator,
    batch_size: int = 32,
    score_points: int = 512,
) -> PlaneFit | None:
    """Fit the dominant plane of ``points`` (N, 3) [m].

    Args:
        points: (N, 3) points [m].
        threshold_m: inlier distance to the plane [m].
        max_iterations: most hypotheses drawn.
        confidence: probability in (0, 1) of having drawn one all-inlier sample at stop.
        rng: generator the samples come from (the only source of randomness).
        batch_size: hypotheses scored per matrix product.
        score_points: hypotheses are scored on an evenly strided subset of at most this
            many points (deterministic); the final inliers use all points.

    Returns:
        The refit plane and its inliers, or None with fewer than 3 points or when every
        sample was degenerate (collinear or repeated points).
    """
    n = points.shape[0]
    if n < 3:
        return None
    stride = max(1, -(-n // score_points))
    scoring_t = points[::stride].T.copy()  # (3, S): hypotheses × points products below
    n_score = scoring_t.shape[1]
    cols = points.T  # (3, N) view: per-coordinate gathers without an (m, 3) temporary
    best_count, best_normal, best_offset = -1, None, 0.0
    scored = 0
    while scored < max_iterations:
        m = min(batch_size, max_iterations - scored)
        idx = rng.integers(0, n, size=(3, m)).reshape(-1)  # rows: a, b, c of each triplet
        g = cols[:, idx]  # (3, 3m): coordinates of the triplets' points
        a = g[:, :m]
        u = g[:, m : 2 * m] - a
        v = g[:, 2 * m :] - a
        normals = np.empty((m, 3))  # rows: u × v, written per coordinate
        np.subtract(u[1] * v[2], u[2] * v[1], out=normals[:, 0])
        np.subtract(u[2] * v[0], u[0] * v[2], out=normals[:, 1])
        np.subtract(u[0] * v[1], u[1] * v[0], out=normals[:, 2])
        norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        scored += m
        good = norms > 1e-12
        n_good = int(np.count_nonzero(good))
        if n_good == 0:
            continue
        if n_good < m:
            normals, norms, a = normals[good], norms[good], a[:, good]
        normals /= norms[:, None]
        offsets = -np.einsum("ij,ji->i", normals, a)
        dist = normals @ scoring_t  # (m, S), rows contiguous
        dist += offsets[:, None]
        np.abs(dist, out=dist)
        counts = np.count_nonzero(dist < threshold_m, axis=1)
        j = int(np.argmax(counts))
        if counts[j] > best_count:
            best_count, best_normal, best_offset = int(counts[j]), normals[j], float(offsets[j])
        if scored >= _required_iterations(best_count / n_score, confidence):
            break
    if best_normal is None:
        return None
    inliers = np.abs(points @ best_normal + best_offset) < threshold_m
    n_in = int(np.count_nonzero(inliers))
    if n_in >= 3:
        normal, offset = fit_plane_lstsq(points[inliers])
        refit = np.abs(points @ normal + offset) < threshold_m
        if np.count_nonzero(refit) >= n_in:
            return PlaneFit(normal=normal, offset=offset, inliers=refit)
    return PlaneFit(normal=best_normal, offset=best_offset, inliers=inliers)
