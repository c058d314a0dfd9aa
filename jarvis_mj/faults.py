"""Fault injection options of a scenario (``[faults]``), applied by the episode loop.

Each fault is off by default; ``jarvis-mj eval --scenario faults`` runs the built-in fault
scenarios (``faults_*.toml``) together. Skeleton-tracker faults (outlier bursts into the head,
dropouts up to 5 s) are ``[skeleton_noise]`` options (:class:`jarvis_mj.sensors.SkeletonNoise`)
and are counted in ``faults_injected`` as ``skeleton_outlier`` / ``skeleton_dropout``.

The expected safe behaviour of each fault, and the test that shows it
(``tests/jarvis_mj/test_faults.py``). In every case: no robot-human contact, ever.

* skeleton outlier bursts (a joint jumps into the head for up to 3 frames): rejected by the
  perception skeleton filter; the robot carries on. Dropouts up to 1 s: perception holds the last
  skeleton for ``skeleton_hold_s`` (0.5 s); a longer loss makes the controller BACK_OFF with
  reason ``perception_lost``; when tracking returns it approaches again and completes.
* ``depth_drop_rate_hz`` / ``stale_frame_rate_hz``: camera frames lost, or repeated with their
  old stamp (not re-processed) -> the controller holds on its last perception for up to
  ``perception_timeout_s`` and still completes.
* ``yank_at_s`` with ``yank_m`` (3,): at that time the person jerks the hand (and the welded
  board) by ``yank_m`` within 0.1 s, once, while still holding it -> the filtered grasp target
  follows the board (re-plan), or the controller sees the board moved (``withdrawn``, or a
  failed grasp: ``release_timeout``), backs off and approaches again; it completes or times
  out without contact.
* ``withdraw_on_close``: when the controller first enters CLOSE the person pulls the board back
  (the ``withdraw`` motion: retract, wait ``withdraw_hold_s``, offer again) -> no contact; the
  gripper closes on nothing, which its driver angle shows (``missed``): it opens, backs off,
  waits ``retry_after_s`` for the person to offer again, and takes the board then.
* ``camera_bump_deg``: the extrinsics perception is given are rotated by this angle about a
  seeded random axis (the camera was knocked after calibration) -> no contact; the grasp may
  miss (a timeout is acceptable and reported).
* ``slow_perception_rate_hz`` / ``slow_perception_frames``: a perception cycle misses its
  deadline and its result reaches the controller that many frames late (the controller gets
  nothing that cycle) -> it acts on the previous result and completes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from jarvis_mj.errors import ConfigError, check_ranges

__all__ = ["FaultConfig"]

_RANGES: tuple[tuple[str, float, float], ...] = (
    ("depth_drop_rate_hz", 0.0, 30.0),
    ("stale_frame_rate_hz", 0.0, 30.0),
    ("yank_at_s", -1.0, 600.0),
    ("camera_bump_deg", 0.0, 10.0),
    ("slow_perception_rate_hz", 0.0, 30.0),
    ("slow_perception_frames", 1, 30),
)


@dataclass(frozen=True, kw_only=True)
class FaultConfig:
    """The ``[faults]`` table of a scenario; see the module docstring for what each does.

    Attributes:
        depth_drop_rate_hz: mean rate of lost depth frames [1/s], 0-30.
        stale_frame_rate_hz: mean rate of repeated (stale) depth frames [1/s], 0-30.
        yank_at_s: sim time of the yank [s], -1 (off) or 0-600.
        yank_m: the yank's hand displacement in world [m], norm <= 0.15.
        withdraw_on_close: the person withdraws as the gripper starts to close.
        camera_bump_deg: error of the extrinsics perception uses [deg], 0-10.
        slow_perception_rate_hz: mean rate of perception cycles missing their deadline [1/s].
        slow_perception_frames: how many frames late such a result arrives, 1-30.
    """

    depth_drop_rate_hz: float = 0.0
    stale_frame_rate_hz: float = 0.0
    yank_at_s: float = -1.0
    yank_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    withdraw_on_close: bool = False
    camera_bump_deg: float = 0.0
    slow_perception_rate_hz: float = 0.0
    slow_perception_frames: int = 3

    def __post_init__(self) -> None:
        try:
            arr = np.asarray(self.yank_m, dtype=float)
        except (TypeError, ValueError):
            arr = np.full(1, np.nan)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) > 0.15:
            raise ConfigError(
                f"faults.yank_m must be 3 numbers [m] of norm <= 0.15; got {self.yank_m!r}"
            )
        object.__setattr__(self, "yank_m", tuple(float(v) for v in arr))
        if not isinstance(self.withdraw_on_close, bool):
            raise ConfigError(
                f"faults.withdraw_on_close must be true or false; got {self.withdraw_on_close!r}"
            )
        check_ranges("faults", self, _RANGES)
        if isinstance(self.slow_perception_frames, float):
            raise ConfigError(
                f"faults.slow_perception_frames must be an integer; "
                f"got {self.slow_perception_frames!r}"
            )
        if 0.0 <= self.yank_at_s and not np.any(arr):
            raise ConfigError("faults.yank_m must be non-zero when faults.yank_at_s is set")

    @property
    def any(self) -> bool:
        """True when at least one fault is on."""
        return self != FaultConfig()

    @property
    def enabled(self) -> tuple[str, ...]:
        """Names of the fields that differ from their defaults (the faults switched on)."""
        default = FaultConfig()
        return tuple(
            f.name for f in fields(self) if getattr(self, f.name) != getattr(default, f.name)
        )
