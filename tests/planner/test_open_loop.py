"""``ControllerConfig.open_loop`` (issue 19's ``paper`` and ``open_loop`` variants): the grasp
and the forearm are perceived once, when the approach starts, and not looked at again until
the grasp ends."""

from __future__ import annotations

import numpy as np
import pytest
from handoff_sim import NOMINAL_GRASP, KinematicLoop, make_controller, offer

from planner import ControllerConfig, Phase, PlannerError

DRIFT = np.array([0.0, 0.03, 0.0])  # [m/s]: the offer keeps moving


def _approach_targets(open_loop: bool) -> np.ndarray:
    loop = KinematicLoop(make_controller(ControllerConfig(offer_settle_s=0.0, open_loop=open_loop)))
    tr = loop.run(
        lambda t, lp: offer(grasp=NOMINAL_GRASP + DRIFT * t),
        3.0,
        until=lambda c: c.phase is not Phase.WAIT and c.phase is not Phase.APPROACH,
    )
    start = tr.first("APPROACH")
    return np.array([c.tcp_target[:3, 3] for c in tr.commands[start:] if c.phase is Phase.APPROACH])


def test_open_loop_moves_to_the_first_grasp_and_closed_loop_follows() -> None:
    closed = _approach_targets(open_loop=False)
    opened = _approach_targets(open_loop=True)
    assert len(opened) > 10 and len(closed) > 10
    assert np.ptp(opened, axis=0).max() < 1e-9  # one perception, one target
    assert closed[-1, 1] - closed[0, 1] > 0.01  # the closed loop followed the drift


def test_open_loop_must_be_a_bool() -> None:
    with pytest.raises(PlannerError, match="open_loop must be a bool"):
        ControllerConfig(open_loop=1)  # type: ignore[arg-type]
