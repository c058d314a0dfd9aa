"""Configuration of the grasp set: the ``grasp_set`` section of the controller's config."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from perception.checks import Range, check_ranges
from planner.errors import PlannerError

__all__ = ["GraspSetConfig"]


# The accepted values of each number (perception.checks: finite, booleans excluded).
_RANGES: dict[str, Range] = {
    "max_angle_deg": Range(0.0, 60.0),
    "angles": Range(1, 15, integer=True),
    "offsets": Range(1, 9, integer=True),
    "edge_fraction": Range(0.0, 1.0),
    "pad_half_width_m": Range(0.002, 0.03),
    "person_margin_m": Range(0.0, 0.1),
    "reach_tolerance_m": Range(1e-4, 0.05),
    "switch_margin": Range(0.0, 10.0),
    "recheck_s": Range(0.0, 10.0),
    "max_evaluations": Range(0, 200, integer=True),
    "edge_window_s": Range(0.0, 5.0),
    "max_evaluations_blocked": Range(0, 200, integer=True),
    "min_insertion_depth_m": Range(0.0, 0.05),
    "min_board_points": Range(1, 10_000, integer=True),
    "min_edge_points": Range(1, 1_000, integer=True),
    "robust_rank": Range(1, 100, integer=True),
    "pad_bins": Range(1, 100, integer=True),
    "obstacle_min_height_m": Range(0.0, 0.2),
    "obstacle_max_height_m": Range(0.0, 0.2, lo_open=True),
    "obstacle_margin_m": Range(0.0, 0.1),
    "obstacle_depth_margin_m": Range(0.0, 0.1),
    "obstacle_min_points": Range(1, 1_000, integer=True),
    "hand_pinch_line": Range(0.0, 1.0),
    "hand_finger_beyond_thumb": Range(0.0, 1.0),
    "hand_breadth": Range(0.0, 1.0),
    "hand_zone_margin_m": Range(0.0, 0.1),
    "hand_zone_seen_margin_m": Range(0.0, 0.1),
    "hand_zone_depth_margin_m": Range(0.0, 0.1),
    "ik_pre_iterations": Range(0, 1_000, integer=True),
    "ik_grasp_iterations": Range(0, 1_000, integer=True),
    "ik_branch_check_iterations": Range(0, 1_000, integer=True),
    "ik_damping": Range(0.0, 10.0, lo_open=True),
    "ik_max_step_rad": Range(0.0, 3.2, lo_open=True),
    "ik_m_per_rad": Range(0.0, 10.0),
    "elbow_straight_margin_rad": Range(0.0, 1.0),
    "joint_margin_rad": Range(0.0, 3.2, lo_open=True),
    "manipulability_ref": Range(0.0, 10.0, lo_open=True),
    "clearance_ref_m": Range(0.0, 1.0, lo_open=True),
    "blocked_margin_m": Range(0.0, 0.1),
    "blocked_cost": Range(0.0, 1e6),
    "branch_cost": Range(0.0, 1e6),
    "w_residual": Range(0.0, 1e6),
    "w_margin": Range(0.0, 1e6),
    "w_manipulability": Range(0.0, 1e6),
    "w_clearance": Range(0.0, 1e6),
    "w_motion": Range(0.0, 1e6),
    "w_angle": Range(0.0, 1e6),
    "w_offset": Range(0.0, 1e6),
    "w_shallow": Range(0.0, 1e6),
}

_BOOLS = ("enabled", "flip", "wrist_branch", "hand_zone")


@dataclass(frozen=True, kw_only=True)
class GraspSetConfig:
    """The grasp set (:mod:`planner.grasp_set`): which members, how they are scored and chosen.

    ``ControllerConfig.grasp_set``; variants are made with :meth:`replace`, never by mutation.

    Attributes:
        enabled: aim at a member of the grasp set computed on the perceived board, not at
            perception's single grasp frame. Off, perception's frame is used as it is and no
            member is ever switched.
        max_angle_deg: the approach direction may turn this far either way in the board plane
            from perception's grasp z [deg] (at most 60: the gripper stays on the robot's side
            of the board, never the person's).
        angles: how many approach angles span ``±max_angle_deg`` (1: only perception's
            direction).
        offsets: how many positions along the edge (1: only its middle).
        edge_fraction: the positions span this fraction of the edge's usable half-length
            either side of its middle (0..1).
        flip: include the 2F-85's 180° turn about its approach axis (fingers swapped) as
            members (off: the turn nearer the current wrist is always taken).
        pad_half_width_m: half the finger pad's width [m]: a member is a valid pinch only
            where the board spans the whole pad width at the edge.
        person_margin_m: members whose pre-grasp (where the approach ends, the gripper facing
            the edge) brings the robot nearer the perceived forearm/hand than this are out
            [m]; at the grasp itself the fingers straddle the board next to the hand: members
            whose grasp pose leaves the robot within ``contact_min_distance_m``
            (+ ``blocked_margin_m``) of the person are ranked after every other (the collision
            limit would stop the straight-in short of them).
        reach_tolerance_m: members the scoring IK cannot reach within this (position +
            ``ik_m_per_rad`` · angle) are out [m].
        switch_margin: hysteresis: another member replaces the chosen one only if its cost is
            lower by this much (the costs are dimensionless, about 0..3).
        recheck_s: the set is scored again this often while the target is not latched [s]
            (0: every cycle).
        max_evaluations: at most this many members (nominal first; of each pinch the flip
            nearer the current wrist, its twin only if that one is out) are scored per search
            (0: none: the nominal member is kept).
        edge_window_s: the chosen member's edge is the outermost one seen in this window [s]:
            perception's segmentation of a steeply tilted board drops its part nearest the
            robot on some frames, and the board does not shrink (0: this frame's).
        max_evaluations_blocked: when none of the first ``max_evaluations`` scored members is
            in (every one blocked by the hand, unreachable or near the person), the search
            goes on through the set up to this many evaluations (below ``max_evaluations``: no
            extension). Around a steep small board the pinches nearest perception's grasp
            (angle 0 and ±15°) leave the open fingers within 15 mm of the perceived hand while
            those turned further (±30°) clear it: with 8, ``steep`` seeds 1002 and 1027 waited
            all episode with every scored member blocked; with 24 both succeed. Typical offers
            stop at 8 (the cost of the search is unchanged there).
        min_insertion_depth_m: the shallowest pinch [m]. A member blocked at
            ``insertion_depth_m`` (the open fingers within ``contact_min_distance_m`` +
            ``blocked_margin_m`` of the perceived hand) is scored again with the TCP halfway
            to this depth past the edge, then at this depth; the deeper that clears the hand
            is in, ranked after the members at full depth of the same cost, and the
            controller inserts it only so far. A member whose closed pads would reach the
            hidden fingers' zone (``hand_zone``) is pinched at the deepest depth that clears
            the zone, down to this one. 0: the pads are judged where the 2F-85's pads lie once
            closed, not where they are open: the outer pad box (18.9 mm along the approach)
            spans 14.3 mm before to 4.4 mm past the pinch site open and 1.2 mm before to
            17.7 mm past it closed on a board (the Menagerie model,
            ``tests/planner/test_pads_clear.py``), so with the pinch site on the edge the
            closed outer pads lie 17.7 of their 18.9 mm on the board (the inner pads from
            1 mm deeper on). At 12 mm (the earlier default, chosen from the open pads) a
            small board held deep (``pinch``) left no band beyond the fingers wide enough:
            6 of ``pinch`` seeds 0-29 succeeded. A small board held near its edge left
            every member blocked by a few millimetres (``steep`` seeds 1027 and 5013 waited
            all episode at 20 mm). The shallow pinch must also keep ``contact_min_distance_m``
            from the perceived hand with the gripper closed
            (:meth:`planner.grasp_set.GraspSetSearch.score`): beside the hand the closing pads
            reach where the person's fingers lie under the board, unseen (without that check
            a pad closed on a finger in ``withdraw`` seed 1014; with it for every member, not
            only the shallow ones, 8 more ``steep`` seeds of 120 waited blocked: the 6 cm hand
            sphere is larger than the hand). At or above ``insertion_depth_m``: no such
            fallback.
        wrist_branch: a member whose pre-grasp the scoring IK cannot reach from the current
            arm angles is scored again from the UR5e's other wrist branch
            (:func:`planner.grasp_set.wrist_flipped`); if it is in reach there the controller
            first moves the arm onto that branch in joint space (mink, posture task only, with
            the collision limits), then approaches. A high edge approached from above left
            every member out of reach from the ready pose (``steep`` seeds 5029, 5030, 7039
            waited all episode; with it all three succeed). Off by default: a member on the
            other branch makes an offer available while the board is still on its way in,
            which moved the approach's timing in the regression batch, where ``drift`` seed
            1007 then closed a pad on the thumb (a latent weakness of the drift, not of the
            move; not yet fixed) and ``withdraw`` seed 1012 on a finger.
        min_board_points: fewer board points than this: no set, the perceived grasp is used
            as it is.
        min_edge_points: a member's edge is found from the board points within the pad width
            of its lateral position; fewer than this many there and it is no valid pinch.
        robust_rank: the edge's position is the ``robust_rank``-th outermost of those points
            (robust to a stray point or two).
        pad_bins: the pad's width is checked for board material in this many bins.
        obstacle_min_height_m: something other than the board between a member's pads (the
            person's fingers lying on the board, a thumb under it): perceived points this far
            off the board plane [m] (nearer are the board, 1.6 mm thick, and its depth noise,
            3.4 mm σ at 1.5 m; at 10 mm a board's own points reached the count in
            ``noisy_skeleton`` seed 1008; a 9 mm finger lying on the board rises 19 mm above
            it)...
        obstacle_max_height_m: ...and no farther than the open 2F-85's fingers reach on either
            side (85 mm apart) [m]...
        obstacle_margin_m: ...within this of the pads' footprint on the board [m]: their
            width, and from the edge to where the closed pads' tips reach (the insertion depth
            and :data:`planner.gripper.PAD_CLOSED_REACH_M`), and ``obstacle_depth_margin_m``
            beyond that, inward...
        obstacle_depth_margin_m: ...the straight-in ends up to ~6 mm deeper than planned
            relative to a hand that moves (5.6 mm in ``steep`` seed 7033) and the camera sees a
            finger's top, not its rounded end (a 9 mm radius): 15 mm [m]. At 5 mm the closing
            pad caught a finger seen 5.4 cm in from the edge.
        obstacle_min_points: ...this many of them (a few stray returns are not a finger) make
            the member no pinch.
        hand_zone: the person's fingers the camera cannot see (under the board) are bounded by
            a hand model about the tracked hand (:mod:`planner.grasp_set.hand`): a member whose
            closed pads' footprint overlaps that zone is no pinch there (a shallower one may
            be). Off: only the fingers seen are an obstacle.
        hand_pinch_line: the pinch line lies this many hand lengths past the tracked palm
            centre, when the thumb is not seen (0.365: :mod:`planner.grasp_set.hand`)...
        hand_finger_beyond_thumb: ...and the hidden fingers reach this many hand lengths past
            the tip of the thumb on it (0: the index's pad lies under the thumb's, as in the
            default person's hand; the curled distal phalanges of the ``people`` hand model
            reach 0.10 past it, 2-3 cm below the board: at 0.10 every small board held deep
            is out (``pinch`` 0 of 10, ``boards`` 9 of 10 against 10 of 10 at 0, seeds
            1000-1009, all waiting with no pinch; at 0.05 ``boards`` 9 of 10 and ``pinch`` 1
            of 10); :mod:`planner.grasp_set.hand` has the anthropometry)...
        hand_breadth: ...over the hand's breadth, in hand lengths (0.45)...
        hand_zone_margin_m: ...grown by this on every side when only the tracked hand places
            it (the filtered tracker's error at the hand) [m]...
        hand_zone_seen_margin_m: ...or by this when the thumb the camera sees places it (the
            tip of a dense cluster of its points: a pixel or two, 2-3 mm at 1.3 m) [m]...
        hand_zone_depth_margin_m: ...and the pads' footprint grown by this inward (the
            straight-in's tolerance at the grasp) [m]. 5 + 3 mm: a 64-66 mm board held at the
            default 15 mm (``boards`` seeds 5000 and 5009, ``steep`` 5002), whose closed pads
            clear the fingers by 10 mm, is pinched; with 8 + 6 mm it was left waiting (so
            were 2 of 10 ``boards`` seeds). A hand that springs as the person lets go (the
            swaying hand's targets have moved while the robot held the board: ``pinch`` seed
            28, the thumb through the lower pad at 510 N) is not bounded by any margin.
        ik_pre_iterations: iterations of the short damped-least-squares IK that scores
            members, from the current pose to the pre-grasp.
        ik_grasp_iterations: its iterations from there, straight in to the grasp.
        ik_branch_check_iterations: a pre-grasp the short IK does not reach is run this many
            more iterations on the same branch before the other wrist branch is tried
            (``MemberScore.branch``).
        ik_damping: the scoring IK's damping λ (λ² is added to J Jᵀ:
            :func:`planner.dls.dls_step`).
        ik_max_step_rad: its largest joint step [rad].
        ik_m_per_rad: the orientation weight in its residual [m/rad] (6 deg counts as 1 cm).
        elbow_straight_margin_rad: the UR5e's elbow joint is straight at 0; the scoring IK
            keeps it at least this far on the side it starts on [rad].
        joint_margin_rad: the cost's joint-limit term counts margins below this [rad].
        manipulability_ref: the cost's manipulability term counts sqrt(det(J Jᵀ)) below this.
        clearance_ref_m: the cost's clearance terms count clearances below this [m].
        blocked_margin_m: a member whose grasp pose leaves the robot nearer the perceived
            hand/forearm than ``contact_min_distance_m`` + this (the IK's linearisation
            margin) is "blocked": the straight-in toward it would stall [m].
        blocked_cost: a blocked member's cost starts here.
        branch_cost: a member in reach only from the other wrist branch
            (``MemberScore.branch``): its cost starts here, after every member in reach from
            the current arm angles, before the blocked ones.
        w_residual: cost weight of the IK residual [1/m].
        w_margin, w_manipulability, w_clearance: cost weights of the joint-limit margin,
            manipulability and clearance terms (each dimensionless).
        w_motion: cost weight of the joint motion from the current pose [1/rad].
        w_angle: cost weight of the member's angle (the prior preference for perception's
            direction) [1/rad].
        w_offset: cost weight of the member's offset (per unit, 0 the edge's middle).
        w_shallow: cost weight of the insertion given up (per unit of ``insertion_depth_m``:
            a shallower pinch holds less of the board).
    """

    enabled: bool = True
    max_angle_deg: float = 30.0
    angles: int = 5
    offsets: int = 3
    edge_fraction: float = 0.5
    flip: bool = True
    pad_half_width_m: float = 0.011
    person_margin_m: float = 0.03
    reach_tolerance_m: float = 0.005
    switch_margin: float = 0.2
    recheck_s: float = 0.25
    max_evaluations: int = 8
    edge_window_s: float = 0.5
    max_evaluations_blocked: int = 24
    min_insertion_depth_m: float = 0.0
    wrist_branch: bool = False
    min_board_points: int = 20
    min_edge_points: int = 3
    robust_rank: int = 3
    pad_bins: int = 3
    obstacle_min_height_m: float = 0.015
    obstacle_max_height_m: float = 0.045
    obstacle_margin_m: float = 0.005
    obstacle_depth_margin_m: float = 0.015
    obstacle_min_points: int = 5
    hand_zone: bool = True
    hand_pinch_line: float = 0.365
    hand_finger_beyond_thumb: float = 0.0
    hand_breadth: float = 0.45
    hand_zone_margin_m: float = 0.015
    hand_zone_seen_margin_m: float = 0.005
    hand_zone_depth_margin_m: float = 0.003
    ik_pre_iterations: int = 12
    ik_grasp_iterations: int = 6
    ik_branch_check_iterations: int = 36
    ik_damping: float = 0.03
    ik_max_step_rad: float = 0.4
    ik_m_per_rad: float = 0.1
    elbow_straight_margin_rad: float = 0.02
    joint_margin_rad: float = 0.5
    manipulability_ref: float = 0.02
    clearance_ref_m: float = 0.10
    blocked_margin_m: float = 0.005
    blocked_cost: float = 10.0
    branch_cost: float = 5.0
    w_residual: float = 100.0
    w_margin: float = 1.0
    w_manipulability: float = 1.0
    w_clearance: float = 1.0
    w_motion: float = 0.1
    w_angle: float = 1.0
    w_offset: float = 0.3
    w_shallow: float = 1.0

    def __post_init__(self) -> None:
        check_ranges(self, _RANGES, PlannerError)
        for name in _BOOLS:
            if not isinstance(getattr(self, name), bool):
                raise PlannerError(f"{name} must be a bool; got {getattr(self, name)!r}")
        if self.obstacle_min_height_m >= self.obstacle_max_height_m:
            raise PlannerError(
                "obstacle_min_height_m must be in [0, obstacle_max_height_m="
                f"{self.obstacle_max_height_m}); got {self.obstacle_min_height_m!r}"
            )

    def replace(self, **changes: object) -> GraspSetConfig:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
