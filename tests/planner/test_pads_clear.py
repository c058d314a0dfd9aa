"""Nothing but the board between a member's pads (issue 16): the person's fingers lying on
the board near its far edge make the members there no pinch."""

from __future__ import annotations

import math

import numpy as np
from test_grasp_set import DEPTH, PAD_W, board

from planner.grasp_set import (
    OBSTACLE_MIN_HEIGHT_M,
    OBSTACLE_MIN_POINTS,
    BoardEdges,
    GraspMember,
)

NOMINAL = GraspMember(0.0, 0.0, 1)


def _finger(edges: BoardEdges, member: GraspMember, height: float, inward: float) -> np.ndarray:
    """A finger's points: a 2 x 1 cm patch ``height`` off the board plane, centred
    ``inward`` from the member's pinch point along its approach, across its pads."""
    frame = edges.frame(member)
    assert frame is not None
    x, y, z = (frame.rotation[:, i] for i in range(3))
    g = np.linspace(-0.005, 0.005, 5)
    a, b = (m.ravel() for m in np.meshgrid(g, 2 * g))
    return frame.position + height * x - (inward + a)[:, None] * z + b[:, None] * y


def _edges(obstacles: np.ndarray | None) -> BoardEdges:
    grasp, pts, _ = board("rect", 0.0, 0.0)
    return BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH, obstacles=obstacles)


def test_a_finger_between_the_pads_makes_the_member_no_pinch() -> None:
    plain = _edges(None)
    assert plain.frame(NOMINAL) is not None
    finger = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)
    assert _edges(finger).frame(NOMINAL) is None


def test_board_noise_a_far_finger_or_a_stray_return_leave_it_a_pinch() -> None:
    plain = _edges(None)
    near_plane = _finger(plain, NOMINAL, 0.5 * OBSTACLE_MIN_HEIGHT_M, 0.5 * DEPTH)
    assert _edges(near_plane).frame(NOMINAL) is not None  # the board's own depth noise
    far_inside = _finger(plain, NOMINAL, 0.018, DEPTH + 0.03)  # beyond the pads' depth
    assert _edges(far_inside).frame(NOMINAL) is not None
    above = _finger(plain, NOMINAL, 0.06, 0.5 * DEPTH)  # beyond the open fingers
    assert _edges(above).frame(NOMINAL) is not None
    few = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)[: OBSTACLE_MIN_POINTS - 1]
    assert _edges(few).frame(NOMINAL) is not None


def test_a_member_along_the_edge_clear_of_the_finger_stays_a_pinch() -> None:
    """The finger under the nominal member's pads; a member at the edge's end, or turned,
    pinches clear of it."""
    plain = _edges(None)
    finger = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)
    edges = _edges(finger)
    side = GraspMember(0.0, 1.0, 1)
    turned = GraspMember(math.radians(30.0), 0.0, 1)
    assert edges.frame(NOMINAL) is None
    assert edges.frame(side) is not None or edges.frame(turned) is not None
