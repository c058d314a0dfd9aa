"""The handoff state machine's state, guards, work and actions; its table is
:data:`planner.transitions.TRANSITIONS`.

:class:`HandoffMachine` knows what perception told it and where the TCP is; it chooses the
phase and the goal pose of the TCP. It never moves the arm itself: the controller
(:mod:`planner.controller`) solves the IK toward :attr:`HandoffMachine.goal_p` /
:attr:`HandoffMachine.goal_r` each cycle.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from perception import GraspFrame, PerceptionResult, Status
from planner.config import ControllerConfig
from planner.grasp_pose import GripperAxes, grasp_tcp_pose, pregrasp_position
from planner.rotations import angle_between
from planner.small import norm, percentile
from planner.target_filter import GraspTargetFilter
from planner.transitions import TRANSITIONS, Transition, mermaid, rows_of
from planner.types import Phase, Reason

__all__ = ["Cycle", "GraspAlternatives", "HandoffMachine", "markdown"]

# Weight of the orientation error in the progress measure of "stalled" [m/rad]: 0.1 m per
# radian makes a 6 deg error count as 1 cm, the size of the pre-grasp tolerance.
ERR_M_PER_RAD = 0.1
# The offer counts as settled once its track spans this fraction of offer_settle_s (the
# camera's frames do not land exactly on the window's ends).
SETTLE_SPAN_FRACTION = 0.8
# Backing off resumes an approach only once the gripper is about open: the driver within this
# of gripper_open_rad [rad] (a board held a moment ago may keep the fingers from opening fully).
REOPEN_MARGIN_RAD = 0.05
# A withdrawal moves the hand and the board's edge this many times withdraw_distance_m away
# (the person pulls back ~0.2 m; a drifting hand sways a few cm and is followed).
HAND_WITHDRAW_FACTOR = 2.0
# The board's person-side edge, for its speed, is this percentile of the board points along
# the grasp axis: robust to single noisy returns, still on the side the gripper cannot hide.
EDGE_PERCENTILE = 5.0
# The window of the board's speed [s]: a slope's noise falls as its window^1.5, and a reach
# (0.5-1.2 m/s peaks) still shows within it; 0.3 s let heavy depth noise read as 0.25 m/s.
MOTION_WINDOW_S = 0.5
# A latched target follows the tracked hand's mean over this window [s] (six frames cut a
# tracker's jitter by 2.4; it lags a hand swaying at 3 cm/s by 3 mm).
HAND_MEAN_S = 0.2
# The arm's position servos lag their command by about this [s] (measured: 12-16 mm behind a
# command moving in at 60-70 mm/s).
SERVO_LAG_S = 0.2
# A latched target is kept on the perceived plane only when that plane can be the latched
# board: its normal turned less than this from the latched board normal [deg]. Near the
# gripper the segmentation can return another surface (in steep seed 7026 one 11 cm off the
# board and turned 80-90 degrees, as not_a_board and at times as ok), and projecting onto it
# dragged the grasp 9 cm along the board until the straight-in stalled. The plane's offset is
# no test: the target the hand's motion carries can be centimetres off the board (4 cm in
# steep seed 1015, tracker lag), which the projection corrects.
PLANE_GATE_DEG = 25.0


@dataclass(frozen=True)
class Cycle:
    """One control cycle's inputs to the machine.

    Attributes:
        t: time [s].
        tcp_p: (3,) TCP position at the commanded arm angles, world [m].
        tcp_r: (3, 3) TCP rotation at the commanded arm angles, world.
        driver: gripper driver joint angle [rad].
        driver_speed: |d driver / dt| since the last cycle [rad/s] (inf on the first).
        arm_tcp_p: (3,) the TCP where the arm's joint encoders put it, world [m] (the servos
            lag the command); None when not computed (outside APPROACH and GRASP).
        gap_m: the pads' distance the driver puts them at through the unloaded linkage [m]
            (it reads 1.5-2 mm under what a squeeze holds); None when unknown (then no close
            counts as blocked).
    """

    t: float
    tcp_p: np.ndarray
    tcp_r: np.ndarray
    driver: float
    driver_speed: float
    arm_tcp_p: np.ndarray | None = None
    gap_m: float | None = None


class GraspAlternatives(Protocol):
    """Other grasps of the same offer (the grasp set, :class:`planner.grasp_set.GraspChooser`
    through the controller): asked before a stalled approach is given up as unreachable."""

    def has_alternative(self) -> bool:
        """Another member is known to be valid, reachable and clear of the person."""
        ...

    def keeps_flip(self) -> bool:
        """The target is a chosen member: its x sign (the flip) is part of the choice."""
        ...

    def switch(self, k: Cycle) -> GraspFrame | None:
        """Give the current member up; the grasp frame of the best other one, or None."""
        ...

    def insertion_depth_m(self) -> float:
        """How far past the edge the TCP goes for the chosen member [m]."""
        ...

    def repositioning(self) -> bool:
        """The arm is moving in joint space onto the other wrist branch before it approaches
        the chosen member (its TCP error need not shrink meanwhile: no stall is counted)."""
        ...


@dataclass
class _Seen:
    """What perception has told the machine, and when."""

    offer: GraspFrame | None = None  # this cycle's grasp, when perception is OK
    withheld: bool = False  # this cycle's "mine!" cue
    hand: np.ndarray | None = None  # the last tracked hand, world [m]
    # The tracked hand over the last HAND_MEAN_S: (t, hand) (its mean: hand_mean).
    hand_track: collections.deque[tuple[float, np.ndarray]] = field(
        default_factory=collections.deque
    )
    board: np.ndarray | None = None  # this cycle's board points (N, 3), world [m]
    board_t: float = -math.inf  # when ``board`` was perceived [s]
    edge_m: float | None = None  # this cycle's person-side board edge along the latched z [m]
    last_offer_t: float = -math.inf
    last_board_t: float = -math.inf  # perception last saw a board offered (status OK)
    last_skeleton_t: float = -math.inf
    last_hand_t: float = -math.inf
    offer_track: collections.deque[tuple[float, np.ndarray]] = field(
        default_factory=collections.deque
    )
    # The board's motion over the last MOTION_WINDOW_S (its speed: board_speed_m_s): per cycle
    # its person-side edge along the grasp z (relative to ``motion_ref``) and its centroid.
    motion_track: collections.deque[tuple[float, float, np.ndarray]] = field(
        default_factory=collections.deque
    )
    motion_ref: np.ndarray | None = None


@dataclass
class _Attempts:
    """Offers given up on, and how often they were retried."""

    rejected: np.ndarray | None = None  # the target given up on, world [m]
    rejected_t: float = -math.inf
    retries: int = 0
    missed_t: float = -math.inf  # when the gripper last closed on nothing


@dataclass
class _Latch:
    """Where the hand, the target and the board's person-side edge were when the grasp target
    was latched (from then on the target moves with the tracked hand, on the board's plane)."""

    hand: np.ndarray | None = None
    hand_to_target_m: float | None = None
    target: np.ndarray | None = None  # the target at the latch, world [m]
    axis: np.ndarray | None = None  # the grasp z at the latch (toward the robot), world
    edge_m: float | None = None  # the board's person-side edge along ``axis`` [m]
    # When the target was last kept on the perceived plane (or the plane seen at the latch) [s].
    plane_t: float | None = None


class HandoffMachine:
    """State, guards, phase work and actions of the handoff (see :mod:`planner.transitions`).

    Attributes:
        phase, reason: the current phase and why it was entered.
        goal_p, goal_r: (3,) position [m] and (3, 3) rotation of the TCP goal, world.
        target: the filtered grasp target (latched from the pre-grasp on).
    """

    def __init__(
        self, config: ControllerConfig, axes: GripperAxes, ready_rotation: np.ndarray
    ) -> None:
        self.config, self.axes = config, axes
        self.ready_rotation = np.array(ready_rotation, dtype=float)
        self.target = GraspTargetFilter(config.target_filter_tau_s)
        # The grasp set, when the controller has one: the target's x sign is then the chosen
        # member's flip (kept as it is), and a stalled approach first tries another member.
        self.alternatives: GraspAlternatives | None = None
        # Where the ready pose is moved to, out of the camera's view of the hand [m] (the
        # controller sets it; kept through resets: the camera does not move).
        self.ready_offset = np.zeros(3)
        self.reset()

    def reset(self) -> None:
        """WAIT at the ready pose, nothing seen, nothing tried."""
        self.target.reset()
        self.phase, self.reason = Phase.WAIT, Reason.RESET
        self.phase_t: float | None = None
        self.seen, self.attempts, self.latch = _Seen(), _Attempts(), _Latch()
        self._go_ready()  # goal_p, goal_r: the ready pose
        self.grasp_pose: np.ndarray | None = None  # (4, 4) TCP pose of the grasp
        self.waypoint: np.ndarray | None = None  # BACK_OFF's first goal: out along grasp +z
        self.opening = False  # BACK_OFF waits for the gripper to open before moving
        self._best_err, self._best_t = math.inf, 0.0
        # Since when the grasp's closed pads would reach the hidden fingers (the controller
        # sets it each cycle from the grasp set; None: clear, or not known).
        self.fingers_blocked_since: float | None = None
        # The grasp goal's speed along the approach in GRASP [m/s] (low-passed over
        # SERVO_LAG_S; positive: inward, a receding board) and its last (t, position).
        self._goal_inward_m_s = 0.0
        self._goal_prev: tuple[float, np.ndarray] | None = None

    # --- perception -----------------------------------------------------------------------

    def perceive(self, result: PerceptionResult | None, t: float) -> None:
        """Take this cycle's perception (None when none arrived)."""
        cfg, seen = self.config, self.seen
        seen.offer, seen.withheld = None, False
        if result is not None:
            if result.forearm is not None:
                seen.last_skeleton_t = t
            skel = result.skeleton
            hand = None
            if skel is not None and np.all(np.isfinite(skel.hand)):
                hand = np.array(skel.hand)
            elif result.hand_sphere is not None:
                hand = np.array(result.hand_sphere.center)
            if hand is not None:
                seen.hand, seen.last_hand_t = hand, t
                seen.hand_track.append((t, hand))
            while seen.hand_track and seen.hand_track[0][0] < t - HAND_MEAN_S:
                seen.hand_track.popleft()
            seen.withheld = result.status is Status.HAND_NOT_OFFERED
            pts = result.target_points
            seen.board = None if result.plane is None or pts is None or len(pts) == 0 else pts
            seen.board_t = t
            seen.edge_m = self._person_edge(seen.board)
            self._track_motion(t)
            if self.target.latched and self.phase in (Phase.APPROACH, Phase.GRASP, Phase.CLOSE):
                self._follow_hand(result, t)
            if result.ok:
                seen.last_board_t = t
            if result.ok and result.grasp is not None:
                seen.offer, seen.last_offer_t = result.grasp, t
                self.target.update(result.grasp.position, result.grasp.rotation, cfg.dt_s)
                track = seen.offer_track
                track.append((t, np.array(result.grasp.position)))
                while track and track[0][0] < t - cfg.offer_settle_s:
                    track.popleft()
        if t - seen.last_board_t > cfg.perception_timeout_s:
            # The person took the board back (perception lost it): a later offer is new. A
            # grasp the controller holds back (the grasp set while the gripper is at the board)
            # is no such loss.
            self.attempts.rejected = None
        if t - seen.last_offer_t > cfg.perception_timeout_s and not self.target.latched:
            self.target.reset()

    def _person_edge(self, board: np.ndarray | None) -> float | None:
        """The board's person-side edge along the latched grasp z [m]: the least projection of
        the board points. The gripper comes from the robot's side, so hiding part of the board
        can only move this edge toward the robot, never away from it; None before the latch or
        without a board this cycle."""
        axis = self.latch.axis
        if axis is None or board is None:
            return None
        return float(np.min(board @ axis))

    def hand_mean(self) -> np.ndarray | None:
        """The tracked hand's mean over the last ``HAND_MEAN_S`` [m] (None when untracked)."""
        track = self.seen.hand_track
        if not track:
            return None
        return np.mean([h for _, h in track], axis=0)

    def _follow_hand(self, result: PerceptionResult, t: float) -> None:
        """A latched target follows the tracked hand's mean over ``HAND_MEAN_S``, from that
        mean at the latch (the board is rigid in the hand), and stays on the board's visible
        plane (when the perceived plane can be that board: ``PLANE_GATE_DEG``); the perceived
        grasp point is not used, for the gripper hides the edge it would be found on. A single
        tracked point taken at the latch put the tracker's jitter (1.5 cm in ``pinch``) into
        every later target, unfiltered: the pads closed 18 mm deeper than chosen in ``pinch``
        seed 79, on a finger. Both ends are means of the same window, so a moving hand's lag
        behind its mean does not shift the target. (The board's edge in the depth image is no
        steadier: as perception segments more or less of a noisy board, its person-side edge
        jumps 2-5 cm from frame to frame.)"""
        latch, target = self.latch, self.target
        hand = self.hand_mean()
        if latch.hand is None or latch.target is None or hand is None:
            return
        shift = hand - latch.hand
        p = latch.target + shift
        plane = result.plane
        if plane is not None and target.rotation is not None:
            n = np.asarray(plane.normal, dtype=float)
            if abs(float(n @ target.rotation[:, 0])) >= math.cos(math.radians(PLANE_GATE_DEG)):
                p = p - (float(n @ p) + float(plane.offset)) * n
                self.latch.plane_t = t
        cfg = self.config
        tau = cfg.target_filter_tau_s
        alpha = 1.0 if tau == 0.0 else 1.0 - math.exp(-cfg.dt_s / tau)
        assert target.position is not None
        target.position = target.position + alpha * (p - target.position)

    def _motion_axis(self) -> np.ndarray | None:
        """The grasp z the board's motion is measured along: the latched one, else the
        filtered target's (it turns slowly)."""
        if self.latch.axis is not None:
            return self.latch.axis
        rot = self.target.rotation
        return None if rot is None else rot[:, 2]

    def _track_motion(self, t: float) -> None:
        seen, track = self.seen, self.seen.motion_track
        axis = self._motion_axis()
        if seen.board is None or axis is None:
            return
        centroid = seen.board.mean(axis=0)
        if seen.motion_ref is None or not track:
            seen.motion_ref = centroid
        # Relative to a point near the board, so the slow turn of the axis adds no motion; a
        # low percentile, not the minimum, so one noisy depth return does not move the edge.
        edge = percentile((seen.board - seen.motion_ref) @ axis, EDGE_PERCENTILE)
        track.append((t, edge, centroid))
        while track and track[0][0] < t - MOTION_WINDOW_S:
            track.popleft()

    def board_speed_m_s(self) -> float:
        """Speed of the perceived board [m/s], least-squares slopes over the last
        ``MOTION_WINDOW_S``: along the grasp z, of its person-side edge (the gripper, coming
        from the robot's side, hides only the other one); across it, of its centroid (which
        the gripper's occlusion shifts along z). The depth image's board is steadier than the
        tracked hand, whose jitter a person's reach cannot be told from. 0 until the track
        spans most of that window."""
        track, axis = self.seen.motion_track, self._motion_axis()
        if axis is None or len(track) < 3:
            return 0.0
        if track[-1][0] - track[0][0] < SETTLE_SPAN_FRACTION * MOTION_WINDOW_S:
            return 0.0
        ts = np.array([s[0] for s in track])
        dt = ts - ts.mean()
        edges = np.array([s[1] for s in track])
        centroids = np.array([s[2] for s in track])
        v_edge = float(dt @ (edges - edges.mean())) / float(dt @ dt)
        v_centroid = dt @ (centroids - centroids.mean(axis=0)) / float(dt @ dt)
        across = v_centroid - float(v_centroid @ axis) * axis
        return math.hypot(v_edge, norm(across))

    def _offer_settled(self) -> bool:
        """The perceived grasp stayed within ``offer_settle_m`` of its latest position for
        ``offer_settle_s`` (the person finished reaching out)."""
        track, cfg = self.seen.offer_track, self.config
        if not track or track[-1][0] - track[0][0] < SETTLE_SPAN_FRACTION * cfg.offer_settle_s:
            return cfg.offer_settle_s == 0.0
        latest = track[-1][1]
        return all(norm(p - latest) <= cfg.offer_settle_m for _, p in track)

    # --- one cycle ------------------------------------------------------------------------

    def step(self, k: Cycle) -> None:
        """Run the table for this cycle: transitions, and the work of the phase(s) it ends in."""
        if self.phase_t is None:
            self.phase_t = self._best_t = k.t
        while True:
            before, after = rows_of(self.phase)
            row = self._first(before, k)
            if row is None:
                _WORK[self.phase](self, k)
                row = self._first(after, k)
            if row is None or row.next is None:
                return
            self._take(row, k)
            if not row.same_cycle:
                return

    def _first(self, rows: tuple[Transition, ...], k: Cycle) -> Transition | None:
        for row in rows:
            if _GUARDS[row.guard](self, k):
                return row
        return None

    def _take(self, row: Transition, k: Cycle) -> None:
        assert row.next is not None and row.reason is not None
        if row.action is not None:
            _ACTIONS[row.action](self, k)
        enter = _ENTER.get(row.next)
        if enter is not None:
            enter(self, k)
        self.phase, self.reason, self.phase_t = row.next, row.reason, k.t
        self._best_err, self._best_t = math.inf, k.t

    def in_phase_s(self, k: Cycle) -> float:
        assert self.phase_t is not None
        return k.t - self.phase_t

    # --- measures the guards share ----------------------------------------------------------

    def _errors(self, k: Cycle) -> tuple[float, float]:
        pos = norm(k.tcp_p - self.goal_p)
        return pos, angle_between(k.tcp_r, self.goal_r)

    def reached(self, k: Cycle, tight: bool = False) -> bool:
        """The TCP is at the goal: within the grasp tolerances (``tight``) or the waypoint ones."""
        cfg = self.config
        pos, ang = self._errors(k)
        if tight:
            return pos <= cfg.grasp_tolerance_m and ang <= math.radians(cfg.grasp_tolerance_deg)
        return pos <= cfg.pregrasp_tolerance_m and ang <= math.radians(cfg.pregrasp_tolerance_deg)

    def stalled(self, k: Cycle) -> bool:
        """No progress toward the goal for ``unreachable_timeout_s`` (updates the best error);
        never while the arm changes wrist branch (its own progress is the controller's)."""
        if self.alternatives is not None and self.alternatives.repositioning():
            self._best_err, self._best_t = math.inf, k.t
            return False
        pos, ang = self._errors(k)
        err = pos + ERR_M_PER_RAD * ang
        if err < self._best_err - self.config.progress_epsilon_m:
            self._best_err, self._best_t = err, k.t
        return k.t - self._best_t > self.config.unreachable_timeout_s

    def offer_available(self, t: float) -> bool:
        """A settled offer that was not just missed, and not one given up on (forgets a
        rejected target once the offer has moved ``new_offer_distance_m`` from it)."""
        if self.wait_cause(t):
            return False
        att = self.attempts
        if att.rejected is not None and self._new_target():
            att.rejected, att.retries = None, 0
        return True

    def _new_target(self) -> bool:
        """The target moved ``new_offer_distance_m`` from the rejected one."""
        rejected, position = self.attempts.rejected, self.target.position
        if rejected is None or position is None:
            return False
        return norm(position - rejected) > self.config.new_offer_distance_m

    def wait_cause(self, t: float) -> str:
        """Why no offer is available at ``t`` (:meth:`offer_available`), "" when one is:
        ``withheld`` ("mine!"), ``no_offer`` (no grasp this cycle), ``settling`` (the target
        filter or the offer is not yet steady), ``retry_pause`` (just missed: the person
        offers again first) or ``given_up`` (a rejected target: retries used, or waiting
        ``retry_after_s``). No side effects."""
        cfg, seen, att = self.config, self.seen, self.attempts
        if seen.withheld:
            return "withheld"
        if seen.offer is None:
            return "no_offer"
        if not self.target.valid or not self._offer_settled():
            return "settling"
        if t - att.missed_t <= cfg.retry_after_s:
            # The person has just pulled the board away: let them offer it again first.
            return "retry_pause"
        if att.rejected is not None and self.target.position is not None:
            if self._new_target():
                return ""
            if att.retries < cfg.max_retries and t - att.rejected_t > cfg.retry_after_s:
                return ""
            return "given_up"
        return ""

    # --- guards (named in the table) --------------------------------------------------------

    def guard_offer_ready(self, k: Cycle) -> bool:
        """A settled offer is available (see ``offer_available``)."""
        return self.offer_available(k.t)

    def guard_hand_withheld(self, k: Cycle) -> bool:
        """Perception reports "mine!": the elbow is closer to the robot than the hand."""
        return self.seen.withheld

    def guard_offer_stale(self, k: Cycle) -> bool:
        """No valid grasp from perception for ``perception_timeout_s``."""
        return k.t - self.seen.last_offer_t > self.config.perception_timeout_s

    def guard_no_target(self, k: Cycle) -> bool:
        """The filtered grasp target is empty (it was reset)."""
        return self.target.position is None or self.target.rotation is None

    def guard_at_goal(self, k: Cycle) -> bool:
        """The TCP is within the waypoint tolerances of the goal."""
        return self.reached(k)

    def guard_stalled(self, k: Cycle) -> bool:
        """No progress toward the goal for ``unreachable_timeout_s``."""
        return self.stalled(k)

    def guard_stalled_other_grasp(self, k: Cycle) -> bool:
        """No progress toward the goal for ``unreachable_timeout_s``, and the grasp set has
        another member to try."""
        return (
            self.alternatives is not None
            and self.stalled(k)
            and self.alternatives.has_alternative()
        )

    def guard_skeleton_lost(self, k: Cycle) -> bool:
        """No forearm from perception for ``perception_timeout_s``."""
        return k.t - self.seen.last_skeleton_t > self.config.perception_timeout_s

    def guard_board_moved(self, k: Cycle) -> bool:
        """The board was pulled back: the tracked hand moved twice ``withdraw_distance_m``
        away from the robot (along the latched grasp z) since the latch, and so did the board's
        person-side edge when a board is seen (hiding part of the board cannot move that edge
        away; a hand drifting a few centimetres is followed, not taken for a withdrawal). A
        perceived grasp point that jumped is no evidence."""
        cfg, seen, latch = self.config, self.seen, self.latch
        if seen.hand is None or latch.hand is None or latch.axis is None:
            return False
        far = HAND_WITHDRAW_FACTOR * cfg.withdraw_distance_m
        if float((latch.hand - seen.hand) @ latch.axis) <= far:
            return False
        if seen.edge_m is None or latch.edge_m is None:
            return True
        return latch.edge_m - seen.edge_m > far

    def guard_hand_moving(self, k: Cycle) -> bool:
        """The board in the hand moves faster than ``grasp_max_offer_speed_m_s``: a person
        still reaching (or reaching again) is not chased with the fingers open at the board."""
        return self.board_speed_m_s() > self.config.grasp_max_offer_speed_m_s

    def guard_fingers_in_the_way(self, k: Cycle) -> bool:
        """The grasp's closed pads would reach the person's hidden fingers (the grasp set's
        hand model, :mod:`planner.grasp_set.hand`, on the latest frames) and have done so for
        ``FINGERS_PERSIST_S``: the straight-in stops short and backs off."""
        since = self.fingers_blocked_since
        return since is not None and k.t - since >= FINGERS_PERSIST_S

    def guard_board_turned(self, k: Cycle) -> bool:
        """The board is seen on this cycle, but the latched target has not been kept on its
        plane for ``BOARD_TURNED_S``: the board turned out of the latched grasp's plane
        (``PLANE_GATE_DEG``), and the straight-in backs off to take it afresh."""
        since, seen = self.latch.plane_t, self.seen
        if since is None or seen.board is None or seen.board_t != k.t:
            return False
        return k.t - since >= BOARD_TURNED_S

    def guard_at_grasp(self, k: Cycle) -> bool:
        """The TCP is within the grasp tolerances of the grasp pose, and the arm (its joint
        encoders) no more than ``grasp_settle_m`` short of it along the approach (more behind
        a receding board: its speed times ``SERVO_LAG_S``): the pads close on an arm that will
        not go on in on the board while they close (lagging a board that sways across or
        toward the robot, it may be off the pose otherwise)."""
        if not self.reached(k, tight=True):
            return False
        if k.arm_tcp_p is None:
            return True
        ax = self.axes
        inward = ax.approach_sign * self.goal_r[:, ax.approach]
        # Behind a board that recedes (the goal moving inward) the arm lags by the goal's
        # speed times the servos' lag without going in on the board: that much more is allowed.
        allow = self.config.grasp_settle_m + max(0.0, self._goal_inward_m_s) * SERVO_LAG_S
        return float((self.goal_p - k.arm_tcp_p) @ inward) <= allow

    def guard_gripper_stopped(self, k: Cycle) -> bool:
        """CLOSE has lasted ``close_min_s`` and the driver joint has stopped."""
        cfg = self.config
        return self.in_phase_s(k) >= cfg.close_min_s and k.driver_speed < cfg.gripper_still_rad_s

    def guard_gripper_blocked(self, k: Cycle) -> bool:
        """The close stopped (or timed out) with the pads more than ``gripper_blocked_m``
        apart: something thicker than a board is between them (a finger): reopen, back off."""
        if k.gap_m is None or k.gap_m <= self.config.gripper_blocked_m:
            return False
        return self.guard_gripper_stopped(k) or self.guard_close_timed_out(k)

    def guard_close_timed_out(self, k: Cycle) -> bool:
        """CLOSE has lasted ``close_timeout_s``."""
        return self.in_phase_s(k) >= self.config.close_timeout_s

    def guard_closed_on_nothing(self, k: Cycle) -> bool:
        """The gripper has closed (stopped, or timed out) past where a board stops it: it
        holds nothing (the gripper's own "no object detected")."""
        closed = self.guard_gripper_stopped(k) or self.guard_close_timed_out(k)
        return closed and k.driver > self.config.gripper_empty_rad

    def guard_hand_moved_away(self, k: Cycle) -> bool:
        """The tracked hand moved ``release_distance_m`` farther from the board than at the
        latch."""
        seen, latch = self.seen, self.latch
        assert self.target.position is not None
        return (
            seen.hand is not None
            and latch.hand_to_target_m is not None
            and norm(seen.hand - self.target.position) - latch.hand_to_target_m
            > self.config.release_distance_m
        )

    def guard_hand_untracked(self, k: Cycle) -> bool:
        """The hand has not been tracked for ``release_untracked_s``."""
        return k.t - self.seen.last_hand_t > self.config.release_untracked_s

    def guard_release_timed_out(self, k: Cycle) -> bool:
        """RELEASE_WAIT has lasted ``release_wait_timeout_s``."""
        return self.in_phase_s(k) > self.config.release_wait_timeout_s

    def guard_gripper_opening(self, k: Cycle) -> bool:
        """The gripper was closed and is still opening (for up to ``close_timeout_s``)."""
        cfg = self.config
        return (
            self.opening
            and k.driver > cfg.gripper_open_rad
            and self.in_phase_s(k) < cfg.close_timeout_s
        )

    def guard_offer_ready_again(self, k: Cycle) -> bool:
        """BACK_OFF has lasted ``back_off_min_s``, the gripper is open and an offer is available."""
        cfg = self.config
        return (
            self.in_phase_s(k) >= cfg.back_off_min_s
            and k.driver <= cfg.gripper_open_rad + REOPEN_MARGIN_RAD
            and self.offer_available(k.t)
        )

    def guard_at_ready(self, k: Cycle) -> bool:
        """No waypoint left and the TCP is at the ready pose."""
        return self.waypoint is None and self.reached(k)

    def guard_ready_stalled(self, k: Cycle) -> bool:
        """No waypoint left and no progress toward the ready pose."""
        return self.waypoint is None and self.stalled(k)

    # --- the work of each phase -------------------------------------------------------------

    def _go_ready(self) -> None:
        self.goal_p = np.array(self.config.ready_position_m) + self.ready_offset
        self.goal_r = self.ready_rotation

    def work_wait(self, k: Cycle) -> None:
        self._go_ready()

    def work_approach(self, k: Cycle) -> None:
        """Follow the filtered target to its pre-grasp standoff; latch it once close and the
        hand is still (a target latched while the person still moves would keep the filter's
        lag behind the board); a hand that starts moving again unlatches it."""
        cfg, target = self.config, self.target
        assert target.position is not None and target.rotation is not None
        moving = self.guard_hand_moving(k)
        if target.latched and moving:
            target.latched, self.latch = False, _Latch()
        elif not moving and norm(k.tcp_p - target.position) < cfg.latch_distance_m:
            self._latch()
        ref: np.ndarray | None = k.tcp_r if self.grasp_pose is None else self.grasp_pose[:3, :3]
        if self.alternatives is not None and self.alternatives.keeps_flip():
            ref = None  # the member's flip is part of the choice
        self.grasp_pose = grasp_tcp_pose(
            target.position, target.rotation, self._insertion_depth(), self.axes, ref
        )
        self.goal_r = self.grasp_pose[:3, :3]
        self.goal_p = pregrasp_position(target.position, target.rotation, cfg.standoff_m)

    def _insertion_depth(self) -> float:
        """How far past the edge the TCP goes [m]: the chosen member's depth when the target
        is a member of the grasp set, else ``insertion_depth_m``."""
        alt = self.alternatives
        if alt is not None and alt.keeps_flip():
            return alt.insertion_depth_m()
        return self.config.insertion_depth_m

    def work_grasp(self, k: Cycle) -> None:
        """Straight in along grasp -z to the grasp pose of the latched target, which follows
        the board in the hand (a drifting hand is followed to the end)."""
        target = self.target
        assert self.grasp_pose is not None and target.position is not None
        assert target.rotation is not None
        self.grasp_pose = grasp_tcp_pose(
            target.position,
            target.rotation,
            self._insertion_depth(),
            self.axes,
            self.grasp_pose[:3, :3],
        )
        goal = self.grasp_pose[:3, 3]
        if self._goal_prev is not None and k.t > self._goal_prev[0]:
            ax = self.axes
            inward = ax.approach_sign * self.grasp_pose[:3, ax.approach]
            v = float((goal - self._goal_prev[1]) @ inward) / (k.t - self._goal_prev[0])
            a = min(1.0, (k.t - self._goal_prev[0]) / SERVO_LAG_S)
            self._goal_inward_m_s += a * (v - self._goal_inward_m_s)
        self._goal_prev = (k.t, goal.copy())
        self.goal_p, self.goal_r = goal, self.grasp_pose[:3, :3]

    def work_close(self, k: Cycle) -> None:
        """The pads close on the grasp pose of the latched target, which goes on following
        the board (a swaying hand carried the board 14 mm along the approach in the 0.4 s the
        pads took to close, its thumb into a pad: ``pinch`` seed 22)."""
        if self.grasp_pose is not None and self.target.position is not None:
            self.work_grasp(k)

    def work_hold_still(self, k: Cycle) -> None:
        """RETREAT, HOLD: the goal set on entry stands."""

    def work_release_wait(self, k: Cycle) -> None:
        """Hold still; note how far the hand is from the board, if it was not seen at latch."""
        assert self.target.position is not None
        seen, latch = self.seen, self.latch
        if seen.hand is not None and latch.hand_to_target_m is None:
            latch.hand_to_target_m = norm(seen.hand - self.target.position)

    def work_back_off(self, k: Cycle) -> None:
        """Out along the grasp axis to the waypoint (if any), then to the ready pose."""
        self.opening = False  # the gripper is open: the hold row let the work run
        if self.waypoint is not None:
            self.goal_p = self.waypoint
            if self.reached(k) or self.stalled(k):
                self.waypoint = None
                self._best_err, self._best_t = math.inf, k.t
        else:
            self._go_ready()

    def _latch(self) -> None:
        target, hand = self.target, self.hand_mean()
        if target.latched or target.position is None:
            return
        target.latched = True
        axis = None if target.rotation is None else np.array(target.rotation[:, 2], dtype=float)
        self.latch = _Latch(
            hand=None if hand is None else hand.copy(),
            hand_to_target_m=None if hand is None else norm(hand - target.position),
            target=target.position.copy(),
            axis=axis,
        )
        self.latch.edge_m = self._person_edge(self.seen.board)
        if self.seen.board is not None:
            self.latch.plane_t = self.seen.board_t

    # --- entering a phase -------------------------------------------------------------------

    def enter_approach(self, k: Cycle) -> None:
        self.grasp_pose = None

    def enter_grasp(self, k: Cycle) -> None:
        self._latch()
        self.fingers_blocked_since = None
        self._goal_inward_m_s, self._goal_prev = 0.0, None

    def enter_retreat(self, k: Cycle) -> None:
        self.goal_p = np.array(self.config.hold_position_m)

    def enter_back_off(self, k: Cycle) -> None:
        """Leave along the grasp axis if the fingers were at the board; open first if closed."""
        self.waypoint = None
        if self.phase in CONTACT_PHASES and self.target.rotation is not None:
            self.waypoint = k.tcp_p + self.config.standoff_m * self.target.rotation[:, 2]
        self.opening = self.phase in GRIPPER_CLOSED_PHASES
        self.target.reset()
        self.grasp_pose = None

    # --- actions (named in the table) -------------------------------------------------------

    def action_count_retry(self, k: Cycle) -> None:
        """Give up on this target for ``retry_after_s``, at most ``max_retries`` times."""
        att = self.attempts
        if self.target.position is not None:
            if att.rejected is not None:
                att.retries += 1
            att.rejected, att.rejected_t = self.target.position.copy(), k.t

    def action_note_miss(self, k: Cycle) -> None:
        """Remember when the gripper closed on nothing (wait ``retry_after_s`` for the person
        to offer again), and count a retry."""
        self.attempts.missed_t = k.t
        self.action_count_retry(k)

    def action_reject_offer(self, k: Cycle) -> None:
        """The person would not let go: leave this offer alone until it changes."""
        att = self.attempts
        if self.target.position is not None:
            att.rejected, att.rejected_t = self.target.position.copy(), k.t
            att.retries = self.config.max_retries

    def action_stop_here(self, k: Cycle) -> None:
        """Hold the board where the arm stopped."""
        self.goal_p = k.tcp_p.copy()

    def action_switch_grasp(self, k: Cycle) -> None:
        """Give up this member of the grasp set and aim at the best other one."""
        frame = None if self.alternatives is None else self.alternatives.switch(k)
        if frame is not None:
            self.target.position = np.array(frame.position, dtype=float)
            self.target.rotation = np.array(frame.rotation, dtype=float)


# The hidden fingers' zone must overlap the grasp this long before the straight-in gives up
# (a frame or two of a thumb seen too far out is not enough) [s].
FINGERS_PERSIST_S = 0.15
# A latched target whose board is seen but has not been a plane it can be kept on (within
# PLANE_GATE_DEG of the latched board normal) for this long [s] is given up: the board turned
# with the wrist out of the grasp's plane, and the target, following the tracked hand alone,
# leaves the board (in ``drift_approach`` seed 3042 by 40-50 mm, the pads then closing beside
# the board, toward the palm: ``missed``). Ten frames at 30 Hz: one frame's other surface
# (steep seed 7026) is not enough.
BOARD_TURNED_S = 0.3

# Phases in which the fingers are at the board, and in which the gripper is closed.
CONTACT_PHASES = (Phase.GRASP, Phase.CLOSE, Phase.RELEASE_WAIT)
GRIPPER_CLOSED_PHASES = (Phase.CLOSE, Phase.RELEASE_WAIT, Phase.RETREAT, Phase.HOLD)

_Fn = Callable[[HandoffMachine, Cycle], object]


def _method(prefix: str, name: str) -> _Fn:
    fn = getattr(HandoffMachine, f"{prefix}_{name}", None)
    if fn is None:
        raise ImportError(f"planner.transitions names {prefix} {name!r}: no HandoffMachine method")
    return fn  # type: ignore[no-any-return]


_GUARDS: dict[str, _Fn] = {t.guard: _method("guard", t.guard) for t in TRANSITIONS}
_ACTIONS: dict[str, _Fn] = {t.action: _method("action", t.action) for t in TRANSITIONS if t.action}
_HOLD_STILL = HandoffMachine.work_hold_still
_WORK: dict[Phase, _Fn] = {
    p: getattr(HandoffMachine, f"work_{p.value}", _HOLD_STILL) for p in Phase
}
_ENTER: dict[Phase, _Fn] = {
    p: getattr(HandoffMachine, f"enter_{p.value}")
    for p in Phase
    if hasattr(HandoffMachine, f"enter_{p.value}")
}


def _doc(fn: _Fn) -> str:
    return " ".join((fn.__doc__ or "").split()).replace("``", "`")


def markdown() -> str:
    """``docs/state_machine.md``: the transition table drawn, and what its names mean."""
    guards = "\n".join(f"| `{name}` | {_doc(fn)} |" for name, fn in _GUARDS.items())
    actions = "\n".join(f"| `{name}` | {_doc(fn)} |" for name, fn in _ACTIONS.items())
    return f"""# The handoff state machine

Generated from `planner/transitions.py` (the table) and `planner/handoff.py` (its guards and
actions) by `python scripts/state_machine_doc.py`; a test fails when this file differs.

Each control cycle the controller runs its current phase: first the phase's rows marked `*`
(checked before the phase's work), then, if none fired, the phase's work (setting the TCP goal,
tracking the target) and its other rows. Rows are checked in the order of their numbers; the
first whose guard holds fires: its action (in brackets) runs and the next phase is entered with
the row's reason (`Command.reason`). `⇒` marks a row after which the next phase runs in the same
cycle. A note is a row that holds its phase for the cycle.

```mermaid
{mermaid()}```

## Guards

| guard | holds when |
| --- | --- |
{guards}

## Actions

| action | what it does |
| --- | --- |
{actions}
"""
