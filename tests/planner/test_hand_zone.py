"""The hidden fingers' zone (planner.grasp_set.hand) and its use by the grasp set's edges."""

from __future__ import annotations

import collections
import dataclasses
import itertools
import math

import numpy as np
import pytest

from planner import Phase
from planner.grasp_set import GraspSetConfig
from planner.grasp_set.chooser import (
    HAND_STILL_M,
    HAND_ZONE_QUANTILE,
    HAND_ZONE_WINDOW_S,
    GraspChooser,
)
from planner.grasp_set.hand import (
    FOREARM_PER_HAND,
    HAND_JOINT_PAST_WRIST,
    HAND_LENGTH_RANGE_M,
    HandZone,
    frame_overlaps,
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
    vs = np.linspace(-0.1 + 0.06, -0.1 + 0.09, 16)  # 2 mm apart, as pixels at 1.3 m
    thumb = np.column_stack([np.full(16, 0.01), vs, np.full(16, 0.02)])
    stray = np.array([[0.0, 0.2, 0.02]])
    z = hidden_finger_zone(o, y0, z0, hand, hl, np.vstack([thumb, stray]), **KW)
    assert z.thumb_seen
    assert z.v_hi == pytest.approx(-0.1 + 0.09 + 0.1 * hl + 0.008)
    assert 0.5 * (z.u_lo + z.u_hi) == pytest.approx(0.01)
    # A few stray returns farther out, not a cluster of five within 1 cm, are no thumb tip.
    strays = np.array([[0.04, -0.1 + 0.092, 0.02], [0.045, -0.1 + 0.092, 0.03]])
    z2 = hidden_finger_zone(o, y0, z0, hand, hl, np.vstack([thumb, strays]), **KW)
    assert z2.v_hi == pytest.approx(z.v_hi)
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


def test_frame_overlaps_in_world_coordinates() -> None:
    o, y0, z0 = _plane()  # u along world y, v along world x
    zone = HandZone(-0.04, 0.04, -0.2, -0.05, True)
    straight = np.array([1.0, 0.0, 0.0])
    # A grasp on the edge at v = 0, straight in: its footprint reaches 4.4 cm in, short of
    # the zone's 5 cm; 6 cm reaches into it.
    assert not frame_overlaps(zone, o, y0, z0, np.zeros(3), straight, 0.011, 0.044)
    assert frame_overlaps(zone, o, y0, z0, np.zeros(3), straight, 0.011, 0.06)
    # Turned 60 degrees, from the side 6 cm out: clear of it at any depth up to 6 cm.
    side = np.array([math.cos(math.radians(60)), math.sin(math.radians(60)), 0.0])
    at = np.array([-0.02, 0.09, 0.0])
    assert not frame_overlaps(zone, o, y0, z0, at, side, 0.011, 0.03)
    assert frame_overlaps(zone, o, y0, z0, at, side, 0.011, 0.09)


def test_scattered_points_are_no_thumb() -> None:
    o, y0, z0 = _plane()
    hand, hl = np.array([-0.1, 0.0, 0.05]), 0.2
    # Eight stray returns 2 cm and more apart: no dense cluster, the tracked hand's zone.
    pts = np.array([[0.03 * (k % 3 - 1), -0.1 + 0.01 + 0.01 * k, 0.02] for k in range(8)])
    z = hidden_finger_zone(o, y0, z0, hand, hl, pts, **KW)
    alone = hidden_finger_zone(o, y0, z0, hand, hl, np.zeros((0, 3)), **KW)
    assert not z.thumb_seen and z == alone


def test_a_thumb_among_thousands_of_palm_points_is_found() -> None:
    o, y0, z0 = _plane()
    hand, hl = np.array([-0.1, 0.0, 0.05]), 0.2
    rng = np.random.default_rng(3)
    # The back of the hand: 3000 points from the palm centre to the knuckles, 3 cm on each
    # side; the thumb, 30 points, 2 mm apart, to 9 cm past the palm centre.
    palm = np.column_stack(
        [rng.uniform(-0.03, 0.03, 3000), rng.uniform(-0.1, -0.1 + 0.05, 3000), np.full(3000, 0.03)]
    )
    vs = np.linspace(-0.1 + 0.03, -0.1 + 0.09, 30)
    thumb = np.column_stack([np.full(30, 0.01), vs, np.full(30, 0.02)])
    z = hidden_finger_zone(o, y0, z0, hand, hl, np.vstack([palm, thumb]), **KW)
    assert z.thumb_seen and z.v_hi == pytest.approx(-0.1 + 0.09 + 0.1 * hl + 0.008)


class _Plane:
    """The plane coordinates of a BoardEdges: origin, y0 (u), z0 (v)."""

    def __init__(self, origin: np.ndarray) -> None:
        self.origin = origin
        self.y0, self.z0 = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])


def test_the_chooser_keeps_the_zone_of_the_last_half_second_in_the_world() -> None:
    chooser = GraspChooser.__new__(GraspChooser)
    chooser._zones = collections.deque()
    # Eleven frames of the same fingers: perception's grasp point (the coordinates' origin)
    # moving along the edge, the tracked hand jittering; one frame's thumb 4 cm too far out.
    v_his = [-0.05, -0.051, -0.049, -0.01, -0.05, -0.048, -0.052, -0.05, -0.049, -0.051, -0.05]
    out = None
    for k, v_hi in enumerate(v_his):
        o = np.array([0.002 * k, 0.0, 0.0])
        jitter = 0.005 * (-1) ** k
        # The zone in the frame's coordinates: world far bound at v_hi (world x).
        z = HandZone(-0.03, 0.03, -0.3, v_hi - o[0], True, jitter, -0.14 - o[0])
        out = chooser._zone_over_frames(z, _Plane(o), 0.04 * k)  # type: ignore[arg-type]
    assert out is not None
    # In the last frame's coordinates (origin at x = 0.02): the HAND_ZONE_QUANTILE of the
    # frames' world far bounds; the outlier does not set it.
    assert out.v_hi + 0.02 == pytest.approx(np.quantile(v_his, HAND_ZONE_QUANTILE))
    assert out.v_hi + 0.02 < -0.045
    # Frames older than the window are gone.
    late = chooser._zone_over_frames(
        HandZone(-0.03, 0.03, -0.3, -0.08, True, 0.0, -0.14),
        _Plane(np.zeros(3)),  # type: ignore[arg-type]
        0.4 + HAND_ZONE_WINDOW_S + 0.01,
    )
    assert late is not None and late.v_hi == pytest.approx(-0.08)


def test_no_zone_while_the_hand_is_still_reaching() -> None:
    chooser = GraspChooser.__new__(GraspChooser)
    chooser._zones = collections.deque()
    out = None
    for k in range(6):  # the hand 2 cm further each frame: a reach
        z = HandZone(-0.03, 0.03, -0.3, -0.05, True, 0.0, -0.14 + 0.02 * k)
        out = chooser._zone_over_frames(z, _Plane(np.zeros(3)), k / 30)  # type: ignore[arg-type]
    assert out is None and HAND_STILL_M < 0.05


def _run_offer(cfg_zone: bool, hand_shift_m: float) -> tuple[set[Phase], str, float]:
    """A still offer of a flat 100 x 80 mm board whose tracked hand lies ``hand_shift_m``
    nearer its far edge than the default person's: (phases seen in 3 s, the last wait cause,
    the chosen member's insertion depth)."""
    from handoff_sim import NOMINAL_Z, make_controller, offer
    from test_grasp_set import board

    from planner import ControllerConfig

    gs = GraspSetConfig(hand_zone=cfg_zone)
    # The hand sphere off: the hand model alone tells where the fingers are.
    c = make_controller(ControllerConfig(offer_settle_s=0.0, grasp_set=gs, use_hand_sphere=False))
    c.reset(c.ready_q)
    grasp, pts, _ = board("rect", 0.0, 0.0)
    res = dataclasses.replace(
        offer(grasp=grasp.position, z=NOMINAL_Z, hand_shift=hand_shift_m * NOMINAL_Z),
        target_points=pts,
        aoi_points=pts,
        hand_sphere=None,
    )
    q = np.r_[c.ready_q, 0.0]
    phases, wait = set(), ""
    for k in range(90):
        cmd = c.step(q, res, k / 30.0)
        q = np.r_[cmd.arm_q_target, 0.0]
        phases.add(cmd.phase)
        wait = cmd.wait or wait
    assert c.grasp_set is not None
    return phases, wait, c.grasp_set.insertion_depth_m


def test_an_offer_whose_hidden_fingers_reach_the_pads_is_not_approached() -> None:
    # The default person: approached at the full insertion depth.
    phases, _, depth = _run_offer(True, 0.0)
    assert Phase.APPROACH in phases and depth == pytest.approx(0.02)
    # The hand 4 cm nearer the far edge (a board held deep): the fingers under the board
    # (0.365 hand lengths past the palm centre, 1.5 cm margin) reach 3.6 cm from the edge, where
    # even the shallowest pinch's closed pads (0 + 1.8 + 0.3 cm) close: it waits, no pinch.
    phases, wait, _ = _run_offer(True, 0.04)
    assert phases == {Phase.WAIT} and wait == "grasp_set_no_pinch"
    # Without the hand model it goes in.
    phases, _, _ = _run_offer(False, 0.04)
    assert Phase.APPROACH in phases


def test_a_board_held_deeper_is_pinched_at_the_deepest_depth_that_clears_the_fingers() -> None:
    # The hand nearer the far edge step by step: the pinch goes in as deep as the closed pads
    # clear the zone (in ZONE_DEPTH_STEP_M steps), never deeper, down to the shallowest.
    from planner.grasp_set.chooser import ZONE_DEPTH_STEP_M

    depths = []
    for shift in (0.0, 0.02, 0.025, 0.03, 0.035):
        phases, _, depth = _run_offer(True, shift)
        assert Phase.APPROACH in phases
        depths.append(depth)
    assert depths[0] == pytest.approx(0.02)
    assert all(b < a for a, b in itertools.pairwise(depths))
    assert all(d >= GraspSetConfig().min_insertion_depth_m for d in depths)
    # Graded: depths between the full and the shallowest, on the steps' grid.
    inner = [d for d in depths if 0.0 < d < 0.02]
    assert len(inner) >= 3
    for d in inner:
        steps = (0.02 - d) / ZONE_DEPTH_STEP_M
        assert steps == pytest.approx(round(steps), abs=1e-6)


def test_the_straight_in_backs_off_once_the_fingers_have_been_in_the_way_a_while() -> None:
    from planner.handoff import FINGERS_PERSIST_S, Cycle, HandoffMachine
    from planner.transitions import TRANSITIONS
    from planner.types import Reason

    m = HandoffMachine.__new__(HandoffMachine)
    eye = np.eye(3)

    def k(t: float) -> Cycle:
        return Cycle(t, np.zeros(3), eye, 0.0, 0.0)

    m.fingers_blocked_since = None
    assert not m.guard_fingers_in_the_way(k(5.0))
    m.fingers_blocked_since = 5.0
    assert not m.guard_fingers_in_the_way(k(5.0 + 0.5 * FINGERS_PERSIST_S))
    assert m.guard_fingers_in_the_way(k(5.0 + FINGERS_PERSIST_S))
    row = next(r for r in TRANSITIONS if r.guard == "fingers_in_the_way")
    assert row.phase is Phase.GRASP and row.next is Phase.BACK_OFF
    assert row.reason is Reason.FINGERS_IN_THE_WAY and row.action == "switch_grasp"
