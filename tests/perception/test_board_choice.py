"""The board, not the hand holding it (issue 18): rounded-palm frames pinching 60-160 mm boards.

Frames from ``synth.make_hand_scene``: a rounded palm (an ellipsoid), a thumb and a finger
pinching the board's near edge, the wrist; random board size and tilt; camera 0.9-1.5 m away,
never within 30° of edge-on; Kinect-like noise 1.5 mm·z². The grasp reference is the README's
far-edge rule on the part of the board inside the AoI (``HandScene.true_grasp_point_in``): a
160 mm board held at the hand reaches past the 20 cm AoI, and the grasp always lies inside it.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np
import pytest
from synth import HandScene, angle_deg, make_hand_scene

from perception import FiltersConfig, Perceiver, PerceptionConfig, Status

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0), filters=FiltersConfig(plane=False))
FRAMES = 120


@functools.lru_cache(maxsize=64)
def _scene(seed: int, **scene) -> HandScene:
    """``make_hand_scene``, each frame synthesised once for the tests that share it (the same
    30 seeds at 0.9 m, the small boards' 30): synthesis, not perception, is most of their time.
    The depth is read-only, so no test can change a frame another one reads."""
    sc = make_hand_scene(seed, **scene)
    sc.frame.depth_m.flags.writeable = False
    return sc


@pytest.fixture(scope="module", autouse=True)
def _drop_scenes() -> Iterator[None]:
    yield
    _scene.cache_clear()


def _errors(cfg: PerceptionConfig, seeds: range, **scene) -> tuple[np.ndarray, np.ndarray]:
    normal, grasp = [], []
    for seed in seeds:
        sc = _scene(seed, **scene)
        r = Perceiver(cfg).update(sc.frame, sc.skeleton)
        assert r.status is Status.OK, (seed, r.status)
        assert r.grasp is not None and r.plane is not None and r.aoi is not None
        normal.append(angle_deg(r.plane.normal, sc.board.normal))
        grasp.append(1e3 * float(np.linalg.norm(r.grasp.position - sc.true_grasp_point_in(r.aoi))))
    return np.array(normal), np.array(grasp)


def test_rounded_palm_frames_meet_the_accuracy_goal() -> None:
    """Normal p95 <= 1° and grasp p95 <= 5 mm over 60-160 x 50-120 mm boards."""
    normal, grasp = _errors(CFG, range(FRAMES))
    print(
        f"\nnormal p50 {np.median(normal):.2f} p95 {np.percentile(normal, 95):.2f} "
        f"max {normal.max():.2f} deg; grasp p50 {np.median(grasp):.1f} "
        f"p95 {np.percentile(grasp, 95):.1f} max {grasp.max():.1f} mm"
    )
    assert np.percentile(normal, 95) <= 1.0
    assert np.percentile(grasp, 95) <= 5.0
    assert normal.max() < 3.0  # no frame takes the palm for the board


@pytest.mark.parametrize("size", [(0.06, 0.05), (0.08, 0.06)])
def test_small_boards_are_not_the_palm(size: tuple[float, float]) -> None:
    """The issue's failure: a 60-90 mm board pinched by a palm whose face lies in the board's
    direction (palm roll 0°), where the palm is the largest plane in the AoI. No frame gets
    the palm's normal (several degrees off); on its own a 60 x 50 mm board at 1.5 m, 60°
    from face-on, with σ = 3.4 mm of depth noise has a normal p95 near 1.3° (noise-limited:
    ~180 pixels over 5 cm), so the small-board bound here is 1.5°."""
    normal, grasp = _errors(CFG, range(200, 230), board_size_m=size, palm_roll_deg=0.0)
    assert normal.max() < 3.0, normal
    assert np.percentile(normal, 95) <= 1.5, normal
    assert np.percentile(grasp, 95) <= 5.0, grasp


def test_the_paper_takes_the_palm_where_ours_does_not() -> None:
    """The switch off (the paper's largest plane) fails on these frames: the selection is what
    makes the difference, not the frames being easy."""
    paper = CFG.replace(board=CFG.board.replace(selection=False))
    seeds = range(200, 230)
    bad = 0
    for seed in seeds:
        sc = _scene(seed, board_size_m=(0.06, 0.05), palm_roll_deg=0.0)
        r = Perceiver(paper).update(sc.frame, sc.skeleton)
        if not r.ok or angle_deg(r.plane.normal, sc.board.normal) > 3.0:
            bad += 1
    assert bad >= 5, bad


@pytest.mark.parametrize("distance", [0.9, 1.5])
def test_both_camera_distances(distance: float) -> None:
    """Per distance over 30 frames (the 1.5 m frames have σ = 3.4 mm: their normal p95
    measured 1.05°, so 1.25° here; the mixed set above holds the 1° goal)."""
    normal, grasp = _errors(CFG, range(300, 330), camera_distance_m=distance)
    assert np.percentile(normal, 95) <= 1.25
    assert np.percentile(grasp, 95) <= 5.0


def test_strided_sampling_keeps_the_accuracy_of_every_pixel() -> None:
    """At 0.9 m the crop samples every other pixel (a quarter of the points) and finds the
    grasp's edge point again at full resolution: per frame the grasp is within 2 mm of the
    every-pixel one, and the p95 errors within 0.5 mm and 0.2°."""
    full = CFG.replace(aoi=CFG.aoi.replace(sample_spacing_m=0.0))
    seeds = range(300, 330)
    n_s, g_s = _errors(CFG, seeds, camera_distance_m=0.9)
    n_f, g_f = _errors(full, seeds, camera_distance_m=0.9)
    strided = fine = 0
    for seed in seeds:
        sc = _scene(seed, camera_distance_m=0.9)
        a = Perceiver(CFG).update(sc.frame, sc.skeleton)
        b = Perceiver(full).update(sc.frame, sc.skeleton)
        assert a.grasp is not None and b.grasp is not None
        strided += a.target_points.shape[0]
        fine += b.target_points.shape[0]
        assert np.linalg.norm(a.grasp.position - b.grasp.position) < 0.002, seed
    assert strided < 0.35 * fine  # it did sample: about a quarter of the board's points
    assert np.percentile(g_s, 95) <= np.percentile(g_f, 95) + 0.5
    assert np.percentile(n_s, 95) <= np.percentile(n_f, 95) + 0.2


def test_candidates_are_reported_and_the_board_reaches_furthest() -> None:
    """The segment carries one row per plane candidate; the chosen one reaches furthest of
    the accepted ones."""
    from perception import _segment_kernels as kernels
    from perception import aoi_box, crop_aoi, segment_board

    sc = make_hand_scene(3, board_size_m=(0.07, 0.06), palm_roll_deg=0.0)
    sk = sc.skeleton
    box = aoi_box(
        sk.elbow,
        sk.hand,
        CFG.aoi.size_m,
        CFG.aoi.offset_m,
        np.array(CFG.world_up),
        CFG.aoi.max_vertical_offset_m,
    )
    cloud = crop_aoi(sc.frame, box, CFG.depth_min_m, CFG.depth_max_m)
    assert cloud is not None
    seg = segment_board(
        cloud,
        CFG,
        np.random.default_rng(0),
        box=box,
        elbow=sk.elbow,
        hand=sk.hand,
        camera_origin=sc.frame.world_from_camera[:3, 3].copy(),
    )
    assert seg is not None and seg.status is Status.OK and seg.candidates is not None
    rows = seg.candidates[~np.isnan(seg.candidates[:, 0])]
    assert 1 <= len(rows) <= CFG.board.candidates
    boards = rows[rows[:, 0] == kernels.VERDICT_BOARD]
    chosen = int(np.count_nonzero(seg.mask))
    assert chosen == int(boards[np.argmax(boards[:, 3]), 1])
    assert angle_deg(seg.normal, sc.board.normal) < 1.0
