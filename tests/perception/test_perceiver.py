"""End-to-end Perceiver: accuracy on synthetic frames, every bad input's status, filters."""

from __future__ import annotations

import numpy as np
import pytest
from synth import INTRINSICS, Scene, angle_deg, make_scene

from perception import (
    DepthFrame,
    Perceiver,
    PerceptionConfig,
    Skeleton,
    Status,
)

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))


def _run(scene: Scene, cfg: PerceptionConfig = CFG, **kw):
    return Perceiver(cfg).update(scene.frame, scene.skeleton, **kw)


def _frame(scene: Scene, depth: np.ndarray) -> DepthFrame:
    return DepthFrame(depth.astype(np.float32), INTRINSICS, scene.frame.world_from_camera, 0.0)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("roll_deg", [-30.0, 0.0, 30.0])
def test_accuracy_under_noise_and_outliers(seed: int, roll_deg: float) -> None:
    sc = make_scene(seed, roll_deg=roll_deg, noise_m=0.0015, dropout=0.02, flying_pixels=0.05)
    r = _run(sc)
    assert r.status is Status.OK
    # ≥ 30 % of the AoI points are outliers (hand, flying pixels): not on the board
    b = sc.board
    q = r.aoi_points - b.center
    on_board = (
        (np.abs(q @ b.normal) < 0.0045)
        & (np.abs(q @ b.a) <= b.half_a + 0.003)
        & (np.abs(q @ b.b) <= b.half_b + 0.003)
    )
    assert 1.0 - on_board.mean() >= 0.3
    assert angle_deg(r.plane.normal, b.normal) < 1.0
    truth = sc.true_grasp_point(CFG.grasp.extension_factor, CFG.grasp.reach_margin_m)
    assert np.linalg.norm(r.grasp.position - truth) < 3e-3
    rot = r.grasp.rotation
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
    assert np.linalg.det(rot) > 0.999
    assert r.forearm is not None and r.hand_sphere is not None and r.aoi is not None
    assert set(r.timings_ms) >= {"skeleton", "crop", "ransac", "segment", "grasp", "total"}


def test_pitched_boards() -> None:
    for seed, pitch in ((10, -20.0), (11, 20.0)):
        sc = make_scene(seed, pitch_deg=pitch)
        r = _run(sc)
        assert r.ok and angle_deg(r.plane.normal, sc.board.normal) < 1.0
        assert np.linalg.norm(r.grasp.position - sc.true_grasp_point()) < 3e-3


def test_deterministic_for_a_seed() -> None:
    sc = make_scene(4, flying_pixels=0.2)
    a, b = _run(sc), _run(sc)
    assert np.array_equal(a.grasp.position, b.grasp.position)
    assert np.array_equal(a.plane.normal, b.plane.normal)
    assert np.array_equal(a.target_points, b.target_points)
    p = Perceiver(CFG)
    first = p.update(sc.frame, sc.skeleton)
    p.reset()
    again = p.update(sc.frame, sc.skeleton)
    assert np.array_equal(first.grasp.position, again.grasp.position)


def test_withheld_hand_not_offered_but_arm_published() -> None:
    r = _run(make_scene(0, offered=False))
    assert r.status is Status.HAND_NOT_OFFERED and r.grasp is None
    assert r.forearm is not None and r.hand_sphere is not None


@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf, -1.0])
def test_no_returns_is_empty_aoi(fill: float) -> None:
    sc = make_scene(0)
    r = Perceiver(CFG).update(_frame(sc, np.full((480, 640), fill)), sc.skeleton)
    assert r.status is Status.EMPTY_AOI and r.forearm is not None


def test_aoi_outside_image_or_behind_camera() -> None:
    sc = make_scene(0)
    wfc = sc.frame.world_from_camera
    for where in (wfc[:3, 3] + 1.5 * wfc[:3, 2] + 3.0 * wfc[:3, 0], wfc[:3, 3] - 0.8 * wfc[:3, 2]):
        u = -where / np.linalg.norm(where)  # pointing at the robot: offered
        skel = Skeleton(elbow=where - 0.35 * u, hand=where - 0.07 * u, stamp_s=0.0)
        r = Perceiver(CFG).update(sc.frame, skel)
        assert r.status is Status.AOI_OUT_OF_VIEW
        assert r.forearm is not None


def test_skeleton_degenerate_and_nan() -> None:
    sc = make_scene(0)
    hand = sc.skeleton.hand
    r = Perceiver(CFG).update(sc.frame, Skeleton(elbow=hand, hand=hand, stamp_s=0.0))
    assert r.status is Status.DEGENERATE_SKELETON
    r = Perceiver(CFG).update(sc.frame, Skeleton(elbow=[np.nan] * 3, hand=hand, stamp_s=0.0))
    assert r.status is Status.NO_SKELETON and r.forearm is None and r.skeleton_rejected


def test_too_small_board() -> None:
    # make_scene's board starts 1.5 cm from the hand point, inside the hand exclusion (its
    # fixed and its hand-scaled radius both turned off)
    cfg = CFG.replace(board=CFG.board.replace(hand_exclusion_m=0.0, hand_exclusion_hands=0.0))
    r = _run(make_scene(2, board_size_m=(0.02, 0.02), hand=False), cfg)
    assert r.status is Status.TARGET_TOO_SMALL and r.grasp is None
    assert r.plane is not None


def test_random_scatter_has_no_plane() -> None:
    sc = make_scene(0)
    rng = np.random.default_rng(0)
    z0 = float(
        (sc.board.center - sc.frame.world_from_camera[:3, 3]) @ sc.frame.world_from_camera[:3, 2]
    )
    depth = z0 + rng.uniform(-0.1, 0.1, (480, 640))
    r = Perceiver(CFG).update(_frame(sc, depth), sc.skeleton)
    assert r.status is Status.NO_PLANE


def test_self_mask_hides_the_board() -> None:
    sc = make_scene(1)
    full = _run(sc)
    mask = np.zeros((480, 640), bool)
    r = _run(sc, self_mask=mask)
    assert np.array_equal(r.grasp.position, full.grasp.position)
    mask[:] = True
    r = _run(sc, self_mask=mask)
    assert r.status is Status.EMPTY_AOI


def test_self_mask_removes_only_masked_points() -> None:
    sc = make_scene(1)
    full = _run(sc)
    wfc = sc.frame.world_from_camera
    pc = (full.aoi_points - wfc[:3, 3]) @ wfc[:3, :3]
    cols = np.round(pc[:, 0] / pc[:, 2] * 525 + 319.5).astype(int)
    mask = np.zeros((480, 640), bool)
    mask[:, : int(np.median(cols))] = True
    r = _run(sc, self_mask=mask)
    assert 0 < len(r.aoi_points) < len(full.aoi_points)
    pc = (r.aoi_points - wfc[:3, 3]) @ wfc[:3, :3]
    cols = np.round(pc[:, 0] / pc[:, 2] * 525 + 319.5).astype(int)
    assert not np.any(mask[0, cols])


def test_wrong_inputs_raise_value_error() -> None:
    sc = make_scene(0)
    p = Perceiver(CFG)
    with pytest.raises(ValueError, match=r"self_mask must be a \(480, 640\) bool"):
        p.update(sc.frame, sc.skeleton, np.zeros((480, 640)))
    with pytest.raises(ValueError, match="frame must be a DepthFrame"):
        p.update(sc.frame.depth_m, sc.skeleton)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="skeleton must be a Skeleton"):
        p.update(sc.frame, (1, 2))  # type: ignore[arg-type]


def test_config_validation_names_field_and_range() -> None:
    with pytest.raises(ValueError, match=r"robot_reference must be a \(3,\)"):
        PerceptionConfig(robot_reference=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"size_m must be a finite number > 0; got -1"):
        CFG.replace(aoi=CFG.aoi.replace(size_m=-1.0))
    with pytest.raises(ValueError, match=r"confidence must be in \(0, 1\)"):
        CFG.replace(ransac=CFG.ransac.replace(confidence=1.0))
    with pytest.raises(ValueError, match=r"depth_max_m must be > depth_min_m"):
        CFG.replace(depth_max_m=0.1)
    with pytest.raises(ValueError, match=r"max_iterations must be an integer >= 1"):
        CFG.replace(ransac=CFG.ransac.replace(max_iterations=0.5))
    with pytest.raises(ValueError, match="sphere must be a bool"):
        CFG.replace(hand=CFG.hand.replace(sphere=1))
    with pytest.raises(TypeError):
        PerceptionConfig((0.0, 0.0, 0.0))  # type: ignore[misc]  # keyword-only


def test_skeleton_outlier_burst_held_over_in_pipeline() -> None:
    sc = make_scene(3)
    p = Perceiver(CFG)
    first = p.update(sc.frame, sc.skeleton)
    assert first.ok and not first.skeleton_rejected
    head = Skeleton(
        elbow=sc.skeleton.elbow, hand=sc.skeleton.hand + np.array([0, 0.25, 0.3]), stamp_s=0.033
    )
    r = p.update(sc.frame, head)
    assert r.skeleton_rejected and r.ok
    np.testing.assert_allclose(r.skeleton.hand, sc.skeleton.hand)
    lost = Skeleton(elbow=[np.nan] * 3, hand=[np.nan] * 3, stamp_s=0.2)
    assert p.update(sc.frame, lost).ok
    lost = Skeleton(elbow=[np.nan] * 3, hand=[np.nan] * 3, stamp_s=0.7)
    assert p.update(sc.frame, lost).status is Status.NO_SKELETON


def test_filters_can_be_switched_off() -> None:
    cfg = CFG.replace(
        filters=CFG.filters.replace(skeleton=False, plane=False),
        hand=CFG.hand.replace(sphere=False),
    )
    sc = make_scene(5)
    r = _run(sc, cfg)
    assert r.ok and r.hand_sphere is None
    lost = Skeleton(elbow=[np.nan] * 3, hand=[np.nan] * 3, stamp_s=0.0)
    assert Perceiver(cfg).update(sc.frame, lost).status is Status.NO_SKELETON


def test_plane_filter_smooths_across_frames() -> None:
    p = Perceiver(CFG)
    normals = [
        p.update(make_scene(6, stamp_s=k / 30).frame, make_scene(6).skeleton).plane.normal
        for k in range(3)
    ]
    assert all(angle_deg(n, normals[0]) < 0.5 for n in normals)
