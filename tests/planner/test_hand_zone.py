"""The hidden fingers' zone (planner.grasp_set.hand) and its use by the grasp set's edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception import GraspFrame
from planner.grasp_set import BoardEdges, GraspMember, GraspSetConfig
from planner.grasp_set.chooser import HAND_ZONE_WINDOW_S, GraspChooser
from planner.grasp_set.hand import (
    FOREARM_PER_HAND,
    HAND_JOINT_PAST_WRIST,
    HAND_LENGTH_RANGE_M,
    HandZone,
    hand_length_m,
    hidden_finger_zone,
    rectangles_overlap,
)

KW = dict(
    pinch_line=0.365, finger_beyond_thumb=0.1, breadth=0.45, margin_m=0.015, seen_margin_m=0.008
)


def test_hand_length_from_the_forearm_and_clamped() -> None:
    hl = 0.18
    d = hl * (FOREARM_PER_HAND + HAND_JOINT_PAST_WRIST)
    assert hand_length_m(np.zeros(3), np.array([0.0, 0.0, d])) == pytest.approx(hl)
    assert hand_length_m(np.zeros(3), np.array([0.0, 0.0, 0.01])) == HAND_LENGTH_RANGE_M[0]
    assert hand_length_m(np.zeros(3), np.array([0.0, 0.0, 5.0])) == HAND_LENGTH_RANGE_M[1]


def _plane() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.zeros(3), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])


def test_zone_from_the_tracked_hand_alone() -> None:
    o, y0, z0 = _plane()
    hand, hl = np.array([-0.1, 0.02, 0.05]), 0.2
    z = hidden_finger_zone(o, y0, z0, hand, hl, np.zeros((0, 3)), **KW)
    assert not z.thumb_seen
    assert z.v_hi == pytest.approx(-0.1 + (0.365 + 0.1) * hl + 0.015)
    assert z.u_lo == pytest.approx(0.02 - 0.5 * 0.45 * hl - 0.015)
    assert z.u_hi == pytest.approx(0.02 + 0.5 * 0.45 * hl + 0.015)


def test_zone_from_the_seen_thumb() -> None:
    o, y0, z0 = _plane()
    hand, hl = np.array([-0.1, 0.0, 0.05]), 0.2
    # The thumb: a row of points from the knuckles to its tip 9 cm past the palm centre, 1 cm
    # to the side; one stray point far out (past the hand's reach) is not the thumb.
    vs = np.linspace(-0.1 + 0.06, -0.1 + 0.09, 8)
    thumb = np.column_stack([np.full(8, 0.01), vs, np.full(8, 0.02)])
    stray = np.array([[0.0, 0.2, 0.02]])
    z = hidden_finger_zone(o, y0, z0, hand, hl, np.vstack([thumb, stray]), **KW)
    assert z.thumb_seen
    assert z.v_hi == pytest.approx(-0.1 + 0.09 + 0.1 * hl + 0.008)
    assert 0.5 * (z.u_lo + z.u_hi) == pytest.approx(0.01)
    # Fewer points than min_thumb_points: the tracked hand's zone.
    few = hidden_finger_zone(o, y0, z0, hand, hl, thumb[:3], min_thumb_points=5, **KW)
    assert not few.thumb_seen


def test_a_thumb_seen_short_of_the_knuckles_is_taken_at_them() -> None:
    o, y0, z0 = _plane()
    hand, hl = np.zeros(3), 0.2
    pts = np.column_stack([np.zeros(6), np.linspace(0.0, 0.02, 6), np.full(6, 0.02)])
    z = hidden_finger_zone(o, y0, z0, hand, hl, pts, **KW)
    assert z.v_hi == pytest.approx(HAND_JOINT_PAST_WRIST * hl + 0.1 * hl + 0.008)


@pytest.mark.parametrize("angle", [0.0, math.radians(30), math.radians(-45), math.radians(60)])
def test_rectangles_overlap_matches_sampling(angle: float) -> None:
    rng = np.random.default_rng(7)
    zone = HandZone(-0.03, 0.02, -0.2, -0.04, True)
    for _ in range(200):
        u_c, edge_v = rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05)
        hw, depth, beyond = 0.011, rng.uniform(0.0, 0.05), rng.uniform(0.0, 0.01)
        a = rng.uniform(u_c - hw, u_c + hw, 4000)
        b = rng.uniform(edge_v - depth, edge_v + beyond, 4000)
        c, s = math.cos(angle), math.sin(angle)
        u, v = c * a + s * b, -s * a + c * b
        hit = np.any((u >= zone.u_lo) & (u <= zone.u_hi) & (v >= zone.v_lo) & (v <= zone.v_hi))
        got = rectangles_overlap(zone, angle, u_c, edge_v, hw, depth, beyond)
        if hit:
            assert got
        # A miss by sampling may still touch at a thin sliver; a far miss never overlaps.
        elif got:
            shrunk = HandZone(
                zone.u_lo + 0.002, zone.u_hi - 0.002, zone.v_lo, zone.v_hi - 0.002, True
            )
            assert (
                not rectangles_overlap(shrunk, angle, u_c, edge_v, hw - 0.002, depth, beyond) or hit
            )


def _board(length: float = 0.1, width: float = 0.08) -> np.ndarray:
    """Board points in the plane z = 0, far edge at x = 0, the hand side at x = -length."""
    xs, ys = np.meshgrid(np.linspace(-length, 0.0, 60), np.linspace(-width / 2, width / 2, 40))
    return np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])


def _grasp() -> GraspFrame:
    # x = board normal (world z), z = toward the robot (world x), y = z x x.
    rot = np.column_stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    rot[:, 1] = np.cross(rot[:, 2], rot[:, 0])
    return GraspFrame(np.zeros(3), rot)


def _edges(hand_x: float, cfg: GraspSetConfig, length: float = 0.1) -> BoardEdges:
    return BoardEdges(
        _grasp(),
        _board(length),
        cfg.pad_half_width_m,
        0.02,
        0.01,
        None,
        None,
        0.012,
        cfg,
        (np.array([hand_x, 0.0, 0.03]), 0.18),
    )


def test_members_over_the_hidden_fingers_are_out_the_others_kept() -> None:
    cfg = GraspSetConfig()
    nominal = GraspMember(0.0, 0.0, 1)
    # The palm centre 17 cm from the far edge: the fingers (to 0.365 hand lengths past it,
    # 6.6 cm, plus the 1.5 cm margin) end 8.9 cm from it; the pads need 4.4 cm: a pinch.
    assert _edges(-0.17, cfg).frame(nominal) is not None
    # 8 cm: the zone reaches the far edge: no pinch of any member.
    near = _edges(-0.08, cfg)
    assert all(
        near.frame(GraspMember(a, o, 1)) is None for a in (0.0, 0.3, -0.3) for o in (-1, 0, 1)
    )
    # 12 cm: the zone ends 3.9 cm from the far edge: the full depth's closed pads (2 + 1.8
    # + 0.6 cm) reach into it, the shallow pinch's (1.2 + 1.8 + 0.6 cm) clear it.
    mid = _edges(-0.12, cfg)
    assert mid.frame(nominal) is not None and mid.depth_cap(nominal) == pytest.approx(0.012)
    # Off: only seen points count.
    off = _edges(-0.08, cfg.replace(hand_zone=False))
    assert off.frame(nominal) is not None


def test_the_chooser_keeps_the_widest_zone_of_the_last_second() -> None:
    chooser = GraspChooser.__new__(GraspChooser)
    import collections

    chooser._zones = collections.deque()
    a = HandZone(-0.03, 0.03, -0.2, -0.05, True)
    b = HandZone(-0.02, 0.04, -0.2, -0.03, True)
    c = HandZone(-0.02, 0.02, -0.2, -0.06, True)
    assert chooser._zone_union(a, 0.0) == a
    assert chooser._zone_union(b, 0.1) == HandZone(-0.03, 0.04, -0.2, -0.03, True)
    later = chooser._zone_union(c, 0.1 + HAND_ZONE_WINDOW_S + 0.01)
    assert later == c
