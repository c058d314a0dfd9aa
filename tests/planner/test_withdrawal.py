"""Withdrawal is told from evidence occlusion cannot fake, and a latched target follows the hand.

Issue 15: when the gripper enters the camera's view of the board it hides the board's far edge,
where perception finds the grasp point, so the perceived grasp point jumps toward the person's
hand. That jump is no withdrawal. A withdrawal moves the tracked hand and the board's person-side
edge away from the robot together; a drifting hand moves the board, and the latched target
follows it on the board's plane.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception import Capsule, GraspFrame, PerceptionResult, Plane, Skeleton, Sphere, Status
from planner import ControllerConfig, Phase
from planner.grasp_pose import GripperAxes
from planner.handoff import BOARD_TURNED_S, HAND_WITHDRAW_FACTOR, Cycle, HandoffMachine
from tests.planner.handoff_sim import ELBOW_TO_HAND_M, NOMINAL_GRASP, grasp_rotation

Z = np.array([-1.0, 0.0, 0.0])  # grasp z: from the board toward the robot (world -x)
BOARD_LENGTH_M = 0.10
BOARD_WIDTH_M = 0.08
# The tracked palm centre to the far edge of the default 100 mm board: the pinch 54 mm past the
# palm centre (models/jarvis_human), the board's near edge 15 mm back from it (grip_overlap_m).
# The grasp set's hand model puts the hidden fingers 0.365 hand lengths past the palm centre.
HAND_TO_EDGE_M = 0.139
FAR = HAND_WITHDRAW_FACTOR * ControllerConfig().withdraw_distance_m


def board(
    shift: np.ndarray | None = None,
    hand_shift: np.ndarray | None = None,
    hidden_far_m: float = 0.0,
    seen: bool = True,
) -> PerceptionResult:
    """A level board whose far (robot-side) edge is at NOMINAL_GRASP + ``shift``, held by a hand
    at ``hand_shift`` from where it holds it; ``hidden_far_m`` of its robot-side part is hidden
    (by the gripper): its points are gone and the grasp point is found on what is left."""
    shift = np.zeros(3) if shift is None else np.asarray(shift, float)
    hand_shift = shift if hand_shift is None else np.asarray(hand_shift, float)
    far = NOMINAL_GRASP + shift
    rot = grasp_rotation(Z)
    # The points of a 4 mm grid on the board (anchored at its edges: hiding part of it does
    # not move the rest), less the hidden part.
    along = np.arange(0.0, BOARD_LENGTH_M + 1e-9, 0.004)
    along = along[along >= hidden_far_m - 1e-9]
    across = np.arange(-BOARD_WIDTH_M / 2, BOARD_WIDTH_M / 2 + 1e-9, 0.004)
    ga, gc = (v.ravel() for v in np.meshgrid(along, across))
    pts = far[None, :] - ga[:, None] * Z[None, :] + gc[:, None] * np.array([0.0, 1.0, 0.0])
    hand = NOMINAL_GRASP - HAND_TO_EDGE_M * Z + hand_shift
    elbow = hand - ELBOW_TO_HAND_M * Z
    grasp = far - hidden_far_m * Z  # the nearest visible point to the query: on the hole's edge
    return PerceptionResult(
        status=Status.OK if seen else Status.NOT_A_BOARD,
        forearm=Capsule(elbow, hand, 0.05),
        hand_sphere=Sphere(hand + 0.02 * Z, 0.06),
        plane=Plane(np.array([0.0, 0.0, 1.0]), -float(far[2]), len(pts)) if seen else None,
        target_points=pts if seen else np.zeros((0, 3)),
        grasp=GraspFrame(grasp, rot) if seen else None,
        skeleton=Skeleton(elbow, hand, 0.0),
    )


def cycle(t: float, tcp: np.ndarray, rot: np.ndarray | None = None) -> Cycle:
    return Cycle(t, np.asarray(tcp, float), np.eye(3) if rot is None else rot, 0.0, 0.0)


def latched_machine(jitter_m: float = 0.0, seed: int = 0) -> tuple[HandoffMachine, float]:
    """A machine that has followed a still board to its pre-grasp and latched it (GRASP);
    the tracked hand jitters by ``jitter_m`` (per axis, normal)."""
    cfg = ControllerConfig()
    m = HandoffMachine(cfg, GripperAxes(0, 2, 1.0), np.eye(3))
    rng = np.random.default_rng(seed)

    def seen() -> PerceptionResult:
        return board(hand_shift=rng.normal(0.0, jitter_m, 3)) if jitter_m else board()

    t = 0.0
    for _ in range(20):
        m.perceive(seen(), t)
        t += cfg.dt_s
    m.phase, m.phase_t = Phase.APPROACH, t
    pregrasp = NOMINAL_GRASP + cfg.standoff_m * Z
    m.perceive(seen(), t)
    m.step(cycle(t, pregrasp))  # at the standoff: latched (the goal's rotation is set)
    t += cfg.dt_s
    m.perceive(seen(), t)
    m.step(cycle(t, pregrasp, m.goal_r))  # at the pre-grasp pose: GRASP (at_pregrasp)
    assert m.target.latched and m.phase is Phase.GRASP
    return m, t


def run(m: HandoffMachine, t: float, result: PerceptionResult, n: int = 30) -> float:
    tcp = NOMINAL_GRASP + 0.05 * Z
    for _ in range(n):
        t += m.config.dt_s
        m.perceive(result, t)
        if m.phase is not Phase.GRASP:
            break
        m.step(cycle(t, tcp, m.goal_r))
    return t


@pytest.mark.parametrize("hidden_m", [0.03, 0.06, 0.09])
def test_a_grasp_point_that_jumped_under_occlusion_is_not_a_withdrawal(hidden_m: float) -> None:
    m, t = latched_machine()
    latched = m.target.position.copy()
    run(m, t, board(hidden_far_m=hidden_m))
    assert m.phase is Phase.GRASP  # no BACK_OFF (withdrawn)
    # The target stayed on the board (the hand did not move); the jump was not followed.
    assert np.linalg.norm(m.target.position - latched) < 0.002


def test_the_hand_and_the_board_pulled_back_together_is_a_withdrawal() -> None:
    m, t = latched_machine()
    run(m, t, board(shift=-(FAR + 0.03) * Z))
    assert m.phase is Phase.BACK_OFF and m.reason == "withdrawn"


def test_the_hand_pulled_back_with_the_board_staying_is_not_a_withdrawal() -> None:
    # e.g. a tracking glitch of the hand: the board, seen, did not move.
    m, t = latched_machine()
    run(m, t, board(hand_shift=-(FAR + 0.03) * Z))
    assert m.phase is Phase.GRASP


def test_a_hidden_board_needs_the_hand_alone_to_go_far() -> None:
    m, t = latched_machine()
    run(m, t, board(shift=-(FAR - 0.02) * Z, seen=False))
    assert m.phase is Phase.GRASP
    m, t = latched_machine()
    run(m, t, board(shift=-(FAR + 0.02) * Z, seen=False))
    assert m.phase is Phase.BACK_OFF and m.reason == "withdrawn"


def test_a_drift_smaller_than_the_withdrawal_distance_is_followed_to_the_grasp() -> None:
    m, t = latched_machine()
    latched = m.target.position.copy()
    drift = np.array([0.03, 0.04, 0.015])  # away, sideways and up: a sway, not a withdrawal
    # A drift is slow (the drift scenarios sway at <= 5 cm/s): reached over 1.2 s, then held.
    ramp = 36
    for i in range(1, ramp + 1):
        t = run(m, t, board(shift=drift * i / ramp, hidden_far_m=0.05), n=1)
    run(m, t, board(shift=drift, hidden_far_m=0.05), n=60)
    assert m.phase is Phase.GRASP
    np.testing.assert_allclose(m.target.position, latched + drift, atol=0.002)
    # ... and the grasp goal moved with it.
    np.testing.assert_allclose(m.grasp_pose[:3, 3], m.target.position - 0.02 * Z, atol=1e-6)


def test_the_followed_target_stays_on_the_perceived_plane() -> None:
    # The tracked hand reads 8 mm high (tracker error); the board's plane did not move.
    m, t = latched_machine()
    run(m, t, board(hand_shift=np.array([0.0, 0.0, 0.008])), n=60)
    assert abs(m.target.position[2] - NOMINAL_GRASP[2]) < 1e-6


@pytest.mark.parametrize(
    ("normal", "offset_m"),
    [
        # another surface 11 cm off the board and turned 80 degrees, as in steep seed 7026
        (np.array([np.sin(np.radians(80.0)), 0.0, np.cos(np.radians(80.0))]), 0.11),
        # a plane through the target but turned 30 degrees from the board
        (np.array([np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))]), 0.0),
    ],
)
def test_a_plane_that_cannot_be_the_latched_board_does_not_move_the_target(
    normal: np.ndarray, offset_m: float
) -> None:
    """Near the gripper the segmentation can return another surface; the latched target
    follows the hand and ignores it (projected onto it, it was dragged along the board), and
    a plane that stays turned out of the grasp's for ``BOARD_TURNED_S`` (the board turned in
    the hand, or only that surface is seen) backs the straight-in off (``board_turned``)."""
    m, t = latched_machine()
    latched = m.target.position.copy()
    other = board()
    p = latched + offset_m * np.array([0.0, 0.0, 1.0])
    other = dataclasses.replace(other, plane=Plane(normal, -float(normal @ p), 100))
    short = round(BOARD_TURNED_S / m.config.dt_s) - 2
    t = run(m, t, other, n=short)
    assert m.phase is Phase.GRASP
    assert np.linalg.norm(m.target.position - latched) < 1e-6
    t = run(m, t, board(), n=1)  # one frame of the board: the count starts again
    t = run(m, t, other, n=short)
    assert m.phase is Phase.GRASP
    run(m, t, other, n=short)
    assert m.phase is Phase.BACK_OFF and m.reason == "board_turned"
    # A plane that can be the board, even centimetres off the target, still holds it.
    m, t = latched_machine()
    near = dataclasses.replace(
        board(), plane=Plane(np.array([0.0, 0.0, 1.0]), -float(latched[2] + 0.04), 100)
    )
    run(m, t, near, n=100)
    assert m.phase is Phase.GRASP
    assert abs(m.target.position[2] - (latched[2] + 0.04)) < 1e-4


def test_the_latch_takes_the_jittering_hand_at_its_mean() -> None:
    # A tracker jittering 1.5 cm (pinch's): the latch takes the hand at its mean over the
    # last HAND_MEAN_S, not its last point, whose error every later target used to carry
    # unfiltered (the pads closed 18 mm deeper than chosen in pinch seed 79, on a finger).
    from planner.handoff import HAND_MEAN_S

    true_hand = NOMINAL_GRASP - HAND_TO_EDGE_M * Z
    errs, last_errs = [], []
    for seed in range(20):
        m, _ = latched_machine(jitter_m=0.015, seed=seed)
        track = m.seen.hand_track
        assert track[-1][0] - track[0][0] <= HAND_MEAN_S
        assert len(track) >= 6
        errs.append(float(np.linalg.norm(m.latch.hand - true_hand)))
        last_errs.append(float(np.linalg.norm(track[-1][1] - true_hand)))
    assert np.mean(errs) < 0.5 * np.mean(last_errs)
    assert max(errs) < 0.025


def test_the_target_follows_the_board_while_the_pads_close() -> None:
    # A swaying hand moves the board on while the pads close (0.3-0.4 s): CLOSE's grasp pose
    # goes with it (it used to stand where it was on entry).
    m, t = latched_machine()
    m.phase, m.phase_t = Phase.CLOSE, t
    goal = m.goal_p.copy()
    sway = np.array([0.01, 0.005, 0.0])
    for i in range(1, 41):  # over 0.4 s, then held (the filters' lag)
        t += m.config.dt_s
        m.perceive(board(shift=sway * min(i, 12) / 12), t)
        m.step(Cycle(t, m.goal_p.copy(), m.goal_r, 0.3, 1.0))  # the driver still closing
        assert m.phase is Phase.CLOSE
    np.testing.assert_allclose(m.goal_p - goal, sway, atol=0.004)
