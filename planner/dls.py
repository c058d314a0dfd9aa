"""One damped-least-squares step: the small IK solve the planner and the simulated person share."""

from __future__ import annotations

import numpy as np

__all__ = ["dls_step"]


def dls_step(jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray:
    """The joint step ``Jᵀ (J Jᵀ + λ² I)⁻¹ e`` (n,) that best reduces the task ``error`` (k,).

    ``jacobian`` (k, n): task rows over joint columns (positions [m] and, where stacked in,
    rotations [rad]); ``damping`` λ: the Levenberg-Marquardt damping (in the task's units),
    which keeps the step bounded near singularities. Solves the (k, k) system, not the (n, n)
    one, so it is cheap for a few task rows.
    """
    k = jacobian.shape[0]
    return jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping**2 * np.eye(k), error)
