"""Choosing one member of the grasp set, cycle after cycle, and keeping the choice stable.

:class:`GraspChooser` keeps the choice stable (hysteresis, no scoring during the approach),
switches members when the arm stalls, remembers the members given up on, drops the gripper's
own points from the board, and takes a member's edge as the outermost of the last half second
(perception's segmentation of a steeply tilted board cuts off the part nearest the robot on
some frames).
"""

from __future__ import annotations

import collections
import functools
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from perception import GraspFrame, PerceptionResult
from planner.grasp_pose import grasp_tcp_pose
from planner.grasp_set.edges import BoardEdges
from planner.grasp_set.hand import HandZone, frame_overlaps, hand_length_m
from planner.grasp_set.members import GraspMember, members_of
from planner.grasp_set.search import GraspSetSearch, MemberScore
from planner.gripper import PAD_CLOSED_REACH_M, SELF_TIP_M
from planner.rotations import angle_between

if TYPE_CHECKING:
    from planner.config import ControllerConfig
    from planner.grasp_set.config import GraspSetConfig

__all__ = ["GraspChooser"]


@dataclass
class _Choice:
    member: GraspMember | None = None
    cost: float = math.inf
    searched_t: float = -math.inf
    ranking: list[MemberScore] = field(default_factory=list)
    excluded: set[GraspMember] = field(default_factory=set)
    excluded_at: np.ndarray | None = None  # where the offer was when members were given up


class GraspChooser:
    """Keeps one member of the grasp set chosen for the controller, cycle after cycle.

    Each cycle :meth:`offer` turns perception's grasp into the chosen member's grasp frame
    (on the perceived board); every ``grasp_set.recheck_s`` it scores the set again and moves
    to another member only if that one is cheaper by ``grasp_set.switch_margin`` (no
    flapping). :meth:`switch` gives the current member up (the arm stalled on it) and moves to
    the best other one; given-up members stay out until the offer moves
    ``new_offer_distance_m``.

    Attributes:
        members: every member, nominal first.
        last_search_ms: wall time of the last scoring of the set [ms] (0 before any).
        search_count: how many times the set was scored.
        scores: the last scoring (best first; excluded members last, with ``excluded`` set).
    """

    def __init__(self, config: ControllerConfig, search: GraspSetSearch) -> None:
        self.config, self.search = config, search
        self.members = members_of(config)
        self._member_set = frozenset(self.members)
        self._tcp_r: np.ndarray | None = None  # the TCP rotation at the last offer
        self.last_search_ms = 0.0
        self.search_count = 0
        self.scores: list[MemberScore] = []
        self.edges: BoardEdges | None = None
        # The last offer's board has enough points for a set, and no member is a valid pinch
        # of it (its edge narrower than the pads, or the person's fingers between them).
        self.no_pinch = False
        self._choice = _Choice()
        # (t, member, frame, how far out its edge lies along its approach axis [m])
        self._history: collections.deque[tuple[float, GraspMember, GraspFrame, float]] = (
            collections.deque()
        )
        # (t, (far-bound point, lateral bounds' points, tracked hand)), world [m]
        self._zones: collections.deque[
            tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
        ] = collections.deque()
        self._zone_cap: float | None = None  # the hidden fingers leave room only this deep
        self._zone_blocked_cycles = 0  # approach cycles the zone has overlapped the member
        self._zone_fallback = False  # the member was chosen past a blocked one, this scoring

    def reset(self) -> None:
        """Forget the choice and every member given up on."""
        self._choice = _Choice()
        self.edges, self.scores = None, []
        self.no_pinch = False
        self._history.clear()
        self._zones.clear()
        self._zone_cap = None
        self._zone_blocked_cycles = 0
        self._zone_fallback = False

    @property
    def member(self) -> GraspMember | None:
        """The chosen member (None before any)."""
        return self._choice.member

    @property
    def chosen_score(self) -> MemberScore | None:
        """The last scoring of the chosen member (None before any, or when it was not
        scored)."""
        ch = self._choice
        return next((s for s in ch.ranking if s.member == ch.member), None)

    @property
    def insertion_depth_m(self) -> float:
        """How far past the edge the TCP goes for the chosen member [m]: its last scoring's
        (``MemberScore.insertion_depth_m``), the config's ``insertion_depth_m`` before any;
        no deeper than the hidden fingers leave room for (``_clear_of_fingers``)."""
        depth = self._scored_depth()
        if self._zone_cap is not None:
            depth = min(depth, self._zone_cap)
        return depth

    def edges_of(
        self,
        result: PerceptionResult,
        tcp_p: np.ndarray | None = None,
        tcp_r: np.ndarray | None = None,
    ) -> BoardEdges | None:
        """The perceived board of ``result`` (None without a grasp or with too few points).

        With the TCP pose (``tcp_p`` (3,) [m], ``tcp_r`` (3, 3)), board points within
        :data:`planner.gripper.SELF_RADIUS_M` of the gripper (from just past the fingertips
        back to the wrist) are dropped: the robot knows where its own gripper is, and as it
        nears the board the camera sees the gripper next to the board's plane, where it would
        pass for board.
        """
        cfg = self.config
        gs = cfg.grasp_set
        if result.grasp is None or result.target_points.shape[0] < gs.min_board_points:
            return None
        gs = _noise_aware(gs, result.depth_sigma_m)
        gripper = None
        if tcp_p is not None and tcp_r is not None:
            ax = self.search.axes
            out = ax.approach_sign * np.asarray(tcp_r)[:, ax.approach]
            gripper = (np.asarray(tcp_p) + SELF_TIP_M * out, -out)
        edges = BoardEdges(
            result.grasp,
            result.target_points,
            gs.pad_half_width_m,
            cfg.insertion_depth_m,
            0.5 * cfg.insertion_depth_m,
            gripper,
            result.aoi_points,
            gs.min_insertion_depth_m,
            gs,
            _tracked_hand(result),
        )
        return edges if edges.uv.shape[0] >= gs.min_board_points else None

    def _default(self, edges: BoardEdges, tcp_r: np.ndarray) -> GraspMember | None:
        """The nominal member whose flip turns the wrist least from ``tcp_r``; any valid
        member if the nominal is not a valid pinch."""
        best, best_a = None, math.inf
        for m in self.members:
            if m in self._choice.excluded:
                continue
            f = edges.frame(m)
            if f is None:
                continue
            if best is not None and (m.angle_rad, m.offset) != (best.angle_rad, best.offset):
                break
            pose = grasp_tcp_pose(f.position, f.rotation, 0.0, self.search.axes)
            a = angle_between(pose[:3, :3], tcp_r)
            if a < best_a:
                best, best_a = m, a
        return best

    def _search(self, edges: BoardEdges, q: np.ndarray, source: mujoco.MjData, t: float) -> None:
        start = time.perf_counter()
        ch = self._choice
        ch.searched_t = t
        scores: list[MemberScore] = []
        # Each pinch (angle, offset) is scored with the flip nearer the current wrist first;
        # the other flip only if that one is out: a flip costs a half turn of the wrist.
        cfg = self.config
        limit = cfg.grasp_set.max_evaluations
        extended = max(limit, cfg.grasp_set.max_evaluations_blocked) if limit > 0 else 0
        any_in = False
        for m in self.members:
            # Up to ``limit``; beyond it only while every member scored so far is out (or in
            # reach only on the other wrist branch).
            if len(scores) >= (limit if any_in else extended):
                break
            if m.flip != 1:
                continue  # scored as the twin of its flip +1 member
            pair = [
                (g, f)
                for g in (m, GraspMember(m.angle_rad, m.offset, -1))
                if g in self._member_set and g not in ch.excluded
                for f in (edges.frame(g),)
                if f is not None
            ]
            if len(pair) == 2 and self._tcp_r is not None:
                pair.sort(key=lambda gf: self._wrist_turn(gf[1]))
            for g, f in pair:
                if len(scores) >= (limit if any_in else extended):
                    break
                score = self.search.score(g, f, q, source, edges.depth_cap(g))
                scores.append(score)
                # A member in reach only on the other wrist branch is a last resort: the
                # search goes on (the twin flip, the next members) as while all were out.
                if not score.excluded and not score.branch:
                    any_in = True
                    break
        scores.sort(key=lambda s: s.cost)
        if not scores and ch.ranking:
            # No member is a valid pinch on this one frame (noise): the last scoring stands
            # (an offer whose every member was out is not taken up on a frame without any).
            self.last_search_ms = (time.perf_counter() - start) * 1e3
            return
        ch.ranking = self.scores = scores
        self.last_search_ms = (time.perf_counter() - start) * 1e3
        self.search_count += 1
        if not scores or not math.isfinite(scores[0].cost):
            return  # nothing better known: keep the current member
        best = scores[0]
        current = next((s for s in scores if s.member == ch.member), None)
        if self._zone_fallback:
            current, self._zone_fallback = None, False  # the fallback holds only till now
        if (
            current is None
            or not math.isfinite(current.cost)
            or best.cost < current.cost - self.config.grasp_set.switch_margin
        ):
            ch.member, ch.cost = best.member, best.cost
        else:
            ch.cost = current.cost

    def _wrist_turn(self, frame: GraspFrame) -> float:
        """How far [rad] the TCP turns from the current one to grasp ``frame``."""
        assert self._tcp_r is not None
        pose = grasp_tcp_pose(frame.position, frame.rotation, 0.0, self.search.axes)
        return angle_between(pose[:3, :3], self._tcp_r)

    def offer(
        self,
        result: PerceptionResult,
        q: np.ndarray,
        tcp_p: np.ndarray,
        tcp_r: np.ndarray,
        source: mujoco.MjData,
        t: float,
        rescore: bool = True,
    ) -> GraspFrame | None:
        """The chosen member's grasp frame on this cycle's perceived board, or None when the
        board gives no valid pinch. With ``rescore`` the set is scored again when it is due
        (before the approach; during it the member changes only through :meth:`switch`)."""
        cfg, ch = self.config, self._choice
        self._tcp_r = np.array(tcp_r, dtype=float)
        self.no_pinch = False
        edges = self.edges_of(result, tcp_p, tcp_r)
        if edges is None:
            return None
        zone = None
        if edges.hand_zone is not None:
            zone = edges.hand_zone = self._zone_over_frames(edges.hand_zone, edges, t)
        assert result.grasp is not None
        self.search.hand = result.hand_sphere
        if ch.excluded_at is not None and (
            np.linalg.norm(edges.centroid - ch.excluded_at) > cfg.new_offer_distance_m
        ):
            ch.excluded, ch.excluded_at = set(), None  # a new offer
        self.edges = edges
        if ch.member is None:
            ch.member = self._default(edges, tcp_r)
            ch.searched_t = -math.inf
            if ch.member is None:
                self.no_pinch = True
                return None
        due = t - ch.searched_t >= cfg.grasp_set.recheck_s
        # During the approach the set is scored only while nothing has been scored yet.
        if (rescore or not ch.ranking) and due and cfg.grasp_set.max_evaluations > 0:
            self._search(edges, q, source, t)
        if ch.member is None:
            return None
        frame = edges.frame(ch.member)
        if frame is None:
            self.no_pinch = all(edges.frame(m) is None for m in self.members)
        final = self._outermost(ch.member, frame, t)
        if final is None or zone is None:
            self._zone_blocked_cycles = 0
            return final
        if not rescore:
            # During the approach the member stands (its depth cap too) unless the zone has
            # overlapped it for ZONE_PERSIST_CYCLES: a zone that flickers over one frame's
            # thumb would break the approach off for a lost offer.
            if not self._overlaps(zone, edges, final, self.insertion_depth_m):
                self._zone_blocked_cycles = 0
                return final
            self._zone_blocked_cycles += 1
            if self._zone_blocked_cycles < ZONE_PERSIST_CYCLES:
                return final
        self._zone_blocked_cycles = 0
        return self._clear_of_fingers(final, zone, edges)

    def _overlaps(self, zone: HandZone, edges: BoardEdges, frame: GraspFrame, depth: float) -> bool:
        """The closed pads of a grasp at ``frame``, ``depth`` past the edge, reach ``zone``."""
        gs = self.config.grasp_set
        return frame_overlaps(
            zone,
            edges.origin,
            edges.y0,
            edges.z0,
            frame.position,
            frame.rotation[:, 2],
            gs.pad_half_width_m,
            depth + PAD_CLOSED_REACH_M + gs.hand_zone_depth_margin_m,
        )

    def zone_blocks(
        self,
        result: PerceptionResult,
        tcp_p: np.ndarray,
        tcp_r: np.ndarray,
        frame: GraspFrame,
        t: float,
    ) -> bool | None:
        """Whether the closed pads of the grasp ``frame`` (the latched target, at the chosen
        member's insertion depth) reach the hidden fingers' zone of this frame and the last
        :data:`HAND_ZONE_WINDOW_S` at every depth down to ``grasp_set.min_insertion_depth_m``
        (where a shallower one clears it, the member's depth is capped to it and this is
        False); None when this frame gives no zone (no board, no skeleton, the model off, the
        thumb not seen)."""
        edges = self.edges_of(result, tcp_p, tcp_r)
        if edges is None or edges.hand_zone is None or not edges.hand_zone.thumb_seen:
            # Near the board the gripper hides the thumb (its own points are dropped with
            # it): the tracked hand's zone, wider, would stop every small board's grasp here.
            # What was seen before the latch stands.
            return None
        zone = self._zone_over_frames(edges.hand_zone, edges, t)
        if zone is None:
            return None
        depth = self.insertion_depth_m
        if not self._overlaps(zone, edges, frame, depth):
            return False
        # A shallower pinch of the same member that clears them is taken instead (the cap
        # only falls while the member stands: the straight-in stops shorter, no back-off).
        d = self._deepest_clear(zone, edges, frame, depth)
        if d is None:
            return True
        self._zone_cap = d
        return False

    def _deepest_clear(
        self, zone: HandZone, edges: BoardEdges, frame: GraspFrame, depth: float
    ) -> float | None:
        """The deepest insertion [m], from ``depth`` down to ``grasp_set.min_insertion_depth_m``
        in :data:`ZONE_DEPTH_STEP_M` steps, at which the closed pads of a grasp at ``frame``
        clear ``zone`` (the footprint only shortens as the pinch does); None when none does."""
        shallow = self.config.grasp_set.min_insertion_depth_m
        if not self._overlaps(zone, edges, frame, depth):
            return depth
        if shallow >= depth or self._overlaps(zone, edges, frame, shallow):
            return None
        d = depth - ZONE_DEPTH_STEP_M
        while d > shallow:
            if not self._overlaps(zone, edges, frame, d):
                return d
            d -= ZONE_DEPTH_STEP_M
        return shallow

    def _clear_of_fingers(
        self, frame: GraspFrame, zone: HandZone, edges: BoardEdges
    ) -> GraspFrame | None:
        """``frame`` if the chosen member's closed pads clear the hidden fingers' ``zone``
        there (at its insertion depth, else at the deepest depth that clears it down to
        ``grasp_set.min_insertion_depth_m``, which it is then capped to); else the next
        member of the last scoring (cheapest first, those out and those given up skipped)
        whose pads clear it on this frame becomes the choice, until the next scoring
        (:meth:`_search` does not hold it by hysteresis); None, with :attr:`no_pinch`, when
        none does. No member is given up for it here (a member is given up only once latched,
        by the machine's ``fingers_in_the_way`` row)."""
        ch = self._choice
        self._zone_cap = None
        d = self._deepest_clear(zone, edges, frame, self._scored_depth())
        if d is not None:
            self._zone_cap = d if d < self._scored_depth() else None
            return frame
        for score in ch.ranking:
            m = score.member
            if score.excluded or m == ch.member or m in ch.excluded:
                continue
            f = edges.frame(m)
            if f is None:
                continue
            full = (
                score.insertion_depth_m
                if math.isfinite(score.insertion_depth_m)
                else self.config.insertion_depth_m
            )
            d = self._deepest_clear(zone, edges, f, full)
            if d is None:
                continue
            ch.member, ch.cost = m, score.cost
            self._zone_fallback = True
            self._history.clear()
            self._zone_cap = d if d < full else None
            return f
        self.no_pinch = True
        return None

    def _scored_depth(self) -> float:
        s = self.chosen_score
        if s is not None and math.isfinite(s.insertion_depth_m):
            return s.insertion_depth_m
        return self.config.insertion_depth_m

    def _zone_over_frames(self, zone: HandZone, edges: BoardEdges, t: float) -> HandZone | None:
        """The hidden fingers' zone over the last :data:`HAND_ZONE_WINDOW_S`, in this frame's
        plane coordinates (``edges``'): each frame's bounds as world points, each bound at its
        :data:`HAND_ZONE_QUANTILE` toward the wider side. The thumb's tip, from which a frame's
        zone is found, is seen centimetres apart from frame to frame (``pinch`` seed 0: 29-52
        mm from the board's near edge, 10th-90th percentile; the fingers there reach 37 mm);
        neither the tracked hand (1.5 cm of jitter in ``pinch``) nor perception's grasp point
        (which moves along the board's edge as the segmentation loses its far part,
        ``noisy_depth``) is steadier than the world over half a second of a swaying hand.
        None while the tracked hand has moved more than :data:`HAND_STILL_M` from its mean in
        the window (the person still reaching: the frames' zones lie along the reach)."""
        o, y0, z0 = edges.origin, edges.y0, edges.z0
        u_mid = 0.5 * (zone.u_lo + zone.u_hi)
        far = o + zone.v_hi * z0 + u_mid * y0
        lo, hi = o + zone.u_lo * y0, o + zone.u_hi * y0
        hand = o + zone.u_hand * y0 + zone.v_hand * z0
        hist = self._zones
        hist.append((t, (far, lo, hi, hand)))
        while hist and hist[0][0] < t - HAND_ZONE_WINDOW_S:
            hist.popleft()
        hands = np.array([w[3] for _, w in hist])
        if float(np.max(np.linalg.norm(hands - hands.mean(axis=0), axis=1))) > HAND_STILL_M:
            return None  # still reaching: no offer is approached now, nor its zone known
        q = HAND_ZONE_QUANTILE
        v_hi = float(np.quantile([float((w[0] - o) @ z0) for _, w in hist], q))
        u_lo = float(np.quantile([float((w[1] - o) @ y0) for _, w in hist], 1.0 - q))
        u_hi = float(np.quantile([float((w[2] - o) @ y0) for _, w in hist], q))
        return HandZone(u_lo, u_hi, zone.v_lo, v_hi, zone.thumb_seen, zone.u_hand, zone.v_hand)

    def _outermost(
        self, member: GraspMember, frame: GraspFrame | None, t: float
    ) -> GraspFrame | None:
        """The member's frame from the last ``grasp_set.edge_window_s`` whose edge lies
        farthest out along its approach axis.

        Perception segments a steeply tilted board from a noisy plane fit; on some frames the
        fit's inlier band cuts off the part nearest the robot, and the edge seems to jump a
        few centimetres inward and back. The board does not shrink: the outermost recent
        edge is where it is.
        """
        hist = self._history
        if hist and hist[-1][1] != member:
            hist.clear()
        if frame is not None:
            out = float(frame.position @ frame.rotation[:, 2])
            hist.append((t, member, frame, out))
        while hist and hist[0][0] < t - self.config.grasp_set.edge_window_s:
            hist.popleft()
        if not hist:
            return None
        # The outermost but one, once there are a few: one stray frame does not move it.
        first: tuple[float, GraspMember, GraspFrame, float] | None = None
        second = first
        for e in hist:
            if first is None or e[3] > first[3]:
                first, second = e, first
            elif second is None or e[3] > second[3]:
                second = e
        assert first is not None
        best = (second if len(hist) >= 4 and second is not None else first)[2]
        latest = hist[-1][2]
        return best if best is latest else GraspFrame(best.position, latest.rotation)

    @property
    def all_out(self) -> bool:
        """The last scoring found members, and every one of them is out (unreachable, near
        the person at the pre-grasp, or blocked at the grasp)."""
        ranking = self._choice.ranking
        return bool(ranking) and all(s.excluded for s in ranking)

    def has_alternative(self) -> bool:
        """Another member is known to be valid, reachable from where the arm is (not only on
        the other wrist branch: from a stalled approach the arm backs off and scores again
        instead; noisy_skeleton seed 1008 went from one such member to the next until the
        episode ended) and clear of the person."""
        ch = self._choice
        return any(
            not s.excluded
            and not s.branch
            and s.member != ch.member
            and s.member not in ch.excluded
            for s in ch.ranking
        )

    def switch(self, q: np.ndarray, source: mujoco.MjData, t: float) -> GraspFrame | None:
        """Give the current member up and choose the best other one (scored again from arm
        angles ``q``); its grasp frame on the last perceived board, or None if none is left."""
        ch = self._choice
        self._zone_cap, self._zone_blocked_cycles = None, 0
        if ch.member is not None:
            ch.excluded.add(ch.member)
            if ch.excluded_at is None and self.edges is not None:
                ch.excluded_at = self.edges.centroid
        ch.member = None
        if self.edges is None:
            return None
        self._search(self.edges, q, source, t)
        if ch.member is None or ch.member in ch.excluded:
            ch.member = None
            return None
        return self.edges.frame(ch.member)


def _tracked_hand(result: PerceptionResult) -> tuple[np.ndarray, float] | None:
    """(palm centre (3,) [m], hand length [m]) of the skeleton perception used, or None."""
    skel = result.skeleton
    if skel is None:
        return None
    hand, elbow = np.asarray(skel.hand, float), np.asarray(skel.elbow, float)
    if not (np.all(np.isfinite(hand)) and np.all(np.isfinite(elbow))):
        return None
    return hand, hand_length_m(elbow, hand)


HAND_ZONE_WINDOW_S = 0.5
"""The hidden fingers' zone is taken over the last half second's frames (a swaying hand
moves the board up to 2 cm in it)
(``GraspChooser._zone_over_frames``)..."""
HAND_ZONE_QUANTILE = 0.9
"""...each bound at this quantile of the frames' toward the wider side. Measured against the
true reach of the hand's geoms along the fingers (``pinch`` seeds 0-11, 1,600-1,700 frames with
the thumb seen): at 0.75 the zone's far bound fell short of it by more than the footprint's
3 mm depth margin in 5% of frames and by 8 mm in 1% (a pad closed on a finger in seeds 61
and 79 of 80); at 0.9, 3.3 mm at the 99th percentile."""
HAND_STILL_M = 0.03
"""The zone is known once the tracked hand stays within this of its mean over the window (a
swaying hand moves up to 2 cm in it; a reach 25-60 cm)."""
ZONE_PERSIST_CYCLES = 5
"""During the approach the chosen member is given up for the hidden fingers only once the
zone has overlapped it this many cycles in a row (a sixth of a second at 30 Hz)."""
ZONE_DEPTH_STEP_M = 0.002
"""A member whose closed pads would reach the hidden fingers at its depth is pinched at the
deepest depth that clears them, tried in these steps down to
``grasp_set.min_insertion_depth_m``."""


OBSTACLE_NOISE_SIGMAS = 3.0
"""Points off the board's plane by fewer depth-noise deviations than this may be the board's
own noisy returns, not a finger (3: 0.3% of them)."""
_OBSTACLE_BAND_M = 0.01  # the obstacle band keeps at least this height


def _noise_aware(gs: GraspSetConfig, depth_sigma_m: float) -> GraspSetConfig:
    """The grasp set's tuning for a frame whose depth noise at the board is ``depth_sigma_m``:
    the obstacle band starts no lower than :data:`OBSTACLE_NOISE_SIGMAS` deviations off the
    plane (and keeps :data:`_OBSTACLE_BAND_M` of height below ``obstacle_max_height_m``); the
    same config when the noise is low enough (the Kinect-like camera within 1.8 m)."""
    low = min(OBSTACLE_NOISE_SIGMAS * depth_sigma_m, gs.obstacle_max_height_m - _OBSTACLE_BAND_M)
    if low <= gs.obstacle_min_height_m:
        return gs
    return _replaced(gs, low)


@functools.lru_cache(maxsize=64)
def _replaced(gs: GraspSetConfig, obstacle_min_height_m: float) -> GraspSetConfig:
    return gs.replace(obstacle_min_height_m=obstacle_min_height_m)
