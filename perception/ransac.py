"""RANSAC plane fit ``a x + b y + c z + d = 0`` (paper §4.2, eq. 1).

The paper fits a plane with RANSAC (PCL) and keeps its inliers. Made exact here:

* minimal samples (point triplets) are drawn a batch at a time from the caller's seeded
  generator and their planes computed with one vectorised cross product per batch;
* hypotheses are scored a batch at a time with one matrix product per batch
  (``|P nᵀ + d| < threshold`` over an ``(N, batch)`` array), on an evenly strided
  subset of at most ``score_points`` points (departure: preemptive scoring; 512 points
  estimate an inlier ratio to ±2 %, and the final inliers are counted on all points);
* adaptive termination: after each batch, stop once
  ``k ≥ log(1 − confidence) / log(1 − w³)`` hypotheses have been scored, ``w`` being the
  best inlier ratio so far (the standard Fischler–Bolles bound);
* the best hypothesis' inliers are refit by total least squares (the smallest
  eigenvector of their 3×3 scatter matrix, which equals the last right-singular vector
  of the centred points' SVD) and the inliers recomputed once with the refit plane.
"""

from __future__ import annotations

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


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) [m] and scatter eigenvectors (3, 3) of (N, 3) points, columns by
    ascending eigenvalue (column 0 is the total-least-squares plane normal)."""
    centroid = points.mean(axis=0)
    scatter = points.T @ points - points.shape[0] * np.outer(centroid, centroid)
    _, vecs = np.linalg.eigh(scatter)
    return centroid, vecs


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
        r = np.abs((points - centroid) @ vecs[:, 0])
        keep = r <= k_sigma * 1.4826 * float(np.median(r)) + 1e-9
        if np.count_nonzero(keep) < 3 or np.all(keep):
            break
        centroid, vecs = principal_axes(points[keep])
    normal = vecs[:, 0]
    return normal, float(-normal @ centroid), vecs[:, 1:]


def _required_iterations(inlier_ratio: float, confidence: float) -> float:
    w3 = inlier_ratio**3
    if w3 >= 1.0:
        return 1.0
    if w3 <= 0.0:
        return np.inf
    return float(np.log(1.0 - confidence) / np.log(1.0 - w3))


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
    scoring = points[::stride]
    n_score = scoring.shape[0]
    best_count, best_normal, best_offset = -1, None, 0.0
    scored = 0
    while scored < max_iterations:
        m = min(batch_size, max_iterations - scored)
        idx = rng.integers(0, n, size=(3, m))
        a, b, c = points[idx[0]], points[idx[1]], points[idx[2]]
        normals = np.cross(b - a, c - a)
        norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        scored += m
        good = norms > 1e-12
        if not np.any(good):
            continue
        normals = normals[good] / norms[good, None]
        offsets = -np.einsum("ij,ij->i", normals, a[good])
        dist = scoring @ normals.T
        dist += offsets
        counts = np.count_nonzero(np.abs(dist) < threshold_m, axis=0)
        j = int(np.argmax(counts))
        if counts[j] > best_count:
            best_count, best_normal, best_offset = int(counts[j]), normals[j], float(offsets[j])
        if scored >= _required_iterations(best_count / n_score, confidence):
            break
    if best_normal is None:
        return None
    inliers = np.abs(points @ best_normal + best_offset) < threshold_m
    if np.count_nonzero(inliers) >= 3:
        normal, offset = fit_plane_lstsq(points[inliers])
        refit = np.abs(points @ normal + offset) < threshold_m
        if np.count_nonzero(refit) >= np.count_nonzero(inliers):
            return PlaneFit(normal=normal, offset=offset, inliers=refit)
    return PlaneFit(normal=best_normal, offset=best_offset, inliers=inliers)
