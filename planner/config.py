"""Configuration of the handoff controller: one keyword-only frozen dataclass, with sections."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import ClassVar

import qpsolvers

from perception.checks import Range, check_ranges, check_vector
from planner.errors import PlannerError
from planner.grasp_set.config import GraspSetConfig

__all__ = ["ControllerConfig"]


# The accepted values of each number (perception.checks: finite, booleans excluded).
_RANGES: dict[str, Range] = {
    "control_rate_hz": Range(10.0, 2000.0),
    "position_cost": Range(0.0, 1e3, lo_open=True),
    "orientation_cost": Range(0.0, 1e3, lo_open=True),
    "posture_cost": Range(0.0, 10.0),
    "frame_lm_damping": Range(0.0, 10.0),
    "solver_damping": Range(0.0, 1.0),
    "collision_min_distance_m": Range(0.0, 0.3),
    "contact_min_distance_m": Range(0.0, 0.3),
    "bench_min_distance_m": Range(0.0, 0.2),
    "collision_detection_distance_m": Range(0.0, 1.0, lo_open=True),
    "collision_gain": Range(0.0, 1.0, lo_open=True),
    "max_tcp_speed_m_s": Range(0.0, 2.0, lo_open=True),
    "near_human_tcp_speed_m_s": Range(0.0, 2.0, lo_open=True),
    "speed_far_separation_m": Range(0.0, 2.0, lo_open=True),
    "speed_near_separation_m": Range(0.0, 2.0),
    "max_tcp_angular_speed_rad_s": Range(0.0, 10.0, lo_open=True),
    "joint_velocity_limit_rad_s": Range(0.0, 3.2, lo_open=True),
    "standoff_m": Range(0.02, 0.5),
    "insertion_depth_m": Range(0.0, 0.05),
    "latch_distance_m": Range(0.0, 0.5),
    "new_offer_distance_m": Range(0.0, 0.5, lo_open=True),
    "target_filter_tau_s": Range(0.0, 5.0),
    "pregrasp_tolerance_m": Range(1e-4, 0.1),
    "pregrasp_tolerance_deg": Range(0.01, 45.0),
    "grasp_tolerance_m": Range(1e-4, 0.05),
    "grasp_settle_m": Range(1e-4, 0.05),
    "grasp_tolerance_deg": Range(0.01, 20.0),
    "perception_timeout_s": Range(0.0, 10.0, lo_open=True),
    "obstacle_memory_s": Range(0.0, 30.0),
    "withdraw_distance_m": Range(0.01, 1.0),
    "offer_settle_s": Range(0.0, 5.0),
    "offer_settle_m": Range(0.001, 0.5),
    "grasp_max_offer_speed_m_s": Range(0.01, 5.0),
    "retry_after_s": Range(0.0, 60.0),
    "close_min_s": Range(0.0, 5.0),
    "close_timeout_s": Range(0.0, 10.0, lo_open=True),
    "gripper_still_rad_s": Range(0.0, 10.0, lo_open=True),
    "gripper_open_rad": Range(0.0, 0.8),
    "gripper_empty_rad": Range(0.0, 0.8),
    "release_distance_m": Range(0.0, 1.0, lo_open=True),
    "release_untracked_s": Range(0.0, 10.0, lo_open=True),
    "release_wait_timeout_s": Range(0.0, 60.0, lo_open=True),
    "back_off_min_s": Range(0.0, 10.0),
    "unreachable_timeout_s": Range(0.0, 60.0, lo_open=True),
    "progress_epsilon_m": Range(0.0, 0.1, lo_open=True),
    "resync_threshold_rad": Range(0.0, 3.2, lo_open=True),
    "gripper_open_m": Range(0.0, 0.085, lo_open=True),
    "gripper_speed_m_s": Range(0.02, 0.15),
    "gripper_blocked_m": Range(0.0, 0.085),
    "gripper_closed_ctrl": Range(0.0, 255.0),
    "max_retries": Range(0, 100, integer=True),
    "view_occlusion_share": Range(0.0, 1.0, lo_open=True),
    "view_shift_speed_m_s": Range(0.0, 1.0),
    "view_shift_max_m": Range(0.0, 0.6),
    "view_margin_m": Range(0.0, 0.3),
}


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Every tunable of :class:`~planner.controller.HandoffController`; units in the names.

    Variants are made with :meth:`replace` (``dataclasses.replace``), never by mutation.

    Attributes:
        solver: QP solver name for mink (one of ``qpsolvers.available_solvers``).
        control_rate_hz: rate at which ``step`` is called [Hz]; the IK step is ``1/rate`` [s].
        position_cost, orientation_cost: FrameTask costs on the pinch site [1/m], [1/rad].
        posture_cost: PostureTask cost toward the ready pose [1/rad].
        frame_lm_damping: FrameTask Levenberg-Marquardt damping.
        solver_damping: global damping passed to ``mink.solve_ik``.
        collision_min_distance_m: clearance kept to the perceived forearm/hand [m].
        contact_min_distance_m: the same clearance during GRASP, CLOSE and RELEASE_WAIT, where
            the fingers must come close to the hand that holds the board [m].
        bench_min_distance_m: clearance kept to the bench top [m].
        collision_detection_distance_m: pairs closer than this enter the QP [m].
        collision_gain: mink's CollisionAvoidanceLimit gain in (0, 1].
        max_tcp_speed_m_s: TCP speed cap far from the human [m/s].
        near_human_tcp_speed_m_s: TCP speed cap at or inside ``speed_near_separation_m`` [m/s].
        speed_far_separation_m, speed_near_separation_m: the cap ramps linearly between these
            perceived separations [m] (speed-and-separation monitoring, ISO/TS 15066 spirit).
        max_tcp_angular_speed_rad_s: TCP angular speed cap [rad/s].
        joint_velocity_limit_rad_s: per-joint speed limit of the six arm joints [rad/s].
        standoff_m: pre-grasp distance along grasp +z from the grasp point [m].
        insertion_depth_m: how far the TCP goes past the board edge, along grasp -z [m].
        latch_distance_m: inside this TCP-to-grasp-point distance the target is latched [m]:
            from then on it no longer takes perception's grasp point (the gripper hides the
            board's far edge, where that point is found, once it is inside the AoI) but moves
            with the tracked hand, kept on the board's perceived plane, up to CLOSE (a drifting
            hand is followed to the end). 0.13 m, just beyond the 0.10 m standoff.
        target_filter_tau_s: low-pass time constant of the perceived grasp [s] (0 = none).
        pregrasp_tolerance_m, pregrasp_tolerance_deg: "reached" for waypoints (pre-grasp,
            hold, ready) [m], [deg].
        grasp_tolerance_m, grasp_tolerance_deg: "reached" for the grasp pose [m], [deg].
        grasp_settle_m: the pads close only once the TCP where the arm's joint encoders put it
            is no more than this short of the grasp pose along the approach [m] (the position
            servos lag the command by about 0.2 s: reached on the command, the arm was still
            12-16 mm short and moving in at 60-70 mm/s, so the pads closed while it went on
            in, on a board the person pushed toward them: ``pinch`` seed 79 closed a pad on a
            finger so). Along the approach only: behind a board swaying across it the arm
            lags sideways too, and required there as well 4 of ``drift`` seeds 1000-1019
            stalled in GRASP. Behind a receding board the arm lags by the goal's speed times
            the servos' lag (``planner.handoff.SERVO_LAG_S``) without going in on the board:
            that much more is allowed (``drift`` seed 1008 lagged 7-14 mm so and stalled).
            6 mm: the lag behind a command moving at 30 mm/s.
        perception_timeout_s: no valid perception this long in APPROACH/GRASP → BACK_OFF [s].
        obstacle_memory_s: the last perceived obstacle is kept this long without news [s].
        withdraw_distance_m: a latched grasp is abandoned (``withdrawn``) when the tracked
            hand and the board's person-side edge have both moved twice this far away from
            the robot since the latch [m] (the hand alone when no board is seen).
        offer_settle_s, offer_settle_m: APPROACH starts only once the perceived grasp has
            stayed within ``offer_settle_m`` [m] for ``offer_settle_s`` [s] (the person has
            finished reaching out; 0 s turns the check off).
        grasp_max_offer_speed_m_s: in GRASP, a board faster than this (the least-squares
            speed of the perceived board over ``planner.handoff.MOTION_WINDOW_S``) makes the
            robot back off
            (``hand_moving``), and in APPROACH it keeps the target from latching [m/s]: a
            person reaching out again is not chased with open fingers at the board. The
            default sits between a drifting hand (the ``drift`` scenarios sway at <= 0.05 m/s)
            and a reach (peak hand speeds of 0.5-1.2 m/s in handovers, ``people``), above the
            board's apparent speed when a jittery skeleton moves the AoI (p99 0.16 m/s in
            ``noisy_skeleton``), and above what the speed-capped gripper can follow near the
            person (``near_human_tcp_speed_m_s``).
        retry_after_s: a target given up as unreachable is tried again after this long [s].
        max_retries: how many times such a target is retried before the controller waits for
            the offer to change (move by more than ``new_offer_distance_m``).
        new_offer_distance_m: an offer this far [m] from a target given up on is a new one.
        close_min_s, close_timeout_s: CLOSE lasts at least / at most this long [s].
        gripper_still_rad_s: the driver joint counts as stopped below this speed [rad/s].
        gripper_open_rad: the driver joint counts as open below this angle [rad] (the
            controller checks that ``gripper_open_m`` is more open than this).
        gripper_empty_rad: a closed gripper whose driver joint is past this angle holds
            nothing: the fingers closed beyond where a board stops them, as the gripper's
            own object detection reports it; the grasp is "missed" and retried like an
            unreachable one (0.8, the end of the driver's range, turns the check off) [rad].
        release_distance_m: release evidence: the hand's distance to the latched grasp point
            grew by more than this since the latch [m].
        release_untracked_s: release evidence: the hand not tracked this long [s].
        release_wait_timeout_s: no release by then → open the gripper and BACK_OFF [s].
        back_off_min_s: BACK_OFF lasts at least this long before resuming [s].
        unreachable_timeout_s: no progress toward the target this long → "unreachable" [s].
        progress_epsilon_m: an error improvement smaller than this is no progress [m].
        resync_threshold_rad: commanded and measured arm joints farther apart than this make
            the controller restart from the measured ones [rad].
        hold_position_m: TCP position of the HOLD working pose, world [m].
        ready_position_m: TCP position of the ready pose, world [m]; the gripper points +x.
        gripper_open_m: the pads' distance while the gripper is open [m]: a partial opening.
            The 2F-85 opens to 85 mm; at the grasp the board's plane lay within 8 mm of the
            pinch site and 14 deg of the pads' faces over 65 episodes of 13 built-ins (at
            most 13 mm off at the pads' 19 mm depth), so 60 mm keeps 17 mm to spare on each side
            while each pad sweeps 29 mm toward the person's fingers, not 42.
        gripper_speed_m_s: how fast the commanded opening moves, closing and opening [m/s]:
            the 2F-85's speed setting (20-150 mm/s, Robotiq 2F-85 manual, section 6.1
            "Specifications"), its top, so the close onto a swaying board is as short as the
            real gripper allows (0.4 s from 60 mm) with each pad at 75 mm/s.
        gripper_blocked_m: a close that stops with the pads farther apart than this holds
            something thicker than a circuit board [m]. The distance is read from the driver
            through the unloaded linkage, which bends under a squeeze: closed on 1.6, 5, 10
            and 17 mm it reads 0.2, 2.9, 8.0 and 15.1 mm (tests/planner/test_gripper_ramp.py).
            Common FR-4 boards are 0.4-3.2 mm thick;
            a finger is about 0.09 hand lengths thick, 17 mm for a 19 cm hand: Buryanov &
            Kotiuk 2010, the hand proportions of :mod:`jarvis_mj.sim.body`); a child's is
            about 10. Past it the gripper reopens at once and backs off (``blocked``).
        gripper_closed_ctrl: the gripper actuator command (0..255) that closes it.
        view_occlusion_share, view_shift_speed_m_s, view_shift_max_m, view_margin_m: out of
            its camera's way. While the robot waits and at least ``view_occlusion_share`` of
            the AoI's pixel window is measured in front of the AoI
            (``PerceptionResult.occlusion``) with a robot geom in the view (the cone from the
            camera's centre to the AoI's, as wide as the AoI at its end, plus
            ``view_margin_m``), the ready pose moves away from the line of sight at
            ``view_shift_speed_m_s`` [m/s], up to ``view_shift_max_m`` [m] from where it
            was: a camera behind the robot's shoulder saw the wrist where the hand was, and
            the robot waited out every episode (``cameras``, 8 of 8 episodes of that camera
            over seeds 1000-1019 and 3000-3049). 0.2 of the window: the wrist there covered
            0.52-0.53 of it, and before the grasp the person's own arm covered at most 0.02
            (``nominal``, ``people``, ``low_offer`` seeds 3000-3001). Speed 0 turns it off.
        use_hand_sphere: also avoid the perceived hand sphere (not only the forearm capsule).
        open_loop: the paper's open loop (the ``open_loop`` and ``paper`` variants): the
            perception result of the cycle the approach starts stands for every result until
            the grasp ends (APPROACH, GRASP, CLOSE): the grasp and the forearm are perceived
            once and the arm moves to them without looking again. Off: closed loop.
        grasp_set: the grasp set (:mod:`planner.grasp_set`): aim at a member of it computed on
            the perceived board, not at perception's single grasp frame
            (``grasp_set.enabled``), which members, how they are scored and chosen: a section,
            :class:`~planner.grasp_set.GraspSetConfig`, whose own docstring holds its fields.

    ``MOVED_FIELDS`` maps each flat name these fields had before they moved into a section
    (``grasp_set_max_angle_deg``) to its place now (``grasp_set.max_angle_deg``).
    """

    # Old flat field name -> its dotted path in a section (the TOML loader reads old names).
    MOVED_FIELDS: ClassVar[Mapping[str, str]] = MappingProxyType(
        {
            "grasp_set": "grasp_set.enabled",
            "grasp_set_max_angle_deg": "grasp_set.max_angle_deg",
            "grasp_set_angles": "grasp_set.angles",
            "grasp_set_offsets": "grasp_set.offsets",
            "grasp_set_edge_fraction": "grasp_set.edge_fraction",
            "grasp_set_flip": "grasp_set.flip",
            "grasp_set_pad_half_width_m": "grasp_set.pad_half_width_m",
            "grasp_set_person_margin_m": "grasp_set.person_margin_m",
            "grasp_set_reach_tolerance_m": "grasp_set.reach_tolerance_m",
            "grasp_set_switch_margin": "grasp_set.switch_margin",
            "grasp_set_recheck_s": "grasp_set.recheck_s",
            "grasp_set_max_evaluations": "grasp_set.max_evaluations",
            "grasp_set_edge_window_s": "grasp_set.edge_window_s",
            "grasp_set_max_evaluations_blocked": "grasp_set.max_evaluations_blocked",
            "grasp_set_min_insertion_depth_m": "grasp_set.min_insertion_depth_m",
            "grasp_set_wrist_branch": "grasp_set.wrist_branch",
        }
    )

    solver: str = "daqp"
    control_rate_hz: float = 100.0
    position_cost: float = 1.0
    orientation_cost: float = 1.0
    posture_cost: float = 1e-3
    frame_lm_damping: float = 1e-3
    solver_damping: float = 1e-4
    collision_min_distance_m: float = 0.05
    contact_min_distance_m: float = 0.01
    bench_min_distance_m: float = 0.02
    collision_detection_distance_m: float = 0.15
    collision_gain: float = 0.85
    max_tcp_speed_m_s: float = 0.25
    near_human_tcp_speed_m_s: float = 0.08
    speed_far_separation_m: float = 0.30
    speed_near_separation_m: float = 0.10
    max_tcp_angular_speed_rad_s: float = 1.5
    joint_velocity_limit_rad_s: float = 1.5
    standoff_m: float = 0.10
    insertion_depth_m: float = 0.02
    latch_distance_m: float = 0.13
    target_filter_tau_s: float = 0.15
    pregrasp_tolerance_m: float = 0.01
    pregrasp_tolerance_deg: float = 5.0
    grasp_tolerance_m: float = 0.002
    grasp_settle_m: float = 0.006
    grasp_tolerance_deg: float = 2.0
    perception_timeout_s: float = 0.5
    obstacle_memory_s: float = 1.0
    withdraw_distance_m: float = 0.06
    offer_settle_s: float = 0.3
    offer_settle_m: float = 0.02
    grasp_max_offer_speed_m_s: float = 0.2
    retry_after_s: float = 2.0
    max_retries: int = 2
    new_offer_distance_m: float = 0.05
    close_min_s: float = 0.3
    close_timeout_s: float = 2.0
    gripper_still_rad_s: float = 0.05
    gripper_open_rad: float = 0.30
    gripper_empty_rad: float = 0.778
    release_distance_m: float = 0.08
    release_untracked_s: float = 0.5
    release_wait_timeout_s: float = 3.0
    back_off_min_s: float = 0.5
    unreachable_timeout_s: float = 1.5
    progress_epsilon_m: float = 0.01
    resync_threshold_rad: float = 0.2
    hold_position_m: tuple[float, float, float] = (0.38, -0.12, 1.15)
    ready_position_m: tuple[float, float, float] = (0.40, -0.17, 1.20)
    gripper_open_m: float = 0.060
    gripper_speed_m_s: float = 0.15
    gripper_blocked_m: float = 0.006
    gripper_closed_ctrl: float = 255.0
    view_occlusion_share: float = 0.2
    view_shift_speed_m_s: float = 0.1
    view_shift_max_m: float = 0.3
    view_margin_m: float = 0.02
    use_hand_sphere: bool = True
    open_loop: bool = False
    grasp_set: GraspSetConfig = field(default_factory=GraspSetConfig)

    def __post_init__(self) -> None:
        available = tuple(qpsolvers.available_solvers)
        if self.solver not in available:
            raise PlannerError(f"solver must be one of {available}; got {self.solver!r}")
        check_ranges(self, _RANGES, PlannerError)
        for name in ("hold_position_m", "ready_position_m"):
            object.__setattr__(self, name, check_vector(name, getattr(self, name), 3, PlannerError))
        if not isinstance(self.grasp_set, GraspSetConfig):
            raise PlannerError(f"grasp_set must be a GraspSetConfig; got {self.grasp_set!r}")
        for name in ("use_hand_sphere", "open_loop"):
            if not isinstance(getattr(self, name), bool):
                raise PlannerError(f"{name} must be a bool; got {getattr(self, name)!r}")
        if self.near_human_tcp_speed_m_s > self.max_tcp_speed_m_s:
            raise PlannerError(
                "near_human_tcp_speed_m_s must be in (0, max_tcp_speed_m_s="
                f"{self.max_tcp_speed_m_s}]; got {self.near_human_tcp_speed_m_s!r}"
            )
        if self.speed_near_separation_m >= self.speed_far_separation_m:
            raise PlannerError(
                "speed_near_separation_m must be in [0, speed_far_separation_m="
                f"{self.speed_far_separation_m}); got {self.speed_near_separation_m!r}"
            )
        if self.close_min_s > self.close_timeout_s:
            raise PlannerError(
                f"close_min_s must be in [0, close_timeout_s={self.close_timeout_s}]; "
                f"got {self.close_min_s!r}"
            )

    @property
    def dt_s(self) -> float:
        """Control period [s] = ``1 / control_rate_hz``."""
        return 1.0 / self.control_rate_hz

    def replace(self, **changes: object) -> ControllerConfig:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
