"""Plane-coefficient filter across frames (paper §5 "approaches not used", now used).

:class:`PlaneFilter` smooths the board plane with an EMA on the sign-aligned unit normal
and the offset, and restarts from the new measurement when it differs from the filtered
plane by more than ``reset_angle_deg`` or ``reset_offset_m`` (measured at the new board
centroid) — the board really moved, so old measurements must not drag it back.
The skeleton filter lives in :mod:`perception.skeleton`.
"""

from __future__ import annotations

import math

import numpy as np

from perception.types import Plane

__all__ = ["PlaneFilter"]


class PlaneFilter:
    """EMA of plane coefficients with a change-detecting reset.

    Args:
        smoothing: EMA weight of the new plane, in (0, 1] (1 = no smoothing).
        reset_angle_deg: normal change above which the filter restarts [deg].
        reset_offset_m: distance of the new centroid to the filtered plane above which
            the filter restarts [m].
    """

    def __init__(self, smoothing: float, reset_angle_deg: float, reset_offset_m: float) -> None:
        self.smoothing = float(smoothing)
        self.cos_reset = float(np.cos(np.deg2rad(reset_angle_deg)))
        self.reset_offset_m = float(reset_offset_m)
        self.reset()

    def reset(self) -> None:
        """Forget the filtered plane."""
        self._normal: list[float] | None = None
        self._offset = 0.0

    def update(self, plane: Plane, centroid: np.ndarray) -> Plane:
        """Filter a new measurement ``plane`` whose support has centroid (3,) [m]."""
        # 3-vectors as Python floats: numpy's per-call overhead is most of this update
        n, d = plane.normal.tolist(), plane.offset
        if self._normal is not None:
            f = self._normal
            if n[0] * f[0] + n[1] * f[1] + n[2] * f[2] < 0.0:
                n, d = [-n[0], -n[1], -n[2]], -d
            c = centroid.tolist()
            moved = (
                n[0] * f[0] + n[1] * f[1] + n[2] * f[2] < self.cos_reset
                or abs(c[0] * f[0] + c[1] * f[1] + c[2] * f[2] + self._offset) > self.reset_offset_m
            )
            if not moved:
                a = self.smoothing
                m = [a * n[i] + (1.0 - a) * f[i] for i in range(3)]
                norm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
                n = [m[i] / norm for i in range(3)]
                d = (a * d + (1.0 - a) * self._offset) / norm
        self._normal, self._offset = n, d
        return Plane(normal=np.array(n), offset=d, inlier_count=plane.inlier_count)
