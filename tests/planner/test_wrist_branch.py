"""The other wrist branch (issue 16): a high edge approached from above is out of reach from the
ready pose on the UR5e's wrist branch there, and in reach on the other one; the arm changes
branch in joint space, then approaches as usual."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from handoff_sim import NOMINAL_Z, KinematicLoop, make_controller, offer

from perception import GraspFrame, PerceptionResult
from planner import ControllerConfig
from planner.controller import BRANCH_DWELL_S, BRANCH_REACHED_RAD
from planner.grasp_pose import grasp_tcp_pose, pregrasp_position
from planner.grasp_set import GraspMember, GraspSetConfig, nearest_turns, wrist_flipped
from planner.types import Phase

CFG = ControllerConfig(
    offer_settle_s=0.0, grasp_set=GraspSetConfig(wrist_branch=True)
)  # off by default
# A board's far edge high in front of the robot, its grasp z (the approach, reversed) tilted
# 45 degrees up: the gripper comes down onto it from above.
HIGH_EDGE = np.array([0.62, 0.06, 1.25])
UP = np.array([0.0, 0.0, 1.0])
HIGH_Z = math.cos(math.radians(45.0)) * NOMINAL_Z + math.sin(math.radians(45.0)) * UP
NOMINAL = GraspMember(0.0, 0.0, 1)


def _high_offer() -> PerceptionResult:
    """The high edge offered, with the board's points (8 x 8 cm behind the edge, on its plane)."""
    result = offer(grasp=HIGH_EDGE, z=HIGH_Z)
    assert result.grasp is not None
    rot = result.grasp.rotation
    a, b = np.meshgrid(np.linspace(0.0, 0.08, 17), np.linspace(-0.04, 0.04, 17))
    pts = HIGH_EDGE - a.ravel()[:, None] * rot[:, 2] + b.ravel()[:, None] * rot[:, 1]
    return dataclasses.replace(result, target_points=pts)


@pytest.fixture(scope="module")
def controller():
    return make_controller(CFG)


def _fk(c, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = c.grasp_set.search
    s.data.qpos[s.arm_qpos] = q
    mujoco.mj_kinematics(s.model, s.data)
    return s.data.site_xpos[s.site_id].copy(), s.data.site_xmat[s.site_id].reshape(3, 3).copy()


def test_the_other_wrist_branch_and_whole_turns(controller) -> None:
    c = controller
    lo, hi = c.ik.arm_range[:, 0], c.ik.arm_range[:, 1]
    q = c.ready_q
    f = wrist_flipped(q, lo, hi)
    assert np.all(f >= lo) and np.all(f <= hi)
    assert np.allclose(f[:3], q[:3])  # shoulder, elbow untouched
    assert f[4] == pytest.approx(-q[4])  # wrist 2 mirrored through the singularity q5 = 0
    for j in (3, 5):  # wrists 1 and 3 half a turn
        assert abs(abs(f[j] - q[j]) - math.pi) < 1e-9
    # Whole turns of any joint leave the pose, and bring each joint within half a turn of ref.
    shifted = q + 2.0 * math.pi * np.array([0, 0, 0, 1, -1, 1])
    shifted = np.clip(shifted, lo, hi)
    back = nearest_turns(shifted, q, lo, hi)
    for a, b in zip(_fk(c, shifted), _fk(c, back), strict=True):
        assert np.allclose(a, b, atol=1e-9)
    assert np.all(np.abs(back - q) <= math.pi + 1e-9)


def test_a_pre_grasp_out_of_reach_on_this_branch_is_scored_on_the_other(controller) -> None:
    c = controller
    grasp = _high_offer().grasp
    assert grasp is not None
    frame = GraspFrame(grasp.position, grasp.rotation)
    c.reset(c.ready_q)
    s = c.grasp_set.search.score(NOMINAL, frame, c.ready_q, c._data)
    assert not s.excluded and s.branch
    assert s.residual_m <= CFG.grasp_set.reach_tolerance_m
    assert CFG.grasp_set.branch_cost <= s.cost < math.inf
    assert s.q_pre is not None
    # the other side of the wrist singularity (sin q5 changes sign; q5 turns ±2π)
    assert np.sign(math.sin(s.q_pre[4])) != np.sign(math.sin(c.ready_q[4]))
    # q_pre is the pre-grasp pose (position and the member's TCP rotation)
    p, r = _fk(c, s.q_pre)
    pose = grasp_tcp_pose(frame.position, frame.rotation, CFG.insertion_depth_m, c.axes)
    assert (
        np.linalg.norm(p - pregrasp_position(frame.position, frame.rotation, CFG.standoff_m)) < 2e-3
    )
    assert np.degrees(np.arccos(np.clip((np.trace(r.T @ pose[:3, :3]) - 1) / 2, -1, 1))) < 1.0
    # Without the other branch the same member is out of reach.
    off = make_controller(CFG.replace(grasp_set=CFG.grasp_set.replace(wrist_branch=False)))
    off.reset(off.ready_q)
    s_off = off.grasp_set.search.score(NOMINAL, frame, off.ready_q, off._data)
    assert s_off.excluded == "unreachable" and not s_off.branch


def test_a_joint_space_step_goes_to_its_goal_within_the_speed_caps(controller) -> None:
    c = controller
    grasp = _high_offer().grasp
    assert grasp is not None
    c.reset(c.ready_q)
    s = c.grasp_set.search.score(NOMINAL, grasp, c.ready_q, c._data)
    assert s.q_pre is not None
    q, speed, ang = c.ready_q.copy(), 0.1, 1.0
    p_prev, r_prev = _fk(c, q)
    for _ in range(3000):
        c.ik.update(q)
        q, solved = c.ik.joint_step(q, s.q_pre, speed, ang, CFG.dt_s)
        assert solved
        p, r = _fk(c, q)
        assert np.linalg.norm(p - p_prev) <= speed * CFG.dt_s + 1e-9
        turn = np.arccos(np.clip((np.trace(r.T @ r_prev) - 1) / 2, -1.0, 1.0))
        assert turn <= ang * CFG.dt_s + 1e-6
        p_prev, r_prev = p, r
        if np.max(np.abs(q - s.q_pre)) < BRANCH_REACHED_RAD:
            break
    assert np.max(np.abs(q - s.q_pre)) < BRANCH_REACHED_RAD
    # The posture task is the ready pose's again.
    assert np.allclose(c.ik.posture_task.target_q[c.ik.arm_qpos], c.ready_q)


@pytest.mark.parametrize("branch", [True, False])
def test_the_arm_changes_branch_then_grasps_the_high_edge(branch: bool) -> None:
    """Closed loop: with the other branch the arm moves there (no stall is counted meanwhile)
    and goes on to grasp; without it every member is out of reach and the robot waits."""
    c = make_controller(CFG.replace(grasp_set=CFG.grasp_set.replace(wrist_branch=branch)))
    c.reset(c.ready_q)
    loop = KinematicLoop(c)
    result = _high_offer()
    moved: list[bool] = []

    def perceive(t: float, _: KinematicLoop) -> PerceptionResult:
        moved.append(c._branch is not None)
        return result

    trace = loop.run(perceive, 15.0, until=lambda cmd: cmd.phase is Phase.CLOSE)
    if not branch:
        assert trace.phases() == ["WAIT"]
        assert trace.commands[-1].wait == "grasp_set_unreachable"
        return
    # It waits BRANCH_DWELL_S first (a board on its way in may come into reach from here).
    assert trace.phases() == ["WAIT", "APPROACH", "GRASP", "CLOSE"], trace.phases()
    first = next(i for i, cmd in enumerate(trace.commands) if cmd.phase is Phase.APPROACH)
    assert trace.times[first] >= BRANCH_DWELL_S
    assert any(moved)
    q5 = trace.commands[-1].arm_q_target[4]
    assert np.sign(math.sin(q5)) != np.sign(math.sin(c.ready_q[4]))


def test_the_scoring_ik_keeps_the_elbow_on_its_side(controller) -> None:
    """Targets high and to the side: the scoring IK stops short rather than flip the elbow
    through straight (a differential IK could not follow)."""
    c = controller
    search = c.grasp_set.search
    c.reset(c.ready_q)
    search.data.qpos[:] = c._data.qpos
    _, rot = _fk(c, c.ready_q)
    side = math.copysign(1.0, c.ready_q[2])
    # (without the bound the IK ends with the elbow flipped at each of these)
    for target in ([0.5, 0.3, 1.5], [0.7, 0.3, 1.5], [0.8, 0.3, 1.3]):
        q, _ = search._ik(c.ready_q, np.array(target), rot, 48)
        assert math.copysign(1.0, q[2]) == side and abs(q[2]) >= 0.02 - 1e-9
