"""The AoI grows along a board it cuts (``aoi.grow_m``): the paper's cube on the first frame,
the cut face moved out on the next ones while the board reaches it, so the grasp lies on the
board's real edge, not on the cube's face."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synth import HandScene, make_hand_scene

from perception import DepthFrame, Perceiver, PerceptionConfig, Skeleton, Status

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
DT = 1.0 / 30.0


def _at(sc: HandScene, k: int) -> tuple[DepthFrame, Skeleton]:
    """The scene's frame and skeleton stamped as the k-th frame (the person holds still)."""
    frame = dataclasses.replace(sc.frame, stamp_s=k * DT)
    return frame, dataclasses.replace(sc.skeleton, stamp_s=k * DT)


def _corners(box) -> tuple[np.ndarray, np.ndarray]:
    return box.center - box.half_size, box.center + box.half_size


@pytest.mark.parametrize("seed", range(4))
def test_a_long_board_cut_by_the_cube_is_read_whole_from_the_next_frame(seed: int) -> None:
    # 16 cm long (the largest built-in board), held at its near edge: it runs ~20 cm past
    # the hand point, the cube only ~17 cm.
    sc = make_hand_scene(seed, board_size_m=(0.16, 0.08), tilt_deg=10.0)
    p = Perceiver(CFG)
    first = p.update(*_at(sc, 0))
    assert first.status is Status.OK
    assert not sc.inside_box(first.aoi)  # the cube cut the board
    # the first grasp is on the part of the board inside the cube (its face)
    cut = sc.true_grasp_point_in(first.aoi, CFG.grasp.extension_factor, CFG.grasp.reach_margin_m)
    assert np.linalg.norm(first.grasp.position - cut) < 4e-3
    frame, skel = _at(sc, 1)
    expected = p.expected_aoi(skel)
    second = p.update(frame, skel)
    assert second.status is Status.OK
    # what a window sensor is told to measure is what the update crops
    np.testing.assert_array_equal(expected.center, second.aoi.center)
    np.testing.assert_array_equal(expected.half_size, second.aoi.half_size)
    lo0, hi0 = _corners(first.aoi)
    lo1, hi1 = _corners(second.aoi)
    moved = np.concatenate([lo0 - lo1, hi1 - hi0])
    # only faces moved out, each by grow_m, and at least one
    assert np.all((np.abs(moved) < 1e-12) | (np.abs(moved - CFG.aoi.grow_m) < 1e-12))
    assert np.count_nonzero(moved) >= 1
    assert sc.inside_box(second.aoi)
    truth = sc.true_grasp_point(CFG.grasp.extension_factor, CFG.grasp.reach_margin_m)
    assert np.linalg.norm(second.grasp.position - truth) < 4e-3
    # the board's far end is now seen: its points reach past the cube's face
    assert np.linalg.norm(second.grasp.position - first.grasp.position) > 0.01
    # and the grown AoI holds while the board still reaches past the cube
    third = p.update(*_at(sc, 2))
    np.testing.assert_array_equal(third.aoi.half_size, second.aoi.half_size)


def test_grow_zero_keeps_the_papers_cube() -> None:
    sc = make_hand_scene(0, board_size_m=(0.16, 0.08), tilt_deg=10.0)
    cfg = CFG.replace(aoi=CFG.aoi.replace(grow_m=0.0))
    p = Perceiver(cfg)
    first = p.update(*_at(sc, 0))
    second = p.update(*_at(sc, 1))
    assert first.ok and second.ok
    np.testing.assert_array_equal(first.aoi.half_size, second.aoi.half_size)
    np.testing.assert_array_equal(first.aoi.center, second.aoi.center)
    assert not sc.inside_box(second.aoi)


@pytest.mark.parametrize("seed", range(3))
def test_a_board_inside_the_cube_grows_nothing(seed: int) -> None:
    sc = make_hand_scene(seed, board_size_m=(0.07, 0.06), tilt_deg=10.0)
    p = Perceiver(CFG)
    first = p.update(*_at(sc, 0))
    assert first.ok and sc.inside_box(first.aoi)
    second = p.update(*_at(sc, 1))
    np.testing.assert_array_equal(first.aoi.half_size, second.aoi.half_size)
    np.testing.assert_array_equal(first.aoi.center, second.aoi.center)


def test_the_growth_ends_with_the_offer() -> None:
    sc = make_hand_scene(1, board_size_m=(0.16, 0.08), tilt_deg=10.0)
    # the skeleton filter off: a "mine!" skeleton right after the offer is taken as it is
    p = Perceiver(CFG.replace(filters=CFG.filters.replace(skeleton=False)))
    cube = p.update(*_at(sc, 0)).aoi
    assert not np.array_equal(p.update(*_at(sc, 1)).aoi.half_size, cube.half_size)
    p.reset()
    frame, skel = _at(sc, 2)
    np.testing.assert_array_equal(p.expected_aoi(skel).half_size, cube.half_size)
    p.update(*_at(sc, 3))
    assert not np.array_equal(p.expected_aoi(skel).half_size, cube.half_size)
    # "mine!": the elbow nearer the robot than the hand
    mine = dataclasses.replace(skel, elbow=skel.hand, hand=skel.elbow)
    assert p.update(frame, mine).status is Status.HAND_NOT_OFFERED
    np.testing.assert_array_equal(p.expected_aoi(skel).half_size, cube.half_size)


def test_a_frame_without_a_board_returns_to_the_cube() -> None:
    sc = make_hand_scene(2, board_size_m=(0.16, 0.08), tilt_deg=10.0)
    p = Perceiver(CFG)
    cube = p.update(*_at(sc, 0)).aoi
    grown = p.update(*_at(sc, 1)).aoi
    assert not np.array_equal(grown.half_size, cube.half_size)
    frame, skel = _at(sc, 2)
    blank = dataclasses.replace(frame, depth_m=np.zeros_like(frame.depth_m))
    r = p.update(blank, skel)  # nothing measured: no board taken on the grown AoI
    assert r.status is Status.EMPTY_AOI
    np.testing.assert_array_equal(r.aoi.half_size, grown.half_size)
    np.testing.assert_array_equal(p.expected_aoi(skel).half_size, cube.half_size)
    # the next frame with the board grows it again
    p.update(*_at(sc, 3))
    np.testing.assert_array_equal(p.expected_aoi(skel).half_size, grown.half_size)


def test_without_board_selection_nothing_grows() -> None:
    """The paper's largest plane may be a bench top: the AoI is grown only along a board the
    selection chose as held."""
    sc = make_hand_scene(0, board_size_m=(0.16, 0.08), tilt_deg=10.0)
    p = Perceiver(CFG.replace(board=CFG.board.replace(selection=False)))
    first = p.update(*_at(sc, 0))
    second = p.update(*_at(sc, 1))
    assert first.status is Status.OK and not sc.inside_box(first.aoi)
    np.testing.assert_array_equal(first.aoi.half_size, second.aoi.half_size)
