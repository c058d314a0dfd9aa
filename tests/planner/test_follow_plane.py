"""A latched target follows the hand on the latched board's plane, not on another surface a
frame took for the board (issue 16: a board seen nearly edge-on, a plane of the hand)."""

from __future__ import annotations

import dataclasses

import numpy as np
from handoff_sim import NOMINAL_GRASP, NOMINAL_Z, grasp_rotation, make_controller, offer

from perception import Plane


def _latched_machine():
    controller = make_controller()
    controller.reset(controller.ready_q)
    machine = controller.machine
    rot = grasp_rotation(NOMINAL_Z)
    machine.target.position = NOMINAL_GRASP.copy()
    machine.target.rotation = rot
    machine.target.latched = True
    machine.latch.hand = np.array([0.7, 0.1, 1.1])
    machine.latch.target = NOMINAL_GRASP.copy()
    machine.seen.hand = machine.latch.hand.copy()  # the hand has not moved
    return machine, rot


def _plane_through(point: np.ndarray, normal: np.ndarray, shift: float) -> Plane:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return Plane(normal=n, offset=float(-(n @ point) - shift), inlier_count=100)


def test_the_target_stays_on_the_latched_boards_plane() -> None:
    machine, rot = _latched_machine()
    board = _plane_through(NOMINAL_GRASP, rot[:, 0], 0.01)  # the board, seen 1 cm off
    machine._follow_hand(dataclasses.replace(offer(), plane=board))
    moved = machine.target.position - NOMINAL_GRASP
    assert np.linalg.norm(moved) > 1e-4  # pulled toward the board's plane
    assert abs(float(moved @ rot[:, 1])) < 1e-9 and abs(float(moved @ rot[:, 2])) < 1e-9


def test_another_surface_does_not_pull_the_target() -> None:
    machine, rot = _latched_machine()
    hand_plane = _plane_through(NOMINAL_GRASP, rot[:, 2] + 0.2 * rot[:, 0], 0.03)  # ~79° off
    machine._follow_hand(dataclasses.replace(offer(), plane=hand_plane))
    assert np.allclose(machine.target.position, NOMINAL_GRASP)
