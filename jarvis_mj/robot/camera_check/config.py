"""The camera check's tunables (:class:`CameraCheckConfig`), validated when built."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from jarvis_mj.errors import ConfigError
from perception.checks import Range, check_ranges

__all__ = ["REFERENCE_FOCAL_PX", "RMS_SIGMAS", "TRIM_SIGMAS", "CameraCheckConfig"]

REFERENCE_FOCAL_PX = 525.0
"""The focal length the pixel tunables were set for (the Kinect-like camera at 640 x 480) [px]."""
TRIM_SIGMAS = 2.5
"""A trimming distance keeps points within this many noise deviations at least (2.5: 99% of a
surface's own returns)."""
RMS_SIGMAS = 1.5
"""A fit's residual may reach this many noise deviations (its inliers' RMS is about 1 σ)."""


@dataclass(frozen=True, kw_only=True)
class CameraCheckConfig:
    """Tunables of the camera check [m, px, s].

    Attributes:
        sample_spacing_m: spacing of the model's surface samples.
        cell_px: the pixel grid the check measures (one pixel per cell).
        search_px: the largest image shift the coarse search tries (64 px is about 7 deg at
            fy = 525 px).
        fine_search_px: how far around the model's projection (at the coarse pose) the ICP's
            pixels are measured.
        max_pixels: at most this many pixels measured per check (an even subset).
        trim_m: the ICP rounds' trimming distances, largest first.
        recheck_pixels, recheck_trim_m: the same for a verification of a calibrated camera
            (it starts close: fewer pixels, only the fine rounds).
        rounds_per_trim: ICP rounds at each trimming distance.
        translation_prior_m: the prior's standard deviation of the camera's translation
            error (a knock turns the camera on its mount more than it moves it); 0 = none.
        min_inliers: a check needs this many points within the last trimming distance.
        max_rms_m: ... and their point-to-plane RMS at most this.
        min_agreement: ... and at least this share of the measured pixels where the model, at
            the fitted pose, shows the robot agree with its depth
            (:meth:`~jarvis_mj.robot.camera_check.CameraCheck.agreement`). Measured on 236
            checks of 62 episodes (`sensors`, `cameras`, `faults_camera_bump`, `low_offer`,
            `drift_approach`, `nominal`): every fit within 1 deg of the truth had 0.70 or
            more (median 0.90); the fit that slid 20 deg off along a top-down view of the arm
            (`sensors` seed 3089) 0.09, its way there 0.6 down to 0.1.
        max_step_deg, max_step_m: ... and its last round's update at most this.
        recheck_s: a passed calibration is verified this often.
        recheck_tolerance_deg, recheck_tolerance_m: a verification within this of the
            calibration confirms it unchanged.
        retry_s: a failed check is retried this often.
    """

    sample_spacing_m: float = 0.004
    cell_px: int = 4
    search_px: int = 64
    fine_search_px: int = 12
    max_pixels: int = 1500
    trim_m: tuple[float, ...] = (0.06, 0.03, 0.015, 0.01)
    recheck_pixels: int = 600
    recheck_trim_m: tuple[float, ...] = (0.02, 0.01)
    rounds_per_trim: int = 3
    translation_prior_m: float = 0.003
    min_inliers: int = 150
    max_rms_m: float = 0.006
    min_agreement: float = 0.5
    max_step_deg: float = 0.15
    max_step_m: float = 0.003
    recheck_s: float = 3.0
    recheck_tolerance_deg: float = 0.6
    recheck_tolerance_m: float = 0.015
    retry_s: float = 0.2

    def for_camera(self, focal_px: float, sigma_m: float) -> CameraCheckConfig:
        """The same check for another camera (issue 30): the pixel tunables (``cell_px``,
        ``search_px``, ``fine_search_px``) kept as angles, scaled by ``focal_px`` /
        :data:`REFERENCE_FOCAL_PX`; the distances a fit is judged by no tighter than the depth
        noise at the robot, ``sigma_m``, allows: each trimming distance at least
        :data:`TRIM_SIGMAS` noise deviations, ``max_rms_m`` at least :data:`RMS_SIGMAS`. The
        Kinect-like camera at the default place gets this config back unchanged."""
        px = focal_px / REFERENCE_FOCAL_PX
        trim = TRIM_SIGMAS * sigma_m
        return dataclasses.replace(
            self,
            cell_px=max(1, min(32, round(self.cell_px * px))),
            search_px=min(200, round(self.search_px * px)),
            fine_search_px=min(100, round(self.fine_search_px * px)),
            trim_m=tuple(min(1.0, max(t, trim)) for t in self.trim_m),
            recheck_trim_m=tuple(min(1.0, max(t, trim)) for t in self.recheck_trim_m),
            max_rms_m=min(0.1, max(self.max_rms_m, RMS_SIGMAS * sigma_m)),
        )

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "sample_spacing_m": Range(0.001, 0.05),
                "cell_px": Range(1, 32, integer=True),
                "search_px": Range(0, 200, integer=True),
                "fine_search_px": Range(0, 100, integer=True),
                "max_pixels": Range(50, 100000, integer=True),
                "recheck_pixels": Range(50, 100000, integer=True),
                "rounds_per_trim": Range(1, 20, integer=True),
                "translation_prior_m": Range(0.0, 1.0),
                "min_inliers": Range(6, 100000, integer=True),
                "max_rms_m": Range(0.0, 0.1, lo_open=True),
                "min_agreement": Range(0.0, 1.0),
                "max_step_deg": Range(0.0, 10.0, lo_open=True),
                "max_step_m": Range(0.0, 0.1, lo_open=True),
                "recheck_s": Range(0.0, 60.0, lo_open=True),
                "recheck_tolerance_deg": Range(0.0, 10.0),
                "recheck_tolerance_m": Range(0.0, 0.5),
                "retry_s": Range(0.0, 60.0, lo_open=True),
            },
            ConfigError,
            "camera_check",
        )
        for name in ("trim_m", "recheck_trim_m"):
            trims = tuple(float(v) for v in getattr(self, name))
            if not trims or any(not 0.001 <= v <= 1.0 for v in trims):
                raise ConfigError(
                    f"camera_check.{name} must be distances in [0.001, 1] m; got {trims}"
                )
            object.__setattr__(self, name, trims)
