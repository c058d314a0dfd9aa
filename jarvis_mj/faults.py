"""Fault injection options of a scenario (``[faults]``), applied by the episode loop.

Each fault is off by default. What the system should do about each:

* ``depth_drop_rate_hz`` / ``stale_frame_rate_hz``: camera frames lost or repeated (stale stamp)
  -> perception holds its last result; the controller backs off if it lasts too long.
* ``yank_at_s`` with ``yank_m``: the person jerks the board by a few cm mid-approach
  -> the filtered grasp target re-plans to the new board pose.
* ``withdraw_on_close``: the person pulls back just as the gripper closes
  -> no contact; the robot lets go or follows at a safe distance, then backs off.
* ``camera_bump_deg``: the extrinsics perception is given are off by this rotation
  -> the grasp may miss, but the arm stays clear of the person.
* ``slow_perception_rate_hz`` / ``slow_perception_frames``: a perception cycle misses its
  deadline and its result arrives that many frames late -> the controller acts on the previous one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jarvis_mj.errors import ConfigError

__all__ = ["FaultConfig"]


@dataclass(frozen=True, kw_only=True)
class FaultConfig:
    depth_drop_rate_hz: float = 0.0
    stale_frame_rate_hz: float = 0.0
    yank_at_s: float = -1.0
    yank_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    withdraw_on_close: bool = False
    camera_bump_deg: float = 0.0
    slow_perception_rate_hz: float = 0.0
    slow_perception_frames: int = 3

    def __post_init__(self) -> None:
        arr = np.asarray(self.yank_m, dtype=float)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) > 0.15:
            raise ConfigError(
                f"faults.yank_m must be 3 numbers of norm <= 0.15 m; got {self.yank_m!r}"
            )
        object.__setattr__(self, "yank_m", tuple(float(v) for v in arr))
        for name, lo, hi in (
            ("depth_drop_rate_hz", 0.0, 30.0),
            ("stale_frame_rate_hz", 0.0, 30.0),
            ("yank_at_s", -1.0, 600.0),
            ("camera_bump_deg", 0.0, 10.0),
            ("slow_perception_rate_hz", 0.0, 30.0),
            ("slow_perception_frames", 1, 30),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                raise ConfigError(f"faults.{name} must be in [{lo}, {hi}]; got {v!r}")

    @property
    def any(self) -> bool:
        return self != FaultConfig()
