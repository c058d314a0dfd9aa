"""A person still reaching is not chased with open fingers at the board: in GRASP a board that
moves faster than ``grasp_max_offer_speed_m_s`` makes the robot back off (``hand_moving``), and
in APPROACH it keeps the target from latching. Measured on the depth image's board (its
person-side edge along the grasp z and its centroid across it), not on the jittery skeleton."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_withdrawal import Z, board, latched_machine, run

from perception import PerceptionResult
from planner import ControllerConfig, Phase
from planner.handoff import _shrunk_slopes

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


# The episodes' control rate (the scenarios' ``[controller]``): 15 frames in the speed's window.
EPISODE_CFG = ControllerConfig(control_rate_hz=30.0, unreachable_timeout_s=60.0)


def _segmented(shift: np.ndarray, rng: np.random.Generator, jump_m: float) -> PerceptionResult:
    """The board at ``shift`` as heavy depth noise lets perception segment it: its
    person-side edge moved by up to ``jump_m`` either way on each frame (part of the board
    lost, or the palm's points taken for board past it; ``noisy_depth`` seed 200002's edge
    spread over 17 cm)."""
    result = board(shift=shift)
    pts = result.target_points
    far = pts[np.argmax(pts @ Z)]
    along = (pts - far) @ -Z  # 0 at the robot-side edge, BOARD_LENGTH_M at the person's
    d = float(rng.uniform(-jump_m, jump_m))
    if d >= 0.0:
        pts = pts[along <= along.max() - d]
    else:  # rows past the edge, on the board's plane
        edge = pts[np.isclose(along, along.max())]
        extra = [edge - k * 0.004 * Z for k in range(1, int(-d / 0.004) + 1)]
        pts = np.concatenate([pts, *extra])
    return dataclasses.replace(result, target_points=pts)


def _noisy_machine(seed: int) -> tuple[object, float, np.random.Generator]:
    rng = np.random.default_rng(seed)
    m, t = latched_machine(cfg=EPISODE_CFG, frame=lambda: _segmented(np.zeros(3), rng, 0.08))
    return m, t, rng


def _moving_noisily(m, t, rng, velocity: np.ndarray, seconds: float) -> float:  # type: ignore[no-untyped-def]
    dt = m.config.dt_s
    for i in range(1, round(seconds / dt) + 1):
        t = run(m, t, _segmented(velocity * i * dt, rng, 0.08), n=1)
        if m.phase is not Phase.GRASP:
            break
    return t


def test_a_still_board_whose_edge_jumps_with_the_depth_noise_is_rarely_a_moving_hand() -> None:
    """A board held still for 4 s whose person-side edge jumps by up to 8 cm either way on
    every frame (from the latch on): its edge's slope is noise, which its standard error
    says. Over these 30 seeds 1 backs off for ``hand_moving`` (seed 9); the raw slopes, not
    shrunk, backed 10 off."""
    moved = []
    for seed in range(30):
        m, t, rng = _noisy_machine(seed)
        _moving_noisily(m, t, rng, np.zeros(3), 4.0)
        if m.phase is not Phase.GRASP:
            assert m.reason == "hand_moving"
            moved.append(seed)
    assert len(moved) <= 2, moved


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("factor", [1.5, 3.0])
def test_a_board_coming_at_the_robot_is_seen_through_the_same_noise(
    seed: int, factor: float
) -> None:
    """A reach at 1.5 and 3 times the limit through the same noise backs off: the shrinkage
    costs one standard error, not the reach."""
    m, t, rng = _noisy_machine(seed)
    _moving_noisily(m, t, rng, factor * SPEED * Z, 1.0)
    assert m.phase is Phase.BACK_OFF and m.reason == "hand_moving"


def test_the_shrunk_slopes_are_the_fits_less_their_standard_errors() -> None:
    """Against numpy's fit and its covariance (scaled by the residuals over n - 2)."""
    rng = np.random.default_rng(7)
    ts = np.linspace(0.0, 0.5, 15)
    series = np.column_stack([0.3 * ts, -0.1 * ts, np.zeros_like(ts)]) + rng.normal(
        0.0, 0.02, (15, 3)
    )
    got = _shrunk_slopes(ts, series)
    for k in range(3):
        (slope, _), cov = np.polyfit(ts, series[:, k], 1, cov=True)
        # polyfit scales its covariance by the residuals over n - 2 (numpy >= 1.16 default)
        se = math.sqrt(cov[0, 0])
        assert got[k] == pytest.approx(math.copysign(max(abs(slope) - se, 0.0), slope), abs=1e-12)
    exact = np.column_stack([0.05 * ts, 0.0 * ts])
    assert _shrunk_slopes(ts, exact) == pytest.approx([0.05, 0.0], abs=1e-12)
