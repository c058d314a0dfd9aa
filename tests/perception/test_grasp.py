"""Grasp frame: orthonormal right-handed axes, eq. 7 against a k-d tree, fallbacks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from synth import INTRINSICS, look_at

from perception import Plane, grasp_axes, grasp_frame, grasp_query_point

vec = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3).map(np.array)


@settings(max_examples=150, deadline=None)
@given(normal=vec, elbow=vec, hand=vec, cam=vec, centroid=vec)
def test_axes_orthonormal_right_handed(normal, elbow, hand, cam, centroid) -> None:
    if np.linalg.norm(normal) < 1e-3 or np.linalg.norm(hand - elbow) < 1e-3:
        return
    r = grasp_axes(normal, elbow, hand, cam * 3, centroid)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) > 0.999
    n = normal / np.linalg.norm(normal)
    assert abs(abs(r[:, 0] @ n) - 1.0) < 1e-9  # x is the plane normal
    if r[:, 0] @ (cam * 3 - centroid) != 0:
        assert r[:, 0] @ (cam * 3 - centroid) >= 0  # pointing toward the camera
    u = (hand - elbow) / np.linalg.norm(hand - elbow)
    if np.linalg.norm(u - (u @ n) * n) >= 0.1:  # not the fallback: z follows the forearm
        assert r[:, 2] @ u > 0


def test_forearm_along_normal_uses_named_fallback() -> None:
    r = grasp_axes(
        np.array([0, 0, 1.0]),
        np.zeros(3),
        np.array([0, 0, 0.3]),
        np.array([0, 0, 2.0]),
        np.array([0.1, 0, 0.3]),
    )
    np.testing.assert_allclose(r[:, 2], [1, 0, 0], atol=1e-12)  # hand → centroid, in plane
    r = grasp_axes(
        np.array([0, 0, 1.0]),
        np.zeros(3),
        np.array([0, 0, 0.3]),
        np.array([0, 0, 2.0]),
        np.array([0, 0, 0.3]),
    )
    assert abs(r[:, 2] @ [0, 0, 1]) < 1e-12 and np.linalg.det(r) > 0.999


def test_query_reaches_beyond_board() -> None:
    plane = Plane(normal=[0, 0, 1], offset=0.0, inlier_count=1)
    board = np.column_stack([np.random.default_rng(0).uniform(-0.5, 0.5, (500, 2)), np.zeros(500)])
    z = np.array([1.0, 0, 0])
    q = grasp_query_point(
        plane, np.array([-0.3, 0, 0.1]), np.array([0.0, 0, 0.1]), z, board, 1.5, 0.01
    )
    assert q[0] >= board[:, 0].max() + 0.01 - 1e-12 and abs(q[2]) < 1e-12


def test_grasp_point_is_the_nearest_edge_point_for_a_grid_board() -> None:
    cam = look_at(np.array([0.0, 0.0, 1.5]), np.zeros(3), up=np.array([0.0, 1.0, 0.0]))
    # board lattice sampled like a camera would: rays of the pixel grid hitting z = 0
    cols, rows = np.meshgrid(np.arange(640), np.arange(480))
    rays = np.stack([(cols - 319.5) / 525, (rows - 239.5) / 525, np.ones(cols.shape)], -1)
    pts = (rays * 1.5).reshape(-1, 3) @ cam[:3, :3].T + cam[:3, 3]
    pts = pts[(np.abs(pts[:, 0]) <= 0.05) & (np.abs(pts[:, 1]) <= 0.04)]
    plane = Plane(normal=[0, 0, 1], offset=0.0, inlier_count=len(pts))
    elbow, hand = np.array([-0.35, 0.01, 0.05]), np.array([-0.07, 0.01, 0.05])
    g = grasp_frame(plane, pts, elbow, hand, cam, INTRINSICS)
    np.testing.assert_allclose(g.position, [0.05, 0.01, 0.0], atol=1.5e-3)
    # the paper's eq. 7 (k-d tree nearest) lands on the same edge, within a pixel
    q = grasp_query_point(plane, elbow, hand, g.rotation[:, 2], pts, 1.5, 0.01)
    _, i = cKDTree(pts).query(q)
    assert np.linalg.norm(pts[i] - g.position) < 3.5e-3
    np.testing.assert_allclose(g.rotation[:, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(g.rotation[:, 2], [1, 0, 0], atol=1e-12)
