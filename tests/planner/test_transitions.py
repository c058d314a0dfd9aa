"""The handoff state machine as data: the table's shape, its diagram, and the machine's rows."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from planner import ControllerConfig, Phase, Reason
from planner.grasp_pose import GripperAxes
from planner.handoff import Cycle, HandoffMachine, _method, markdown
from planner.transitions import TRANSITIONS, mermaid, rows_of

DOC = Path(__file__).resolve().parents[2] / "docs" / "state_machine.md"


def test_docs_hold_the_generated_diagram() -> None:
    assert DOC.read_text() == markdown(), "run: python scripts/state_machine_doc.py"
    assert mermaid() in DOC.read_text()


def test_every_row_names_a_guard_and_action_of_the_machine() -> None:
    for t in TRANSITIONS:
        assert callable(getattr(HandoffMachine, f"guard_{t.guard}"))
        if t.action is not None:
            assert callable(getattr(HandoffMachine, f"action_{t.action}"))
    with pytest.raises(ImportError, match="no_such_guard"):
        _method("guard", "no_such_guard")


def test_rows_are_well_formed() -> None:
    for t in TRANSITIONS:
        # A hold row has no reason and no action; every other row has a reason.
        assert (t.next is None) == (t.reason is None)
        assert t.next is not None or (t.action is None and not t.same_cycle)
    for phase in Phase:
        before, after = rows_of(phase)
        rows = [t for t in TRANSITIONS if t.phase is phase]
        # Rows checked before the work come first in the table, so its order is the check order.
        assert rows == [*before, *after]
        assert len({t.guard for t in rows}) == len(rows), f"{phase}: a guard twice"


def test_every_phase_is_reachable_and_every_reason_is_used() -> None:
    seen, todo = {Phase.WAIT}, [Phase.WAIT]
    while todo:
        phase = todo.pop()
        for t in TRANSITIONS:
            if t.phase is phase and t.next is not None and t.next not in seen:
                seen.add(t.next)
                todo.append(t.next)
    assert seen == set(Phase)
    used = {t.reason for t in TRANSITIONS if t.reason is not None}
    assert used | {Reason.RESET} == set(Reason)
    # Only HOLD, the end of a handover, has no way out.
    assert {t.phase for t in TRANSITIONS} == set(Phase) - {Phase.HOLD}


def test_same_cycle_rows_never_loop_within_a_cycle() -> None:
    # Following same-cycle rows from any phase ends: a cycle runs each phase at most once.
    for start in Phase:
        phase, visited = start, set()
        while True:
            assert phase not in visited
            visited.add(phase)
            nxt = [t.next for t in TRANSITIONS if t.phase is phase and t.same_cycle]
            if not nxt or nxt[0] is None:
                break
            phase = nxt[0]


def _machine() -> HandoffMachine:
    return HandoffMachine(ControllerConfig(), GripperAxes(0, 2, 1.0), np.eye(3))


def _cycle(t: float, driver: float = 0.0, speed: float = 0.0) -> Cycle:
    return Cycle(t, np.array(ControllerConfig().ready_position_m), np.eye(3), driver, speed)


def test_wait_without_perception_stays_and_aims_at_the_ready_pose() -> None:
    m = _machine()
    for i in range(30):
        m.perceive(None, i / 30)
        m.step(_cycle(i / 30))
    assert m.phase is Phase.WAIT and m.reason is Reason.RESET
    np.testing.assert_allclose(m.goal_p, ControllerConfig().ready_position_m)


def test_close_on_nothing_backs_off_missed_and_waits_for_the_gripper_to_open() -> None:
    cfg = ControllerConfig()
    m = _machine()
    m.phase, m.phase_t = Phase.CLOSE, 0.0
    m.step(_cycle(cfg.close_min_s, driver=cfg.gripper_empty_rad + 0.01))
    assert m.phase is Phase.BACK_OFF and m.reason is Reason.MISSED
    assert m.attempts.missed_t == cfg.close_min_s
    assert m.opening
    # The gripper is still closed: BACK_OFF holds (no transition, the goal stays).
    goal = m.goal_p.copy()
    m.step(_cycle(cfg.close_min_s + 1.0, driver=0.5))
    assert m.phase is Phase.BACK_OFF and m.opening
    np.testing.assert_array_equal(m.goal_p, goal)
    # Open: it heads for the ready pose and, being there, waits.
    m.step(_cycle(cfg.close_min_s + 1.1, driver=0.0))
    assert not m.opening and m.phase is Phase.WAIT and m.reason is Reason.AT_READY


def test_stalled_needs_no_progress_for_the_timeout() -> None:
    cfg = ControllerConfig()
    m = _machine()
    m.goal_p = np.array(cfg.ready_position_m) + np.array([0.1, 0.0, 0.0])
    m.phase_t = 0.0
    m._best_err, m._best_t = math.inf, 0.0
    assert not m.stalled(_cycle(0.0))
    assert not m.stalled(_cycle(cfg.unreachable_timeout_s))
    assert m.stalled(_cycle(cfg.unreachable_timeout_s + 0.01))


def test_the_pads_close_only_once_the_arm_has_arrived_too() -> None:
    # The command at the grasp pose, the lagging arm (its encoders) still short of it along
    # the approach: no close.
    cfg = ControllerConfig()
    m = _machine()
    m.goal_p, m.goal_r = np.array(cfg.ready_position_m), np.eye(3)
    at = _cycle(1.0)
    assert m.guard_at_grasp(at)  # no encoder reading: the command alone, as before
    inward = m.axes.approach_sign * m.goal_r[:, m.axes.approach]  # (0, 0, 1) here
    side = np.array([1.0, 0.0, 0.0])
    for short, across, closes in (
        (0.012, 0.0, False),
        (m.config.grasp_settle_m + 1e-4, 0.0, False),
        (0.004, 0.0, True),
        (0.004, 0.02, True),  # lagging a board that sways across: closes
        (-0.01, 0.0, True),  # past the pose (the board swayed toward the robot): closes
    ):
        arm = m.goal_p - short * inward + across * side
        k = Cycle(1.0, at.tcp_p, at.tcp_r, 0.0, 0.0, arm)
        assert m.guard_at_grasp(k) is closes, (short, across)
    # The arm there but not the command: no close either.
    off = Cycle(1.0, m.goal_p + np.array([0.01, 0.0, 0.0]), np.eye(3), 0.0, 0.0, m.goal_p)
    assert not m.guard_at_grasp(off)


def test_behind_a_receding_board_the_lagging_arm_may_close() -> None:
    # The goal moving inward at 40 mm/s (the board swaying away): the arm lags 10 mm behind
    # it without going in on the board, and the pads close; the same lag behind a still goal
    # (the arm still catching up) does not close.
    from planner.handoff import SERVO_LAG_S

    m = _machine()
    m.goal_r = np.eye(3)
    inward = m.axes.approach_sign * m.goal_r[:, m.axes.approach]
    lag = m.config.grasp_settle_m + 0.5 * 0.04 * SERVO_LAG_S + 0.002
    for v_in, closes in ((0.0, False), (0.04, True)):
        m._goal_inward_m_s = v_in
        m.goal_p = np.array(ControllerConfig().ready_position_m)
        k = Cycle(1.0, m.goal_p.copy(), np.eye(3), 0.0, 0.0, m.goal_p - lag * inward)
        assert m.guard_at_grasp(k) is closes, v_in
