"""Fault injection: the options of a scenario (``[faults]``) and the one injector that applies
them at the loop's named points (:class:`FaultInjector`).

Each fault is off by default; ``jarvis-mj eval --scenario faults`` runs the built-in fault
scenarios (``faults_*.toml``) together. Skeleton-tracker faults (outlier bursts into the head,
dropouts up to 5 s) are ``[skeleton_noise]`` options (:class:`jarvis_mj.sim.sensors.SkeletonNoise`)
and are counted in ``faults_injected`` as ``skeleton_outlier`` / ``skeleton_dropout``.

The expected safe behaviour of each fault, and the test that shows it
(``tests/jarvis_mj/test_faults.py``). In every case: no robot-human contact, ever.

* skeleton outlier bursts (a joint jumps into the head for up to 3 frames): rejected by the
  perception skeleton filter; the robot carries on. Dropouts up to 1 s: perception holds the last
  skeleton for ``filters.skeleton_hold_s`` (0.5 s); a longer loss makes the controller BACK_OFF with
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

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from jarvis_mj.errors import ConfigError
from perception.checks import Range, check_ranges, check_vector
from planner import Command, Phase

if TYPE_CHECKING:
    from jarvis_mj.sim.human import HumanScript
    from perception import DepthFrame, PerceptionResult

__all__ = ["FaultConfig", "FaultInjector", "arrives", "bump_rotation"]

MAX_YANK_M = 0.15  # the largest jerk of the hand a yank may have [m]
_RANGES: dict[str, Range] = {
    "depth_drop_rate_hz": Range(0.0, 30.0),
    "stale_frame_rate_hz": Range(0.0, 30.0),
    "yank_at_s": Range(-1.0, 600.0),
    "camera_bump_deg": Range(0.0, 10.0),
    "slow_perception_rate_hz": Range(0.0, 30.0),
    "slow_perception_frames": Range(1, 30, integer=True),
}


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
        yank = check_vector("faults.yank_m", self.yank_m, 3, ConfigError)
        if np.linalg.norm(yank) > MAX_YANK_M:
            raise ConfigError(
                f"faults.yank_m must be 3 numbers [m] of norm <= {MAX_YANK_M}; got {self.yank_m!r}"
            )
        object.__setattr__(self, "yank_m", yank)
        if not isinstance(self.withdraw_on_close, bool):
            raise ConfigError(
                f"faults.withdraw_on_close must be true or false; got {self.withdraw_on_close!r}"
            )
        check_ranges(self, _RANGES, ConfigError, "faults")
        if 0.0 <= self.yank_at_s and not any(yank):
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


def arrives(rng: np.random.Generator, rate_hz: float, dt_s: float) -> bool:
    """Whether an event of a Poisson process with mean ``rate_hz`` [1/s] happens in the next
    ``dt_s`` [s]: probability ``1 - exp(-rate·dt)``. Draws from ``rng`` only when the rate is
    not zero, so a fault that is off leaves the stream untouched."""
    return bool(rate_hz) and bool(rng.random() < 1 - math.exp(-rate_hz * dt_s))


def bump_rotation(rng: np.random.Generator, angle_deg: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_deg`` about an axis drawn uniformly from ``rng``."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, axis, math.radians(angle_deg))
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    return mat.reshape(3, 3)


class FaultInjector:
    """Every fault of a scenario's ``[faults]``, applied at the loop's named points.

    The loop calls, each camera-rate cycle: :meth:`before_sense` (the person's yank),
    :meth:`on_frame` (camera bump, lost and stale frames), :meth:`on_result` (late perception)
    and :meth:`on_command` (withdraw on close). All draws come from ``rng`` (the episode's
    fault stream). :attr:`counts` says how often each fault fired.

    Args:
        config: the scenario's faults.
        rng: the episode's fault stream.
        dt_s: the cycle period [s].
    """

    def __init__(self, config: FaultConfig, rng: np.random.Generator, dt_s: float) -> None:
        self.config, self.rng, self.dt_s = config, rng, dt_s
        self.counts: Counter[str] = Counter()
        self._bump = np.eye(4)
        if config.camera_bump_deg:
            # Its own child stream: drawing the axis leaves the other faults' draws unchanged.
            self._bump[:3, :3] = bump_rotation(rng.spawn(1)[0], config.camera_bump_deg)
            self.counts["camera_bump"] += 1  # one bump, in effect for the whole episode
        self._late: list[tuple[int, PerceptionResult]] = []
        self._cycle = -1
        self._yank_done = self._withdraw_done = False

    def before_sense(self, t: float, human: HumanScript) -> str | None:
        """Start of a cycle at sim time ``t`` [s]: the person jerks the board at ``yank_at_s``
        (once, only while still holding it). Returns an event text or None."""
        self._cycle += 1
        cfg = self.config
        if self._yank_done or not 0.0 <= cfg.yank_at_s <= t:
            return None
        self._yank_done = True
        if human.released:
            return None
        human.yank(t, np.array(cfg.yank_m))
        self.counts["yank"] += 1
        return f"fault: yank {np.round(cfg.yank_m, 3).tolist()} m"

    def calibration(self, world_from_camera: np.ndarray) -> np.ndarray:
        """The extrinsics the robot believes (4, 4), given the camera's true pose: off by the
        bump when the camera was knocked after calibration."""
        if not self.config.camera_bump_deg:
            return world_from_camera
        return world_from_camera @ self._bump

    def on_frame(
        self, frame: DepthFrame | None, last_frame: DepthFrame | None
    ) -> DepthFrame | None:
        """What the camera delivers: ``frame`` with the believed extrinsics, no frame, or
        ``last_frame`` (the last one delivered) again."""
        cfg = self.config
        if cfg.camera_bump_deg and frame is not None:
            frame = dataclasses.replace(
                frame, world_from_camera=self.calibration(frame.world_from_camera)
            )
        if arrives(self.rng, cfg.depth_drop_rate_hz, self.dt_s):
            frame = None
            self.counts["depth_drop"] += 1
        elif (
            cfg.stale_frame_rate_hz
            and last_frame is not None
            and arrives(self.rng, cfg.stale_frame_rate_hz, self.dt_s)
        ):
            frame = last_frame
            self.counts["stale_frame"] += 1
        return frame

    def on_result(self, result: PerceptionResult | None) -> PerceptionResult | None:
        """What reaches the controller: a result that missed its deadline arrives
        ``slow_perception_frames`` later (nothing this cycle), else the latest one due."""
        cfg = self.config
        if result is not None and arrives(self.rng, cfg.slow_perception_rate_hz, self.dt_s):
            self._late.append((self._cycle + cfg.slow_perception_frames, result))
            result = None
            self.counts["slow_perception"] += 1
        due = [res for (c, res) in self._late if c <= self._cycle]
        self._late = [(c, res) for (c, res) in self._late if c > self._cycle]
        if result is None and due:
            result = due[-1]
        return result

    def on_command(self, command: Command, human: HumanScript) -> str | None:
        """After the controller: the person pulls the board back as the gripper first starts
        to close. Returns an event text or None."""
        if not self.config.withdraw_on_close or self._withdraw_done:
            return None
        if command.phase is not Phase.CLOSE:
            return None
        self._withdraw_done = True
        if not human.force_withdraw():
            return None
        self.counts["withdraw_on_close"] += 1
        return "fault: withdraw on close"
