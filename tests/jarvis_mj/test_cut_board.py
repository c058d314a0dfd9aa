"""A board the paper's cube cuts short (issue 31): in a low offer the forearm points 50-60
degrees down, the AoI cube's offset is mostly vertical, and its face cut a 100 mm board 25-32
mm short of its far edge. The grasp set took the cut for the edge and the pads went in that
much deeper, onto the fingers curled under the board (``low_offer`` seeds 3018 and 3027, 8
and 11 N, window sensing). The AoI now grows along a board it cuts (``aoi.grow_m``)."""

from __future__ import annotations

import numpy as np
import pytest

from jarvis_mj.episode.loop import build_episode
from planner.types import Phase

SEEDS = (3018, 3027)


def _close(scenario: str, seed: int, variant: str) -> tuple[str, float]:
    """The episode's outcome, and how far the board's true far edge lay beyond the latched
    grasp target along the approach when the pads began to close [m] (ground truth, for
    the test only: the robot never reads it)."""
    ep = build_episode(scenario, seed, variant=variant)
    m, d = ep.model, ep.data
    gid = m.geom(ep.names.board_body.split("/")[0] + "/board_geom").id
    short: list[float] = []

    class Watch:
        def on_start(self, e: object) -> None: ...
        def on_event(self, e: object, text: str) -> None: ...
        def on_end(self, e: object, r: object) -> None: ...

        def on_cycle(self, e, frame, result, command) -> None:  # type: ignore[no-untyped-def]
            mc = e.controller.machine
            if mc.phase is not Phase.CLOSE or short:
                return
            out = -mc.axes.approach_sign * mc.grasp_pose[:3, mc.axes.approach]
            rot, c, s = d.geom_xmat[gid].reshape(3, 3), d.geom_xpos[gid], m.geom_size[gid]
            corners = [c + rot @ (np.array([a, b, 0.0]) * s) for a in (-1, 1) for b in (-1, 1)]
            short.append(float(np.max((np.array(corners) - mc.target.position) @ out)))

    result = ep.run(Watch())  # type: ignore[arg-type]
    return result.outcome, (short[0] if short else float("nan"))


@pytest.mark.parametrize("seed", SEEDS)
def test_the_grasp_is_on_the_far_edge_and_no_pad_touches(seed: int) -> None:
    outcome, short = _close("low_offer", seed, "ours")
    assert outcome == "success"
    assert short < 0.01  # the latched target on the board's real edge


def test_the_cube_alone_grasps_short_of_the_edge() -> None:
    """The same seed with the paper's cube (``cube_aoi``): the defect the growth mends."""
    outcome, short = _close("low_offer", SEEDS[0], "cube_aoi")
    assert short > 0.025
    assert outcome == "hand_contact"
