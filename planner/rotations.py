"""Small rotation helpers on (3, 3) matrices (quaternions wxyz, MuJoCo's convention)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from planner.small import norm

__all__ = ["angle_between", "mat_to_quat", "quat_to_mat", "slerp"]


def mat_to_quat(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) wxyz of a rotation matrix (3, 3)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(-1))
    return q


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (4,) wxyz."""
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(quat, dtype=float))
    return m.reshape(3, 3)


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle [rad] between rotations ``a`` and ``b`` (3, 3)."""
    c = (float((a * b).sum()) - 1.0) / 2.0  # trace(a.T @ b); the same reduction as np.sum
    return math.acos(min(1.0, max(-1.0, c)))


def slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Rotation (3, 3) a ``fraction`` in [0, 1] of the way from ``a`` to ``b`` (3, 3)."""
    if fraction <= 0.0:
        return np.array(a, dtype=float)
    if fraction >= 1.0:
        return np.array(b, dtype=float)
    qa, qb = mat_to_quat(a), mat_to_quat(b)
    d = float(qa @ qb)
    if d < 0.0:
        qb, d = -qb, -d
    if d > 0.9995:
        q = qa + fraction * (qb - qa)
    else:
        theta = math.acos(d)
        s = math.sin(theta)
        q = (math.sin((1.0 - fraction) * theta) * qa + math.sin(fraction * theta) * qb) / s
    return quat_to_mat(q / norm(q))
