"""Bench tops, walls and planes filling the AoI are not boards (issue 18).

A hand held 5-15 cm above a bench top, and a wall 3-10 cm behind the hand and board, must give
the board (or a status), never the bench or the wall; a plane filling the AoI with no board is
``NOT_A_BOARD`` (>= 90 %: 280 of 300 measured; the rest get a grasp, inside the AoI); no grasp
ever lies outside the AoI.
"""

from __future__ import annotations

import numpy as np
import pytest
from synth import INTRINSICS, angle_deg, look_at, make_hand_scene

from perception import DepthFrame, FiltersConfig, Perceiver, PerceptionConfig, Skeleton, Status

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0), filters=FiltersConfig(plane=False))


def _check_board_or_not(sc, r) -> None:
    """An OK result is the board (never the bench or wall); a miss is a status."""
    assert r.ok or r.grasp is None
    if r.ok:
        assert angle_deg(r.plane.normal, sc.board.normal) < 3.0  # the board's plane, not the other
        g = r.grasp.position
        assert float(np.linalg.norm(g - sc.true_grasp_point_in(r.aoi))) < 0.01
        assert np.all(np.abs(g - r.aoi.center) <= r.aoi.half_size + 1e-12)


@pytest.mark.parametrize("below", [0.05, 0.07, 0.09, 0.10, 0.11, 0.13, 0.15])
def test_hand_above_the_bench_gives_the_board(below: float) -> None:
    oks = 0
    for seed in range(400, 420):
        sc = make_hand_scene(seed, bench_below_m=below)
        r = Perceiver(CFG).update(sc.frame, sc.skeleton)
        _check_board_or_not(sc, r)
        oks += r.ok
    assert oks >= 17


def test_a_bench_cut_into_pieces_leaves_rounds_for_the_board() -> None:
    """Bands of pixels without a return (the robot's arm, self-filtered) cut the bench top
    10 cm below the hand into pieces. A rejected plane takes its whole slab: its pieces do
    not fill every candidate round and crowd the board out (the board's pixels stay whole)."""
    oks = 0
    for seed in range(400, 420):
        sc = make_hand_scene(seed, bench_below_m=0.10)
        k, pose = sc.frame.intrinsics, sc.frame.world_from_camera
        rows, cols = np.mgrid[0 : k.height, 0 : k.width]
        z = sc.frame.depth_m.astype(np.float64)
        rays = np.stack([(cols - k.cx) / k.fx, (rows - k.cy) / k.fy, np.ones(z.shape)], -1)
        world = (rays * z[..., None]) @ pose[:3, :3].T + pose[:3, 3]
        on_board = np.abs((world - sc.board.center) @ sc.board.normal) < 0.02
        bands = (cols % 40 < 6) | (rows % 40 < 6)
        mask = bands & ~on_board & (z > 0)
        r = Perceiver(CFG).update(sc.frame, sc.skeleton, self_mask=mask)
        _check_board_or_not(sc, r)
        oks += r.ok
    assert oks >= 17, oks


@pytest.mark.parametrize("behind", [0.03, 0.06, 0.1])
def test_wall_behind_gives_the_board(behind: float) -> None:
    oks = 0
    for seed in range(500, 520):
        sc = make_hand_scene(seed, wall_behind_m=behind)
        r = Perceiver(CFG).update(sc.frame, sc.skeleton)
        _check_board_or_not(sc, r)
        oks += r.ok
    assert oks >= 17


def test_the_paper_takes_the_bench() -> None:
    """With the selection off (the largest plane is the board) the bench wins often: the
    frames above are not easy ones."""
    paper = CFG.replace(board=CFG.board.replace(selection=False))
    wrong = 0
    for seed in range(400, 420):
        sc = make_hand_scene(seed, bench_below_m=0.08)
        r = Perceiver(paper).update(sc.frame, sc.skeleton)
        wrong += (not r.ok) or angle_deg(r.plane.normal, sc.board.normal) > 3.0
    assert wrong >= 5, wrong


def _plane_frame(rng: np.random.Generator):
    """A plane through the AoI's central region (within 5 cm of its centre: it cuts opposite
    faces), random normal, seen from 0.6-2 m, Kinect-like noise; no board, no hand."""
    elbow = np.array([rng.uniform(-0.2, 0.2), 0.8, 1.0])
    u = np.array([rng.uniform(-0.3, 0.3), -1.0, rng.uniform(-0.3, 0.3)])
    u /= np.linalg.norm(u)
    hand = elbow + rng.uniform(0.25, 0.3) * u
    center = hand + 0.07 * u
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    point = center + rng.uniform(-0.05, 0.05) * n
    view = rng.normal(size=3)
    view /= np.linalg.norm(view)
    if abs(view @ n) < 0.5:  # not within 30° of edge-on
        view = view + np.sign(view @ n or 1.0) * n
        view /= np.linalg.norm(view)
    eye = center + rng.uniform(0.6, 2.0) * view
    wfc = look_at(eye, center + rng.normal(0, 0.03, 3))
    cols, rows = np.meshgrid(np.arange(INTRINSICS.width), np.arange(INTRINSICS.height))
    rays = (
        np.stack(
            [
                (cols - INTRINSICS.cx) / INTRINSICS.fx,
                (rows - INTRINSICS.cy) / INTRINSICS.fy,
                0 * cols + 1.0,
            ],
            -1,
        )
        @ wfc[:3, :3].T
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((point - eye) @ n) / (rays @ n)
    t = np.where(t > 0, t, 0.0)
    depth = t + rng.normal(0.0, 1.0, t.shape) * 0.0015 * t * t
    depth[t == 0] = 0.0
    frame = DepthFrame(depth.astype(np.float32), INTRINSICS, wfc, 0.0)
    return frame, Skeleton(elbow=elbow, hand=hand, stamp_s=0.0)


def test_fuzz_planes_filling_the_aoi_are_not_boards() -> None:
    rng = np.random.default_rng(18)
    counts: dict[Status, int] = {}
    for i in range(300):
        frame, skel = _plane_frame(rng)
        r = Perceiver(CFG, rng=np.random.default_rng(i)).update(frame, skel)
        counts[r.status] = counts.get(r.status, 0) + 1
        if r.grasp is not None:  # never outside the AoI
            assert np.all(np.abs(r.grasp.position - r.aoi.center) <= r.aoi.half_size + 1e-12)
    print(f"\n{ {s.name: k for s, k in counts.items()} }")
    # measured: 280 NOT_A_BOARD, 20 OK of 300 (the OK ones' grasps inside the AoI); 287 and 13
    # with the fixed 4 cm hand tolerances (board.hand_scaled_tolerances=False)
    assert counts.get(Status.NOT_A_BOARD, 0) >= 270, counts


def test_paper_switches_are_validated_and_change_the_result() -> None:
    with pytest.raises(ValueError, match=r"rule must be one of 'far_edge', 'nearest_point'"):
        CFG.replace(grasp=CFG.grasp.replace(rule="nearest"))
    for section, name in (("ransac", "local_optimisation"), ("board", "selection")):
        with pytest.raises(ValueError, match=f"{name} must be a bool"):
            CFG.replace(**{section: getattr(CFG, section).replace(**{name: 1})})
    with pytest.raises(ValueError, match=r"candidates must be an integer in \[1, 8\]"):
        CFG.replace(board=CFG.board.replace(candidates=0))
    sc = make_hand_scene(7, board_size_m=(0.12, 0.08), camera_distance_m=1.2)
    ours = Perceiver(CFG).update(sc.frame, sc.skeleton)
    nearest = Perceiver(CFG.replace(grasp=CFG.grasp.replace(rule="nearest_point"))).update(
        sc.frame, sc.skeleton
    )
    assert ours.ok and nearest.ok
    # eq. 7 verbatim returns one of the target points, unconditioned
    assert np.any(np.all(nearest.target_points == nearest.grasp.position, axis=1))
    assert not np.array_equal(ours.grasp.position, nearest.grasp.position)
    plain = Perceiver(CFG.replace(ransac=CFG.ransac.replace(local_optimisation=False))).update(
        sc.frame, sc.skeleton
    )
    assert plain.ok and not np.array_equal(plain.plane.normal, ours.plane.normal)
