"""RANSAC plane fit, trimmed refit, connected components."""

from __future__ import annotations

import numpy as np
import pytest

from perception import (
    fit_plane_lstsq,
    fit_plane_ransac,
    fit_plane_trimmed,
    largest_component,
    planar_extent,
)


def _plane_cloud(rng: np.random.Generator, n_in: int, n_out: int, noise: float):
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    uv = rng.uniform(-0.05, 0.05, (n_in, 2))
    pts = 1.0 + uv[:, :1] * a + uv[:, 1:] * b + rng.normal(0, noise, (n_in, 1)) * normal
    out = rng.uniform(0.9, 1.1, (n_out, 3))
    return np.vstack([pts, out]), normal, -normal @ np.ones(3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_plane_with_outliers(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts, normal, _ = _plane_cloud(rng, 700, 300, 0.0015)
    fit = fit_plane_ransac(pts, 0.005, 200, 0.99, np.random.default_rng(seed))
    assert fit is not None
    angle = np.degrees(np.arccos(min(1.0, abs(fit.normal @ normal))))
    assert angle < 1.0
    assert np.count_nonzero(fit.inliers[:700]) > 0.95 * 700
    assert np.count_nonzero(fit.inliers[700:]) < 0.15 * 300


def test_deterministic_for_a_seed() -> None:
    pts, _, _ = _plane_cloud(np.random.default_rng(5), 500, 500, 0.002)
    a = fit_plane_ransac(pts, 0.005, 200, 0.99, np.random.default_rng(7))
    b = fit_plane_ransac(pts, 0.005, 200, 0.99, np.random.default_rng(7))
    assert np.array_equal(a.normal, b.normal) and np.array_equal(a.inliers, b.inliers)


def test_degenerate_inputs() -> None:
    rng = np.random.default_rng(0)
    assert fit_plane_ransac(np.zeros((2, 3)), 0.005, 10, 0.99, rng) is None
    assert fit_plane_ransac(np.zeros((50, 3)), 0.005, 10, 0.99, rng) is None  # all repeated


def test_trimmed_fit_reduces_bias_of_slab_touching_points() -> None:
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.05, 0.05, (800, 2))
    board = np.column_stack([xy, rng.normal(0, 0.0015, 800)])
    bump = np.column_stack([rng.uniform(0.05, 0.07, (30, 2)), rng.uniform(0.006, 0.01, 30)])
    pts = np.vstack([board, bump])
    plain = np.degrees(np.arccos(abs(fit_plane_lstsq(pts)[0][2])))
    normal, _, axes = fit_plane_trimmed(pts, iterations=2)
    trimmed = np.degrees(np.arccos(abs(normal[2])))
    assert trimmed < 0.6 * plain and trimmed < 0.5
    assert axes.shape == (3, 2)
    assert 0.095 < planar_extent(board, axes) < 0.1415  # a square: any in-plane axes


def test_largest_component() -> None:
    rows = np.array([0, 0, 1, 5, 5, 5, 6])
    cols = np.array([0, 1, 1, 5, 6, 7, 8])
    keep = np.array([True, True, True, True, True, True, True])
    mask = largest_component(rows, cols, (10, 10), keep)
    assert mask.tolist() == [False, False, False, True, True, True, True]
    assert not largest_component(rows, cols, (10, 10), np.zeros(7, bool)).any()


def test_closed_form_eigh_matches_lapack() -> None:
    from perception.ransac import _eigh3, principal_axes

    rng = np.random.default_rng(3)
    for i in range(3000):
        if i % 2:
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            scale = 10 ** rng.uniform(-6, 1)
            evals = np.array([1e-5, 0.3, 0.3 + rng.uniform(0, 1e-3)]) * scale  # plane-like
            a = q @ np.diag(evals) @ q.T
        else:
            m = rng.normal(size=(3, 3))
            a = m @ m.T
        vecs = _eigh3(a)
        _, ref = np.linalg.eigh(a)
        if vecs is None:
            continue
        assert np.allclose(vecs.T @ vecs, np.eye(3), atol=1e-9)
        assert np.linalg.det(vecs) > 0.999
        assert abs(vecs[:, 0] @ ref[:, 0]) > 1 - 1e-9  # the normal
    # exactly degenerate inputs fall back to LAPACK instead of returning garbage
    assert _eigh3(np.zeros((3, 3))) is None
    assert _eigh3(np.eye(3)) is None
    line = np.column_stack([np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)])
    centroid, vecs = principal_axes(line)
    assert np.allclose(centroid, [0.5, 0, 0]) and np.allclose(vecs.T @ vecs, np.eye(3))
