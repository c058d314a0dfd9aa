"""The compiled kernels (``perception._*_kernels``) against independent numpy/scipy references.

Every public wrapper that calls a kernel is compared with a straightforward reference of
its docstring: connected components against ``scipy.ndimage.label``, the window crop
against a full-frame deprojection, the plane fits against ``np.linalg.eigh`` of the
centred scatter, the grasp point against a direct numpy transcription. Bad inputs must
raise :class:`~perception.PerceptionError` naming the argument, never crash the process.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from synth import INTRINSICS, look_at, make_scene, pixel_rays

from perception import (
    Box,
    DepthFrame,
    PerceptionError,
    Plane,
    _ransac_kernels,
    _segment_kernels,
    aoi_box,
    crop_aoi,
    fit_plane_ransac,
    fit_plane_trimmed,
    grasp_point,
    grasp_query_point,
    largest_component,
    planar_extent,
    principal_axes,
)
from perception.grasp import half_pixel_m, slide_onto_plane

ROOT = Path(__file__).resolve().parents[2]
EIGHT = np.ones((3, 3), dtype=int)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _same_up_to_sign(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    return min(np.abs(a - b).max(), np.abs(a + b).max()) < tol


# --------------------------------------------------------------------------------------
# 1. largest_component vs scipy.ndimage.label
# --------------------------------------------------------------------------------------


def _reference_component(rows: np.ndarray, cols: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """8-connected labelling of the kept pixels by scipy; ties go to the lowest label (the
    component whose first pixel comes first in raster order)."""
    out = np.zeros(rows.shape[0], bool)
    if not keep.any():
        return out
    r0, c0 = rows[keep].min(), cols[keep].min()
    grid = np.zeros((rows[keep].max() - r0 + 1, cols[keep].max() - c0 + 1), bool)
    grid[rows[keep] - r0, cols[keep] - c0] = True
    labels, n = ndimage.label(grid, structure=EIGHT)
    assert n > 0
    best = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    out[keep] = labels[rows[keep] - r0, cols[keep] - c0] == best
    return out


def _random_mask_case(i: int):
    rng = np.random.default_rng(1000 + i)
    kind = i % 6
    if kind == 0:
        shape = (1, int(rng.integers(1, 80)))
    elif kind == 1:
        shape = (int(rng.integers(1, 80)), 1)
    else:
        shape = (int(rng.integers(2, 61)), int(rng.integers(2, 61)))
    density = rng.uniform(0.05, 0.9)
    grid = rng.random(shape) < density
    # the points: every kept pixel plus about half of the others (not kept), shuffled
    listed = grid | (rng.random(shape) < 0.5)
    rows, cols = np.nonzero(listed)
    keep = grid[rows, cols]
    order = rng.permutation(rows.shape[0])
    rows, cols, keep = rows[order], cols[order], keep[order]
    dtype = (np.int64, np.int32, np.uint16, np.intp)[i % 4]
    return shape, rows.astype(dtype), cols.astype(dtype), keep


def test_largest_component_matches_scipy_on_random_masks() -> None:
    n_ties = 0
    for i in range(200):
        shape, rows, cols, keep = _random_mask_case(i)
        got = largest_component(rows, cols, shape, keep)
        ref = _reference_component(rows.astype(np.int64), cols.astype(np.int64), keep)
        assert got.dtype == np.bool_ and got.shape == keep.shape, i
        assert np.array_equal(got, ref), f"case {i}: shape {shape}"
        if keep.any():
            grid = np.zeros(shape, bool)
            grid[rows, cols] = keep
            labels, _ = ndimage.label(grid, structure=EIGHT)
            sizes = np.bincount(labels.ravel())[1:]
            n_ties += int(np.count_nonzero(sizes == sizes.max()) > 1)
    assert n_ties > 20  # the tie rule was exercised, not just the unique-largest case


def test_largest_component_ties_go_to_the_first_in_raster_order() -> None:
    pixels = {
        # a V whose two arms get separate provisional labels and merge a row later: the
        # first component in raster order, so the winner among the size-4 ones
        "v": [(0, 0), (0, 2), (1, 1), (2, 1)],
        # an 8-connected (not 4-connected) diagonal, first pixel (0, 8)
        "diagonal": [(0, 8), (1, 7), (2, 6), (3, 5)],
        # a 2x2 block, first pixel (5, 0)
        "block": [(5, 0), (5, 1), (6, 0), (6, 1)],
        # an L, first pixel (5, 6)
        "l": [(5, 6), (6, 6), (7, 6), (7, 7)],
        "single": [(9, 9)],
    }
    names = [k for k, v in pixels.items() for _ in v]
    rc = np.array([p for v in pixels.values() for p in v])
    rng = np.random.default_rng(4)
    for _ in range(20):
        order = rng.permutation(len(rc))
        rows, cols = rc[order, 0], rc[order, 1]
        keep = np.ones(len(rc), bool)
        got = largest_component(rows, cols, (10, 10), keep)
        assert {names[j] for j in order[got]} == {"v"}
        assert np.array_equal(got, _reference_component(rows, cols, keep))
        # without the V, the diagonal (first pixel (0, 8)) beats the block and the L
        keep = np.array([names[j] != "v" for j in order])
        got = largest_component(rows, cols, (10, 10), keep)
        assert {names[j] for j in order[got]} == {"diagonal"}
        assert np.array_equal(got, _reference_component(rows, cols, keep))


def test_largest_component_all_false_and_empty() -> None:
    shape, rows, cols, _ = _random_mask_case(7)
    got = largest_component(rows, cols, shape, np.zeros(rows.shape[0], bool))
    assert got.shape == rows.shape and not got.any()
    empty = np.zeros(0, np.int64)
    assert largest_component(empty, empty, (5, 5), np.zeros(0, bool)).shape == (0,)


# --------------------------------------------------------------------------------------
# 2. crop_aoi vs a full-frame deprojection
# --------------------------------------------------------------------------------------

BAD_DEPTHS = np.array([np.nan, np.inf, -1.0, 0.0, 1e30, 3.4e38, -np.inf], np.float32)


def _full_frame_reference(frame: DepthFrame, box: Box, z_min: float, z_max: float, mask):
    """Deproject every pixel with z in [z_min, z_max] (and not masked), keep those in the
    box. Returns (rows, cols) image pixels in row-major order and their world points."""
    z = frame.depth_m.astype(np.float64)
    with np.errstate(invalid="ignore"):
        ok = (z >= z_min) & (z <= z_max)
    if mask is not None:
        ok &= ~mask
    rows, cols = np.nonzero(ok)
    pts_c = pixel_rays(frame.intrinsics)[rows, cols] * z[rows, cols, None]
    wfc = frame.world_from_camera
    pts = pts_c @ wfc[:3, :3].T + wfc[:3, 3]
    inside = np.all((pts >= box.center - box.half_size) & (pts <= box.center + box.half_size), 1)
    return rows[inside], cols[inside], pts[inside]


def _lexsorted(pts: np.ndarray) -> np.ndarray:
    return pts[np.lexsort(pts.T[::-1])]


@pytest.mark.parametrize("seed", range(8))
def test_crop_aoi_matches_full_frame_reference(seed: int) -> None:
    sc = make_scene(seed, dropout=0.05, hand=seed % 2 == 0)
    rng = np.random.default_rng(seed)
    depth = sc.frame.depth_m.copy()
    bad = rng.random(depth.shape) < 0.15
    depth[bad] = rng.choice(BAD_DEPTHS, int(bad.sum()))
    frame = DepthFrame(depth, sc.frame.intrinsics, sc.frame.world_from_camera, 0.0)
    wfc = frame.world_from_camera
    if seed % 4 == 3:
        # a box about the wall point seen near the image corner: the window is clipped
        ray = pixel_rays(INTRINSICS)[3, 5]
        centre = wfc[:3, :3] @ (ray * float(sc.frame.depth_m[3, 5])) + wfc[:3, 3]
        box = Box(center=centre, half_size=[0.15, 0.2, 0.25])
    else:
        size = rng.uniform(0.15, 0.5)
        box = aoi_box(sc.skeleton.elbow, sc.skeleton.hand, size, rng.uniform(0.0, 0.1))
    z_min, z_max = rng.uniform(0.1, 1.3), rng.uniform(1.6, 8.0)
    self_mask = None if seed % 3 == 0 else rng.random(depth.shape) < rng.uniform(0.05, 0.5)

    cloud = crop_aoi(frame, box, z_min, z_max, self_mask)
    assert cloud is not None
    rows, cols, ref = _full_frame_reference(frame, box, z_min, z_max, self_mask)
    assert ref.shape[0] > 50  # the comparison is not vacuous
    r0, r1, c0, c1 = cloud.window
    assert 0 <= r0 < r1 <= INTRINSICS.height and 0 <= c0 < c1 <= INTRINSICS.width
    if seed % 4 == 3:
        assert r0 == 0 and c0 == 0
    # the same set of points
    assert cloud.points.shape == ref.shape
    np.testing.assert_allclose(_lexsorted(cloud.points), _lexsorted(ref), rtol=0, atol=1e-12)
    # rows/cols index the right pixels, in row-major order within the window
    assert cloud.rows.dtype.kind == "i" and cloud.cols.dtype.kind == "i"
    assert np.all((cloud.rows >= 0) & (cloud.rows < r1 - r0))
    assert np.all((cloud.cols >= 0) & (cloud.cols < c1 - c0))
    np.testing.assert_array_equal(cloud.rows + r0, rows)
    np.testing.assert_array_equal(cloud.cols + c0, cols)
    np.testing.assert_allclose(cloud.points, ref, rtol=0, atol=1e-12)


def test_crop_aoi_fully_masked_is_empty() -> None:
    sc = make_scene(2)
    box = aoi_box(sc.skeleton.elbow, sc.skeleton.hand, 0.2, 0.07)
    cloud = crop_aoi(sc.frame, box, 0.2, 6.0, np.ones((480, 640), bool))
    assert cloud is not None and cloud.points.shape == (0, 3)
    assert cloud.rows.shape == (0,) and cloud.cols.shape == (0,)


# --------------------------------------------------------------------------------------
# 3. fit_plane_trimmed / principal_axes vs np.linalg.eigh
# --------------------------------------------------------------------------------------


def _reference_principal(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centroid = pts.mean(axis=0)
    d = pts - centroid
    _, vecs = np.linalg.eigh(d.T @ d)
    return centroid, vecs


def _reference_trimmed(pts: np.ndarray, iterations: int, k_sigma: float):
    """The docstring: least squares, then refit on the points within k_sigma robust sigmas
    (1.4826 x the median absolute residual) of the previous fit; stop early when fewer
    than 3 or all of them remain."""
    centroid, vecs = _reference_principal(pts)
    for _ in range(iterations):
        resid = np.abs((pts - centroid) @ vecs[:, 0])
        keep = resid <= k_sigma * 1.4826 * np.median(resid) + 1e-9
        if keep.sum() < 3 or keep.all():
            break
        centroid, vecs = _reference_principal(pts[keep])
    normal = vecs[:, 0]
    return normal, -normal @ centroid, vecs[:, 1:]


def _slab_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """A noisy, anisotropic plane patch with a few points above it (a hand in the slab)."""
    normal = _unit(rng)
    a = np.cross(normal, _unit(rng))
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    centre = rng.uniform(-5.0, 5.0, 3)
    uv = rng.uniform(-1, 1, (n, 2)) * [0.1, 0.04]
    h = rng.normal(0, 0.0015, n)
    n_out = int(rng.integers(0, max(2, n // 8)))
    h[:n_out] = rng.uniform(0.004, 0.02, n_out)
    return centre + uv[:, :1] * a + uv[:, 1:] * b + h[:, None] * normal


@pytest.mark.parametrize("seed", range(10))
def test_principal_axes_matches_eigh(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = _slab_cloud(rng, int(rng.integers(3, 600)))
    centroid, vecs = principal_axes(pts)
    ref_c, ref_v = _reference_principal(pts)
    np.testing.assert_allclose(centroid, ref_c, rtol=0, atol=1e-12)
    for j in range(3):
        assert _same_up_to_sign(vecs[:, j], ref_v[:, j]), (j, vecs, ref_v)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(3), atol=1e-12)
    # a list of lists is accepted like an array
    c2, v2 = principal_axes(pts.tolist())
    np.testing.assert_array_equal(c2, centroid)
    np.testing.assert_array_equal(v2, vecs)


@pytest.mark.parametrize("seed", range(12))
def test_fit_plane_trimmed_matches_reference(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    pts = _slab_cloud(rng, int(rng.integers(20, 800)))
    k_sigma = (2.5, 1.5, 3.0)[seed % 3]
    for iterations in (0, 1, 2):
        normal, offset, axes = fit_plane_trimmed(pts, iterations=iterations, k_sigma=k_sigma)
        ref_n, ref_d, ref_axes = _reference_trimmed(pts, iterations, k_sigma)
        assert _same_up_to_sign(normal, ref_n), (iterations, normal, ref_n)
        sign = 1.0 if normal @ ref_n > 0 else -1.0
        assert abs(offset - sign * ref_d) < 1e-9
        assert abs(np.linalg.norm(normal) - 1.0) < 1e-12 and isinstance(offset, float)
        assert axes.shape == (3, 2)
        for j in range(2):
            assert _same_up_to_sign(axes[:, j], ref_axes[:, j], 1e-7), (iterations, j)
    # iterations = 0 is the plain least-squares plane
    n0, d0, _ = fit_plane_trimmed(pts, iterations=0)
    c, v = _reference_principal(pts)
    assert _same_up_to_sign(n0, v[:, 0]) and abs(abs(d0) - abs(v[:, 0] @ c)) < 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_fit_plane_trimmed_mask_equals_fitting_the_subset(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    pts = _slab_cloud(rng, 400)
    # points far off the plane that the mask excludes
    pts[rng.random(400) < 0.2] += rng.normal(0, 0.3, 3)
    mask = rng.random(400) < rng.uniform(0.05, 0.9)
    mask[:3] = True
    for iterations in (0, 1, 2):
        got = fit_plane_trimmed(pts, iterations=iterations, mask=mask)
        sub = fit_plane_trimmed(pts[mask], iterations=iterations)
        ref_n, ref_d, _ = _reference_trimmed(pts[mask], iterations, 2.5)
        np.testing.assert_allclose(got[0], sub[0], rtol=0, atol=1e-13)
        assert abs(got[1] - sub[1]) < 1e-13
        np.testing.assert_allclose(got[2], sub[2], rtol=0, atol=1e-12)
        assert _same_up_to_sign(got[0], ref_n)
        assert abs(got[1] - (1 if got[0] @ ref_n > 0 else -1) * ref_d) < 1e-9


# --------------------------------------------------------------------------------------
# 4. grasp_point (and the query point, the ray slide, the half pixel) vs numpy
# --------------------------------------------------------------------------------------

MIN_SINE = math.sin(math.radians(10.0))
MAX_CORRECTION_M = 0.004


def _reference_slide(plane: Plane, pts: np.ndarray, origin: np.ndarray):
    """Along each camera ray onto the plane; orthogonal projection within 10 deg of edge-on.
    Returns the points and which were projected orthogonally."""
    n, d = plane.normal, plane.offset
    ray = pts - origin
    along = ray @ n
    dist = pts @ n + d
    grazing = np.abs(along) <= MIN_SINE * np.linalg.norm(ray, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        slid = pts - (dist / along)[:, None] * ray
    slid[grazing] = pts[grazing] - dist[grazing, None] * n
    return slid, grazing


def _reference_half_pixel(point, direction, wfc, fx, fy) -> float:
    """Half the metric spacing of the pixel lattice across an edge with outward normal
    ``direction``: the image-space derivative J = d(u, v)/dt along ``direction``, spacing
    max(|du|, |dv|) / |J| px = that / |J| m."""
    rot_cw = wfc[:3, :3].T
    x, y, z = rot_cw @ (point - wfc[:3, 3])
    gx, gy, gz = rot_cw @ direction
    jac = np.array([fx * (gx / z - x * gz / z**2), fy * (gy / z - y * gz / z**2)])
    norm = np.linalg.norm(jac)
    if not norm > 0:
        return 0.0
    return 0.5 * np.abs(jac).max() / norm**2


def _reference_grasp_point(plane, targets, query, wfc, band_m):
    slid, grazing = _reference_slide(plane, targets, wfc[:3, 3])
    dist = np.linalg.norm(slid - query, axis=1)
    i0 = int(np.argmin(dist))
    mean = slid[dist <= dist[i0] + band_m].mean(axis=0)
    p0 = slid[i0]
    outward = query - p0
    info = {"grazing": int(grazing.sum()), "capped": False}
    if np.linalg.norm(outward) <= 1e-9:
        return plane.project(p0), info
    g = outward / np.linalg.norm(outward)
    half = _reference_half_pixel(p0, g, wfc, INTRINSICS.fx, INTRINSICS.fy)
    info["capped"] = half > MAX_CORRECTION_M
    pos = mean + ((p0 - mean) @ g + min(half, MAX_CORRECTION_M)) * g
    return plane.project(pos), info


def _board_case(seed: int):
    """Board points of a synthetic scene, a plane near (not exactly) the true one."""
    sc = make_scene(seed, hand=False, wall=False, noise_m=0.002)
    box = aoi_box(sc.skeleton.elbow, sc.skeleton.hand, 0.25, 0.07)
    cloud = crop_aoi(sc.frame, box, 0.2, 6.0)
    bd = sc.board
    targets = cloud.points[np.abs((cloud.points - bd.center) @ bd.normal) < 0.008]
    rng = np.random.default_rng(seed)
    normal = bd.normal + rng.normal(0, 0.01, 3)
    plane = Plane(
        normal=normal, offset=-(normal / np.linalg.norm(normal)) @ bd.center, inlier_count=1
    )
    return sc, targets, plane


@pytest.mark.parametrize("seed", range(6))
def test_grasp_point_matches_reference_on_synthetic_boards(seed: int) -> None:
    sc, targets, plane = _board_case(seed)
    assert targets.shape[0] > 300
    wfc = sc.frame.world_from_camera
    rng = np.random.default_rng(seed)
    bd = sc.board
    queries = [
        bd.center + rng.uniform(-0.12, 0.12) * bd.a + rng.uniform(-0.1, 0.1) * bd.b
        for _ in range(6)
    ]
    queries.append(plane.project(sc.skeleton.elbow + 1.5 * (sc.skeleton.hand - sc.skeleton.elbow)))
    queries.append(_reference_slide(plane, targets, wfc[:3, 3])[0][17])  # on a target: d0 = 0
    for q in queries:
        for band in (0.0, 0.003, 0.02):
            got = grasp_point(plane, targets, q, wfc, INTRINSICS, band)
            ref, _ = _reference_grasp_point(plane, targets, q, wfc, band)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
            assert abs(plane.signed_distance(got)) < 1e-12


def test_grasp_point_matches_reference_at_grazing_views() -> None:
    """Camera 4-8 cm above a large plane: many rays are within 10 deg of edge-on (projected
    orthogonally) and the half-pixel correction hits its 4 mm cap."""
    n_grazing = n_capped = n_uncapped = 0
    for seed in range(12):
        rng = np.random.default_rng(300 + seed)
        normal = _unit(rng)
        plane = Plane(normal=normal, offset=rng.uniform(-1, 1), inlier_count=1)
        a = np.cross(normal, _unit(rng))
        a /= np.linalg.norm(a)
        b = np.cross(normal, a)
        foot = -plane.offset * normal
        uv = rng.uniform(-0.6, 0.6, (500, 2))
        targets = foot + uv @ np.array([a, b]) + rng.normal(0, 0.003, (500, 1)) * normal
        eye = foot + rng.uniform(0.04, 0.08) * normal + rng.uniform(-0.3, 0.3) * a
        wfc = look_at(eye, foot + 0.3 * b, up=normal if abs(normal[2]) < 0.9 else a)
        for _ in range(4):
            q = plane.project(foot + rng.uniform(-0.8, 0.8) * a + rng.uniform(-0.8, 0.8) * b)
            got = grasp_point(plane, targets, q, wfc, INTRINSICS, 0.01)
            ref, info = _reference_grasp_point(plane, targets, q, wfc, 0.01)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
            n_grazing += info["grazing"] > 0
            n_capped += info["capped"]
            n_uncapped += not info["capped"]
    assert n_grazing > 10 and n_capped > 0 and n_uncapped > 0


@pytest.mark.parametrize("seed", range(4))
def test_slide_and_query_point_match_reference(seed: int) -> None:
    sc, targets, plane = _board_case(seed)
    wfc = sc.frame.world_from_camera
    slid = slide_onto_plane(plane, targets, wfc[:3, 3])
    ref, grazing = _reference_slide(plane, targets, wfc[:3, 3])
    assert not grazing.any()  # a board seen from the front
    np.testing.assert_allclose(slid, ref, rtol=0, atol=1e-12)
    # slid points lie on their own camera rays
    rays = targets - wfc[:3, 3]
    moved = slid - wfc[:3, 3]
    cross = (
        np.cross(rays, moved)
        / (np.linalg.norm(rays, axis=1) * np.linalg.norm(moved, axis=1))[:, None]
    )
    assert np.abs(cross).max() < 1e-12
    e, h = sc.skeleton.elbow, sc.skeleton.hand
    z = (h - e) - ((h - e) @ plane.normal) * plane.normal
    z /= np.linalg.norm(z)
    for k, margin in ((1.5, 0.01), (1.0, 0.0), (3.0, 0.02), (0.5, 0.05)):
        got = grasp_query_point(plane, e, h, z, targets, k, margin)
        q = plane.project(e + k * (h - e))
        beyond = (targets @ z).max() - q @ z
        if beyond > -margin:
            q = q + (beyond + margin) * z
        np.testing.assert_allclose(got, q, rtol=0, atol=1e-12)


def test_half_pixel_m_against_finite_differences_and_geometry() -> None:
    rng = np.random.default_rng(9)
    wfc = look_at(np.array([0.3, -1.0, 1.2]), np.array([0.0, 0.2, 0.9]))
    fx, fy = INTRINSICS.fx, INTRINSICS.fy

    def uv(p: np.ndarray) -> np.ndarray:
        pc = wfc[:3, :3].T @ (p - wfc[:3, 3])
        return np.array([fx * pc[0] / pc[2], fy * pc[1] / pc[2]])

    for _ in range(50):
        p = wfc[:3, 3] + wfc[:3, :3] @ np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(0.5, 3)])
        g = _unit(rng)
        h = 1e-6
        du, dv = (uv(p + h * g) - uv(p - h * g)) / (2 * h)
        expect = 0.5 * max(abs(du), abs(dv)) / (du * du + dv * dv)
        got = half_pixel_m(p, g, wfc, INTRINSICS)
        assert got == pytest.approx(expect, rel=1e-6)
        assert got == pytest.approx(_reference_half_pixel(p, g, wfc, fx, fy), rel=1e-12)
    # a fronto-parallel edge at depth Z: half a pixel is Z / (2 fx) across the columns,
    # Z / (2 sqrt(2) fx) across a 45-degree edge (the lattice's diagonal lines)
    depth = 1.7
    p = wfc[:3, 3] + depth * wfc[:3, 2]
    assert half_pixel_m(p, wfc[:3, 0], wfc, INTRINSICS) == pytest.approx(
        depth / (2 * fx), rel=1e-12
    )
    diag = (wfc[:3, 0] + wfc[:3, 1]) / math.sqrt(2)
    assert half_pixel_m(p, diag, wfc, INTRINSICS) == pytest.approx(
        depth / (2 * math.sqrt(2) * fx), rel=1e-12
    )


# --------------------------------------------------------------------------------------
# 5. RANSAC: determinism and recovery; the scoring kernels vs numpy
# --------------------------------------------------------------------------------------


def _noisy_plane(seed: int, n: int = 1000, outlier_fraction: float = 0.3):
    """Shuffled points: a noisy 20 cm patch and uniform outliers in a 20 cm cube about it;
    returns (points, normal, centre)."""
    rng = np.random.default_rng(seed)
    normal = _unit(rng)
    a = np.cross(normal, _unit(rng))
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    centre = rng.uniform(-1, 1, 3)
    n_out = int(outlier_fraction * n)
    uv = rng.uniform(-0.1, 0.1, (n - n_out, 2))
    pts = centre + uv @ np.array([a, b]) + rng.normal(0, 0.0015, (n - n_out, 1)) * normal
    out = centre + rng.uniform(-0.1, 0.1, (n_out, 3))
    all_pts = np.vstack([pts, out])[rng.permutation(n)]
    return all_pts, normal, centre


def test_ransac_same_seed_gives_identical_result() -> None:
    pts, _, _ = _noisy_plane(1)
    for seed in (0, 1, 2):
        a = fit_plane_ransac(pts, 0.005, 200, 0.99, np.random.default_rng(seed), 16, 256)
        b = fit_plane_ransac(pts.copy(), 0.005, 200, 0.99, np.random.default_rng(seed), 16, 256)
        assert a is not None and b is not None
        assert np.array_equal(a.normal, b.normal) and a.offset == b.offset
        assert np.array_equal(a.inliers, b.inliers)


@pytest.mark.parametrize("plane_seed", range(3))
def test_ransac_recovers_plane_for_any_seed(plane_seed: int) -> None:
    pts, normal, centre = _noisy_plane(10 + plane_seed)
    results = set()
    for seed in range(6):
        fit = fit_plane_ransac(pts, 0.005, 300, 0.99, np.random.default_rng(seed))
        assert fit is not None
        cos = abs(float(fit.normal @ normal))
        assert np.degrees(np.arccos(min(1.0, cos))) < 1.0, seed
        assert abs(fit.normal @ centre + fit.offset) < 1e-3  # the plane passes the patch
        # the inliers are exactly the points of the returned plane's slab
        dist = np.abs(pts @ fit.normal + fit.offset)
        unclear = np.abs(dist - 0.005) < 1e-12
        assert np.array_equal(fit.inliers[~unclear], (dist < 0.005)[~unclear])
        assert np.count_nonzero(fit.inliers) > 0.65 * len(pts)
        results.add(fit.normal.tobytes())
    assert len(results) > 1  # the seeds really drew different samples


def test_score_hypotheses_matches_numpy() -> None:
    rng = np.random.default_rng(5)
    pts, _, _ = _noisy_plane(3, 600, 0.5)
    idx = rng.integers(0, len(pts), (3, 64))
    idx[:, 5] = [0, 0, 1]  # a degenerate (repeated-point) triplet is skipped
    for stride in (1, 3, 7):
        count, normal, offset = _ransac_kernels.score_hypotheses(pts, idx, stride, 0.004)
        counts = []
        for a, b, c in idx.T:
            n = np.cross(pts[b] - pts[a], pts[c] - pts[a])
            if not np.linalg.norm(n) > 1e-12:
                counts.append(-1)
                continue
            n /= np.linalg.norm(n)
            counts.append(int(np.count_nonzero(np.abs(pts[::stride] @ n - n @ pts[a]) < 0.004)))
        best = int(np.argmax(counts))  # ties: the first
        assert count == counts[best]
        a, b, c = idx[:, best]
        n = np.cross(pts[b] - pts[a], pts[c] - pts[a])
        n /= np.linalg.norm(n)
        np.testing.assert_allclose(normal, n, atol=1e-12)
        assert abs(offset + n @ pts[a]) < 1e-12
    inl, k = _ransac_kernels.plane_inliers(pts, normal, offset, 0.004)
    assert k == inl.sum() and np.array_equal(inl, np.abs(pts @ normal + offset) < 0.004)


def test_grow_board_matches_its_steps() -> None:
    """``_segment_kernels.grow_board`` against its steps called one by one, bit for bit.

    It calls ``plane_inliers`` and ``trimmed_fit`` from ``_ransac_kernels.py``, and numba's
    disk cache only notices changes to grow_board's own file: after an edit of the RANSAC
    kernels a stale cached grow_board still runs the old ones, and fails here.
    """
    thr, min_points, rounds = 0.005, 30, 3
    grew = 0
    # 3 hypotheses give rough planes whose inliers miss part of the board, so it grows
    for seed, max_iterations in [(s, k) for s in range(6) for k in (200, 3)]:
        sc = make_scene(seed, noise_m=0.0015, dropout=0.02, flying_pixels=0.05)
        cloud = crop_aoi(
            sc.frame, aoi_box(sc.skeleton.elbow, sc.skeleton.hand, 0.2, 0.07), 0.2, 6.0
        )
        assert cloud is not None
        pts, rows, cols = cloud.points, cloud.rows, cloud.cols
        fit = fit_plane_ransac(pts, thr, max_iterations, 0.99, np.random.default_rng(seed))
        assert fit is not None
        board, n_board, normal, offset, in_plane = _segment_kernels.grow_board(
            pts, rows, cols, fit.inliers, thr, min_points, rounds
        )
        ref = largest_component(rows, cols, cloud.shape, fit.inliers)
        n_ref = int(np.count_nonzero(ref))
        assert n_ref >= min_points
        ref_n, ref_d, ref_axes = fit_plane_trimmed(pts, 1, 2.5, ref)
        for _ in range(rounds):
            again, n_again = _ransac_kernels.plane_inliers(pts, ref_n, ref_d, thr)
            if n_again <= n_ref:
                break
            grown = largest_component(rows, cols, cloud.shape, again)
            if np.count_nonzero(grown) <= n_ref:
                break
            ref, n_ref = grown, int(np.count_nonzero(grown))
            ref_n, ref_d, ref_axes = fit_plane_trimmed(pts, 1, 2.5, ref)
            grew += 1
        case = (seed, max_iterations)
        assert np.array_equal(board, ref) and n_board == n_ref, case
        assert np.array_equal(normal, ref_n) and offset == ref_d, case
        assert np.array_equal(in_plane, ref_axes), case
    assert grew > 0  # the re-selection rounds ran


# --------------------------------------------------------------------------------------
# 6. Bad inputs: PerceptionError naming the argument, never a crash
# --------------------------------------------------------------------------------------

_R = np.arange(5)
_KEEP = np.ones(5, bool)
_PTS = np.random.default_rng(0).normal(size=(10, 3))
_PLANE = Plane(normal=[0, 0, 1], offset=0.0, inlier_count=1)
_WFC = look_at(np.array([0.0, 0.0, 1.5]), np.zeros(3), up=np.array([0.0, 1.0, 0.0]))
_NON_NUMERIC = [["a", "b", "c"]] * 5


def _ransac(points):
    return fit_plane_ransac(points, 0.005, 10, 0.99, np.random.default_rng(0))


_CROP_SCENE = make_scene(0, hand=False, wall=False, noise_m=0.0)


def _crop(self_mask):
    sk = _CROP_SCENE.skeleton
    return crop_aoi(_CROP_SCENE.frame, aoi_box(sk.elbow, sk.hand, 0.2, 0.07), 0.2, 6.0, self_mask)


_BAD_CALLS = [
    ("cols", lambda: largest_component(_R, _R[:4], (5, 5), _KEEP)),
    ("keep", lambda: largest_component(_R, _R, (5, 5), _KEEP[:4])),
    ("cols", lambda: largest_component(_R[:4], _R, (5, 5), _KEEP)),  # rows set the length
    ("rows", lambda: largest_component(_R.astype(float), _R, (5, 5), _KEEP)),
    ("cols", lambda: largest_component(_R, _R + 0.5, (5, 5), _KEEP)),
    ("keep", lambda: largest_component(_R, _R, (5, 5), np.ones(5))),
    ("rows", lambda: largest_component(np.zeros((5, 1), int), _R, (5, 5), _KEEP)),
    ("points", lambda: _ransac(np.zeros((10, 2)))),
    ("points", lambda: _ransac(_NON_NUMERIC)),
    ("points", lambda: _ransac(np.zeros((10, 2)).tolist())),
    ("points", lambda: _ransac(np.full((10, 3), np.nan))),
    ("points", lambda: fit_plane_trimmed(np.full((10, 3), np.nan))),
    ("points", lambda: principal_axes(np.zeros((10, 2)))),
    ("points", lambda: principal_axes(_NON_NUMERIC)),
    ("points", lambda: principal_axes(np.zeros((0, 3)))),
    ("points", lambda: fit_plane_trimmed(np.zeros((10, 2)))),
    ("points", lambda: fit_plane_trimmed(_NON_NUMERIC)),
    ("points", lambda: fit_plane_trimmed(np.zeros((2, 3)))),
    ("mask", lambda: fit_plane_trimmed(_PTS, mask=np.ones(9, bool))),
    ("mask", lambda: fit_plane_trimmed(_PTS, mask=np.ones(11, bool))),
    ("mask", lambda: fit_plane_trimmed(_PTS, mask=np.ones(10))),
    ("mask", lambda: fit_plane_trimmed(_PTS, mask=np.arange(10) < 2)),
    ("mask", lambda: fit_plane_trimmed(_PTS, mask=np.zeros(10, bool))),
    ("iterations", lambda: fit_plane_trimmed(_PTS, iterations=-1)),
    ("iterations", lambda: fit_plane_trimmed(_PTS, iterations=1.5)),
    (
        "target_points",
        lambda: grasp_point(_PLANE, np.zeros((0, 3)), np.zeros(3), _WFC, INTRINSICS, 0.003),
    ),
    (
        "target_points",
        lambda: grasp_point(_PLANE, np.zeros((4, 2)), np.zeros(3), _WFC, INTRINSICS, 0.003),
    ),
    ("query", lambda: grasp_point(_PLANE, _PTS, np.zeros(2), _WFC, INTRINSICS, 0.003)),
    (
        "world_from_camera",
        lambda: grasp_point(_PLANE, _PTS, np.zeros(3), _WFC[:3], INTRINSICS, 0.003),
    ),
    (
        "target_points",
        lambda: grasp_query_point(
            _PLANE, np.zeros(3), np.ones(3), np.ones(3), np.zeros((0, 3)), 1.5, 0.01
        ),
    ),
    (
        "z_axis",
        lambda: grasp_query_point(_PLANE, np.zeros(3), np.ones(3), np.ones(2), _PTS, 1.5, 0.01),
    ),
    (
        "elbow",
        lambda: grasp_query_point(_PLANE, np.zeros(2), np.ones(3), np.ones(3), _PTS, 1.5, 0.01),
    ),
    ("self_mask", lambda: _crop(np.zeros((480, 639), bool))),
    ("self_mask", lambda: _crop(np.zeros((640, 480), bool))),
    ("self_mask", lambda: _crop(np.zeros((480, 640), np.uint8))),
    ("self_mask", lambda: _crop(np.zeros((480, 640)))),
    ("self_mask", lambda: _crop([[False] * 640] * 480)),
    ("in_plane_axes", lambda: planar_extent(_PTS, np.zeros((2, 2)))),
    ("in_plane_axes", lambda: planar_extent(_PTS, np.zeros(3))),
    ("points", lambda: planar_extent(np.zeros((5, 2)), np.eye(3)[:, 1:])),
]


BAD_CALLS = [
    c if hasattr(c, "marks") else pytest.param(*c, id=f"{i:02d}-{c[0]}")
    for i, c in enumerate(_BAD_CALLS)
]


@pytest.mark.parametrize(("name", "call"), BAD_CALLS)
def test_bad_inputs_raise_naming_the_argument(name: str, call) -> None:
    with pytest.raises(PerceptionError, match=rf"\b{name}\b"):
        call()


def test_bad_inputs_do_not_corrupt_later_calls() -> None:
    shape, rows, cols, keep = _random_mask_case(11)
    before = largest_component(rows, cols, shape, keep)
    for _, call in (c.values for c in BAD_CALLS if not c.marks):
        with pytest.raises(PerceptionError):
            call()
    assert np.array_equal(largest_component(rows, cols, shape, keep), before)


_FAR_PIXELS = """
import numpy as np
from perception import PerceptionError, largest_component
for rows, cols in (
    ([0, 2**32 - 1], [0, 2**32 - 1]),  # h * w overflows int64 to 0: writes past the grid
    ([-(2**62), 2**62], [0, 1]),  # r_hi - r_lo overflows
):
    try:
        largest_component(np.array(rows), np.array(cols), (5, 5), np.ones(2, bool))
    except PerceptionError as exc:
        assert "rows" in str(exc) or "cols" in str(exc), exc
    else:
        raise SystemExit("accepted pixel indices outside shape")
print("ok")
"""


def test_largest_component_rejects_pixels_outside_shape_without_crashing() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _FAR_PIXELS], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", (
        proc.returncode,
        proc.stderr[-2000:],
    )


@pytest.mark.parametrize(
    ("name", "kwargs"),
    [
        ("max_iterations", {"max_iterations": 0}),
        ("max_iterations", {"max_iterations": -5}),
        ("batch_size", {"batch_size": 0}),  # would never advance
        ("score_points", {"score_points": 0}),
        ("threshold_m", {"threshold_m": 0.0}),
        ("threshold_m", {"threshold_m": float("nan")}),
        ("confidence", {"confidence": 1.0}),
    ],
)
def test_ransac_parameters_are_checked(name: str, kwargs: dict) -> None:
    args = {
        "threshold_m": 0.005,
        "max_iterations": 50,
        "confidence": 0.99,
        "batch_size": 8,
        "score_points": 64,
    } | kwargs
    points = np.random.default_rng(0).normal(size=(40, 3))
    with pytest.raises(PerceptionError, match=rf"\b{name}\b"):
        fit_plane_ransac(points, rng=np.random.default_rng(0), **args)
