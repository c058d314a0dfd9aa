"""Forearm capsule, hand sphere, the offered cue and the skeleton outlier filter."""

from __future__ import annotations

import numpy as np

from perception import (
    Skeleton,
    SkeletonFilter,
    forearm_capsule,
    hand_offered,
    hand_sphere,
    is_degenerate,
)

ELBOW = np.array([0.0, 0.8, 1.0])
HAND = np.array([0.0, 0.52, 1.05])


def test_capsule_and_sphere() -> None:
    cap = forearm_capsule(ELBOW, HAND, 0.05)
    np.testing.assert_allclose(cap.p0, ELBOW)
    np.testing.assert_allclose(cap.p1, HAND)
    assert cap.radius_m == 0.05
    sph = hand_sphere(ELBOW, HAND, 0.06, 0.02)
    assert sph is not None
    u = (HAND - ELBOW) / np.linalg.norm(HAND - ELBOW)
    np.testing.assert_allclose(sph.center, HAND + 0.02 * u)
    assert hand_sphere(HAND, HAND, 0.06, 0.02) is None


def test_cue_accepts_offered_and_rejects_withheld() -> None:
    robot = np.zeros(3)
    assert hand_offered(ELBOW, HAND, robot)
    assert not hand_offered(HAND, ELBOW, robot)  # hand pulled back toward the body
    assert not hand_offered(ELBOW, ELBOW, robot)  # equal distance: not offered


def test_degenerate() -> None:
    assert is_degenerate(HAND, HAND, 0.05)
    assert is_degenerate(HAND, HAND + 0.01, 0.05)
    assert not is_degenerate(ELBOW, HAND, 0.05)
    assert is_degenerate(ELBOW, np.full(3, np.nan), 0.05)


def _skel(elbow: np.ndarray, hand: np.ndarray, t: float) -> Skeleton:
    return Skeleton(elbow=elbow, hand=hand, stamp_s=t)


def _filter() -> SkeletonFilter:
    return SkeletonFilter(max_jump_m=0.15, hold_s=0.5, smoothing=1.0, max_burst_frames=3)


def test_outlier_bursts_rejected_and_held() -> None:
    head = HAND + np.array([0.0, 0.2, 0.35])  # the tracker puts the hand in the head
    for burst in (1, 2, 3):
        f = _filter()
        dt = 1 / 30
        out, rej = f.update(_skel(ELBOW, HAND, 0.0))
        assert not rej
        for k in range(1, burst + 1):
            out, rej = f.update(_skel(ELBOW, head, k * dt))
            assert rej and out is not None
            np.testing.assert_allclose(out.hand, HAND)
        out, rej = f.update(_skel(ELBOW, HAND, (burst + 1) * dt))
        assert not rej
        np.testing.assert_allclose(out.hand, HAND)


def test_persistent_move_is_reacquired() -> None:
    f = _filter()
    f.update(_skel(ELBOW, HAND, 0.0))
    moved_e, moved_h = ELBOW + np.array([0.3, 0, 0]), HAND + np.array([0.3, 0, 0])
    rejected = []
    for k in range(1, 6):
        out, rej = f.update(_skel(moved_e, moved_h, k / 30))
        rejected.append(rej)
    assert rejected == [True, True, True, False, False]
    np.testing.assert_allclose(out.hand, moved_h)


def test_dropout_held_then_lost() -> None:
    f = _filter()
    f.update(_skel(ELBOW, HAND, 0.0))
    nan = np.full(3, np.nan)
    out, rej = f.update(_skel(ELBOW, nan, 0.3))
    assert rej and out is not None
    np.testing.assert_allclose(out.hand, HAND)
    out, rej = f.update(_skel(nan, nan, 0.6))
    assert rej and out is None
    out, rej = f.update(_skel(ELBOW, HAND + 0.5, 0.7))  # stale history: accepted fresh
    assert not rej
    np.testing.assert_allclose(out.hand, HAND + 0.5)


def test_ema_smoothing_and_reset() -> None:
    f = SkeletonFilter(max_jump_m=0.15, hold_s=0.5, smoothing=0.5, max_burst_frames=3)
    f.update(_skel(ELBOW, HAND, 0.0))
    out, _ = f.update(_skel(ELBOW, HAND + np.array([0.02, 0, 0]), 0.1))
    np.testing.assert_allclose(out.hand, HAND + np.array([0.01, 0, 0]))
    f.reset()
    out, _ = f.update(_skel(ELBOW, HAND + np.array([0.02, 0, 0]), 0.2))
    np.testing.assert_allclose(out.hand, HAND + np.array([0.02, 0, 0]))


def test_stamp_going_back_resets() -> None:
    f = _filter()
    f.update(_skel(ELBOW, HAND, 5.0))
    out, rej = f.update(_skel(ELBOW + 1.0, HAND + 1.0, 0.0))
    assert not rej
    np.testing.assert_allclose(out.elbow, ELBOW + 1.0)
