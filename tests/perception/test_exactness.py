"""The fast paths of the compiled kernels against plain references of what they compute.

The kernels skip work whose result cannot matter (a RANSAC hypothesis that can no longer
win, a component that cannot grow, grid cells nothing reads) and fuse passes; these tests
hold them to the straightforward computation, bit for bit where the arithmetic is the same:
``core_component`` against ``scipy.ndimage`` (core, largest component, one-pixel growth),
``median_inplace`` against ``np.median``, RANSAC's early-stopping scoring against scoring
every hypothesis in full, ``thin_pixels`` against a direct transcription of its docstring.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from perception import _ransac_kernels, _segment_kernels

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
