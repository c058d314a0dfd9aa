"""Boards seen nearly edge-on (issue 16): a sliver of thin pixels, found by its shape.

A board within a few degrees of edge-on to the camera shows a sliver one or two pixels
wide, broken by the sensor's dropout next to depth jumps; RANSAC seldom draws three of its
points and a plane through the camera cannot be told from any band of pixels by its
inliers (``PerceptionConfig.board.edge_on``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from synth import angle_deg, make_hand_scene

from perception import FiltersConfig, Perceiver, PerceptionConfig, Status
from perception import _segment_kernels as kernels
from perception.segment import BoardSegment

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0), filters=FiltersConfig(plane=False))
ORIGIN = np.zeros(3)


def _cloud(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (N, 3), rows, cols of the finite pixels of a depth grid (points straight
    ahead of the origin along +z at the pixel's depth, 2 mm apart)."""
    rows, cols = np.nonzero(np.isfinite(depth))
    z = depth[rows, cols]
    pts = np.column_stack([cols * 0.002, rows * 0.002, z])
    return pts, rows.astype(np.int64), cols.astype(np.int64)


def test_thin_pixels_are_slivers_not_surfaces() -> None:
    depth = np.full((40, 60), np.nan)
    depth[5:25, 5:25] = 1.0  # a surface seen from the front, 20 px across
    for k in range(30):  # a 1-pixel sliver whose depth runs away along it
        depth[30 + k // 10, 30 + k] = 1.2 + 0.04 * k
    depth[10:12, 40:58] = 1.5  # a 2-pixel band: thin across
    pts, rows, cols = _cloud(depth)
    thin = kernels.thin_pixels(pts, rows, cols, ORIGIN, 0.03, 3, np.ones(len(pts), bool))
    surface = (rows >= 5) & (rows < 25) & (cols >= 5) & (cols < 25)
    interior = surface & (rows >= 8) & (rows < 22) & (cols >= 8) & (cols < 22)
    assert not thin[interior].any()
    assert thin[rows >= 30].all()  # the sliver
    assert thin[(rows >= 10) & (rows < 12) & (cols >= 40)].all()  # the band


@pytest.mark.parametrize("link", [1, 2, 4])
def test_linked_labels_match_connected_components_of_the_chebyshev_graph(link: int) -> None:
    rng = np.random.default_rng(link)
    rows = np.repeat(np.arange(30), 30)
    cols = np.tile(np.arange(30), 30)
    keep = rng.random(900) < 0.12
    labels, k = kernels.linked_labels(rows, cols, keep, link)
    idx = np.flatnonzero(keep)
    d = np.maximum(
        np.abs(rows[idx, None] - rows[None, idx]), np.abs(cols[idx, None] - cols[None, idx])
    )
    n, ref = connected_components(coo_matrix(d <= link), directed=False)
    assert k == n and np.all(labels[~keep] == -1)
    # the same partition, numbered by each component's first point
    pairs = set(zip(labels[idx].tolist(), ref.tolist(), strict=True))
    assert len(pairs) == n
    firsts = [int(np.flatnonzero(labels == c)[0]) for c in range(k)]
    assert firsts == sorted(firsts)


def _edge_on_frames(cfg: PerceptionConfig, seeds: range) -> list[tuple[Status, float, float]]:
    out = []
    for seed in seeds:
        sc = make_hand_scene(
            seed,
            min_view_angle_deg=86.0,
            max_view_angle_deg=89.0,
            edge_dropout=0.5,
            camera_distance_m=1.2,
        )
        r = Perceiver(cfg).update(sc.frame, sc.skeleton)
        if not r.ok or r.plane is None or r.grasp is None or r.aoi is None:
            out.append((r.status, np.inf, np.inf))
            continue
        normal = angle_deg(r.plane.normal, sc.board.normal)
        grasp = float(np.linalg.norm(r.grasp.position - sc.true_grasp_point_in(r.aoi)))
        out.append((r.status, normal, grasp))
    return out


def test_edge_on_boards_are_found_where_the_planes_miss_them() -> None:
    """Rounded-palm frames with the camera 86-89° from the board normal at 1.2 m and 50 %
    edge dropout: with the edge-on candidate half of them get the board (normal within 5°,
    grasp within 3 cm; measured 10 of 20), without it none (the palm, a finger or part of
    the sliver)."""
    seeds = range(20)
    good = lambda rs: sum(n < 5.0 and g < 0.03 for _, n, g in rs)  # noqa: E731
    ours = good(_edge_on_frames(CFG, seeds))
    off = good(_edge_on_frames(CFG.replace(board=CFG.board.replace(edge_on=False)), seeds))
    assert ours >= 8, ours
    assert off <= 2, off


def test_the_frames_away_from_edge_on_are_unchanged() -> None:
    """The candidate is looked for after the planes, among points no candidate took: on the
    accuracy frames (never within 30° of edge-on) the results are the same without it."""
    off = CFG.replace(board=CFG.board.replace(edge_on=False))
    for seed in range(40):
        sc = make_hand_scene(seed)
        a = Perceiver(CFG).update(sc.frame, sc.skeleton)
        b = Perceiver(off).update(sc.frame, sc.skeleton)
        assert a.status is b.status, seed
        if a.grasp is not None and b.grasp is not None:
            assert np.allclose(a.grasp.position, b.grasp.position), seed


def _segment(normal: np.ndarray, reach: float) -> BoardSegment:
    info = np.full((1, kernels.INFO_COLUMNS), np.nan)
    info[0, 3] = reach
    return BoardSegment(
        mask=np.zeros(0, bool),
        normal=np.asarray(normal, float),
        offset=0.0,
        in_plane=np.zeros((3, 2)),
        candidates=info,
        chosen=0,
    )


def test_a_board_missed_for_a_moment_is_not_replaced_by_a_surface_reaching_less_far() -> None:
    p = Perceiver(CFG)
    board = _segment([0.0, 0.0, 1.0], 0.15)
    hand = _segment([1.0, 0.0, 0.0], 0.04)  # turned 90°, reaching less far
    assert not p._board_lost(board, 0.0)
    assert p._board_lost(hand, 0.1)  # within board.switch_hold_s
    assert p._board_lost(hand, 0.25)
    assert not p._board_lost(board, 0.3)  # the board again
    assert not p._board_lost(_segment([0.0, 0.2, 1.0], 0.14), 0.35)  # turned a little
    assert not p._board_lost(_segment([1.0, 0.0, 0.0], 0.2), 0.4)  # reaching further
    assert not p._board_lost(hand, 0.8)  # the last board was 0.4 s ago: taken
    off = Perceiver(CFG.replace(board=CFG.board.replace(switch_hold_s=0.0)))
    assert not off._board_lost(board, 0.0) and not off._board_lost(hand, 0.1)
