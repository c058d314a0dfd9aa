"""Low-pass filter of the perceived grasp frame (position EMA, rotation slerp), with a latch."""

from __future__ import annotations

import math

import numpy as np

from planner.rotations import slerp

__all__ = ["GraspTargetFilter"]


class GraspTargetFilter:
    """First-order filter of a grasp frame so the gripper does not chase perception noise.

    Each update moves the estimate a fraction ``1 − exp(−dt/tau)`` toward the measurement:
    linearly in position, by slerp in rotation. The grasp is symmetric under a 180° turn about
    its z axis (the 2F-85 closes either way), so a measurement whose x axis points against the
    estimate's is turned before filtering. While :attr:`latched`, updates are ignored.
    """

    def __init__(self, tau_s: float) -> None:
        """``tau_s``: time constant [s]; 0 passes measurements through."""
        self.tau_s = float(tau_s)
        self.position: np.ndarray | None = None
        self.rotation: np.ndarray | None = None
        self.latched = False

    def reset(self) -> None:
        """Forget the estimate and release the latch."""
        self.position, self.rotation, self.latched = None, None, False

    @property
    def valid(self) -> bool:
        """True once an estimate exists."""
        return self.position is not None

    def update(self, position: np.ndarray, rotation: np.ndarray, dt_s: float) -> None:
        """Fold in a measured grasp ``position`` (3,) [m], ``rotation`` (3, 3), ``dt_s`` [s]."""
        if self.latched:
            return
        rot = np.array(rotation, dtype=float)
        if self.position is None or self.rotation is None:
            self.position, self.rotation = np.array(position, dtype=float), rot
            return
        if float(rot[:, 0] @ self.rotation[:, 0]) < 0.0:
            rot[:, 0] *= -1.0
            rot[:, 1] *= -1.0
        alpha = 1.0 if self.tau_s == 0.0 else 1.0 - math.exp(-dt_s / self.tau_s)
        self.position = self.position + alpha * (np.asarray(position) - self.position)
        self.rotation = slerp(self.rotation, rot, alpha)
