"""Plane coefficient filter."""

from __future__ import annotations

import numpy as np

from perception import Plane, PlaneFilter


def _plane(angle_deg: float, offset: float) -> Plane:
    a = np.deg2rad(angle_deg)
    return Plane(normal=[np.sin(a), 0, np.cos(a)], offset=offset, inlier_count=100)


def test_smooths_small_changes_and_aligns_sign() -> None:
    f = PlaneFilter(smoothing=0.5, reset_angle_deg=10.0, reset_offset_m=0.02)
    f.update(_plane(0.0, -1.0), np.array([0, 0, 1.0]))
    flipped = Plane(normal=-_plane(2.0, -1.0).normal, offset=1.0, inlier_count=100)
    out = f.update(flipped, np.array([0, 0, 1.0]))
    assert out.normal[2] > 0
    assert 0.5 < np.degrees(np.arccos(out.normal[2])) < 1.5


def test_resets_when_board_moves() -> None:
    f = PlaneFilter(smoothing=0.5, reset_angle_deg=10.0, reset_offset_m=0.02)
    f.update(_plane(0.0, -1.0), np.array([0, 0, 1.0]))
    out = f.update(_plane(30.0, -1.0), np.array([0, 0, 1.0]))
    np.testing.assert_allclose(out.normal, _plane(30.0, -1.0).normal)
    out = f.update(_plane(30.0, -1.2), np.array([0, 0, 1.2]))
    assert out.offset == -1.2
    f.reset()
    out = f.update(_plane(5.0, -1.0), np.array([0, 0, 1.0]))
    np.testing.assert_allclose(out.normal, _plane(5.0, -1.0).normal)
