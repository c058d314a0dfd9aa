"""The grasp set: every member is a valid pinch of the board's edge, flipped members are the
same grasp with the fingers swapped, and the chooser neither flaps nor grasps from the
person's side."""

from __future__ import annotations

import dataclasses
import itertools
import math

import mujoco
import numpy as np
import pytest
from handoff_sim import NOMINAL_GRASP, NOMINAL_Z, grasp_rotation, make_controller, offer

from perception import GraspFrame, PerceptionResult, Sphere
from planner import ControllerConfig, PlannerError
from planner.grasp_pose import GripperAxes, grasp_tcp_pose
from planner.grasp_set import (
    BoardEdges,
    GraspChooser,
    GraspMember,
    GraspSetConfig,
    MemberScore,
    members_of,
)
from planner.handoff import Cycle, HandoffMachine
from planner.rotations import angle_between
from planner.types import Phase, Reason

AXES = GripperAxes(closing=1, approach=2, approach_sign=1.0)  # the 2F-85's pinch site
CFG = ControllerConfig()
PAD_W = CFG.grasp_set.pad_half_width_m
DEPTH = CFG.insertion_depth_m
SPACING_M = 0.003
SHALLOW = CFG.grasp_set.min_insertion_depth_m  # the shallow pinch beside the hand


def _inside(shape: str, a: np.ndarray, b: np.ndarray, half_l: float, half_w: float) -> np.ndarray:
    """Board membership of in-plane coordinates (a toward the robot, b across) [m]."""
    if shape == "rect":
        return (np.abs(a) <= half_l) & (np.abs(b) <= half_w)
    if shape == "round":
        return a**2 + b**2 <= half_l**2
    # L: the rectangle less its quarter at (+a, +b).
    return (np.abs(a) <= half_l) & (np.abs(b) <= half_w) & ~((a > 0.0) & (b > 0.0))


def board(shape: str, tilt_deg: float, yaw_deg: float, half_l: float = 0.05, half_w: float = 0.04):
    """Points of a board whose far edge faces the robot, in a plane tilted ``tilt_deg`` about
    the approach axis and turned ``yaw_deg`` in its plane (the edge oblique to the forearm);
    returns (perceived grasp frame, points (M, 3), in-plane membership test of world points)."""
    rot = grasp_rotation(NOMINAL_Z, tilt_deg)
    x, y, z = rot[:, 0], rot[:, 1], rot[:, 2]
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    ba, bb = c * z + s * y, -s * z + c * y  # the board's own in-plane axes
    centre = NOMINAL_GRASP - half_l * z
    g = np.arange(-0.09, 0.09, SPACING_M)
    aa, bbb = (m.ravel() for m in np.meshgrid(g, g))
    keep = _inside(shape, aa, bbb, half_l, half_w)
    rng = np.random.default_rng(0)
    pts = centre + aa[keep, None] * ba + bbb[keep, None] * bb
    pts += rng.normal(0.0, 0.0005, (len(pts), 1)) * x  # depth noise along the normal

    def on_board(p: np.ndarray) -> np.ndarray:
        rel = np.atleast_2d(p) - centre
        return _inside(
            shape, rel @ ba, rel @ bb, half_l + 0.5 * SPACING_M, half_w + 0.5 * SPACING_M
        )

    far = float(np.max((pts - centre) @ z))
    grasp = GraspFrame(centre + far * z, rot)
    return grasp, pts, on_board


CASES = [
    (shape, tilt, yaw)
    for shape in ("rect", "round", "L")
    for tilt in (-45.0, 0.0, 30.0)
    for yaw in (0.0, 20.0)
]


@pytest.mark.parametrize("shape, tilt, yaw", CASES)
def test_every_member_is_a_valid_pinch_of_the_edge(shape: str, tilt: float, yaw: float) -> None:
    grasp, pts, on_board = board(shape, tilt, yaw)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    normal, z0 = grasp.rotation[:, 0], grasp.rotation[:, 2]
    members = members_of(CFG)
    assert len(members) == CFG.grasp_set.angles * CFG.grasp_set.offsets * 2
    valid = 0
    for m in members:
        f = edges.frame(m)
        if f is None:
            continue
        valid += 1
        r = f.rotation
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
        assert np.linalg.det(r) == pytest.approx(1.0)
        # Fingers close along the board normal: the pads straddle the board.
        assert abs(x @ normal) == pytest.approx(1.0)
        tcp = f.position - DEPTH * z
        half_open = 0.0425
        assert ((tcp + half_open * x - f.position) @ normal) * (
            (tcp - half_open * x - f.position) @ normal
        ) < 0.0
        # The approach lies in the board plane, turned at most the set's angle from the
        # perceived one, so it never comes from the person's side.
        assert abs(z @ normal) < 1e-9
        assert z @ z0 >= math.cos(math.radians(CFG.grasp_set.max_angle_deg)) - 1e-9
        # The grasp point is on the board's edge: on the board, with no board beyond it.
        assert on_board(f.position - 0.004 * z)[0]
        assert not on_board(f.position + 0.008 * z)[0]
        # Both pads, across their whole width, lie on the board at the insertion depth.
        for s in np.linspace(-PAD_W, PAD_W, 5):
            assert on_board(tcp + s * y + 0.002 * z)[0], (m, s)
    assert valid >= 4, f"only {valid} valid members"


@pytest.mark.parametrize("shape, tilt, yaw", CASES[::4])
def test_flipped_members_are_the_same_grasp_with_fingers_swapped(
    shape: str, tilt: float, yaw: float
) -> None:
    grasp, pts, _ = board(shape, tilt, yaw)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    pairs = 0
    for m in members_of(CFG):
        if m.flip != 1:
            continue
        a, b = edges.frame(m), edges.frame(GraspMember(m.angle_rad, m.offset, -1))
        assert (a is None) == (b is None)
        if a is None or b is None:
            continue
        pairs += 1
        np.testing.assert_allclose(a.position, b.position, atol=1e-12)
        np.testing.assert_allclose(a.rotation[:, 2], b.rotation[:, 2], atol=1e-12)
        np.testing.assert_allclose(a.rotation[:, 0], -b.rotation[:, 0], atol=1e-12)
        pa = grasp_tcp_pose(a.position, a.rotation, DEPTH, AXES)
        pb = grasp_tcp_pose(b.position, b.rotation, DEPTH, AXES)
        np.testing.assert_allclose(pa[:3, 3], pb[:3, 3], atol=1e-12)
        # 180° about the approach axis: the pads (± closing axis) swap places.
        assert angle_between(pa[:3, :3], pb[:3, :3]) == pytest.approx(math.pi, abs=1e-6)
        np.testing.assert_allclose(pa[:3, AXES.approach], pb[:3, AXES.approach], atol=1e-12)
        left_a = pa[:3, 3] + 0.02 * pa[:3, AXES.closing]
        right_b = pb[:3, 3] - 0.02 * pb[:3, AXES.closing]
        np.testing.assert_allclose(left_a, right_b, atol=1e-12)
    assert pairs >= 2


def test_edge_narrower_than_the_pads_is_no_pinch() -> None:
    grasp, pts, _ = board("rect", 0.0, 0.0, half_l=0.05, half_w=0.008)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    assert edges.frame(GraspMember(0.0, 0.0, 1)) is None


def test_the_member_does_not_follow_perceptions_jumps_along_the_edge() -> None:
    grasp, pts, _ = board("rect", 30.0, 0.0)
    y = grasp.rotation[:, 1]
    a = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    moved = GraspFrame(grasp.position + 0.035 * y, grasp.rotation)  # another edge point
    b = BoardEdges(moved, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    m = GraspMember(0.0, 0.0, 1)
    fa, fb = a.frame(m), b.frame(m)
    assert fa is not None and fb is not None
    np.testing.assert_allclose(fa.position, fb.position, atol=1e-9)


def test_config_checks() -> None:
    with pytest.raises(PlannerError, match=r"^max_angle_deg"):
        GraspSetConfig(max_angle_deg=75.0)
    with pytest.raises(PlannerError, match=r"^angles"):
        GraspSetConfig(angles=2.5)  # type: ignore[arg-type]
    with pytest.raises(PlannerError, match=r"^flip must be a bool"):
        GraspSetConfig(flip=1)  # type: ignore[arg-type]
    with pytest.raises(PlannerError, match=r"^grasp_set must be a GraspSetConfig"):
        ControllerConfig(grasp_set=True)  # type: ignore[arg-type]
    single = ControllerConfig(grasp_set=GraspSetConfig(angles=1, offsets=1, flip=False))
    assert members_of(single) == (GraspMember(0.0, 0.0, 1),)


def _with_board(result: PerceptionResult, pts: np.ndarray) -> PerceptionResult:
    return dataclasses.replace(result, target_points=pts)


@pytest.fixture(scope="module")
def controller():
    return make_controller()


def test_choice_is_stable_and_clear_of_the_person(controller) -> None:
    """Over a second of noisy frames of the same offer the chosen member never changes, and
    every scored member that is in keeps the approach clear of the perceived person."""
    grasp, pts, _ = board("rect", 30.0, 0.0)
    base = offer(grasp=grasp.position, z=NOMINAL_Z, tilt_deg=30.0)
    controller.reset(controller.ready_q)
    rng = np.random.default_rng(1)
    chosen = []
    q = np.r_[controller.ready_q, 0.0]
    for k in range(30):
        noisy = pts + rng.normal(0.0, 0.001, pts.shape)
        controller.step(q, _with_board(base, noisy), k / 30.0)
        chosen.append(controller.grasp_set.member)
    assert chosen[-1] is not None
    assert len(set(chosen[5:])) == 1, set(chosen)
    scores = controller.grasp_set.scores
    assert scores and math.isfinite(scores[0].cost)
    for s in scores:
        if not s.excluded:
            assert s.clearance_m >= CFG.grasp_set.person_margin_m
            assert s.residual_m <= CFG.grasp_set.reach_tolerance_m


class _TwoOthers:
    """Grasp alternatives with two other members to offer."""

    def __init__(self) -> None:
        self.left, self.switched_at = 2, []

    def has_alternative(self) -> bool:
        return self.left > 0

    def keeps_flip(self) -> bool:
        return True

    def insertion_depth_m(self) -> float:
        return ControllerConfig().insertion_depth_m

    def repositioning(self) -> bool:
        return False

    def switch(self, k):
        self.left -= 1
        self.switched_at.append(k.t)
        rot = grasp_rotation(NOMINAL_Z)
        return GraspFrame(NOMINAL_GRASP + 0.01 * (2 - self.left) * rot[:, 1], rot)


def test_a_stalled_approach_switches_members_before_it_is_unreachable() -> None:
    cfg = ControllerConfig(offer_settle_s=0.0)
    m = HandoffMachine(cfg, AXES, np.eye(3))
    alts = _TwoOthers()
    m.alternatives = alts
    tcp = np.array(cfg.ready_position_m)  # the arm never moves: every goal stalls
    reasons = []
    for i in range(int(8.0 * 30)):
        t = i / 30.0
        m.perceive(offer(), t)
        m.step(Cycle(t, tcp, np.eye(3), 0.0, 0.0))
        if not reasons or reasons[-1] != (m.phase, m.reason):
            reasons.append((m.phase, m.reason))
        if m.phase is Phase.BACK_OFF:
            break
    assert [r for _, r in reasons] == [Reason.OFFER, Reason.OTHER_GRASP, Reason.UNREACHABLE]
    assert len(alts.switched_at) == 2
    # Each member gets the full stall timeout before the next is tried.
    assert alts.switched_at[1] - alts.switched_at[0] >= cfg.unreachable_timeout_s


def _jumping_offers(n: int) -> list[PerceptionResult]:
    """A still, tilted board whose perceived grasp point jumps between the two ends of the far
    edge from frame to frame (as perception's nearest-point grasp does on a tilted edge)."""
    grasp, pts, _ = board("rect", 30.0, 0.0)
    y = grasp.rotation[:, 1]
    out = []
    for k in range(n):
        g = grasp.position + (0.03 if k % 2 else -0.03) * y
        base = offer(grasp=g, z=NOMINAL_Z, tilt_deg=30.0)
        out.append(dataclasses.replace(base, target_points=pts))
    return out


@pytest.mark.parametrize("grasp_set", [True, False])
def test_an_offer_whose_grasp_point_jumps_along_the_edge_is_taken_up(grasp_set: bool) -> None:
    """The WAIT bug: the settle test saw a still board as moving because perception's grasp
    point jumps along the edge; the grasp set's member sits on the board, not on that point."""
    c = make_controller(ControllerConfig(grasp_set=GraspSetConfig(enabled=grasp_set)))
    c.reset(c.ready_q)
    q = np.r_[c.ready_q, 0.0]
    phases = set()
    for k, res in enumerate(_jumping_offers(60)):
        cmd = c.step(q, res, k / 30.0)
        q = np.r_[cmd.arm_q_target, 0.0]
        phases.add(cmd.phase)
    assert (Phase.APPROACH in phases) is grasp_set


class _StubSearch:
    """A GraspSetSearch stand-in: members turned less than ``clear_deg`` are blocked."""

    def __init__(self, clear_deg: float) -> None:
        self.axes = GripperAxes(closing=1, approach=2, approach_sign=1.0)
        self.clear_rad = math.radians(clear_deg)
        self.scored: list[GraspMember] = []
        self.hand = None

    def score(self, member, frame, q_now, source, depth_cap=None) -> MemberScore:
        self.scored.append(member)
        blocked = abs(member.angle_rad) < self.clear_rad - 1e-9
        cost = 10.0 if blocked else abs(member.angle_rad)
        return MemberScore(
            member, frame, cost, 0.0, 1.0, 0.1, 0.1, 0.0, np.zeros(6), "blocked" * blocked
        )


@pytest.mark.parametrize("clear_deg, n_scored", [(0.0, 8), (30.0, None), (90.0, 24)])
def test_search_goes_past_its_limit_only_while_every_member_is_out(
    clear_deg: float, n_scored: int | None
) -> None:
    """With members in among the first ``grasp_set.max_evaluations`` the search stops there;
    with all of them out it goes on (up to ``grasp_set.max_evaluations_blocked``) and takes
    the first member that is in (the ±30° pinches when the nearer ones are blocked)."""
    cfg = ControllerConfig(grasp_set=GraspSetConfig(max_evaluations=8, max_evaluations_blocked=24))
    grasp, pts, _ = board("rect", 30.0, 0.0)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    stub = _StubSearch(clear_deg)
    chooser = GraspChooser(cfg, stub)  # type: ignore[arg-type]
    chooser._search(edges, np.zeros(6), None, 0.0)  # type: ignore[arg-type]
    if n_scored is not None:
        assert len(stub.scored) == n_scored
    if clear_deg <= 30.0:
        assert chooser.member is not None
        assert abs(chooser.member.angle_rad) >= math.radians(clear_deg) - 1e-9
        assert not chooser.all_out
    else:
        assert chooser.all_out
    if clear_deg == 30.0:
        assert 8 < len(stub.scored) <= 24
        assert not stub.scored[-1].angle_rad == 0.0
    off = ControllerConfig(grasp_set=GraspSetConfig(max_evaluations=8, max_evaluations_blocked=0))
    stub = _StubSearch(90.0)
    GraspChooser(off, stub)._search(edges, np.zeros(6), None, 0.0)  # type: ignore[arg-type]
    assert len(stub.scored) == 8


def test_a_member_pinching_inside_the_perceived_hand_is_out(controller) -> None:
    """A grasp point inside perception's hand sphere (a "board" that may be the person's
    fingers) is out, whatever the IK says."""
    grasp, pts, _ = board("rect", 30.0, 0.0)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    member = GraspMember(0.0, 0.0, 1)
    frame = edges.frame(member)
    assert frame is not None
    search = controller.grasp_set.search
    controller.reset(controller.ready_q)
    try:
        search.hand = Sphere(center=frame.position + np.array([0.0, 0.0, 0.05]), radius_m=0.06)
        s = search.score(member, frame, controller.ready_q, controller._data)
        assert s.excluded == "in_hand" and s.cost == math.inf
        search.hand = Sphere(center=frame.position + np.array([0.0, 0.0, 0.5]), radius_m=0.06)
        s = search.score(member, frame, controller.ready_q, controller._data)
        assert s.excluded != "in_hand"
    finally:
        search.hand = None


def _score_with_hand(c, member: GraspMember, frame: GraspFrame, center: np.ndarray) -> MemberScore:
    c.reset(c.ready_q)
    c.obstacles.set_hand(c._data, center, 0.03)
    try:
        return c.grasp_set.search.score(member, frame, c.ready_q, c._data)
    finally:
        c.obstacles.park_hand(c._data)


def test_a_member_blocked_by_the_hand_at_full_depth_pinches_shallower(controller) -> None:
    """With the hand so near the edge that the open fingers at ``insertion_depth_m`` come
    within the contact limit of it, the same pinch halfway to ``grasp_set.min_insertion_depth_m``
    past the edge, or only that far, is in (and clears the hand); without the fallback it is blocked; a hand
    farther away gets the full depth."""
    assert SHALLOW < DEPTH  # on by default
    full_only = make_controller(
        ControllerConfig(offer_settle_s=0.0, grasp_set=GraspSetConfig(min_insertion_depth_m=DEPTH))
    )
    shallow = SHALLOW
    limit = CFG.contact_min_distance_m + 0.005
    grasp, pts, _ = board("rect", 30.0, 0.0)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    member = GraspMember(0.0, 0.0, 1)
    frame = edges.frame(member)
    assert frame is not None
    inward = -frame.rotation[:, 2]  # from the edge toward the person's hand
    fallbacks = 0
    # The hand sphere (3 cm) centre this far in from the edge and off the board's plane (a
    # hand the closed pads would reach is out: the next test), beside an open finger.
    for gap_mm, above_mm in itertools.product(range(30, 72, 2), (-40, -30, 30, 40)):
        center = frame.position + 1e-3 * (gap_mm * inward + above_mm * frame.rotation[:, 0])
        s = _score_with_hand(controller, member, frame, center)
        ref = _score_with_hand(full_only, member, frame, center)
        assert ref.insertion_depth_m == DEPTH
        if ref.excluded != "blocked":
            assert s.insertion_depth_m == DEPTH and s.excluded == ref.excluded
            continue
        if s.excluded:
            assert s.excluded == "blocked" and s.insertion_depth_m == DEPTH
            continue
        fallbacks += 1
        # Halfway to the shallowest pinch, else the shallowest: the deeper that clears.
        assert s.insertion_depth_m in (0.5 * (DEPTH + shallow), shallow)
        assert s.grasp_clearance_m >= limit > ref.grasp_clearance_m
        assert s.residual_m <= CFG.grasp_set.reach_tolerance_m
        # Its TCP is where the shallower pinch puts it.
        pose = grasp_tcp_pose(frame.position, frame.rotation, s.insertion_depth_m, AXES)
        d = full_only.grasp_set.search.data
        d.qpos[full_only.grasp_set.search.arm_qpos] = s.q
        mujoco.mj_kinematics(full_only.grasp_set.search.model, d)
        site = full_only.grasp_set.search.site_id
        assert np.linalg.norm(d.site_xpos[site] - pose[:3, 3]) < 2e-3
    assert fallbacks >= 2  # hands at a few distances are cleared only by the shallow pinch


def test_a_shallow_pinch_whose_closing_pads_reach_the_hand_is_out(controller) -> None:
    """Beside the hand the person's fingers lie under the board, where the camera does not
    see them but the closing pads go: a shallow pinch is in only if the gripper, closed there,
    keeps ``contact_min_distance_m`` from the perceived hand (the open fingers straddle the
    board ~4 cm off it and clear a hand the closed pads reach)."""
    search = controller.grasp_set.search
    assert search.closed_gripper is not None
    grasp, pts, _ = board("rect", 30.0, 0.0)
    edges = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    member = GraspMember(0.0, 0.0, 1)
    frame = edges.frame(member)
    assert frame is not None
    inward, normal = -frame.rotation[:, 2], frame.rotation[:, 0]
    caught = 0
    for gap_mm in range(30, 70, 2):
        for below_mm in (0, 10, 20):  # the hand's centre this far under the board's plane
            center = frame.position + 1e-3 * (gap_mm * inward - below_mm * normal)
            s = _score_with_hand(controller, member, frame, center)
            closed_gripper = search.closed_gripper
            search.closed_gripper = None  # the open fingers' clearance alone
            try:
                open_only = _score_with_hand(controller, member, frame, center)
            finally:
                search.closed_gripper = closed_gripper
            if s.insertion_depth_m == SHALLOW and not s.excluded:
                controller.obstacles.set_hand(controller._data, center, 0.03)
                try:
                    closed = search._closed_clearance(s.q)
                finally:
                    controller.obstacles.park_hand(controller._data)
                assert closed >= CFG.contact_min_distance_m
            if open_only.insertion_depth_m == SHALLOW and s.insertion_depth_m != SHALLOW:
                assert s.excluded == "blocked"
                caught += 1
    assert caught >= 1  # some hands only the closed pads reach


class _ShallowMember(_TwoOthers):
    """Grasp alternatives whose chosen member pinches ``depth`` past the edge."""

    def __init__(self, depth: float) -> None:
        super().__init__()
        self.depth = depth

    def insertion_depth_m(self) -> float:
        return self.depth


def test_the_grasp_goes_only_as_deep_as_the_chosen_member() -> None:
    """The straight-in ends ``insertion_depth_m`` of the chosen member past the edge (the
    shallower pinch of a member blocked at full depth), not the config's."""
    cfg = ControllerConfig(offer_settle_s=0.0)
    depth = SHALLOW
    m = HandoffMachine(cfg, AXES, np.eye(3))
    m.alternatives = _ShallowMember(depth)
    tcp, rot = np.array(cfg.ready_position_m), np.eye(3)
    for i in range(int(8.0 * 30)):
        t = i / 30.0
        m.perceive(offer(), t)
        m.step(Cycle(t, tcp, rot, 0.0, 0.0))
        tcp, rot = m.goal_p.copy(), m.goal_r.copy()  # the arm follows its goal exactly
        if m.phase is Phase.GRASP:
            break
    assert m.phase is Phase.GRASP
    target = m.target
    assert target.position is not None and target.rotation is not None
    expected = target.position - depth * target.rotation[:, 2]
    assert np.allclose(m.goal_p, expected, atol=1e-9)
    assert not np.allclose(
        m.goal_p, target.position - cfg.insertion_depth_m * target.rotation[:, 2]
    )


def test_a_depth_cap_is_how_deep_the_member_goes(controller) -> None:
    """A member capped shallower (fingers where the full-depth pads close) is scored, and
    reached, only that far past the edge."""
    grasp, pts, _ = board("rect", 30.0, 0.0)
    member = GraspMember(0.0, 0.0, 1)
    frame = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH).frame(member)
    assert frame is not None
    cap = SHALLOW
    c = controller
    c.reset(c.ready_q)
    search = c.grasp_set.search
    s = search.score(member, frame, c.ready_q, c._data, cap)
    assert not s.excluded and s.insertion_depth_m == cap
    full = search.score(member, frame, c.ready_q, c._data)
    assert full.insertion_depth_m == DEPTH and full.cost < s.cost  # the cap costs
    d = search.data
    d.qpos[search.arm_qpos] = s.q
    mujoco.mj_kinematics(search.model, d)
    pose = grasp_tcp_pose(frame.position, frame.rotation, cap, AXES)
    assert np.linalg.norm(d.site_xpos[search.site_id] - pose[:3, 3]) < 2e-3
