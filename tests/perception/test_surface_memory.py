"""Surfaces larger than the AoI stay so (``board.surface_memory_s``): a bench top rejected as
cut by three AoI faces is not taken for the board on a later frame where something hides one
of its cuts (in a low offer, the gripper coming in over the bench).

The clouds are built point by point (a 5 mm grid, 1.5 mm of noise): a bench top 7 cm under the
hand, which runs out of the AoI through three faces and stops 2 cm short of the fourth, and a
6 x 5 cm board in the hand's plane. Seen whole, the bench is rejected (it spans the AoI) and
the board is taken. With the bench's strip along one face hidden, it cuts only two adjacent
faces and, reaching further toward the robot than the board, would be chosen.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception import PerceptionConfig
from perception import _segment_kernels as kernels
from perception.aoi import AoiCloud
from perception.segment import BoardSegment, segment_board
from perception.types import Box

CFG = PerceptionConfig(robot_reference=(1.0, 0.1, 0.1))
BOX = Box(center=np.array([0.1, 0.1, 0.1]), half_size=np.array([0.1, 0.1, 0.1]))
HAND = np.array([0.05, 0.1, 0.12])
ELBOW = HAND - np.array([0.30, 0.0, 0.0])  # the forearm along +x, toward the robot (a 1.9 m
# person: the bench 7 cm under the hand is within the plane-to-hand tolerance, 7.3 cm)
CAMERA = np.array([0.1, 0.1, 1.0])
STEP = 0.005
BENCH_Z, BOARD_Z = 0.05, 0.12


def _grid(x: tuple[float, float], y: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    xs = np.arange(x[0], x[1] + 1e-9, STEP)
    ys = np.arange(y[0], y[1] + 1e-9, STEP)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return gx.ravel(), gy.ravel()


def _cloud(rng: np.random.Generator, hide_y_above: float | None = None) -> AoiCloud:
    """The bench (x 0-0.18 m, y 0-0.2 m: out through the x-lo, y-lo and y-hi faces) and the
    board (x 0.09-0.15, y 0.075-0.125), as an image: the bench in columns 0-40, the board
    beside it in columns 60-71 (not adjacent: neither hides the other). ``hide_y_above``:
    the bench's points beyond this y are hidden (no return)."""
    bx, by = _grid((0.0, 0.18), (0.0, 0.2))
    keep = np.ones(bx.shape, bool) if hide_y_above is None else by <= hide_y_above
    bx, by = bx[keep], by[keep]
    bench = np.column_stack((bx, by, np.full(bx.shape, BENCH_Z)))
    b_rows = np.rint(bx / STEP).astype(np.int64)
    b_cols = np.rint(by / STEP).astype(np.int64)
    kx, ky = _grid((0.09, 0.15), (0.075, 0.125))
    board = np.column_stack((kx, ky, np.full(kx.shape, BOARD_Z)))
    k_rows = np.rint(kx / STEP).astype(np.int64)
    k_cols = 60 + np.rint((ky - 0.075) / STEP).astype(np.int64)
    points = np.vstack((bench, board))
    points[:, 2] += rng.normal(0.0, 0.0015, points.shape[0])
    rows = np.concatenate((b_rows, k_rows))
    cols = np.concatenate((b_cols, k_cols))
    return AoiCloud(points=points, rows=rows, cols=cols, window=(0, 80, 0, 80), stride=1)


def _segment(cloud: AoiCloud, cfg: PerceptionConfig, known: np.ndarray | None) -> BoardSegment:
    seg = segment_board(
        cloud,
        cfg,
        np.random.default_rng(0),
        box=BOX,
        elbow=ELBOW,
        hand=HAND,
        camera_origin=CAMERA,
        known_surfaces=known,
    )
    assert seg is not None and seg.candidates is not None and seg.planes is not None
    return seg


def _chosen_z(seg: BoardSegment, cloud: AoiCloud) -> float:
    return float(np.median(cloud.points[seg.mask, 2]))


def _bench_rows(seg: BoardSegment, cloud: AoiCloud) -> np.ndarray:
    """The candidates' rows whose plane is the bench's (normal up, 5 cm high)."""
    assert seg.planes is not None
    made = ~np.isnan(seg.candidates[:, 0])
    z = -seg.planes[:, 3] / np.where(seg.planes[:, 2] == 0.0, np.nan, seg.planes[:, 2])
    return np.flatnonzero(made & (np.abs(z - BENCH_Z) < 0.01))


def _hidden() -> AoiCloud:
    """The frame with the bench's strip along the y-hi face hidden (its third cut gone)."""
    return _cloud(np.random.default_rng(2), hide_y_above=0.17)


def _known_bench() -> np.ndarray:
    """(1, 4) the bench's plane as the whole frame's segmentation rejects it."""
    whole = _cloud(np.random.default_rng(1))
    first = _segment(whole, CFG, None)
    return first.planes[_bench_rows(first, whole)]


def test_the_whole_bench_spans_the_aoi_and_the_board_is_taken() -> None:
    cloud = _cloud(np.random.default_rng(1))
    seg = _segment(cloud, CFG, None)
    bench = _bench_rows(seg, cloud)
    assert len(bench) == 1
    assert seg.candidates[bench[0], 0] == kernels.VERDICT_SPANS
    assert seg.candidates[bench[0], 6] == 1.0  # spans on its own
    assert abs(_chosen_z(seg, cloud) - BOARD_Z) < 0.005


def test_a_hidden_cut_makes_the_bench_a_board_without_the_memory() -> None:
    """The failure the memory mends: the bench reaches further than the board."""
    cloud = _hidden()
    seg = _segment(cloud, CFG, None)
    assert abs(_chosen_z(seg, cloud) - BENCH_Z) < 0.005


def test_a_remembered_bench_stays_rejected_when_a_cut_is_hidden() -> None:
    hidden = _hidden()
    seg = _segment(hidden, CFG, _known_bench())
    bench = _bench_rows(seg, hidden)
    assert len(bench) == 1
    assert seg.candidates[bench[0], 0] == kernels.VERDICT_SPANS
    assert seg.candidates[bench[0], 6] == 2.0  # as the known surface
    assert abs(_chosen_z(seg, hidden) - BOARD_Z) < 0.005


@pytest.mark.parametrize("shift", [0.03, -0.03])
def test_a_plane_a_few_cm_off_the_known_one_is_not_it(shift: float) -> None:
    """A board held over the bench is centimetres above it: not the bench."""
    known = _known_bench().copy()
    known[:, 3] -= shift * known[:, 2]  # the plane moved along z by ``shift``
    hidden = _hidden()
    seg = _segment(hidden, CFG, known)
    assert abs(_chosen_z(seg, hidden) - BENCH_Z) < 0.005


def test_the_perceiver_remembers_across_frames_and_forgets() -> None:
    """Through the Perceiver's memory: the spanning bench of one frame is remembered, the
    board taken is not; past ``surface_memory_s`` and after ``reset`` it is gone."""
    from perception.perceiver import Perceiver

    p = Perceiver(CFG)
    whole = _cloud(np.random.default_rng(1))
    first = _segment(whole, CFG, p._known_surfaces(0.0))
    p._remember_surfaces(first, HAND, 0.0)
    p._taken = (first.planes[first.chosen].copy(), 0.0)
    known = p._known_surfaces(0.5)
    assert known is not None and known.shape == (1, 4)
    assert abs(abs(known[0, 2]) - 1.0) < 1e-3  # the bench's plane, not the board's
    # the board taken is never remembered, even on a frame where it is rejected as spanning
    spanning_board = dataclasses.replace(
        first,
        candidates=np.where(
            np.arange(first.candidates.shape[0])[:, None] == first.chosen,
            np.array([kernels.VERDICT_SPANS, *first.candidates[first.chosen, 1:]]),
            first.candidates,
        ),
    )
    p._remember_surfaces(spanning_board, HAND, 0.1)
    known = p._known_surfaces(0.1)
    assert known is not None and known.shape == (1, 4)
    hidden = _hidden()
    assert abs(_chosen_z(_segment(hidden, CFG, p._known_surfaces(0.9)), hidden) - BOARD_Z) < 5e-3
    assert p._known_surfaces(0.1 + CFG.board.surface_memory_s + 0.01) is None
    p.reset()
    assert p._known_surfaces(0.2) is None


def test_memory_zero_turns_it_off() -> None:
    cfg = CFG.replace(board=CFG.board.replace(surface_memory_s=0.0))
    from perception.perceiver import Perceiver

    p = Perceiver(cfg)
    whole = _cloud(np.random.default_rng(1))
    p._remember_surfaces(_segment(whole, cfg, None), HAND, 0.0)
    assert p._known_surfaces(0.0) is None
