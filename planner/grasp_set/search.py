"""The grasp as a set: every pinch of the board's far edge the 2F-85 can make, and a choice.

A parallel gripper pinching a thin board's edge has a family of equally good grasps. A
*member* of the set is ``(angle, offset, flip)``:

* ``angle`` [rad]: the approach direction turned within the board plane, about the board
  normal, from the perceived grasp z (elbow → hand in the plane, from the person toward the
  robot); the member's grasp z is ``d = cos(angle) z + sin(angle) y``.
* ``offset`` in [-1, 1]: where along the edge facing ``d`` the pads go, as a fraction of the
  half-length of that edge left once the pads (``pad_half_width_m``) fit on it.
* ``flip`` (+1 / -1): the 2F-85's 180° symmetry about its approach axis (the fingers swap):
  the member's grasp x is ``flip`` times the board normal.

:class:`BoardEdges` computes a member's grasp frame from the perceived board points (not from
the single edge point perception picked, which can jump from one end of a tilted edge to the
other from frame to frame): the edge facing ``d`` is the board's support in ``d``; a member is
a valid pinch only where the board's material spans the whole pad width at the edge (the pads
land on the edge within the board's extent). :class:`GraspSetSearch` scores members with a short
damped-least-squares IK on the planning model (IK residual, joint-limit margin,
manipulability, clearance of the robot to the perceived forearm capsule and hand sphere at the
pre-grasp and the grasp) and drops those whose grasp point lies inside perception's hand
sphere, those the IK cannot reach and those whose pre-grasp comes nearer the person than a
margin. :class:`GraspChooser` keeps the choice stable (hysteresis,
no scoring during the approach), switches members when the arm stalls, remembers the members
given up on, drops the gripper's own points from the board, and takes a member's edge as the
outermost of the last half second (perception's segmentation of a steeply tilted board cuts
off the part nearest the robot on some frames).
"""

from __future__ import annotations

import collections
import itertools
import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numba import njit

from perception import GraspFrame, PerceptionResult, Sphere
from planner.config import ControllerConfig
from planner.grasp_pose import GripperAxes, grasp_tcp_pose, pregrasp_position
from planner.obstacles import ObstacleSet
from planner.rotations import angle_between

__all__ = [
    "BoardEdges",
    "GraspChooser",
    "GraspMember",
    "GraspSetSearch",
    "MemberScore",
    "members_of",
    "nearest_turns",
    "wrist_flipped",
]

# A member's edge is found from the board points within the pad width of its lateral
# position; fewer than this many points there and it is no valid pinch.
MIN_EDGE_POINTS = 3
# The edge's position is the ROBUST_RANK-th outermost point (robust to a stray point or two).
ROBUST_RANK = 3
# The pad's width is checked for board material in this many bins.
PAD_BINS = 3
# The gripper as the planner sees it when it drops its own points from the board: a capsule
# of SELF_RADIUS_M from SELF_TIP_M past the pinch site back SELF_LENGTH_M toward the wrist [m].
SELF_RADIUS_M = 0.05
SELF_TIP_M = 0.02
SELF_LENGTH_M = 0.18
# Fewer board points than this: no set, the perceived grasp is used as it is.
MIN_BOARD_POINTS = 20
# Something other than the board between a member's pads (the person's fingers lying on the
# board, a thumb under it): perceived points this far off the board plane (nearer are the
# board, 1.6 mm thick, and its depth noise, 3.4 mm σ at 1.5 m; at 10 mm a board's own points
# reached the count in noisy_skeleton seed 1008; a 9 mm finger lying on the board rises
# 19 mm above it)...
OBSTACLE_MIN_HEIGHT_M = 0.015
# ...and no farther than the open 2F-85's fingers reach on either side (85 mm apart)...
OBSTACLE_MAX_HEIGHT_M = 0.045
# ...within this of the pads' footprint on the board: their width, and from the edge to
# where the closed pads' tips reach (the insertion depth and PAD_CLOSED_REACH_M), and
# OBSTACLE_DEPTH_MARGIN_M beyond that, inward...
OBSTACLE_MARGIN_M = 0.005
# ...the straight-in ends up to ~6 mm deeper than planned relative to a hand that moves
# (5.6 mm in steep seed 7033) and the camera sees a finger's top, not its rounded end (a 9 mm
# radius): 15 mm. At 5 mm the closing pad caught a finger seen 5.4 cm in from the edge.
OBSTACLE_DEPTH_MARGIN_M = 0.015
# How far past the pinch site the pads' tips reach once closed on a board [m]: the 2F-85's
# linkage moves them along the approach as it closes, from 4.5 mm past the pinch site open to
# 17.8 mm closed on the 1.6 mm board (the Menagerie model; tests/planner/test_pads_clear.py
# measures it).
PAD_CLOSED_REACH_M = 0.018
# ...this many of them (a few stray returns are not a finger) make the member no pinch.
OBSTACLE_MIN_POINTS = 5
# Short DLS IK used to score members: iterations per pose, damping, largest joint step [rad],
# and the orientation weight in the residual [m/rad] (6 deg counts as 1 cm).
IK_PRE_ITERATIONS = 12  # from the current pose to the pre-grasp
IK_GRASP_ITERATIONS = 6  # from there, straight in to the grasp
# A pre-grasp the short IK does not reach is run this many more iterations on the same branch
# before the other wrist branch is tried (MemberScore.branch).
IK_BRANCH_CHECK_ITERATIONS = 36
# The UR5e's elbow joint (index 2) is straight at 0; the scoring IK keeps it at least this far
# on the side it starts on [rad].
ELBOW = 2
ELBOW_STRAIGHT_MARGIN_RAD = 0.02
IK_DAMPING = 0.03
IK_MAX_STEP_RAD = 0.4
IK_M_PER_RAD = 0.1
# Cost weights (each term is dimensionless): joint-limit margin below JOINT_MARGIN_RAD,
# manipulability below MANIPULABILITY_REF, clearance below CLEARANCE_REF_M, joint motion from
# the current pose [per rad], and the prior preference for the perceived grasp (angle 0, the
# edge's middle).
JOINT_MARGIN_RAD = 0.5
MANIPULABILITY_REF = 0.02
CLEARANCE_REF_M = 0.10
# A member whose grasp pose leaves the robot nearer the perceived hand/forearm than
# contact_min_distance_m + BLOCKED_MARGIN_M (the IK's linearisation margin) is "blocked": the
# straight-in toward it would stall. Its cost starts at BLOCKED_COST.
BLOCKED_MARGIN_M = 0.005
BLOCKED_COST = 10.0
# A member in reach only from the other wrist branch (MemberScore.branch): its cost starts here,
# after every member in reach from the current arm angles, before the blocked ones.
BRANCH_COST = 5.0
W_RESIDUAL = 100.0  # per metre of residual
W_MARGIN = 1.0
W_MANIPULABILITY = 1.0
W_CLEARANCE = 1.0
W_MOTION = 0.1
W_ANGLE = 1.0  # per radian of angle
W_OFFSET = 0.3  # per unit of offset
W_SHALLOW = 1.0  # per unit of insertion given up (a shallower pinch holds less of the board)


@dataclass(frozen=True, order=True)
class GraspMember:
    """One member of the grasp set.

    Attributes:
        angle_rad: approach direction turned in the board plane from the perceived grasp z.
        offset: lateral position along the edge, -1 … 1 (0: the middle of the edge).
        flip: +1 or -1: the gripper turned 180° about its approach axis (fingers swapped).
    """

    angle_rad: float
    offset: float
    flip: int


def members_of(config: ControllerConfig) -> tuple[GraspMember, ...]:
    """Every member of the set ``config`` describes (``grasp_set_*``), nominal first."""
    n_a, n_o = config.grasp_set_angles, config.grasp_set_offsets
    amax = math.radians(config.grasp_set_max_angle_deg)
    angles = np.linspace(-amax, amax, n_a) if n_a > 1 else np.zeros(1)
    offsets = (
        np.linspace(-config.grasp_set_edge_fraction, config.grasp_set_edge_fraction, n_o)
        if n_o > 1
        else np.zeros(1)
    )
    flips = (1, -1) if config.grasp_set_flip else (1,)
    out = [
        GraspMember(float(a), float(o), f) for a, o, f in itertools.product(angles, offsets, flips)
    ]
    out.sort(key=lambda m: (abs(m.angle_rad), abs(m.offset), m.flip < 0, m.angle_rad, m.offset))
    return tuple(out)


class BoardEdges:
    """The perceived board in its own plane: grasp frames of members, valid pinches only.

    Coordinates: origin ``g`` (the perceived grasp point, on the board plane), ``x`` the board
    normal, ``z0`` the perceived grasp z, ``y0 = z0 × x``; the board points are projected onto
    the plane (their normal component is depth noise).
    """

    def __init__(
        self,
        grasp: GraspFrame,
        points: np.ndarray,
        pad_half_width_m: float,
        edge_depth_m: float,
        max_recess_m: float,
        gripper: tuple[np.ndarray, np.ndarray] | None = None,
        obstacles: np.ndarray | None = None,
        shallow_depth_m: float | None = None,
    ) -> None:
        """``points`` (M, 3) board points [m]; ``edge_depth_m`` [m]: how far in from its
        outermost point the edge facing a direction counts (the insertion depth);
        ``max_recess_m`` [m]: how far the edge may recede across the pad width;
        ``gripper``: (fingertip point (3,) [m], unit direction (3,) from it back toward the
        wrist): points within ``SELF_RADIUS_M`` of that segment (``SELF_LENGTH_M`` long) are
        the robot's own and are dropped; ``obstacles``: (K, 3) other perceived points (the
        AoI's): a member with ``OBSTACLE_MIN_POINTS`` of them between its pads, off the
        board plane, is no pinch (the person's fingers on the board; see :meth:`frame`);
        ``shallow_depth_m`` [m]: a shallower insertion whose closed pads may clear them
        (:meth:`depth_cap`)."""
        rot = np.asarray(grasp.rotation, dtype=float)
        self.origin = np.asarray(grasp.position, dtype=float)
        self.x, self.y0, self.z0 = rot[:, 0].copy(), rot[:, 1].copy(), rot[:, 2].copy()
        tip, back = (np.zeros(3), np.zeros(3)) if gripper is None else gripper
        # (K, 2) in-plane coordinates of the points kept (one compiled pass)
        self.uv = _plane_coords(
            np.ascontiguousarray(points, dtype=np.float64),
            self.origin,
            self.y0,
            self.z0,
            np.asarray(tip, dtype=np.float64),
            np.asarray(back, dtype=np.float64),
            SELF_LENGTH_M,
            SELF_RADIUS_M**2 if gripper is not None else -1.0,
        )
        self.pad_half_width_m = float(pad_half_width_m)
        self.edge_depth_m = float(edge_depth_m)
        self.max_recess_m = float(max_recess_m)
        self.shallow_depth_m = (
            None
            if shallow_depth_m is None or shallow_depth_m >= edge_depth_m
            else float(shallow_depth_m)
        )
        self._caps: dict[GraspMember, float] = {}  # members pinched only shallower
        # (K, 3): the obstacle points' in-plane coordinates and height off the plane
        self.obstacle_uvh = np.zeros((0, 3))
        if obstacles is not None and len(obstacles):
            self.obstacle_uvh = _obstacle_coords(
                np.ascontiguousarray(obstacles, dtype=np.float64),
                self.origin,
                self.x,
                self.y0,
                self.z0,
                np.asarray(tip, dtype=np.float64),
                np.asarray(back, dtype=np.float64),
                SELF_LENGTH_M,
                SELF_RADIUS_M**2 if gripper is not None else -1.0,
                OBSTACLE_MIN_HEIGHT_M,
                OBSTACLE_MAX_HEIGHT_M,
            )

    def _between(self, angle: float, u_c: float, edge_v: float, depth: float) -> bool:
        """Obstacle points where the pads of a pinch ``depth`` past the edge close."""
        return self.obstacle_uvh.shape[0] >= OBSTACLE_MIN_POINTS and _between_pads(
            self.obstacle_uvh,
            angle,
            u_c,
            edge_v,
            self.pad_half_width_m + OBSTACLE_MARGIN_M,
            depth + PAD_CLOSED_REACH_M + OBSTACLE_DEPTH_MARGIN_M,
            OBSTACLE_MARGIN_M,
            OBSTACLE_MIN_POINTS,
        )

    def depth_cap(self, member: GraspMember) -> float | None:
        """How far past the edge the TCP may go for ``member`` as its last :meth:`frame` found
        it [m]: ``shallow_depth_m`` when something lies where the pads close at the full
        depth but not at that one, else None (no cap)."""
        return self._caps.get(member)

    @property
    def centroid(self) -> np.ndarray:
        """(3,) the board points' centroid in the plane, world [m] (where the board is, however
        perception picked its grasp point)."""
        mu, mv = np.mean(self.uv, axis=0)
        return self.origin + float(mu) * self.y0 + float(mv) * self.z0

    def axes(self, member: GraspMember) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World (x, y, z) grasp axes of ``member``: x = flip·normal, z = d in the plane."""
        c, s = math.cos(member.angle_rad), math.sin(member.angle_rad)
        d = c * self.z0 + s * self.y0
        x = member.flip * self.x
        return x, _cross(d, x), d

    def frame(self, member: GraspMember) -> GraspFrame | None:
        """The member's grasp frame (position on the edge facing its ``d``), or None when it
        is not a valid pinch (the pads would not both lie on the board along their width).

        The edge facing ``d`` is the set of points within ``edge_depth_m`` of the board's
        outermost point along ``d``; the pads go at ``offset`` along it; the edge's position
        there is the ``ROBUST_RANK``-th outermost point within the pad width; the pinch is
        valid when each of ``PAD_BINS`` bins across the pad width holds board within
        ``max_recess_m`` of that edge (one compiled pass: :func:`_edge_pinch`), and nothing
        else lies between the pads: fewer than ``OBSTACLE_MIN_POINTS`` obstacle points
        within the closed pads' footprint (from ``OBSTACLE_MARGIN_M`` outside the edge to
        ``edge_depth_m`` + ``PAD_CLOSED_REACH_M`` + ``OBSTACLE_DEPTH_MARGIN_M`` inside it,
        ``OBSTACLE_MARGIN_M`` either side of the pads' width) between
        ``OBSTACLE_MIN_HEIGHT_M`` and ``OBSTACLE_MAX_HEIGHT_M`` off the plane."""
        if self.uv.shape[0] < MIN_BOARD_POINTS:
            return None
        u_c, edge_v = _edge_pinch(
            self.uv,
            member.angle_rad,
            member.offset,
            self.pad_half_width_m,
            self.edge_depth_m,
            self.max_recess_m,
            MIN_EDGE_POINTS,
            ROBUST_RANK,
            PAD_BINS,
        )
        if math.isnan(u_c):
            return None
        self._caps.pop(member, None)
        if self._between(member.angle_rad, u_c, edge_v, self.edge_depth_m):
            # The person's fingers (or something else) lie where the closed pads reach; a
            # shallower pinch may close short of them.
            shallow = self.shallow_depth_m
            if shallow is None or self._between(member.angle_rad, u_c, edge_v, shallow):
                return None
            self._caps[member] = shallow
        x, y, z = self.axes(member)
        c, s = math.cos(member.angle_rad), math.sin(member.angle_rad)
        t = c * self.y0 - s * self.z0
        position = self.origin + u_c * t + edge_v * z
        rot = np.empty((3, 3))
        rot[:, 0], rot[:, 1], rot[:, 2] = x, y, z
        return GraspFrame(position, rot)


@njit(cache=True, nogil=True, error_model="numpy")
def _plane_coords(
    points: np.ndarray,
    origin: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    tip: np.ndarray,
    back: np.ndarray,
    length: float,
    radius2: float,
) -> np.ndarray:
    """(K, 2) coordinates along ``y0``, ``z0`` from ``origin`` of the ``points`` (M, 3) that
    lie farther than sqrt(``radius2``) from the segment ``tip`` + [0, ``length``] ``back``
    (all of them when ``radius2`` < 0)."""
    n = points.shape[0]
    out = np.empty((n, 2))
    k = 0
    for i in range(n):
        if radius2 >= 0.0:
            rx, ry, rz = points[i, 0] - tip[0], points[i, 1] - tip[1], points[i, 2] - tip[2]
            a = min(max(rx * back[0] + ry * back[1] + rz * back[2], 0.0), length)
            dx, dy, dz = rx - a * back[0], ry - a * back[1], rz - a * back[2]
            if dx * dx + dy * dy + dz * dz <= radius2:
                continue
        px, py, pz = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        out[k, 0] = px * y0[0] + py * y0[1] + pz * y0[2]
        out[k, 1] = px * z0[0] + py * z0[1] + pz * z0[2]
        k += 1
    return out[:k]


@njit(cache=True, nogil=True, error_model="numpy")
def _obstacle_coords(
    points: np.ndarray,
    origin: np.ndarray,
    x: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    tip: np.ndarray,
    back: np.ndarray,
    length: float,
    radius2: float,
    h_min: float,
    h_max: float,
) -> np.ndarray:
    """(K, 3) coordinates (along ``y0``, ``z0``, height along ``x``) from ``origin`` of the
    ``points`` (M, 3) between ``h_min`` and ``h_max`` off the plane (either side), dropping
    those within sqrt(``radius2``) of the gripper segment as :func:`_plane_coords` does."""
    n = points.shape[0]
    out = np.empty((n, 3))
    k = 0
    for i in range(n):
        px, py, pz = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        h = px * x[0] + py * x[1] + pz * x[2]
        if not h_min <= abs(h) <= h_max:
            continue
        if radius2 >= 0.0:
            rx, ry, rz = points[i, 0] - tip[0], points[i, 1] - tip[1], points[i, 2] - tip[2]
            a = min(max(rx * back[0] + ry * back[1] + rz * back[2], 0.0), length)
            dx, dy, dz = rx - a * back[0], ry - a * back[1], rz - a * back[2]
            if dx * dx + dy * dy + dz * dz <= radius2:
                continue
        out[k, 0] = px * y0[0] + py * y0[1] + pz * y0[2]
        out[k, 1] = px * z0[0] + py * z0[1] + pz * z0[2]
        out[k, 2] = h
        k += 1
    return out[:k]


@njit(cache=True, nogil=True, error_model="numpy")
def _between_pads(
    uvh: np.ndarray,
    angle: float,
    u_c: float,
    edge_v: float,
    half_width: float,
    depth: float,
    beyond: float,
    min_points: int,
) -> bool:
    """True when ``min_points`` of the obstacle points ``uvh`` (K, 3) lie over the pads'
    footprint of a pinch turned by ``angle`` at ``u_c`` on the edge ``edge_v``: within
    ``half_width`` of ``u_c`` along the edge, from ``depth`` inside the edge to ``beyond``
    past it (their heights were checked when they were made)."""
    c, s = math.cos(angle), math.sin(angle)
    count = 0
    for i in range(uvh.shape[0]):
        u = c * uvh[i, 0] - s * uvh[i, 1]
        if abs(u - u_c) > half_width:
            continue
        v = s * uvh[i, 0] + c * uvh[i, 1]
        if edge_v - depth <= v <= edge_v + beyond:
            count += 1
            if count >= min_points:
                return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def _edge_pinch(
    uv: np.ndarray,
    angle: float,
    offset: float,
    w: float,
    depth: float,
    recess: float,
    min_points: int,
    rank: int,
    bins: int,
) -> tuple[float, float]:
    """(lateral position u_c, edge position v) [m] of a pinch in the frame turned by
    ``angle`` (u along the edge, v toward d), or (nan, nan) when it is no valid pinch; see
    :meth:`BoardEdges.frame`. ``uv`` (M, 2): in-plane coordinates of the board points."""
    c, s = math.cos(angle), math.sin(angle)
    n = uv.shape[0]
    vmax = -math.inf
    for i in range(n):
        v = s * uv[i, 0] + c * uv[i, 1]
        vmax = max(vmax, v)
    lo, hi = math.inf, -math.inf
    for i in range(n):
        v = s * uv[i, 0] + c * uv[i, 1]
        if v >= vmax - depth:
            u = c * uv[i, 0] - s * uv[i, 1]
            lo, hi = min(lo, u), max(hi, u)
    half = 0.5 * (hi - lo) - w
    if half < 0.0:
        return math.nan, math.nan  # the edge facing d is narrower than the pads
    u_c = 0.5 * (lo + hi) + offset * half
    top = np.full(rank, -math.inf)  # the rank outermost v in the band, descending
    binmax = np.full(bins, -math.inf)
    count = 0
    for i in range(n):
        u = c * uv[i, 0] - s * uv[i, 1]
        if abs(u - u_c) > w:
            continue
        v = s * uv[i, 0] + c * uv[i, 1]
        count += 1
        k = min(int((u - (u_c - w)) / (2.0 * w) * bins), bins - 1)
        binmax[k] = max(binmax[k], v)
        if v > top[rank - 1]:
            j = rank - 1
            while j > 0 and top[j - 1] < v:
                top[j] = top[j - 1]
                j -= 1
            top[j] = v
    if count < min_points:
        return math.nan, math.nan
    edge_v = top[min(rank, count) - 1]
    for k in range(bins):
        if binmax[k] < edge_v - recess:
            return math.nan, math.nan  # no board under part of the pad
    return u_c, edge_v


@dataclass(frozen=True)
class MemberScore:
    """How well the arm can take one member.

    Attributes:
        member: the member.
        frame: its grasp frame.
        cost: lower is better; ``inf`` when excluded.
        residual_m: the IK's remaining error at the grasp (position + 0.1 m/rad · angle) [m].
        joint_margin_rad: the smallest distance of a joint to its limit at the grasp [rad].
        manipulability: sqrt(det(J Jᵀ)) at the grasp.
        clearance_m: robot to the perceived forearm/hand at the pre-grasp [m] (inf when none
            is perceived or farther than 0.15 m).
        grasp_clearance_m: the same at the grasp, where the fingers straddle the board next to
            the hand (negative: inside the perceived hand sphere) [m].
        q: (6,) the IK's arm angles at the grasp [rad].
        excluded: why it is out ("" when it is in): ``in_hand`` (the grasp point inside
            perception's hand sphere; the IK figures are then nan), ``unreachable``,
            ``near_person`` or ``blocked``.
        insertion_depth_m: how far past the edge the TCP goes for this member [m]: the
            config's ``insertion_depth_m``, or ``grasp_set_min_insertion_depth_m`` where the
            full depth is blocked by the hand and the shallower one is not, or where the
            member's depth cap (:meth:`BoardEdges.depth_cap`) says so.
        q_pre: (6,) the IK's arm angles at the pre-grasp [rad] (None when not scored).
        branch: the pre-grasp is out of reach from the current arm angles but in reach on
            the UR5e's other wrist branch (:func:`wrist_flipped`): the controller first moves
            the arm there in joint space (to ``q_pre``), then approaches as usual. Such a
            member's cost starts at ``BRANCH_COST``: it is taken only when no member is in
            from where the arm is.
    """

    member: GraspMember
    frame: GraspFrame
    cost: float
    residual_m: float
    joint_margin_rad: float
    manipulability: float
    clearance_m: float
    grasp_clearance_m: float
    q: np.ndarray
    excluded: str = ""
    insertion_depth_m: float = math.nan
    q_pre: np.ndarray | None = None
    branch: bool = False


class GraspSetSearch:
    """Scores members with a short DLS IK on a scratch copy of the planning model's state."""

    def __init__(
        self,
        model: mujoco.MjModel,
        config: ControllerConfig,
        axes: GripperAxes,
        site_id: int,
        arm_qpos: np.ndarray,
        arm_dof: np.ndarray,
        arm_range: np.ndarray,
        robot_geoms: np.ndarray,
        obstacles: ObstacleSet,
        closed_gripper: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.model, self.config, self.axes = model, config, axes
        self.closed_gripper = closed_gripper
        self.site_id = site_id
        # Perception's hand sphere of the offer being scored (set by GraspChooser.offer):
        # no member pinches inside it (the "board" there may be the person's fingers).
        self.hand: Sphere | None = None
        self.arm_qpos, self.arm_dof = np.asarray(arm_qpos), np.asarray(arm_dof)
        self.lo, self.hi = np.asarray(arm_range)[:, 0], np.asarray(arm_range)[:, 1]
        self.robot_geoms, self.obstacles = robot_geoms, obstacles
        self.data = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def _ik(
        self, q: np.ndarray, p: np.ndarray, r: np.ndarray, iterations: int
    ) -> tuple[np.ndarray, float]:
        """DLS IK of the TCP to (p, r) from ``q``; (arm angles, residual [m]). The elbow stays
        on the side of straight (q3 = 0) it starts on: a differential IK cannot follow a
        solution through the elbow singularity (noisy_skeleton seed 1008's scored grasp had
        the elbow flipped)."""
        m, d = self.model, self.data
        q = q.copy()
        lo, hi = self.lo, self.hi
        if q[ELBOW] != 0.0:
            lo, hi = lo.copy(), hi.copy()
            if q[ELBOW] < 0.0:
                hi[ELBOW] = min(hi[ELBOW], -ELBOW_STRAIGHT_MARGIN_RAD)
            else:
                lo[ELBOW] = max(lo[ELBOW], ELBOW_STRAIGHT_MARGIN_RAD)
        err = math.inf
        eye = IK_DAMPING**2 * np.eye(6)
        for it in range(iterations + 1):
            d.qpos[self.arm_qpos] = q
            mujoco.mj_kinematics(m, d)
            sp = d.site_xpos[self.site_id]
            sr = d.site_xmat[self.site_id].reshape(3, 3)
            e_p = p - sp
            # 0.5 Σ_i sr_i × r_i (columns): the vee of the skew part of r srᵀ.
            skew = r @ sr.T
            e_r = 0.5 * np.array(
                [skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]]
            )
            err = float(np.linalg.norm(e_p)) + IK_M_PER_RAD * float(np.linalg.norm(e_r))
            if err < 1e-4 or it == iterations:
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site_id)
            jac = np.vstack([self._jacp[:, self.arm_dof], self._jacr[:, self.arm_dof]])
            e = np.concatenate([e_p, e_r])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + eye, e)
            big = float(np.max(np.abs(dq)))
            if big > IK_MAX_STEP_RAD:
                dq *= IK_MAX_STEP_RAD / big
            q = np.clip(q + dq, lo, hi)
        return q, err

    def _clearance(self, q: np.ndarray) -> float:
        d = self.data
        d.qpos[self.arm_qpos] = q
        mujoco.mj_kinematics(self.model, d)
        return self.obstacles.clearance(d, self.robot_geoms, CLEARANCE_REF_M + 0.05)

    def _closed_clearance(self, q: np.ndarray) -> float:
        """Robot to the perceived forearm/hand at arm angles ``q`` with the gripper closed [m]
        (inf without ``closed_gripper``); the scratch state is left at ``q``, gripper as it
        was."""
        if self.closed_gripper is None:
            return math.inf
        adr, closed = self.closed_gripper
        d = self.data
        was = d.qpos[adr].copy()
        d.qpos[adr] = closed
        clear = self._clearance(q)
        d.qpos[adr] = was
        mujoco.mj_kinematics(self.model, d)
        return clear

    def score(
        self,
        member: GraspMember,
        frame: GraspFrame,
        q_now: np.ndarray,
        source: mujoco.MjData,
        depth_cap: float | None = None,
    ) -> MemberScore:
        """Score ``member`` (grasp ``frame``) from arm angles ``q_now`` (6,) [rad]; the
        obstacles' poses and the gripper joints are read from ``source`` (the controller's
        planning data). ``depth_cap`` [m]: the TCP goes at most this far past the edge
        (:meth:`BoardEdges.depth_cap`)."""
        cfg, d = self.config, self.data
        hand = self.hand
        if hand is not None and _dist(frame.position, hand.center) < hand.radius_m:
            # The pinch would be inside the person's hand (no IK needed to say so).
            nan = math.nan
            q = np.array(q_now, dtype=float)
            return MemberScore(member, frame, math.inf, nan, nan, nan, nan, nan, q, "in_hand", nan)
        d.qpos[:] = source.qpos
        d.mocap_pos[:] = source.mocap_pos
        d.mocap_quat[:] = source.mocap_quat
        depth = (
            cfg.insertion_depth_m if depth_cap is None else min(cfg.insertion_depth_m, depth_cap)
        )
        pose = grasp_tcp_pose(frame.position, frame.rotation, depth, self.axes)
        pre = pregrasp_position(frame.position, frame.rotation, cfg.standoff_m)
        q_start = np.asarray(q_now, dtype=float)
        q_pre, res_pre = self._ik(q_start, pre, pose[:3, :3], IK_PRE_ITERATIONS)
        branch = False
        if res_pre > cfg.grasp_set_reach_tolerance_m and cfg.grasp_set_wrist_branch:
            # Out of reach on this branch of the arm (a high edge approached from above leaves
            # the elbow straight)? The short IK also stops short of a pre-grasp that is merely
            # far from the current pose (a board still on its way in, or held low): only if
            # a longer run from here fails too, the same short IK from the other wrist branch.
            q_l, res_l = self._ik(q_pre, pre, pose[:3, :3], IK_BRANCH_CHECK_ITERATIONS)
            if res_l <= cfg.grasp_set_reach_tolerance_m:
                q_pre, res_pre = q_l, res_l
            else:
                q_b, res_b = self._ik(
                    wrist_flipped(q_start, self.lo, self.hi), pre, pose[:3, :3], IK_PRE_ITERATIONS
                )
                if res_b <= cfg.grasp_set_reach_tolerance_m:
                    q_pre, res_pre = nearest_turns(q_b, q_start, self.lo, self.hi), res_b
                    branch = True
        clear_pre = self._clearance(q_pre)
        q, res = self._ik(q_pre, pose[:3, 3], pose[:3, :3], IK_GRASP_ITERATIONS)
        clear = self._clearance(q)
        limit = cfg.contact_min_distance_m + BLOCKED_MARGIN_M
        shallow = cfg.grasp_set_min_insertion_depth_m
        if clear < limit and shallow < depth:
            # The open fingers would straddle the board too near the hand: a shallower
            # pinch of the same edge is in if it clears the hand with the pads open, and
            # closed (beside the hand the person's fingers under the board, unseen, lie
            # where the closing pads go: withdraw seed 1014; see the config).
            pose_s = grasp_tcp_pose(frame.position, frame.rotation, shallow, self.axes)
            q_s, res_s = self._ik(q_pre, pose_s[:3, 3], pose_s[:3, :3], IK_GRASP_ITERATIONS)
            clear_s = self._clearance(q_s)
            if clear_s >= limit and self._closed_clearance(q_s) >= cfg.contact_min_distance_m:
                q, res, clear, depth = q_s, res_s, clear_s, shallow
            else:  # the scratch state back at the full-depth grasp
                d.qpos[self.arm_qpos] = q
                mujoco.mj_kinematics(self.model, d)
        margin = float(np.min(np.minimum(q - self.lo, self.hi - q)))
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_jacSite(self.model, d, self._jacp, self._jacr, self.site_id)
        jac = np.vstack([self._jacp[:, self.arm_dof], self._jacr[:, self.arm_dof]])
        manip = math.sqrt(max(float(np.linalg.det(jac @ jac.T)), 0.0))
        residual = max(res, res_pre)
        excluded = ""
        if residual > cfg.grasp_set_reach_tolerance_m:
            excluded = "unreachable"
        elif clear_pre < cfg.grasp_set_person_margin_m:
            excluded = "near_person"
        elif clear < limit:
            excluded = "blocked"
        cost = math.inf
        if excluded == "blocked":
            # The collision limit will stop the straight-in short of this grasp. Ranked after
            # every member that is in (least blocked first), kept only when none is.
            cost = BLOCKED_COST + (limit - clear) / 0.01
        elif not excluded:
            cost = (
                W_RESIDUAL * residual
                + W_MARGIN * max(0.0, JOINT_MARGIN_RAD - margin) / JOINT_MARGIN_RAD
                + W_MANIPULABILITY * max(0.0, MANIPULABILITY_REF - manip) / MANIPULABILITY_REF
                + W_CLEARANCE * max(0.0, CLEARANCE_REF_M - clear_pre) / CLEARANCE_REF_M
                + W_CLEARANCE * max(0.0, cfg.contact_min_distance_m - clear) / CLEARANCE_REF_M
                + W_MOTION * float(np.linalg.norm(q_pre - q_start))
                + W_ANGLE * abs(member.angle_rad)
                + W_OFFSET * abs(member.offset)
                + W_SHALLOW * (cfg.insertion_depth_m - depth) / cfg.insertion_depth_m
                + (BRANCH_COST if branch else 0.0)
            )
        return MemberScore(
            member,
            frame,
            cost,
            residual,
            margin,
            manip,
            clear_pre,
            clear,
            q,
            excluded,
            depth,
            q_pre,
            branch,
        )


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
    (on the perceived board); every ``grasp_set_recheck_s`` it scores the set again and moves
    to another member only if that one is cheaper by ``grasp_set_switch_margin`` (no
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

    def reset(self) -> None:
        """Forget the choice and every member given up on."""
        self._choice = _Choice()
        self.edges, self.scores = None, []
        self.no_pinch = False
        self._history.clear()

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
        (``MemberScore.insertion_depth_m``), the config's ``insertion_depth_m`` before any."""
        s = self.chosen_score
        if s is not None and math.isfinite(s.insertion_depth_m):
            return s.insertion_depth_m
        return self.config.insertion_depth_m

    def edges_of(
        self,
        result: PerceptionResult,
        tcp_p: np.ndarray | None = None,
        tcp_r: np.ndarray | None = None,
    ) -> BoardEdges | None:
        """The perceived board of ``result`` (None without a grasp or with too few points).

        With the TCP pose (``tcp_p`` (3,) [m], ``tcp_r`` (3, 3)), board points within
        ``SELF_RADIUS_M`` of the gripper (from just past the fingertips back to the wrist)
        are dropped: the robot knows where its own gripper is, and as it nears the board the
        camera sees the gripper next to the board's plane, where it would pass for board.
        """
        cfg = self.config
        if result.grasp is None or result.target_points.shape[0] < MIN_BOARD_POINTS:
            return None
        gripper = None
        if tcp_p is not None and tcp_r is not None:
            ax = self.search.axes
            out = ax.approach_sign * np.asarray(tcp_r)[:, ax.approach]
            gripper = (np.asarray(tcp_p) + SELF_TIP_M * out, -out)
        edges = BoardEdges(
            result.grasp,
            result.target_points,
            cfg.grasp_set_pad_half_width_m,
            cfg.insertion_depth_m,
            0.5 * cfg.insertion_depth_m,
            gripper,
            result.aoi_points,
            cfg.grasp_set_min_insertion_depth_m,
        )
        return edges if edges.uv.shape[0] >= MIN_BOARD_POINTS else None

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
        limit = cfg.grasp_set_max_evaluations
        extended = max(limit, cfg.grasp_set_max_evaluations_blocked) if limit > 0 else 0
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
        if (
            current is None
            or not math.isfinite(current.cost)
            or best.cost < current.cost - self.config.grasp_set_switch_margin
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
        due = t - ch.searched_t >= cfg.grasp_set_recheck_s
        # During the approach the set is scored only while nothing has been scored yet.
        if (rescore or not ch.ranking) and due and cfg.grasp_set_max_evaluations > 0:
            self._search(edges, q, source, t)
        if ch.member is None:
            return None
        frame = edges.frame(ch.member)
        if frame is None:
            self.no_pinch = all(edges.frame(m) is None for m in self.members)
        return self._outermost(ch.member, frame, t)

    def _outermost(
        self, member: GraspMember, frame: GraspFrame | None, t: float
    ) -> GraspFrame | None:
        """The member's frame from the last ``grasp_set_edge_window_s`` whose edge lies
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
        while hist and hist[0][0] < t - self.config.grasp_set_edge_window_s:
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


def wrist_flipped(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(6,) arm angles [rad] on the UR5e's other wrist branch from ``q`` (6,): wrist 1 and
    wrist 3 turned half a turn, wrist 2 mirrored (q4 + π, -q5, q6 + π, each half turn taken
    in whichever sense stays inside the joint range ``lo`` … ``hi`` (6,)). The TCP does not
    keep its pose (the UR's wrist offsets move it by up to ~0.2 m): this is a seed for the
    IK, on the other side of the wrist singularity (q5 = 0) that a differential IK cannot
    cross."""
    out = np.array(q, dtype=float)
    out[4] = -out[4]
    for j in (3, 5):
        up = out[j] + math.pi
        out[j] = up if up <= hi[j] else out[j] - math.pi
    return np.clip(out, lo, hi)


def nearest_turns(q: np.ndarray, ref: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``q`` (6,) [rad] with each joint moved by whole turns (2π, the same pose) to the angle
    nearest ``ref`` (6,) that stays inside ``lo`` … ``hi`` (6,): the UR5e's joints turn ±2π,
    and a move to the other wrist branch need not turn a wrist more than half a turn extra."""
    out = np.array(q, dtype=float)
    for j in range(out.shape[0]):
        best = out[j]
        for k in (-2, -1, 1, 2):
            c = out[j] + 2.0 * math.pi * k
            if lo[j] <= c <= hi[j] and abs(c - ref[j]) < abs(best - ref[j]):
                best = c
        out[j] = best
    return out


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    """|a - b| for (3,) arrays [m]."""
    return math.sqrt(float((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for (3,) arrays (``np.cross`` costs tens of microseconds on small arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
