"""The fast paths of the compiled kernels against plain references of what they compute.

The kernels skip work whose result cannot matter (a RANSAC hypothesis that can no longer
win, a component that cannot grow, grid cells nothing reads) and fuse passes; these tests
hold them to the straightforward computation, bit for bit where the arithmetic is the same:
``core_component`` against ``scipy.ndimage`` (core, largest component, one-pixel growth),
``median_inplace`` against ``np.median``, RANSAC's early-stopping scoring against scoring
every hypothesis in full (and its raw draws, reduced as they are scored, against draws
reduced up front), ``thin_pixels`` against a direct transcription of its docstring, the
AoI crop (one compiled call, rows read in place, blocks of background passed over) against
the window deprojected in numpy, ``aoi_box``'s cube against its general formula.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from perception import (
    Box,
    CameraIntrinsics,
    DepthFrame,
    _aoi_kernels,
    _ransac_kernels,
    _segment_kernels,
)
from perception.aoi import aoi_box, crop_aoi_unchecked, sample_stride

EIGHT = np.ones((3, 3), dtype=int)


def _core_reference(
    rows: np.ndarray, cols: np.ndarray, keep: np.ndarray, min_neighbours: int
) -> np.ndarray:
    """The docstring of ``core_component`` with scipy: the kept pixels with at least
    ``min_neighbours`` kept 8-neighbours, their largest 8-connected component (ties: the
    one whose first pixel comes first in raster order; sizes count points), grown by one
    pixel into the kept ones (``min_neighbours`` 0: the plain largest component)."""
    out = np.zeros(rows.shape[0], bool)
    if not keep.any():
        return out
    r0, c0 = rows[keep].min() - 1, cols[keep].min() - 1
    shape = (rows[keep].max() - r0 + 2, cols[keep].max() - c0 + 2)
    kept = np.zeros(shape, bool)
    kept[rows[keep] - r0, cols[keep] - c0] = True
    if min_neighbours > 0:
        count = ndimage.convolve(kept.astype(int), EIGHT, mode="constant") - kept
        core_px = kept & (count >= min_neighbours)
    else:
        core_px = kept
    labels, n = ndimage.label(core_px, structure=EIGHT)
    if n == 0:
        return out
    point_labels = labels[rows[keep] - r0, cols[keep] - c0]
    sizes = np.bincount(point_labels, minlength=n + 1)[1:]  # points, not pixels
    best = 1 + int(np.argmax(sizes))
    comp_px = labels == best
    if min_neighbours > 0:
        comp_px = comp_px | (kept & ndimage.binary_dilation(comp_px, structure=EIGHT))
    out[keep] = comp_px[rows[keep] - r0, cols[keep] - c0]
    return out


def _mask_case(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7000 + i)
    shape = (int(rng.integers(1, 45)), int(rng.integers(1, 45)))
    grid = rng.random(shape) < rng.uniform(0.05, 0.95)
    listed = grid | (rng.random(shape) < 0.5)
    rows, cols = np.nonzero(listed)  # raster order, as an AoI cloud's
    keep = grid[rows, cols]
    if i % 3 == 1:  # shuffled
        order = rng.permutation(rows.shape[0])
        rows, cols, keep = rows[order], cols[order], keep[order]
    elif i % 3 == 2 and rows.shape[0]:  # shuffled, some pixels listed twice
        order = rng.integers(0, rows.shape[0], rows.shape[0])
        rows, cols, keep = rows[order], cols[order], keep[order]
    dtype = (np.int64, np.int32, np.uint16)[i % 3]
    return rows.astype(dtype), cols.astype(dtype), keep


@pytest.mark.parametrize("min_neighbours", [0, 1, 4, 6, 8])
def test_core_component_matches_scipy(min_neighbours: int) -> None:
    grew = 0
    for i in range(150):
        rows, cols, keep = _mask_case(i)
        got = _segment_kernels.core_component(rows, cols, keep, min_neighbours)
        ref = _core_reference(rows.astype(np.int64), cols.astype(np.int64), keep, min_neighbours)
        assert got.dtype == np.bool_ and np.array_equal(got, ref), (i, min_neighbours)
        if min_neighbours > 0:
            core = _core_reference(rows.astype(np.int64), cols.astype(np.int64), keep, 0)
            grew += int(np.count_nonzero(got & ~core) > 0)
    if min_neighbours == 0:
        return
    assert grew > 0 or min_neighbours == 8  # the growth step ran


def test_largest_component_with_pixels_listed_twice_matches_scipy() -> None:
    for i in range(2, 300, 3):  # the cases with duplicates
        rows, cols, keep = _mask_case(i)
        got = _segment_kernels.largest_component(rows, cols, keep)
        ref = _core_reference(rows.astype(np.int64), cols.astype(np.int64), keep, 0)
        assert np.array_equal(got, ref), i


def test_median_inplace_equals_np_median() -> None:
    rng = np.random.default_rng(11)
    for i in range(600):
        n = int(rng.integers(0, 40)) if i % 2 else int(rng.integers(40, 3000))
        a = rng.normal(size=n)
        if i % 3 == 0:
            a = np.round(a, 1)  # ties
        if i % 7 == 0:
            a = np.sort(a)[:: 1 if i % 2 else -1]
        scratch = a.copy()
        got = _ransac_kernels.median_inplace(scratch, n)
        if n == 0:
            assert np.isnan(got)
            continue
        assert got == np.median(a), i
        assert np.array_equal(np.sort(scratch), np.sort(a))  # reordered, not changed


def _ransac_reference(
    points: np.ndarray, triplets: np.ndarray, stride: int, threshold: float, conf: float, batch: int
) -> tuple[int, np.ndarray]:
    """Every hypothesis of each batch scored on every ``stride``-th point (numpy), the
    batch's first best kept when it beats the best so far, the adaptive stop: (best count,
    the best plane's inliers over all points)."""
    scored_pts = points[::stride]
    best, plane = -1, None
    for start in range(0, triplets.shape[1], batch):
        t = triplets[:, start : start + batch]
        a, b, c = points[t[0]], points[t[1]], points[t[2]]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-12
        n = n / np.where(ok, norm, 1.0)[:, None]
        d = -np.einsum("ij,ij->i", n, a)
        counts = (np.abs(scored_pts @ n.T + d) < threshold).sum(axis=0)
        counts[~ok] = -1
        j = int(np.argmax(counts))
        if counts[j] > best:
            best, plane = int(counts[j]), (n[j], d[j])
        scored = start + t.shape[1]
        if best >= 0 and scored >= _ransac_kernels.required_iterations(
            best / scored_pts.shape[0], conf
        ):
            break
    assert plane is not None
    return best, np.abs(points @ plane[0] + plane[1]) < threshold


def test_ransac_early_stopping_scores_as_the_full_scoring() -> None:
    rng = np.random.default_rng(5)
    for case in range(40):
        n_board, n_out = int(rng.integers(40, 900)), int(rng.integers(0, 900))
        board = np.column_stack(
            [rng.uniform(-0.05, 0.05, (n_board, 2)), rng.normal(0, 0.0015, n_board)]
        )
        points = np.vstack([board, rng.uniform(-0.1, 0.1, (n_out, 3))])
        points = points[rng.permutation(points.shape[0])]
        triplets = rng.integers(0, points.shape[0], (3, 200))
        stride = 1 + case % 3
        found, _, _, inliers, n_in = _ransac_kernels.ransac_fit(
            points, triplets, stride, 0.005, 0.99, 32
        )
        ref_best, ref_inliers = _ransac_reference(points, triplets, stride, 0.005, 0.99, 32)
        assert found
        # ransac_fit returns the refit's inliers when they are at least as many: either
        # way they contain at least the best hypothesis' count of scored points
        assert n_in >= int(np.count_nonzero(ref_inliers)) or np.array_equal(inliers, ref_inliers)
        count, _, _ = _ransac_kernels.score_hypotheses(points, triplets[:, :32], stride, 0.005)
        full = _ransac_reference(points, triplets[:, :32], stride, 0.005, 1.0 - 1e-300, 32)[0]
        assert count == full, case
        assert ref_best >= count


def _thin_reference(points, rows, cols, origin, jump, max_run, only) -> np.ndarray:
    """``thin_pixels``' docstring in plain Python: the run of depth-continuous pixels through
    each measured point along each of the four directions, at most ``max_run`` long."""
    dist = np.linalg.norm(points - origin, axis=1)
    at = {(int(r), int(c)): float(d) for r, c, d in zip(rows, cols, dist, strict=True)}
    out = np.zeros(points.shape[0], bool)
    for i in np.flatnonzero(only):
        r, c = int(rows[i]), int(cols[i])
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            run = 1
            for sign in (1, -1):
                prev, k = at[(r, c)], 1
                while k <= max_run:
                    v = at.get((r + sign * k * dr, c + sign * k * dc))
                    if v is None or not abs(v - prev) < jump:
                        break
                    prev, run, k = v, run + 1, k + 1
            if run <= max_run:
                out[i] = True
                break
    return out


def test_thin_pixels_matches_its_docstring() -> None:
    rng = np.random.default_rng(9)
    for case in range(60):
        shape = (int(rng.integers(1, 30)), int(rng.integers(1, 30)))
        rows, cols = np.nonzero(rng.random(shape) < rng.uniform(0.3, 1.0))
        n = rows.shape[0]
        points = rng.normal(0, 0.01, (n, 3)) + np.array([0.0, 0.0, 1.0])
        points[:, 2] += (rng.random(n) < 0.3) * 0.2  # depth steps
        only = rng.random(n) < rng.uniform(0.0, 1.0)
        max_run = int(rng.integers(1, 5))
        got = _segment_kernels.thin_pixels(points, rows, cols, np.zeros(3), 0.03, max_run, only)
        ref = _thin_reference(points, rows, cols, np.zeros(3), 0.03, max_run, only)
        assert np.array_equal(got, ref), case


def test_ransac_fit_reduces_raw_draws_as_draws_reduced_up_front() -> None:
    rng = np.random.default_rng(12)
    for case in range(40):
        n = int(rng.integers(3, 700))
        points = np.column_stack([rng.uniform(-0.05, 0.05, (n, 2)), rng.normal(0, 0.002, n)])
        points[: n // 3] = rng.uniform(-0.1, 0.1, (n // 3, 3))
        raw = rng.integers(0, 2**31, (3, 200))  # as segment_board draws them
        stride = 1 + case % 3
        got = _ransac_kernels.ransac_fit(points, raw, stride, 0.005, 0.99, 32)
        ref = _ransac_kernels.ransac_fit(points, raw % n, stride, 0.005, 0.99, 32)
        assert got[0] == ref[0] and got[4] == ref[4], case
        for a, b in zip(got[1:4], ref[1:4], strict=True):
            assert np.array_equal(a, b), case
        got_s = _ransac_kernels.score_hypotheses(points, raw, stride, 0.005)
        ref_s = _ransac_kernels.score_hypotheses(points, raw % n, stride, 0.005)
        assert got_s[0] == ref_s[0] and np.array_equal(got_s[1], ref_s[1]), case
        assert got_s[2] == ref_s[2], case


def _crop_reference(
    depth: np.ndarray,
    mask: np.ndarray | None,
    k: CameraIntrinsics,
    wfc: np.ndarray,
    box: Box,
    depth_min: float,
    depth_max: float,
    stride: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int, int]] | None:
    """``crop_window``'s docstring in numpy: every sampled pixel of the window deprojected
    with the same operations in the same order, then the depth range, the mask and the box."""
    lo, hi = box.center - box.half_size, box.center + box.half_size
    intr = np.array((k.fx, k.fy, k.cx, k.cy))
    ok, r0, r1, c0, c1, z_min, z_max = _aoi_kernels.aoi_window(
        lo, hi, wfc, intr, k.width, k.height, 1e-6
    )
    if not ok:
        return None
    z_lo, z_hi = max(depth_min, z_min), min(depth_max, z_max)
    rs = np.arange(r0 + (-r0) % stride, r1, stride)
    cs = np.arange(c0 + (-c0) % stride, c1, stride)
    rr, cc = np.meshgrid(rs, cs, indexing="ij")
    z = depth[rr, cc].astype(np.float64)
    xc = ((cc - k.cx) * (1.0 / k.fx)) * z
    yc = ((rr - k.cy) * (1.0 / k.fy)) * z
    p = [wfc[i, 0] * xc + wfc[i, 1] * yc + wfc[i, 2] * z + wfc[i, 3] for i in range(3)]
    keep = (z >= z_lo) & (z <= z_hi)
    if mask is not None:
        keep &= ~mask[rr, cc]
    for i in range(3):
        keep &= (p[i] >= lo[i]) & (p[i] <= hi[i])
    pts = np.column_stack([p[i][keep] for i in range(3)])
    gr, gc = np.meshgrid(np.arange(rs.size), np.arange(cs.size), indexing="ij")
    return pts, gr[keep], gc[keep], (r0, r1, c0, c1)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the reference's inf depths
def test_crop_matches_the_window_deprojected_in_numpy() -> None:
    rng = np.random.default_rng(21)
    k = CameraIntrinsics(fx=60.0, fy=58.0, cx=31.5, cy=24.0, width=64, height=48)
    wfc = np.eye(4)
    kinds = 0
    for case in range(120):
        depth = rng.uniform(0.5, 2.0, (48, 64)).astype(np.float32)
        depth[rng.random(depth.shape) < 0.2] = rng.choice([0.0, np.nan, np.inf, -1.0])
        if case % 4 == 0:
            depth[:, : int(rng.integers(0, 64))] = 5.0  # background blocks
        mask = rng.random(depth.shape) < 0.1 if case % 3 == 0 else None
        centre = np.array([rng.uniform(-0.8, 0.8), rng.uniform(-0.6, 0.6), rng.uniform(0.7, 1.5)])
        box = Box(center=centre, half_size=np.full(3, rng.uniform(0.05, 0.4)))
        stride = 1 + case % 3
        frame = DepthFrame(depth_m=depth, intrinsics=k, world_from_camera=wfc, stamp_s=0.0)
        ref = _crop_reference(depth, mask, k, wfc, box, 0.3, 3.0, stride)
        spacing = 0.0
        if stride > 1:  # the stride sample_stride gives for this spacing
            z = float(box.center @ wfc[:3, 2])
            spacing = stride * z / np.sqrt(k.fx * k.fy)
            assert sample_stride(z, k, spacing) == stride
        got = crop_aoi_unchecked(frame, box, 0.3, 3.0, mask, spacing)
        assert (got is None) == (ref is None), case
        if got is None:
            continue
        kinds += got.points.shape[0] > 0
        assert got.stride == stride and got.window == ref[3], case
        assert np.array_equal(got.points, ref[0]), case
        assert np.array_equal(got.rows, ref[1]) and np.array_equal(got.cols, ref[2]), case
    assert kinds > 50


def _aoi_box_reference(elbow, hand, size_m, offset_m, up, max_vertical_m) -> Box:
    """``aoi_box``'s general formula: the box holding both cubes, as 0.5 (lo + hi) ±
    half + 0.5 (hi − lo), also when the two are one."""
    hand = np.asarray(hand, float)
    v = hand - np.asarray(elbow, float)
    move = (offset_m / math.sqrt(v @ v)) * v
    half = np.full(3, size_m / 2)
    lo = hi = hand + move
    if up is not None:
        rise = float(move @ up)
        capped = min(max(rise, -max_vertical_m), max_vertical_m)
        if capped != rise:
            other = hand + move + (capped - rise) * up
            lo, hi = np.minimum(lo, other), np.maximum(hi, other)
    return Box(center=0.5 * (lo + hi), half_size=half + 0.5 * (hi - lo))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_aoi_box_cube_is_the_general_formula() -> None:
    rng = np.random.default_rng(4)
    ups = (None, np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))
    for case in range(3000):
        elbow = rng.normal(size=3)
        hand = elbow + rng.normal(size=3) * rng.choice([1e-3, 0.3, 1e3])
        if case % 50 == 0:
            hand[case % 3] = rng.choice([np.inf, -np.inf, np.nan, 1e308, -1.7e308])
        up = ups[case % 3]
        cap = float(rng.choice([0.0, 0.03, 1.0, np.inf]))
        size = (0.2, -0.0, 0.0, 1e-300)[case % 4]
        got = aoi_box(elbow, hand, size, 0.07, up, cap)
        ref = _aoi_box_reference(elbow, hand, size, 0.07, up, cap)
        for a, b in ((got.center, ref.center), (got.half_size, ref.half_size)):
            assert np.array_equal(a, b, equal_nan=True), case
            assert np.array_equal(np.signbit(a), np.signbit(b)), case
