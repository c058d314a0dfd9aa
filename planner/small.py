"""Small-array helpers for the planner's hot paths: the same floating-point operations as the
numpy functions they stand for, without their Python-level argument handling.

Each returns bit-identical results to its numpy counterpart on the inputs the planner passes
(1-D float64 vectors of a few elements; float bounds); ``tests/planner/test_small.py`` checks
that.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["cross3", "norm", "percentile"]


_F64 = np.dtype(np.float64)


def norm(x: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector ``x`` (n,) as a float: ``np.linalg.norm(x)``, which
    for float64 is ``sqrt(x · x)`` (other dtypes and shapes go to numpy)."""
    if x.dtype != _F64 or x.ndim != 1:
        return float(np.linalg.norm(x))
    return math.sqrt(float(x.dot(x)))


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` (3,) of two (3,) float64 vectors: its products and differences."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def percentile(x: np.ndarray, q: float) -> float:
    """``float(np.percentile(x, q))`` (its default, linear method) of a 1-D vector ``x`` (n,):
    the two order statistics around the virtual index ``(n - 1) q / 100`` by a partition, and
    numpy's interpolation between them (``b - (b - a)(1 - γ)`` for γ ≥ 0.5, else
    ``a + (b - a) γ``). Other dtypes, NaNs and the ends of the range go to numpy."""
    n = x.shape[0] if x.ndim == 1 else 0
    vi = (n - 1) * (q / 100)
    if x.dtype != _F64 or n < 2 or not 0.0 <= vi < n - 1 or np.isnan(x).any():
        return float(np.percentile(x, q))
    k = math.floor(vi)
    part = np.partition(x, (k, k + 1))
    a, b = float(part[k]), float(part[k + 1])
    gamma = vi - k
    diff = b - a
    if gamma >= 0.5:
        return b - diff * (1 - gamma)
    return a + diff * gamma
