"""The perceived board in its own plane: each member's grasp frame on the edge facing its
approach, valid pinches only.

A member's grasp frame is computed from the perceived board points (not from the single edge
point perception picked, which can jump from one end of a tilted edge to the other from frame
to frame): the edge facing ``d`` is the board's support in ``d``; a member is a valid pinch only
where the board's material spans the whole pad width at the edge (the pads land on the edge
within the board's extent), and where nothing else (the person's fingers) lies where its pads
close. The loops are compiled (:mod:`planner.grasp_set._edges_kernels`).
"""

from __future__ import annotations

import math

import numpy as np

from perception import GraspFrame
from planner.grasp_set import _edges_kernels as _k
from planner.grasp_set.config import GraspSetConfig
from planner.grasp_set.hand import HandZone, hidden_finger_zone
from planner.grasp_set.members import GraspMember
from planner.gripper import PAD_CLOSED_REACH_M, SELF_LENGTH_M, SELF_RADIUS_M

__all__ = ["BoardEdges"]

_DEFAULT = GraspSetConfig()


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
        config: GraspSetConfig = _DEFAULT,
        hand: tuple[np.ndarray, float] | None = None,
    ) -> None:
        """``points`` (M, 3) board points [m]; ``edge_depth_m`` [m]: how far in from its
        outermost point the edge facing a direction counts (the insertion depth);
        ``max_recess_m`` [m]: how far the edge may recede across the pad width;
        ``gripper``: (fingertip point (3,) [m], unit direction (3,) from it back toward the
        wrist): points within ``SELF_RADIUS_M`` of that segment (``SELF_LENGTH_M`` long) are
        the robot's own and are dropped; ``obstacles``: (K, 3) other perceived points (the
        AoI's): a member with ``config.obstacle_min_points`` of them between its pads, off the
        board plane, is no pinch (the person's fingers on the board; see :meth:`frame`);
        ``shallow_depth_m`` [m]: a shallower insertion whose closed pads may clear them
        (:meth:`depth_cap`); ``config``: the obstacle and edge tuning (``min_board_points``,
        ``obstacle_*``, ``hand_*``, ...; the rest of it is not read here); ``hand``: (the
        tracked palm centre (3,) [m], the hand's length [m]): with ``config.hand_zone`` this
        frame's zone of the hidden fingers about it (:attr:`hand_zone`,
        :mod:`planner.grasp_set.hand`; the chooser keeps it over frames and checks its offer
        against it)."""
        self.config = config
        rot = np.asarray(grasp.rotation, dtype=float)
        self.origin = np.asarray(grasp.position, dtype=float)
        self.x, self.y0, self.z0 = rot[:, 0].copy(), rot[:, 1].copy(), rot[:, 2].copy()
        tip, back = (np.zeros(3), np.zeros(3)) if gripper is None else gripper
        # The gripper's own capsule, whose points are dropped (radius² < 0: none).
        self_capsule = (
            np.asarray(tip, dtype=np.float64),
            np.asarray(back, dtype=np.float64),
            SELF_LENGTH_M,
            SELF_RADIUS_M**2 if gripper is not None else -1.0,
        )
        # (K, 2) in-plane coordinates of the points kept (one compiled pass)
        self.uv = _k.plane_coords(
            np.ascontiguousarray(points, dtype=np.float64),
            self.origin,
            self.y0,
            self.z0,
            *self_capsule,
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
            self.obstacle_uvh = _k.obstacle_coords(
                np.ascontiguousarray(obstacles, dtype=np.float64),
                self.origin,
                self.x,
                self.y0,
                self.z0,
                *self_capsule,
                config.obstacle_min_height_m,
                config.obstacle_max_height_m,
            )
        self.hand_zone: HandZone | None = None
        if hand is not None and config.hand_zone:
            self.hand_zone = hidden_finger_zone(
                self.origin,
                self.y0,
                self.z0,
                hand[0],
                hand[1],
                self.obstacle_uvh,
                pinch_line=config.hand_pinch_line,
                finger_beyond_thumb=config.hand_finger_beyond_thumb,
                breadth=config.hand_breadth,
                margin_m=config.hand_zone_margin_m,
                seen_margin_m=config.hand_zone_seen_margin_m,
                min_thumb_points=config.obstacle_min_points,
            )

    def _between(self, angle: float, u_c: float, edge_v: float, depth: float) -> bool:
        """Obstacle points where the pads of a pinch ``depth`` past the edge close."""
        cfg = self.config
        return self.obstacle_uvh.shape[0] >= cfg.obstacle_min_points and _k.between_pads(
            self.obstacle_uvh,
            angle,
            u_c,
            edge_v,
            self.pad_half_width_m + cfg.obstacle_margin_m,
            depth + PAD_CLOSED_REACH_M + cfg.obstacle_depth_margin_m,
            cfg.obstacle_margin_m,
            cfg.obstacle_min_points,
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
        there is the ``robust_rank``-th outermost point within the pad width; the pinch is
        valid when each of ``pad_bins`` bins across the pad width holds board within
        ``max_recess_m`` of that edge (one compiled pass: :func:`_edge_pinch`), and nothing
        else lies between the pads: fewer than ``obstacle_min_points`` obstacle points
        within the closed pads' footprint (from ``obstacle_margin_m`` outside the edge to
        ``edge_depth_m`` + ``PAD_CLOSED_REACH_M`` + ``obstacle_depth_margin_m`` inside it,
        ``obstacle_margin_m`` either side of the pads' width) between
        ``obstacle_min_height_m`` and ``obstacle_max_height_m`` off the plane (the fields of
        ``config``)."""
        cfg = self.config
        if self.uv.shape[0] < cfg.min_board_points:
            return None
        u_c, edge_v = _k.edge_pinch(
            self.uv,
            member.angle_rad,
            member.offset,
            self.pad_half_width_m,
            self.edge_depth_m,
            self.max_recess_m,
            cfg.min_edge_points,
            cfg.robust_rank,
            cfg.pad_bins,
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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for (3,) arrays (``np.cross`` costs tens of microseconds on small arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
