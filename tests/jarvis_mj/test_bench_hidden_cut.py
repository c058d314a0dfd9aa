"""A bench top is not the board when the gripper hides one of its cuts (issue 31's board that
moves, ``board.surface_memory_s``). In a low offer the bench runs 5-8 cm under the hand,
within the plane-to-hand tolerance, and out of the AoI through three faces. As the gripper
came in over it in GRASP (``low_offer`` seed 7000, a seated 1.83 m person), it hid one of
them: the bench cut only two, reached further toward the robot than the board, and was
taken. The perceived board jumped 12 cm down, read as a board moving at 0.3 m/s
(``hand_moving``), and four back-offs later the episode timed out. The board choice now
remembers the planes it rejected as larger than the AoI."""

from __future__ import annotations

import numpy as np

from jarvis_mj.episode.loop import build_episode
from perception import Perceiver, Status
from planner.types import Phase

SEED = 7000
BENCH_TOP_Z = (
    0.75  # the built-in cell's bench top [m] (for the test only: the robot never reads it)
)


def _run(memory: bool) -> tuple[str, float, dict[str, int]]:
    """The outcome, the lowest median height of the board perception took in GRASP [m], and
    the back-offs."""
    ep = build_episode("low_offer", SEED)
    if not memory:
        cfg = ep.perceiver.config
        ep.perceiver = Perceiver(
            cfg.replace(board=cfg.board.replace(surface_memory_s=0.0)), rng=ep.perceiver.rng
        )
    lowest = [np.inf]

    class Watch:
        def on_start(self, e: object) -> None: ...
        def on_event(self, e: object, text: str) -> None: ...
        def on_end(self, e: object, r: object) -> None: ...

        def on_cycle(self, e, frame, result, command) -> None:  # type: ignore[no-untyped-def]
            if command.phase is not Phase.GRASP or result is None:
                return
            if result.status is Status.OK and result.target_points is not None:
                lowest[0] = min(lowest[0], float(np.median(result.target_points[:, 2])))

    result = ep.run(Watch())  # type: ignore[arg-type]
    return result.outcome, lowest[0], dict(result.back_offs)


def test_the_board_is_taken_all_through_the_grasp() -> None:
    outcome, lowest, back_offs = _run(memory=True)
    assert outcome == "success"
    assert lowest > BENCH_TOP_Z + 0.05  # never the bench
    assert "hand_moving" not in back_offs


def test_without_the_memory_the_bench_is_taken() -> None:
    """The defect the memory mends, so the test above can fail."""
    outcome, lowest, back_offs = _run(memory=False)
    assert lowest < BENCH_TOP_Z + 0.01
    assert back_offs.get("hand_moving", 0) >= 1
    assert outcome != "success"
