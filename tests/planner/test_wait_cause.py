"""Why the robot waits: ``Command.wait`` names the cause in WAIT, and "" elsewhere.

An episode that times out in WAIT with perception OK (issue 16) says why in its record's
``wait_s``; these tests check each cause where it comes from.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from handoff_sim import NOMINAL_GRASP, NOMINAL_Z, grasp_rotation, make_controller, offer

from perception import GraspFrame, PerceptionResult, Status
from planner import ControllerConfig
from planner.types import Phase


def _board_points(grasp: np.ndarray, half_l: float = 0.05, half_w: float = 0.04) -> np.ndarray:
    """A flat 10 x 8 cm board whose far edge (facing the robot) is at ``grasp``."""
    rot = grasp_rotation(NOMINAL_Z)
    y, z = rot[:, 1], rot[:, 2]
    centre = np.asarray(grasp) - half_l * z
    g = np.arange(-1.0, 1.0 + 1e-9, 0.04)
    a, b = (m.ravel() for m in np.meshgrid(g * half_l, g * half_w))
    return centre + a[:, None] * z + b[:, None] * y


def _offer_with_board(grasp: np.ndarray) -> PerceptionResult:
    r = offer(np.asarray(grasp, float))
    return dataclasses.replace(r, target_points=_board_points(grasp))


def _step(controller, result: PerceptionResult | None, t: float):
    q = np.concatenate([controller.ready_q, [0.0]])
    return controller.step(q, result, t)


@pytest.mark.parametrize(
    "status", [Status.TARGET_TOO_SMALL, Status.NOT_A_BOARD, Status.HAND_NOT_OFFERED]
)
def test_perceptions_status_is_the_cause_when_it_has_no_grasp(status: Status) -> None:
    controller = make_controller()
    controller.reset(controller.ready_q)
    command = _step(controller, offer(status=status), 0.0)
    assert command.phase is Phase.WAIT
    assert command.wait == status.value


def test_no_result_is_no_perception() -> None:
    controller = make_controller()
    controller.reset(controller.ready_q)
    assert _step(controller, None, 0.0).wait == "no_perception"


def test_an_offer_out_of_reach_waits_for_the_grasp_set() -> None:
    """A board 2 m away: every member of its grasp set is unreachable."""
    controller = make_controller()
    controller.reset(controller.ready_q)
    far = NOMINAL_GRASP + np.array([1.5, 0.0, 0.0])
    commands = [_step(controller, _offer_with_board(far), 0.033 * i) for i in range(3)]
    assert all(c.phase is Phase.WAIT for c in commands)
    assert commands[-1].wait == "grasp_set_unreachable"


def test_a_reachable_offer_settles_then_sets_out() -> None:
    """With the settle time on, the first cycles wait for the offer to settle; then the
    robot leaves WAIT and ``wait`` is empty."""
    controller = make_controller(ControllerConfig())
    controller.reset(controller.ready_q)
    result = _offer_with_board(NOMINAL_GRASP)
    commands = [_step(controller, result, 0.033 * i) for i in range(90)]
    assert commands[0].phase is Phase.WAIT and commands[0].wait == "settling"
    left = next(i for i, c in enumerate(commands) if c.phase is not Phase.WAIT)
    assert all(c.wait for c in commands[:left])
    assert all(c.wait == "" for c in commands[left:])


def test_the_machine_names_its_own_causes() -> None:
    controller = make_controller()
    controller.reset(controller.ready_q)
    machine = controller.machine
    assert machine.wait_cause(0.0) == "no_offer"
    withheld = dataclasses.replace(offer(status=Status.HAND_NOT_OFFERED), grasp=None)
    _step(controller, withheld, 0.0)
    assert machine.wait_cause(0.0) == "withheld"
    assert not machine.offer_available(0.0)


def test_a_grasp_without_board_points_is_no_grasp_set_cause() -> None:
    """Without board points the grasp set has nothing to score: the perceived grasp is
    offered as it is and the robot sets out (no ``grasp_set_*`` cause)."""
    controller = make_controller()
    controller.reset(controller.ready_q)
    grasp = GraspFrame(NOMINAL_GRASP.copy(), grasp_rotation(NOMINAL_Z))
    result = dataclasses.replace(offer(), grasp=grasp)
    commands = [_step(controller, result, 0.033 * i) for i in range(5)]
    assert not any(c.wait.startswith("grasp_set_") for c in commands)
