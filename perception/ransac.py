"""RANSAC plane fit ``a x + b y + c z + d = 0`` (paper §4.2, eq. 1).

The paper fits a plane with RANSAC (PCL) and keeps its inliers. Made exact here:

* minimal samples (point triplets) are drawn from the caller's seeded generator, all
  ``max_iterations`` of them in one ``rng.integers`` call (so a frame consumes the same
  amount of the stream whatever the data), and scored a batch at a time in a compiled
  loop (:func:`perception._ransac_kernels.ransac_fit`) on an evenly strided subset of at
  most ``score_points`` points (departure: preemptive scoring; 512 points estimate an
  inlier ratio to ±2 %, and the final inliers are counted on all points);
* adaptive termination: after each batch, stop once
  ``k ≥ log(1 − confidence) / log(1 − w³)`` hypotheses have been scored, ``w`` being the
  best inlier ratio so far (the standard Fischler–Bolles bound);
* the best hypothesis' inliers are refit by total least squares (the smallest
  eigenvector of their 3×3 scatter matrix, which equals the last right-singular vector
  of the centred points' SVD) and the inliers recomputed once with the refit plane. The
  3×3 eigenproblem is solved in closed form (:func:`perception._ransac_kernels.eigh3`,
  trigonometric eigenvalues, cross-product eigenvectors; LAPACK's ``eigh`` only when the
  smallest eigenvalue is not separated), which agrees with LAPACK to ~1e-15.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception import _ransac_kernels
from perception.errors import PerceptionError
from perception.types import index_view, points_view

__all__ = [
    "PlaneFit",
    "centroid_unchecked",
    "fit_plane_lstsq",
    "fit_plane_ransac",
    "fit_plane_ransac_unchecked",
    "fit_plane_trimmed",
    "principal_axes",
]


_NO_MASK = np.zeros(1, dtype=bool)


def _as_points(points: np.ndarray, min_rows: int = 0) -> np.ndarray:
    arr = points_view("points", points, min_rows)
    if not np.isfinite(arr).all():
        raise PerceptionError("points must be finite (drop pixels without a return first)")
    return arr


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


def _eigh3(scatter: np.ndarray) -> np.ndarray | None:
    """Eigenvectors (3, 3) of a symmetric 3×3 matrix, columns by ascending eigenvalue, in
    closed form (:func:`perception._ransac_kernels.eigh3`); None when the smallest
    eigenvalue is not clearly separated (the callers then use ``np.linalg.eigh``)."""
    ok, vecs = _ransac_kernels.eigh3(np.ascontiguousarray(scatter, dtype=np.float64))
    return vecs if ok else None


def centroid_unchecked(points: np.ndarray) -> np.ndarray:
    """Centroid (3,) [m] of (N ≥ 1, 3) float64 ``points``, without input checks.

    The caller guarantees the shape (the Perceiver passes its board points); an empty
    array gives NaN rather than an error.
    """
    # ones @ P is one BLAS call; points.mean(axis=0) is a slow strided reduction.
    return np.ones(points.shape[0]) @ points / points.shape[0]


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) [m] and scatter eigenvectors (3, 3) of (N, 3) points, columns by
    ascending eigenvalue (column 0 is the total-least-squares plane normal)."""
    return _ransac_kernels.principal(_as_points(points, 1), _NO_MASK, False)


def fit_plane_trimmed(
    points: np.ndarray,
    iterations: int = 1,
    k_sigma: float = 2.5,
    mask: np.ndarray | None = None,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane of (N ≥ 3, 3) points [m], refit ``iterations`` times on the points
    within ``k_sigma`` robust sigmas (1.4826 · MAD of the residuals) of the previous fit.

    Removes the bias of points that touch the plane's slab without belonging to the plane
    (a hand's surface curving through it). ``mask`` (N,) bool, if given, selects the points
    fitted (at least 3), sparing the caller a copy.

    Returns:
        (unit normal (3,), offset [m], in-plane principal axes (3, 2)).
    """
    points = _as_points(points, 3)
    if mask is None:
        use, mask = False, _NO_MASK
    else:
        use, mask = True, index_view("mask", mask, points.shape[0], np.bool_)
        if np.count_nonzero(mask) < 3:
            raise PerceptionError("mask must select at least 3 points")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 0:
        raise PerceptionError(f"iterations must be an integer >= 0; got {iterations!r}")
    normal, offset, in_plane = _ransac_kernels.trimmed_fit(
        points, mask, use, iterations, float(k_sigma)
    )
    return normal, float(offset), in_plane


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
    for name, value in (
        ("max_iterations", max_iterations),
        ("batch_size", batch_size),
        ("score_points", score_points),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise PerceptionError(f"{name} must be an integer >= 1; got {value!r}")
    if not (
        isinstance(threshold_m, float | int) and math.isfinite(threshold_m) and threshold_m > 0
    ):
        raise PerceptionError(f"threshold_m must be a finite number > 0; got {threshold_m!r}")
    if not (isinstance(confidence, float | int) and 0 < confidence < 1):
        raise PerceptionError(f"confidence must be in (0, 1); got {confidence!r}")
    return fit_plane_ransac_unchecked(
        _as_points(points), threshold_m, max_iterations, confidence, rng, batch_size, score_points
    )


def fit_plane_ransac_unchecked(
    points: np.ndarray,
    threshold_m: float,
    max_iterations: int,
    confidence: float,
    rng: np.random.Generator,
    batch_size: int,
    score_points: int,
) -> PlaneFit | None:
    """Fast path of :func:`fit_plane_ransac` (same arguments and result) that skips every
    input check.

    The caller guarantees ``points`` is (N, 3) float64, C-contiguous and finite (an AoI
    cloud from :func:`perception.aoi.crop_aoi` is) and the parameters are in the ranges
    :func:`fit_plane_ransac` checks (a :class:`~perception.PerceptionConfig` validates
    them). Draws the same samples from ``rng`` as :func:`fit_plane_ransac`.
    """
    n = points.shape[0]
    if n < 3:
        return None
    stride = max(1, -(-n // score_points))
    triplets = rng.integers(0, n, size=(3, max_iterations))  # rows: a, b, c of each triplet
    found, normal, offset, inliers, _ = _ransac_kernels.ransac_fit(
        points, triplets, stride, threshold_m, confidence, batch_size
    )
    if not found:
        return None
    return PlaneFit(normal=normal, offset=float(offset), inliers=inliers)
