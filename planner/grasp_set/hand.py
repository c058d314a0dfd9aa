"""Where the person's fingers may be that the camera cannot see: a hand model about the
tracked hand, in the perceived board's plane.

A person offering a board pinches its near edge between the thumb (on the side the camera sees
when the board is held out flat) and the index finger, the other fingers curled under it. The
fingers under the board are hidden by it in every depth frame; the pads of a pinch that closes
over them close on a finger. :func:`hidden_finger_zone` bounds them from what the robot knows:

* the tracked skeleton's elbow and hand (the palm centre, OpenNI's ``hand`` joint): the hand's
  length from the forearm's, its breadth from its length, the direction the fingers point;
* the thumb, where the camera sees it: the farthest non-board point near the hand along the
  fingers' direction is the tip of the thumb, which lies on the pinch line; the fingers
  opposing it reach at most ``finger_beyond_thumb`` hand lengths farther;
* where the thumb is not seen (hidden by the gripper, or the hand turned): the pinch line lies
  ``pinch_line`` hand lengths past the palm centre.

Anthropometry: hand length 0.108 and forearm 0.146 of stature (Drillis & Contini 1966, the
segment lengths of Winter's *Biomechanics and Motor Control of Human Movement*, Table 4.1);
the tracker's elbow-to-hand distance is the forearm plus half the palm (palm length 0.57 of the
hand's, Buryanov & Kotiuk 2010), so the hand length is that distance / (0.146/0.108 + 0.285).
Palm breadth 0.45 of hand length (Buryanov & Kotiuk 2010). The pinch line: the palm's distal
half (0.285) and the pinch 0.08 beyond the knuckles, 0.365 hand lengths past the palm centre.
The index's middle and distal phalanges (0.22) curl under the thumb's pad; their far side lies
at most 0.167 hand lengths past the pinch line, 0.10 past the tip of the thumb on it (the
thumb's pad and its radius, 0.07, lie past that line too).

The zone is a rectangle in the board plane (the coordinates of
:class:`planner.grasp_set.BoardEdges`: ``u`` across the fingers' direction, ``v`` along it),
of every height the open pads reach. The chooser (:class:`planner.grasp_set.GraspChooser`)
keeps it over the last half second as world points, each bound at its 75th percentile toward
the wider side, and checks the grasp it offers, at the edge as it will be approached (the outermost of the last
half second's: perception's segmentation may lose the board's far part on a frame): a grasp
whose closed pads' footprint overlaps the zone is pinched shallower, or not at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FOREARM_PER_HAND",
    "HandZone",
    "frame_overlaps",
    "hand_length_m",
    "hidden_finger_zone",
    "rectangles_overlap",
]

#: Forearm length / hand length (Drillis & Contini 1966: 0.146 H and 0.108 H).
FOREARM_PER_HAND = 0.146 / 0.108
#: The tracked hand joint lies at the palm centre: half the palm (0.57 hand lengths).
HAND_JOINT_PAST_WRIST = 0.285
#: Hand lengths the tracker's elbow-to-hand distance may be taken for [m]: 0.12-0.26 m spans the
#: 1st percentile woman to well past the 99th percentile man (Pheasant & Haslegrave, *Bodyspace*,
#: hand length 159-208 mm, 5th-95th, both sexes); outside it a tracker's bad elbow is assumed.
HAND_LENGTH_RANGE_M = (0.12, 0.26)
#: The thumb's tip: a cluster of its points this wide [m].
THUMB_TIP_BAND_M = 0.01


@dataclass(frozen=True)
class HandZone:
    """Where hidden fingers may be, in the board plane's (u, v) coordinates [m]:
    ``u_lo <= u <= u_hi`` and ``v <= v_hi`` (from the palm on, ``v_lo``).

    Attributes:
        u_lo, u_hi, v_lo, v_hi: the rectangle [m].
        thumb_seen: the far edge came from the thumb the camera sees (else from the tracked
            hand alone).
        u_hand, v_hand: the tracked palm centre in the same coordinates [m].
    """

    u_lo: float
    u_hi: float
    v_lo: float
    v_hi: float
    thumb_seen: bool
    u_hand: float = 0.0
    v_hand: float = 0.0


def hand_length_m(elbow: np.ndarray, hand: np.ndarray) -> float:
    """The person's hand length [m] from the tracked elbow and hand (palm centre), clamped to
    :data:`HAND_LENGTH_RANGE_M`."""
    d = float(np.linalg.norm(np.asarray(hand, float) - np.asarray(elbow, float)))
    hl = d / (FOREARM_PER_HAND + HAND_JOINT_PAST_WRIST)
    lo, hi = HAND_LENGTH_RANGE_M
    return min(max(hl, lo), hi)


def hidden_finger_zone(
    origin: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    hand: np.ndarray,
    hand_length: float,
    obstacle_uvh: np.ndarray,
    *,
    pinch_line: float,
    finger_beyond_thumb: float,
    breadth: float,
    margin_m: float,
    seen_margin_m: float,
    min_thumb_points: int = 5,
) -> HandZone:
    """The zone of the hidden fingers (:class:`HandZone`) in the plane coordinates of
    ``origin``, ``y0`` (u) and ``z0`` (v, the fingers' direction: elbow → hand in the plane).

    ``hand`` (3,): the tracked palm centre [m]; ``hand_length`` [m]; ``obstacle_uvh`` (K, 3):
    the non-board points near the plane (u, v, height), of which those over the hand's breadth
    and within its reach are the thumb (and the fingers the camera sees); ``pinch_line``,
    ``finger_beyond_thumb``, ``breadth``: in hand lengths (the module's doc); ``margin_m``:
    added on every side when the zone comes from the tracked hand alone (the filtered
    tracker's error) [m]; ``seen_margin_m``: when it comes from the thumb seen (at least
    ``min_thumb_points`` of its points: the depth noise of its tip) [m].
    """
    rel = np.asarray(hand, float) - np.asarray(origin, float)
    u_h, v_h = float(rel @ y0), float(rel @ z0)
    half_b = 0.5 * breadth * hand_length
    reach = (pinch_line + finger_beyond_thumb) * hand_length
    tip = None
    if obstacle_uvh.shape[0]:
        u, v = obstacle_uvh[:, 0], obstacle_uvh[:, 1]
        # Over the hand's breadth (grown by the tracked hand's error), from the palm centre to
        # the pinch line and the fingers past it (not grown: farther out, near the gripper,
        # lie points the self-filter leaves of the robot's own fingers).
        near = (np.abs(u - u_h) <= half_b + margin_m) & (v >= v_h) & (v <= v_h + reach)
        if np.count_nonzero(near) >= min_thumb_points:
            # The thumb's tip: the farthest of them along the fingers that is part of a
            # thumb-sized cluster (a finger seen farther out within that reach counts too).
            # No cluster: the tracked hand's zone.
            tip = _thumb_tip(u[near], v[near], min_thumb_points)
    if tip is not None:
        # The pinch line at the thumb's tip, which lies past the knuckles (the palm's distal
        # end) however little of the thumb is seen; the fingers opposing it centre on it.
        v_tip, u_c = tip
        v_line, m = max(v_tip, v_h + HAND_JOINT_PAST_WRIST * hand_length), seen_margin_m
    else:
        u_c, v_line, m = u_h, v_h + pinch_line * hand_length, margin_m
    return HandZone(
        u_c - half_b - m,
        u_c + half_b + m,
        v_h - hand_length,
        v_line + finger_beyond_thumb * hand_length + m,
        tip is not None,
        u_h,
        v_h,
    )


def _thumb_tip(u: np.ndarray, v: np.ndarray, min_points: int) -> tuple[float, float] | None:
    """(v, u) of the thumb's tip among points (u, v) near the hand [m], or None when no dense
    cluster is among them: the farthest point along v with ``min_points`` of them (itself
    included) within :data:`THUMB_TIP_BAND_M` in the plane, and the mean u of those (the thumb
    is a solid 2 cm finger; the board's stray depth returns off its plane, some per frame under
    heavy noise, are scattered). Neighbours are counted among the points within the band in v
    only (sorted, farthest first), so a frame's thousands of palm points cost no more than its
    thumb's."""
    order = np.argsort(v)
    vv, uu = v[order], u[order]
    band = THUMB_TIP_BAND_M
    lo = np.searchsorted(vv, vv - band, side="left")
    hi = np.searchsorted(vv, vv + band, side="right")
    for i in range(vv.size - 1, -1, -1):
        if hi[i] - lo[i] < min_points:
            continue
        du = uu[lo[i] : hi[i]] - uu[i]
        dv = vv[lo[i] : hi[i]] - vv[i]
        close = du * du + dv * dv <= band * band
        if int(np.count_nonzero(close)) >= min_points:
            return float(vv[i]), float(np.mean(uu[lo[i] : hi[i]][close]))
    return None


def frame_overlaps(
    zone: HandZone,
    origin: np.ndarray,
    y0: np.ndarray,
    z0: np.ndarray,
    position: np.ndarray,
    approach: np.ndarray,
    half_width: float,
    depth: float,
) -> bool:
    """The closed pads' footprint of a grasp at ``position`` (3,) [m], approach axis
    ``approach`` (3,) (its grasp z, out of the board toward the robot), ``half_width`` either
    side and ``depth`` inward [m], overlaps ``zone`` (in the plane coordinates of ``origin``,
    ``y0``, ``z0``)."""
    rel = np.asarray(position, float) - np.asarray(origin, float)
    u, v = float(rel @ y0), float(rel @ z0)
    angle = math.atan2(float(np.asarray(approach) @ y0), float(np.asarray(approach) @ z0))
    c, s = math.cos(angle), math.sin(angle)
    return rectangles_overlap(zone, angle, c * u - s * v, s * u + c * v, half_width, depth, 0.0)


def rectangles_overlap(
    zone: HandZone,
    angle: float,
    u_c: float,
    edge_v: float,
    half_width: float,
    depth: float,
    beyond: float,
) -> bool:
    """The pads' footprint of a pinch turned by ``angle`` (``u_c`` along its edge, the edge at
    ``edge_v`` along its approach, ``half_width`` either side, from ``depth`` inside the edge
    to ``beyond`` past it: the frame of :func:`planner.grasp_set._edges_kernels.between_pads`)
    overlaps ``zone`` (separating axes of two rectangles)."""
    c, s = math.cos(angle), math.sin(angle)
    # The footprint's corners in (u, v): its frame's (a, b) = (c u - s v, s u + c v).
    a0, a1 = u_c - half_width, u_c + half_width
    b0, b1 = edge_v - depth, edge_v + beyond
    fa = np.array([a0, a1, a1, a0])
    fb = np.array([b0, b0, b1, b1])
    fu, fv = c * fa + s * fb, -s * fa + c * fb
    if fu.max() < zone.u_lo or fu.min() > zone.u_hi:
        return False
    if fv.max() < zone.v_lo or fv.min() > zone.v_hi:
        return False
    zu = np.array([zone.u_lo, zone.u_hi, zone.u_hi, zone.u_lo])
    zv = np.array([zone.v_lo, zone.v_lo, zone.v_hi, zone.v_hi])
    za, zb = c * zu - s * zv, s * zu + c * zv
    if za.max() < a0 or za.min() > a1:
        return False
    return not (zb.max() < b0 or zb.min() > b1)
