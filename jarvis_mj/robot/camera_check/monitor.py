"""The camera checks over an episode (:class:`CameraMonitor`): when a check is due, what a
pass, a verification or a failure does to the believed pose, and whether perception may be
trusted meanwhile."""

from __future__ import annotations

import math
import time

import numpy as np

from jarvis_mj.robot.camera_check.fit import CameraCheck, CameraCheckResult, DepthReader, pose_error
from perception import Box

__all__ = ["CameraMonitor"]


class CameraMonitor:
    """Camera checks over an episode: correct the believed pose, verify it, and say whether
    perception may be trusted (:attr:`calibrated`).

    The first check searches coarsely (a knocked camera); a check whose fit is good (enough
    inliers, small residual) is kept as the estimate even if it had not quite converged, so
    the next one (``retry_s`` later) refines it; a converged one makes the camera
    ``calibrated``, verified every ``recheck_s``. A calibrated camera whose check no longer
    fits at all (the camera moved again) is uncalibrated: the loop holds still again.

    Attributes:
        correction: (4, 4) corrected = correction @ believed (world frame).
        calibrated: the last check passed (or a verification did not fail outright).
        last: the last check's result.
        checks, failures: how many checks ran, and how many did not pass.
        check_ms: wall time of each check [ms].
        rays: pixels measured by each check.
    """

    def __init__(self, check: CameraCheck) -> None:
        self.check = check
        self.correction = np.eye(4)
        self.calibrated = False
        self.last: CameraCheckResult | None = None
        self.checks = 0
        self.failures = 0
        self.check_ms: list[float] = []
        self.rays: list[int] = []
        self._next_t = -math.inf
        self._estimated = False

    def corrected(self, believed: np.ndarray) -> np.ndarray:
        """The pose the robot uses: the believed calibration with the correction applied."""
        return self.correction @ believed

    def due(self, t: float) -> bool:
        """Whether a check is due at time ``t`` [s]."""
        return t >= self._next_t

    def update(
        self,
        t: float,
        q_measured: np.ndarray,
        believed: np.ndarray,
        read: DepthReader,
        exclude: Box | None = None,
    ) -> str | None:
        """Run a check at time ``t`` [s] on the robot at ``q_measured`` (7,), the believed
        calibration ``believed`` (4, 4) and the depth ``read``er, leaving out the points in
        ``exclude``; returns an event text when the state changes.

        A verification of a calibrated camera that agrees with it within
        ``recheck_tolerance_deg`` / ``recheck_tolerance_m`` leaves the correction as it is
        (the checks near the person see fewer of the robot's points: they verify, they do not
        re-estimate); one that fits elsewhere moves it (the camera moved again)."""
        cfg = self.check.config
        t0 = time.perf_counter()
        res = self.check.run(
            q_measured,
            self.corrected(believed),
            read,
            calibrated_position=believed[:3, 3],
            coarse=not self._estimated,
            recheck=self.calibrated,
            exclude=exclude,
        )
        self.check_ms.append((time.perf_counter() - t0) * 1e3)
        self.rays.append(res.pixels)
        self.checks += 1
        self.last = res
        was = self.calibrated
        fits = res.inliers >= cfg.min_inliers and res.rms_m <= cfg.max_rms_m
        if (
            was
            and fits
            and res.correction_deg <= cfg.recheck_tolerance_deg
            and res.correction_m <= cfg.recheck_tolerance_m
        ):
            self._next_t = t + cfg.recheck_s
            return None  # verified: the calibration stands
        if fits:
            self.correction = res.world_from_camera @ np.linalg.inv(believed)
            self._estimated = True
        if res.ok:
            self.calibrated = True
            self._next_t = t + cfg.recheck_s
            if not was:
                total_deg, total_m = pose_error(believed, self.corrected(believed))
                return (
                    f"camera check: calibrated, corrected by {total_deg:.2f} deg, "
                    f"{total_m * 1e3:.1f} mm (residual {res.rms_m * 1e3:.1f} mm, "
                    f"{res.inliers} robot points)"
                )
            return None
        self.failures += 1
        self._next_t = t + cfg.retry_s
        if was and fits:
            return None  # a verification that fits but has not settled: the estimate moved on
        self.calibrated = False
        if not fits:
            self._estimated = False  # search coarsely again
        if was or self.failures == 1:
            return f"camera check failed: {res.why}; holding still"
        return None
