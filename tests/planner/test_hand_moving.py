"""A person still reaching is not chased with open fingers at the board: in GRASP a board that
moves faster than ``grasp_max_offer_speed_m_s`` makes the robot back off (``hand_moving``), and
in APPROACH it keeps the target from latching. Measured on the depth image's board (its
person-side edge along the grasp z and its centroid across it), not on the jittery skeleton."""

from __future__ import annotations

import dataclasses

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


def _partly_segmented(result, rng: np.random.Generator, lost_max_m: float):  # type: ignore[no-untyped-def]
    """``result`` with a random part of the board's person side lost, up to ``lost_max_m``:
    heavy depth noise lets perception segment more or less of the board, and its person-side
    edge jumps by centimetres from frame to frame (``noisy_depth``)."""
    pts = result.target_points
    along = (pts - pts[np.argmax(pts @ Z)]) @ -Z  # 0 at the robot-side edge
    keep = along <= along.max() - rng.uniform(0.0, lost_max_m)
    return dataclasses.replace(result, target_points=pts[keep])


def _moving_noisily(m, t, velocity: np.ndarray, seconds: float, seed: int) -> float:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    dt = m.config.dt_s
    for i in range(1, round(seconds / dt) + 1):
        result = _partly_segmented(board(shift=velocity * i * dt), rng, 0.10)
        t = run(m, t, result, n=1)
        if m.phase is not Phase.GRASP:
            break
    return t


@pytest.mark.parametrize("seed", range(10))
def test_a_still_board_whose_edge_jumps_with_the_depth_noise_is_not_moving(seed: int) -> None:
    """Up to 10 cm of the person's side of a board held still lost at random on each frame:
    its edge's slope is noise, which its standard error says (the raw slopes backed 3 of these
    10 seeds off for ``hand_moving``)."""
    m, t = latched_machine()
    _moving_noisily(m, t, np.zeros(3), 1.0, seed)
    assert m.phase is Phase.GRASP, m.reason


@pytest.mark.parametrize("seed", range(5))
def test_a_board_coming_at_the_robot_is_seen_through_the_same_noise(seed: int) -> None:
    m, t = latched_machine()
    _moving_noisily(m, t, 3.0 * SPEED * Z, 0.8, seed)
    assert m.phase is Phase.BACK_OFF and m.reason == "hand_moving"
