"""A person still reaching is not chased with open fingers at the board: in GRASP a board that
moves faster than ``grasp_max_offer_speed_m_s`` makes the robot back off (``hand_moving``), and
in APPROACH it keeps the target from latching. Measured on the depth image's board (its
person-side edge along the grasp z and its centroid across it), not on the jittery skeleton."""

from __future__ import annotations

import numpy as np
import pytest
from test_withdrawal import Z, board, latched_machine, run

from planner import ControllerConfig, Phase

SPEED = ControllerConfig().grasp_max_offer_speed_m_s


def _moving(m, t, velocity: np.ndarray, seconds: float, hidden_far_m: float = 0.0) -> float:  # type: ignore[no-untyped-def]
    dt = m.config.dt_s
    for i in range(1, round(seconds / dt) + 1):
        t = run(m, t, board(shift=velocity * i * dt, hidden_far_m=hidden_far_m), n=1)
        if m.phase is not Phase.GRASP:
            break
    return t


@pytest.mark.parametrize(
    "direction",
    [Z, np.array([0.0, 1.0, 0.0])],  # toward the robot (reaching again), and sideways
)
def test_a_board_moving_fast_in_grasp_backs_off(direction: np.ndarray) -> None:
    m, t = latched_machine()
    _moving(m, t, 2.0 * SPEED * direction, 0.6)
    assert m.phase is Phase.BACK_OFF and m.reason == "hand_moving"


def test_a_slow_drift_and_a_growing_occlusion_are_not_a_moving_hand() -> None:
    m, t = latched_machine()
    t = _moving(m, t, 0.04 * np.array([0.6, 0.8, 0.0]), 1.0)  # the drift scenarios' sway
    assert m.phase is Phase.GRASP
    # The gripper hides the robot's side of the board faster than any reach would move it.
    for i in range(1, 10):
        t = run(m, t, board(shift=0.04 * np.array([0.6, 0.8, 0.0]), hidden_far_m=0.01 * i), n=1)
    assert m.phase is Phase.GRASP
    assert m.board_speed_m_s() < SPEED


def test_the_speed_estimate_measures_a_known_motion() -> None:
    m, t = latched_machine()
    v = np.array([0.05, 0.0, 0.0])  # away from the robot along -Z, 5 cm/s
    _moving(m, t, v, 0.5)
    assert m.board_speed_m_s() == pytest.approx(0.05, rel=0.05)
