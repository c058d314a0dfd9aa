"""Small-array helpers for the planner's hot paths: the same floating-point operations as the
numpy functions they stand for, without their Python-level argument handling.

Each returns bit-identical results to its numpy counterpart on the inputs the planner passes
(1-D float64 vectors of a few elements; float bounds); ``tests/planner/test_small.py`` checks
that.
"""

from __future__ import annotations

import math

import numpy as np
from numpy._core import umath

__all__ = ["clip", "norm"]

# What np.clip calls for float arrays with both bounds (numpy._core._methods._clip).
_clip_ufunc = umath.clip  # type: ignore[attr-defined]


_F64 = np.dtype(np.float64)


def norm(x: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector ``x`` (n,) as a float: ``np.linalg.norm(x)``, which
    for float64 is ``sqrt(x · x)`` (other dtypes and shapes go to numpy)."""
    if x.dtype != _F64 or x.ndim != 1:
        return float(np.linalg.norm(x))
    return math.sqrt(float(x.dot(x)))


def clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``np.clip(x, lo, hi)`` for float64 arrays with both bounds given (a new array)."""
    result: np.ndarray = _clip_ufunc(x, lo, hi)
    return result
