"""The camera checks over an episode (:class:`CameraMonitor`): when a check is due, what a
pass, a verification or a failure does to the believed pose, and whether perception may be
trusted meanwhile."""

from __future__ import annotations

import math
import time

import numpy as np

from jarvis_mj.robot.camera_check.fit import CameraCheck, CameraCheckResult, DepthReader, pose_error
from perception import Box

__all__ = ["EVIDENCE_FACTOR", "CameraMonitor"]

EVIDENCE_FACTOR = 2.0
"""While the installed calibration is used unverified, a check that does not fit ends the trust
in it only with the robot this many times ``min_inliers`` cells in view: at the edge of the
image about four in five of the robot's cells fit (``sensors`` seed 69: 136 of 167 as the arm
came into view, then 170 of 207 a check later), so a check there can fall short with a good
calibration."""


class CameraMonitor:
    """Camera checks over an episode: correct the believed pose, verify it, and say whether
    perception may be trusted (:attr:`calibrated`).

    The first check searches coarsely (a knocked camera); a check whose fit is good (enough
    inliers, small residual) is kept as the estimate even if it had not quite converged, so
    the next one (``retry_s`` later) refines it; a converged one makes the camera
    ``calibrated``, verified every ``recheck_s``. A calibrated camera whose check no longer
    fits at all (the camera moved again) is uncalibrated: the loop holds still again.

    A check can only contradict a calibration where the robot is in the camera's view: a
    camera placed so that the robot's model, seen from the believed pose, shows fewer than
    ``min_inliers`` cells (a camera high over the handover zone sees the arm at its ready
    pose only at the edge of the image, if at all) measures nothing
    (:attr:`CameraCheckResult.in_view` False). Before any check has seen the robot, the
    installed calibration is then used (:attr:`unverified`) and checked again every
    ``retry_s``; the first check with the robot in view decides as at the start (a pass
    calibrates, a misfit with the robot well in view, :data:`EVIDENCE_FACTOR`, holds
    still). A calibrated camera stays calibrated while the robot is out of view.

    Attributes:
        correction: (4, 4) corrected = correction @ believed (world frame).
        calibrated: the last check passed (or a verification did not fail outright).
        unverified: no check has seen the robot yet, for it was out of the camera's view:
            the installed calibration is used meanwhile.
        last: the last check's result.
        checks, failures: how many checks ran, and how many did not pass.
        check_ms: wall time of each check [ms].
        rays: pixels measured by each check.
    """

    def __init__(self, check: CameraCheck) -> None:
        self.check = check
        self.correction = np.eye(4)
        self.calibrated = False
        self.unverified = False
        self.last: CameraCheckResult | None = None
        self.checks = 0
        self.failures = 0
        self.check_ms: list[float] = []
        self.rays: list[int] = []
        self._next_t = -math.inf
        self._estimated = False

    @property
    def trusted(self) -> bool:
        """Whether perception may be acted on: the camera is calibrated, or no check could
        see the robot yet (:attr:`unverified`)."""
        return self.calibrated or self.unverified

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
        if not res.in_view:
            self._next_t = t + (cfg.recheck_s if self.calibrated else cfg.retry_s)
            if self.calibrated or self.unverified or self._estimated or self.failures:
                return None  # no evidence either way: the state stands
            self.unverified = True
            return (
                "camera check: the robot is out of the camera's view; using the installed "
                "calibration until it comes into view"
            )
        was = self.calibrated
        # A fit: enough of the robot's points, a small residual, and the model at the fitted
        # pose explains the robot's pixels (a fit can slide along the arm's surfaces to a
        # pose where it does not).
        fits = (
            res.inliers >= cfg.min_inliers
            and res.rms_m <= cfg.max_rms_m
            and res.agreement >= cfg.min_agreement
        )
        if self.unverified and not fits and res.visible < EVIDENCE_FACTOR * cfg.min_inliers:
            self._next_t = t + cfg.retry_s
            return None  # the robot at the edge of the view: no evidence yet
        # The robot in view: a pass calibrates, a fit refines the estimate, a misfit ends
        # the trust in the installed calibration.
        self.unverified = self.unverified and fits and not res.ok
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
            if not was:
                # from the installed calibration: an estimate that led to no fit is no start
                self.correction = np.eye(4)
        if was or self.failures == 1:
            return f"camera check failed: {res.why}; holding still"
        return None
