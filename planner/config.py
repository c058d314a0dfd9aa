"""Configuration of the handoff controller: one keyword-only frozen dataclass."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import qpsolvers

from perception.checks import Range, check_ranges, check_vector
from planner.errors import PlannerError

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
    "gripper_open_ctrl": Range(0.0, 255.0),
    "gripper_closed_ctrl": Range(0.0, 255.0),
    "max_retries": Range(0, 100, integer=True),
    "grasp_set_max_angle_deg": Range(0.0, 60.0),
    "grasp_set_angles": Range(1, 15, integer=True),
    "grasp_set_offsets": Range(1, 9, integer=True),
    "grasp_set_edge_fraction": Range(0.0, 1.0),
    "grasp_set_pad_half_width_m": Range(0.002, 0.03),
    "grasp_set_person_margin_m": Range(0.0, 0.1),
    "grasp_set_reach_tolerance_m": Range(1e-4, 0.05),
    "grasp_set_switch_margin": Range(0.0, 10.0),
    "grasp_set_recheck_s": Range(0.0, 10.0),
    "grasp_set_max_evaluations": Range(0, 200, integer=True),
    "grasp_set_edge_window_s": Range(0.0, 5.0),
    "grasp_set_max_evaluations_blocked": Range(0, 200, integer=True),
    "grasp_set_min_insertion_depth_m": Range(0.0, 0.05),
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
        perception_timeout_s: no valid perception this long in APPROACH/GRASP → BACK_OFF [s].
        obstacle_memory_s: the last perceived obstacle is kept this long without news [s].
        withdraw_distance_m: a latched grasp is abandoned (``withdrawn``) when the tracked
            hand and the board's person-side edge have both moved twice this far away from
            the robot since the latch [m] (the hand alone when no board is seen).
        offer_settle_s, offer_settle_m: APPROACH starts only once the perceived grasp has
            stayed within ``offer_settle_m`` [m] for ``offer_settle_s`` [s] (the person has
            finished reaching out; 0 s turns the check off).
        grasp_max_offer_speed_m_s: in GRASP, a board faster than this (the least-squares
            speed over ``offer_settle_s`` of the perceived board) makes the robot back off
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
        gripper_open_rad: the driver joint counts as open below this angle [rad].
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
        gripper_open_ctrl, gripper_closed_ctrl: gripper actuator commands (0..255).
        use_hand_sphere: also avoid the perceived hand sphere (not only the forearm capsule).
        open_loop: the paper's open loop (the ``open_loop`` and ``paper`` variants): the
            perception result of the cycle the approach starts stands for every result until
            the grasp ends (APPROACH, GRASP, CLOSE): the grasp and the forearm are perceived
            once and the arm moves to them without looking again. Off: closed loop.
        grasp_set: aim at a member of the grasp set (:mod:`planner.grasp_set`) computed on the
            perceived board, not at perception's single grasp frame. Off, perception's frame
            is used as it is and no member is ever switched.
        grasp_set_max_angle_deg: the approach direction may turn this far either way in the
            board plane from perception's grasp z [deg] (at most 60: the gripper stays on the
            robot's side of the board, never the person's).
        grasp_set_angles: how many approach angles span ``±grasp_set_max_angle_deg`` (1: only
            perception's direction).
        grasp_set_offsets: how many positions along the edge (1: only its middle).
        grasp_set_edge_fraction: the positions span this fraction of the edge's usable
            half-length either side of its middle (0..1).
        grasp_set_flip: include the 2F-85's 180° turn about its approach axis (fingers
            swapped) as members (off: the turn nearer the current wrist is always taken).
        grasp_set_pad_half_width_m: half the finger pad's width [m]: a member is a valid pinch
            only where the board spans the whole pad width at the edge.
        grasp_set_person_margin_m: members whose pre-grasp (where the approach ends, the
            gripper facing the edge) brings the robot nearer the perceived forearm/hand than
            this are out [m]; at the grasp itself the fingers straddle the board next to the
            hand: members whose grasp pose leaves the robot within
            ``contact_min_distance_m`` (+5 mm) of the person are ranked after every other
            (the collision limit would stop the straight-in short of them).
        grasp_set_reach_tolerance_m: members the scoring IK cannot reach within this
            (position + 0.1 m/rad · angle) are out [m].
        grasp_set_switch_margin: hysteresis: another member replaces the chosen one only if
            its cost is lower by this much (the costs are dimensionless, about 0..3).
        grasp_set_recheck_s: the set is scored again this often while the target is not
            latched [s] (0: every cycle).
        grasp_set_max_evaluations: at most this many members (nominal first; of each pinch
            the flip nearer the current wrist, its twin only if that one is out) are scored
            per search (0: none: the nominal member is kept).
        grasp_set_edge_window_s: the chosen member's edge is the outermost one seen in this
            window [s]: perception's segmentation of a steeply tilted board drops its part
            nearest the robot on some frames, and the board does not shrink (0: this frame's).
        grasp_set_max_evaluations_blocked: when none of the first
            ``grasp_set_max_evaluations`` scored members is in (every one blocked by the
            hand, unreachable or near the person), the search goes on through the set up to
            this many evaluations (below ``grasp_set_max_evaluations``: no extension). Around
            a steep small board the pinches nearest perception's grasp (angle 0 and ±15°)
            leave the open fingers within 15 mm of the perceived hand while those turned
            further (±30°) clear it: with 8, ``steep`` seeds 1002 and 1027 waited all
            episode with every scored member blocked; with 24 both succeed. Typical offers
            stop at 8 (the cost of the search is unchanged there).
        grasp_set_min_insertion_depth_m: a member blocked at ``insertion_depth_m`` (the open
            fingers within ``contact_min_distance_m`` + 5 mm of the perceived hand) is
            scored again with the TCP only this far past the edge [m]; if that clears the
            hand it is in, ranked after the members at full depth of the same cost, and the
            controller inserts it only so far. 12 mm: the fingertip pad (the Menagerie
            2F-85's outer pad box, 18.8 mm along the approach, reaching 4.4 mm beyond the
            pinch site) lies 16 of its 19 mm on the board (at 20 mm all of it, and 6 mm of the
            inner pad). A small board held near its edge left every member blocked by a
            few millimetres (``steep`` seeds 1027 and 5013 waited all episode). The shallow
            pinch must also keep ``contact_min_distance_m`` from the perceived hand with the
            gripper closed (:meth:`planner.grasp_set.GraspSetSearch.score`): beside the hand
            the closing pads reach where the person's fingers lie under the board, unseen
            (without that check a pad closed on a finger in ``withdraw`` seed 1014; with it
            for every member, not only the shallow ones, 8 more ``steep`` seeds of 120 waited
            blocked: the 6 cm hand sphere is larger than the hand). At or above
            ``insertion_depth_m``: no such fallback.
        grasp_set_wrist_branch: a member whose pre-grasp the scoring IK cannot reach from the
            current arm angles is scored again from the UR5e's other wrist branch
            (:func:`planner.grasp_set.wrist_flipped`); if it is in reach there the controller
            first moves the arm onto that branch in joint space (mink, posture task only,
            with the collision limits), then approaches. A high edge approached from above
            left every member out of reach from the ready pose (``steep`` seeds 5029, 5030,
            7039 waited all episode; with it all three succeed). Off by default: a member on
            the other branch makes an offer available while the board is still on its way in,
            which moved the approach's timing in the regression batch, where ``drift`` seed
            1007 then closed a pad on the thumb (a latent weakness of the drift, not of the
            move; not yet fixed) and ``withdraw`` seed 1012 on a finger.
    """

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
    gripper_open_rad: float = 0.05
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
    gripper_open_ctrl: float = 0.0
    gripper_closed_ctrl: float = 255.0
    use_hand_sphere: bool = True
    open_loop: bool = False
    grasp_set: bool = True
    grasp_set_max_angle_deg: float = 30.0
    grasp_set_angles: int = 5
    grasp_set_offsets: int = 3
    grasp_set_edge_fraction: float = 0.5
    grasp_set_flip: bool = True
    grasp_set_pad_half_width_m: float = 0.011
    grasp_set_person_margin_m: float = 0.03
    grasp_set_reach_tolerance_m: float = 0.005
    grasp_set_switch_margin: float = 0.2
    grasp_set_recheck_s: float = 0.25
    grasp_set_max_evaluations: int = 8
    grasp_set_edge_window_s: float = 0.5
    grasp_set_max_evaluations_blocked: int = 24
    grasp_set_min_insertion_depth_m: float = 0.012
    grasp_set_wrist_branch: bool = False

    def __post_init__(self) -> None:
        available = tuple(qpsolvers.available_solvers)
        if self.solver not in available:
            raise PlannerError(f"solver must be one of {available}; got {self.solver!r}")
        check_ranges(self, _RANGES, PlannerError)
        for name in ("hold_position_m", "ready_position_m"):
            object.__setattr__(self, name, check_vector(name, getattr(self, name), 3, PlannerError))
        for name in (
            "use_hand_sphere",
            "open_loop",
            "grasp_set",
            "grasp_set_flip",
            "grasp_set_wrist_branch",
        ):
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
