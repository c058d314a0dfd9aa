"""Compiled loops of the segmentation stage (:mod:`perception.segment`); see
:mod:`perception._jit`.

* :func:`largest_component` – one-pass union–find 8-connected components (replaces
  ``scipy.ndimage.label``, same tie-break);
* :func:`grow_board` – the board from the plane inliers: largest component, trimmed
  refit, LO-RANSAC re-selection rounds;
* :func:`planar_extent` – the board's largest in-plane extent.

No input checks: the public functions of :mod:`perception.segment` check theirs (and
:func:`~perception.segment.segment_board` trusts its AoI cloud), then call these.

:func:`grow_board` calls :func:`~perception._ransac_kernels.plane_inliers` and
:func:`~perception._ransac_kernels.trimmed_fit` from the RANSAC stage. numba's disk cache
only notices changes to *this* file: after editing ``_ransac_kernels.py``, the cached
``grow_board`` still runs the old RANSAC kernels until this file changes or
``perception/__pycache__`` is cleared (``test_grow_board_matches_its_steps`` in
``tests/perception/test_kernels.py`` compares it with its steps, so a stale cache whose
results differ fails there).
"""

from __future__ import annotations

import math

import numpy as np

from perception._jit import jit
from perception._ransac_kernels import plane_inliers, trimmed_fit


@jit
def _root(parent: np.ndarray, label: int) -> int:
    while parent[label] != label:
        parent[label] = parent[parent[label]]  # path halving
        label = parent[label]
    return label


@jit
def largest_component(rows: np.ndarray, cols: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(N,) mask of the kept points in the largest 8-connected component of their pixels.

    One raster scan of the kept pixels' bounding box with provisional labels and
    union–find (the decision tree of Wu, Otoo & Suzuki 2009: a pixel whose upper
    neighbour is set takes its label without a union, since its other scanned neighbours
    already touch that one). A component's root is its first label, so of equal
    components the one starting first in raster order wins (as with
    ``scipy.ndimage.label`` + ``argmax`` of the sizes, which the tests compare against).
    """
    n = rows.shape[0]
    out = np.zeros(n, np.bool_)
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    n_kept = 0
    for i in range(n):
        if keep[i]:
            r_lo = min(r_lo, rows[i])
            r_hi = max(r_hi, rows[i])
            c_lo = min(c_lo, cols[i])
            c_hi = max(c_hi, cols[i])
            n_kept += 1
    if n_kept == 0:
        return out
    h = r_hi - r_lo + 1
    w = c_hi - c_lo + 1
    grid = np.full(h * w, -1, np.int32)  # -1 empty, -2 kept and unlabelled, else a label
    for i in range(n):
        if keep[i]:
            grid[(rows[i] - r_lo) * w + cols[i] - c_lo] = -2
    parent = np.empty(n_kept, np.int32)
    labels = 0
    for r in range(h):
        for c in range(w):
            p = r * w + c
            if grid[p] == -1:
                continue
            up = grid[p - w] if r > 0 else -1
            if up >= 0:
                grid[p] = up
                continue
            left = grid[p - 1] if c > 0 else -1
            if left < 0 and r > 0 and c > 0:
                left = grid[p - w - 1]  # up-left; it touches left, so either one will do
            right = grid[p - w + 1] if r > 0 and c + 1 < w else -1  # up-right
            if left >= 0 and right >= 0:
                a = _root(parent, left)
                b = _root(parent, right)
                if a < b:
                    parent[b] = a
                elif b < a:
                    parent[a] = b
                grid[p] = left
            elif left >= 0:
                grid[p] = left
            elif right >= 0:
                grid[p] = right
            else:
                parent[labels] = labels
                grid[p] = labels
                labels += 1
    for label in range(labels):  # parents precede children: one pass flattens
        parent[label] = parent[parent[label]]
    size = np.zeros(labels, np.int64)
    for i in range(n):
        if keep[i]:
            size[parent[grid[(rows[i] - r_lo) * w + cols[i] - c_lo]]] += 1
    best = 0
    for label in range(labels):
        if size[label] > size[best]:
            best = label
    for i in range(n):
        if keep[i]:
            out[i] = parent[grid[(rows[i] - r_lo) * w + cols[i] - c_lo]] == best
    return out


@jit
def grow_board(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    inliers: np.ndarray,
    threshold: float,
    min_points: int,
    rounds: int,
) -> tuple[np.ndarray, int, np.ndarray, float, np.ndarray]:
    """The board from the plane ``inliers``: their largest 8-connected component, its
    trimmed refit, then up to ``rounds`` of LO-RANSAC re-selection (the slab of the refit
    plane, its largest component) while the board grows. Returns (board (N,), count,
    normal, offset, in-plane axes (3, 2)); when the first component has fewer than
    ``min_points`` points only the mask and count are meaningful."""
    board = largest_component(rows, cols, inliers)
    n_board = 0
    for i in range(board.shape[0]):
        n_board += board[i]
    if n_board < max(min_points, 3):
        return board, n_board, np.zeros(3), 0.0, np.zeros((3, 2))
    normal, offset, in_plane = trimmed_fit(points, board, True, 1, 2.5)
    for _ in range(rounds):
        again, n_again = plane_inliers(points, normal, offset, threshold)
        if n_again <= n_board:  # its largest component cannot be larger
            break
        grown = largest_component(rows, cols, again)
        n_grown = 0
        for i in range(grown.shape[0]):
            n_grown += grown[i]
        if n_grown <= n_board:
            break
        board, n_board = grown, n_grown
        normal, offset, in_plane = trimmed_fit(points, board, True, 1, 2.5)
    return board, n_board, normal, offset, in_plane


@jit
def planar_extent(points: np.ndarray, axes: np.ndarray) -> float:
    """Largest (max − min) extent of the points (N ≥ 1, 3) along the columns of ``axes``
    (3, k)."""
    best = 0.0
    for j in range(axes.shape[1]):
        lo = math.inf
        hi = -math.inf
        for i in range(points.shape[0]):
            v = points[i, 0] * axes[0, j] + points[i, 1] * axes[1, j] + points[i, 2] * axes[2, j]
            lo = min(lo, v)
            hi = max(hi, v)
        best = max(best, hi - lo)
    return best
