"""Compiled loops of the segmentation stage (:mod:`perception.segment`); see
:mod:`perception._jit`.

* :func:`largest_component`, :func:`core_component` – one-pass union–find 8-connected
  components (replaces ``scipy.ndimage.label``, same tie-break), of the kept pixels or of
  their core grown back by a pixel; both are :func:`_components`, which counts the core,
  labels and sizes in one raster scan;
* :func:`grow_board` – the board from the plane inliers: largest component, trimmed
  refit, LO-RANSAC re-selection rounds;
* :func:`planar_extent` – the board's largest in-plane extent;
* :func:`board_points` – the chosen candidate's points, centroid and extent in one pass;
* :func:`select_board` – the board among several plane candidates (RANSAC, grow, remove,
  again), each scored for board-likeness against the AoI and the hand (issue 18): its
  steps :func:`_plane_rounds`, :func:`_edge_on_round`, :func:`_mark_behind`,
  :func:`_choose`; its parameters a :class:`BoardScene` (the AoI and the person) and a
  :class:`BoardParams` (scalars), its result a :class:`BoardChoice`.

No input checks: the public functions of :mod:`perception.segment` check theirs (and
:func:`~perception.segment.segment_board` trusts its AoI cloud), then call these.

:func:`grow_board` calls :func:`~perception._ransac_kernels.plane_inliers` and
:func:`~perception._ransac_kernels.trimmed_fit` from the RANSAC stage. numba's disk cache
only notices changes to *this* file: after editing ``_ransac_kernels.py``, the cached
``grow_board`` (and :func:`select_board`, which calls ``ransac_fit`` too) still runs the old RANSAC kernels until this file changes or
``perception/__pycache__`` is cleared (``test_grow_board_matches_its_steps`` in
``tests/perception/test_kernels.py`` compares it with its steps, so a stale cache whose
results differ fails there).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from perception._jit import jit, jit_inline
from perception._ransac_kernels import plane_inliers, principal, ransac_fit, trimmed_fit


@jit
def _root(parent: np.ndarray, label: int) -> int:
    while parent[label] != label:
        parent[label] = parent[parent[label]]  # path halving
        label = parent[label]
    return label


_EMPTY = -1  # a grid cell of no kept pixel
_KEPT = -2  # a kept pixel that is not a core pixel
_CORE = -3  # a core pixel not labelled yet (labels are >= 0)


@jit_inline
def _label_pixel(grid: np.ndarray, parent: np.ndarray, p: int, w: int, labels: int) -> int:
    """Give the core pixel at cell ``p`` of the padded ``grid`` (row length ``w``) its
    provisional label from its scanned neighbours (the decision tree of Wu, Otoo & Suzuki
    2009: a pixel whose upper neighbour is labelled takes its label without a union, since
    its other scanned neighbours already touch that one), uniting the labels of its left
    (or up-left) and up-right neighbours; returns the number of labels made so far."""
    up = grid[p - w]
    if up >= 0:
        grid[p] = up
        return labels
    left = grid[p - 1]
    if left < 0:
        left = grid[p - w - 1]  # up-left; it touches left, so either one will do
    right = grid[p - w + 1]  # up-right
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
    return labels


@jit_inline
def _in_label(grid: np.ndarray, parent: np.ndarray, q: int, best: int) -> bool:
    """True when cell ``q`` of the labelled ``grid`` is a pixel of component ``best``."""
    label = grid[q]
    return label >= 0 and parent[label] == best


@jit_inline
def _is_core(grid: np.ndarray, p: int, w: int, min_neighbours: int) -> bool:
    """True when the kept pixel at cell ``p`` of the padded ``grid`` (row length ``w``) has
    at least ``min_neighbours`` kept 8-neighbours (any cell that is not ``_EMPTY``)."""
    if min_neighbours <= 0:
        return True
    count = (grid[p - w - 1] != _EMPTY) + (grid[p - w] != _EMPTY)
    count += (grid[p - w + 1] != _EMPTY) + (grid[p - 1] != _EMPTY)
    count += (grid[p + 1] != _EMPTY) + (grid[p + w - 1] != _EMPTY)
    count += (grid[p + w] != _EMPTY) + (grid[p + w + 1] != _EMPTY)
    return count >= min_neighbours


@jit
def _components(
    rows: np.ndarray, cols: np.ndarray, keep: np.ndarray, min_neighbours: int, grow: bool
) -> np.ndarray:
    """(N,) mask: the largest 8-connected component of the kept pixels' core (the kept
    pixels with at least ``min_neighbours`` kept 8-neighbours; all of them with 0), with
    ``grow`` the kept pixels 8-adjacent to it added. The work of :func:`largest_component`
    and :func:`core_component`.

    One grid of the kept pixels' bounding box, padded by a pixel on every side (no bounds
    checks), holds everything: empty cells, kept pixels, core pixels and then their
    labels. One raster scan of the core pixels labels them with union–find
    (:func:`_label_pixel`). When the points come in strictly increasing raster order (an
    AoI cloud's do) that scan runs over the points themselves and also tells each point's
    core from its neighbour count (the whole grid is filled before it) and counts the
    points of each label; otherwise the core is marked first and the grid scanned. A
    component's root is its first label, so of equal components the one starting first in
    raster order wins (as with ``scipy.ndimage.label`` + ``argmax`` of the sizes). Sizes
    count points (a pixel listed twice counts twice).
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
    w = c_hi - c_lo + 3
    grid = np.full((r_hi - r_lo + 3) * w, _EMPTY, np.int32)
    pix = np.empty(n, np.int64)  # each kept point's grid cell
    ordered = True  # strictly increasing cells: raster order, no pixel twice
    last = -1
    for i in range(n):
        if keep[i]:
            p = (rows[i] - r_lo + 1) * w + cols[i] - c_lo + 1
            pix[i] = p
            grid[p] = _KEPT
            ordered = ordered and p > last
            last = p
    parent = np.empty(n_kept, np.int32)
    count = np.zeros(n_kept, np.int64)  # points per provisional label (ordered scan)
    labels = 0
    if ordered:
        # a pixel's scanned neighbours are labelled (core) or _KEPT already, its later
        # ones still _KEPT: its core test reads the same grid as before any labelling
        for i in range(n):
            if keep[i]:
                p = pix[i]
                if _is_core(grid, p, w, min_neighbours):
                    labels = _label_pixel(grid, parent, p, w, labels)
                    count[grid[p]] += 1
    else:
        for i in range(n):
            if keep[i] and _is_core(grid, pix[i], w, min_neighbours):
                grid[pix[i]] = _CORE  # not _EMPTY: the later core tests are unchanged
        for p in range(w, grid.shape[0] - w):  # the unpadded rows, in raster order
            if grid[p] == _CORE:
                labels = _label_pixel(grid, parent, p, w, labels)
        for i in range(n):
            label = grid[pix[i]] if keep[i] else -1
            if label >= 0:
                count[label] += 1
    if labels == 0:
        return out
    for label in range(labels):  # parents precede children: one pass flattens
        parent[label] = parent[parent[label]]
    size = np.zeros(labels, np.int64)
    for label in range(labels):
        size[parent[label]] += count[label]
    best = 0
    for label in range(labels):
        if size[label] > size[best]:
            best = label
    for i in range(n):
        if not keep[i]:
            continue
        p = pix[i]
        if _in_label(grid, parent, p, best):
            out[i] = True
        elif grow:
            out[i] = (
                _in_label(grid, parent, p - w - 1, best)
                or _in_label(grid, parent, p - w, best)
                or _in_label(grid, parent, p - w + 1, best)
                or _in_label(grid, parent, p - 1, best)
                or _in_label(grid, parent, p + 1, best)
                or _in_label(grid, parent, p + w - 1, best)
                or _in_label(grid, parent, p + w, best)
                or _in_label(grid, parent, p + w + 1, best)
            )
    return out


@jit
def largest_component(rows: np.ndarray, cols: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(N,) mask of the kept points in the largest 8-connected component of their pixels.

    One raster scan with provisional labels and union–find (:func:`_components`). A
    component's root is its first label, so of equal components the one starting first in
    raster order wins (as with ``scipy.ndimage.label`` + ``argmax`` of the sizes, which the
    tests compare against).
    """
    return _components(rows, cols, keep, 0, False)


@jit
def core_component(
    rows: np.ndarray, cols: np.ndarray, keep: np.ndarray, min_neighbours: int
) -> np.ndarray:
    """(N,) mask: the largest 8-connected component of the kept pixels' *core* (kept pixels
    with at least ``min_neighbours`` kept 8-neighbours), grown back by one pixel into the
    kept ones 8-adjacent to it. ``min_neighbours`` 0 is :func:`largest_component`.

    Where a curved surface (a palm's rim, a wrist) crosses the plane's slab it leaves a
    band of inliers one or two pixels wide that joins it to the board in the image; such
    a band has no core (a pixel of a 2-wide band has at most 5 kept neighbours), so the
    board's core component stops there, and the one-pixel growth puts back the board's
    own edge pixels (5 kept neighbours on a straight edge) without crossing the bridge.
    One pass of :func:`_components` does the counting, the labelling and the growth.
    """
    if min_neighbours <= 0:
        return _components(rows, cols, keep, 0, False)
    return _components(rows, cols, keep, min_neighbours, True)


@jit
def thin_pixels(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    origin: np.ndarray,
    jump: float,
    max_run: int,
    only: np.ndarray,
) -> np.ndarray:
    """(N,) mask of the points on a structure at most ``max_run`` pixels thick in the image:
    along one of the four pixel directions (row, column, both diagonals) the run of
    depth-continuous pixels through the point (neighbours whose distance from ``origin``
    differs by less than ``jump``) is ``max_run`` pixels or shorter. Only the points in
    ``only`` (N,) are measured (the rest are False, though they still continue runs).

    A board seen within a few degrees of edge-on is such a sliver: across it lie the
    background, far behind, or no return; a surface seen from the front continues across
    every direction for many pixels.

    Only the pixels within ``max_run`` of a measured point are read, so only those get a
    cell of the grid (an int32 index into the distances, -1 where there is no point).
    """
    n = points.shape[0]
    out = np.zeros(n, np.bool_)
    # the runs from the measured points read at most max_run pixels away: the grid covers
    # their bounding box grown by that, and holds the points there as indices into dist
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    for i in range(n):
        if only[i]:
            r_lo = min(r_lo, rows[i])
            r_hi = max(r_hi, rows[i])
            c_lo = min(c_lo, cols[i])
            c_hi = max(c_hi, cols[i])
    if r_hi < 0:
        return out
    r_lo, r_hi, c_lo, c_hi = r_lo - max_run, r_hi + max_run, c_lo - max_run, c_hi + max_run
    pad = max_run + 1
    w = c_hi - c_lo + 1 + 2 * pad
    grid = np.full((r_hi - r_lo + 1 + 2 * pad) * w, -1, np.int32)
    # every point's distance in a branch-free loop (vectorised; the same arithmetic per
    # point), then the grid of those around the measured ones
    dist = np.empty(n)
    ox, oy, oz = origin[0], origin[1], origin[2]
    for i in range(n):
        dx, dy = points[i, 0] - ox, points[i, 1] - oy
        dz = points[i, 2] - oz
        dist[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
    for i in range(n):
        if r_lo <= rows[i] <= r_hi and c_lo <= cols[i] <= c_hi:
            grid[(rows[i] - r_lo + pad) * w + cols[i] - c_lo + pad] = i
    for i in range(n):
        if not only[i]:
            continue
        p = (rows[i] - r_lo + pad) * w + cols[i] - c_lo + pad
        for step in (1, w, w + 1, w - 1):  # right, down, down-right, down-left
            run = 1
            for sign in (1, -1):
                prev = dist[i]
                q = p
                while run <= max_run:  # a run longer than max_run need not be counted
                    q += sign * step
                    j = grid[q]
                    if j < 0:  # no point: the run ends
                        break
                    v = dist[j]
                    if not abs(v - prev) < jump:
                        break
                    prev = v
                    run += 1
            if run <= max_run:
                out[i] = True
                break
    return out
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    for i in range(n):
        r_lo = min(r_lo, rows[i])
        r_hi = max(r_hi, rows[i])
        c_lo = min(c_lo, cols[i])
        c_hi = max(c_hi, cols[i])
    pad = max_run + 1
    h = r_hi - r_lo + 1 + 2 * pad
    w = c_hi - c_lo + 1 + 2 * pad
    grid = np.full(h * w, np.nan)
    dist = np.empty(n)
    for i in range(n):
        dx, dy, dz = points[i, 0] - origin[0], points[i, 1] - origin[1], points[i, 2] - origin[2]
        dist[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
        grid[(rows[i] - r_lo + pad) * w + cols[i] - c_lo + pad] = dist[i]
    for i in range(n):
        if not only[i]:
            continue
        p = (rows[i] - r_lo + pad) * w + cols[i] - c_lo + pad
        for step in (1, w, w + 1, w - 1):  # right, down, down-right, down-left
            run = 1
            for sign in (1, -1):
                prev = dist[i]
                q = p
                for _ in range(max_run):  # a run longer than max_run need not be counted
                    q += sign * step
                    v = grid[q]
                    if not abs(v - prev) < jump:  # NaN (no point) ends the run too
                        break
                    prev = v
                    run += 1
            if run <= max_run:
                out[i] = True
                break
    return out


@jit
def linked_labels(
    rows: np.ndarray, cols: np.ndarray, keep: np.ndarray, link: int
) -> tuple[np.ndarray, int]:
    """Components of the kept points' pixels linked across gaps: two kept pixels are linked
    when they lie within ``link`` pixels of each other in both image directions (Chebyshev
    distance; ``link`` 1 is 8-connectivity). Returns (labels (N,), -1 where not kept, 0…k-1
    in the order of each component's first point; k).

    A board seen within a few degrees of edge-on shows a sliver one or two pixels wide,
    broken where the depth sensor drops returns next to depth jumps: no gap along it is
    wider than a few pixels.
    """
    n = rows.shape[0]
    labels = np.full(n, -1, np.int64)
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    for i in range(n):
        if keep[i]:
            r_lo = min(r_lo, rows[i])
            r_hi = max(r_hi, rows[i])
            c_lo = min(c_lo, cols[i])
            c_hi = max(c_hi, cols[i])
    if r_hi < 0:
        return labels, 0
    h = r_hi - r_lo + 1 + link  # padding below and on both sides: no bounds checks
    w = c_hi - c_lo + 1 + 2 * link
    grid = np.full(h * w, -1, np.int32)  # the kept point at each pixel, -1 none
    for i in range(n):
        if keep[i]:
            grid[(rows[i] - r_lo) * w + cols[i] - c_lo + link] = i
    parent = np.arange(n)
    for i in range(n):
        if not keep[i]:
            continue
        p = (rows[i] - r_lo) * w + cols[i] - c_lo + link
        for dr in range(link + 1):  # the half of the neighbourhood after p in raster order
            for dc in range(-link, link + 1):
                if dr == 0 and dc <= 0:
                    continue
                j = grid[p + dr * w + dc]
                if j < 0:
                    continue
                a = _root(parent, i)
                b = _root(parent, j)
                if a < b:  # a component's root is its lowest index
                    parent[b] = a
                elif b < a:
                    parent[a] = b
    k = 0
    for i in range(n):
        if keep[i]:
            root = _root(parent, i)
            if root == i:
                labels[i] = k
                k += 1
            else:
                labels[i] = labels[root]
    return labels, k


@jit
def _same_mask(a: np.ndarray, b: np.ndarray) -> bool:
    """True when the (N,) masks ``a`` and ``b`` are equal."""
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@jit
def grow_board(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    inliers: np.ndarray,
    threshold: float,
    min_points: int,
    rounds: int,
    core: int = 0,
) -> tuple[np.ndarray, int, np.ndarray, float, np.ndarray]:
    """The board from the plane ``inliers``: their largest 8-connected component (of their
    core, :func:`core_component`, with ``core`` > 0), its trimmed refit, then up to
    ``rounds`` of LO-RANSAC re-selection (the slab of the refit plane, its largest
    component) while the board grows. Returns (board (N,), count, normal, offset,
    in-plane axes (3, 2)); when the first component has fewer than ``min_points`` points
    only the mask and count are meaningful."""
    board = core_component(rows, cols, inliers, core)
    n_board = 0
    for i in range(board.shape[0]):
        n_board += board[i]
    if n_board < max(min_points, 3):
        return board, n_board, np.zeros(3), 0.0, np.zeros((3, 2))
    normal, offset, in_plane = trimmed_fit(points, board, True, 1, 2.5)
    source = inliers  # the mask whose component the board is
    for _ in range(rounds):
        again, n_again = plane_inliers(points, normal, offset, threshold)
        if n_again <= n_board:  # its largest component cannot be larger
            break
        if _same_mask(again, source):  # the same component again: it did not grow
            break
        grown = core_component(rows, cols, again, core)
        n_grown = 0
        for i in range(grown.shape[0]):
            n_grown += grown[i]
        if n_grown <= n_board:
            break
        board, n_board, source = grown, n_grown, again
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


@jit
def board_points(
    points: np.ndarray, mask: np.ndarray, axes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """The ``mask``ed points (M, 3), their centroid (3,) (NaN when M is 0) and their
    :func:`planar_extent` along the columns of ``axes`` (3, k), in one pass."""
    n = points.shape[0]
    m = 0
    for i in range(n):
        m += mask[i]
    out = np.empty((m, 3))
    k = axes.shape[1]
    lo = np.full(k, math.inf)
    hi = np.full(k, -math.inf)
    sx = sy = sz = 0.0
    j = 0
    for i in range(n):
        if not mask[i]:
            continue
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        out[j, 0], out[j, 1], out[j, 2] = x, y, z
        j += 1
        sx += x
        sy += y
        sz += z
        for a in range(k):
            v = x * axes[0, a] + y * axes[1, a] + z * axes[2, a]
            lo[a] = min(lo[a], v)
            hi[a] = max(hi[a], v)
    centroid = np.array((sx / m, sy / m, sz / m)) if m > 0 else np.full(3, np.nan)
    extent = 0.0
    if m >= 2:
        for a in range(k):
            extent = max(extent, hi[a] - lo[a])
    return out, centroid, extent


# Candidate verdicts of select_board (column 0 of its ``info`` rows)
VERDICT_BOARD = 0  # near the hand, inside the AoI, large enough: a board
VERDICT_SMALL = 1  # near the hand, inside the AoI, too small (TARGET_TOO_SMALL)
VERDICT_SPANS = 2  # cut by opposite AoI faces, or by three: larger than the AoI
VERDICT_AWAY = 3  # its plane misses the hand: nobody holds it (a bench, a wall)
VERDICT_BEHIND = 4  # another board candidate hides part of it: a surface behind the board
# select_board's result codes
SELECT_BOARD = 0
SELECT_NO_PLANE = 1
SELECT_TOO_SMALL = 2
SELECT_NOT_A_BOARD = 3
EDGE_ON_TRIES = 3  # planes tried per component of thin pixels (a finger's rim may join it)
INFO_COLUMNS = 9  # verdict, points, hand distance, reach, extent, faces cut, spans, hidden px,
# seen edge-on (0/1)


@jit_inline
def _chord(
    c_lo: np.ndarray,
    c_hi: np.ndarray,
    tang: np.ndarray,
    j: int,
    near_lo: bool,
    x: float,
    y: float,
    z: float,
) -> None:
    """Widen the chord of the AoI face on axis ``j`` (its lower face when ``near_lo``, else
    its upper one) by the point (x, y, z): its coordinate along the face's tangent
    ``tang[j]`` (:func:`_board_features`)."""
    v = x * tang[j, 0] + y * tang[j, 1]
    v += z * tang[j, 2]
    f = j if near_lo else j + 3
    c_lo[f] = min(c_lo[f], v)
    c_hi[f] = max(c_hi[f], v)


@jit
def _board_features(
    points: np.ndarray,
    mask: np.ndarray,
    normal: np.ndarray,
    offset: float,
    in_plane: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    hand: np.ndarray,
    forearm: np.ndarray,
    face_tol: float,
    min_chord: float,
) -> tuple[float, float, float, int, bool, float]:
    """(hand distance, reach, extent, faces touched, spans, bulge) of a candidate's points.

    * hand distance: ``|normal · hand + offset|``, how far the plane passes from the hand;
    * reach: how far the points reach beyond the hand along the forearm direction in the
      plane (in-plane distance from the hand when the forearm is along the normal);
    * extent: largest in-plane extent along the principal axes;
    * faces cut: how many of the 6 AoI faces the points cut along a chord of at least
      ``min_chord`` (the spread, along the line where the plane meets the face, of the
      points within ``face_tol`` of it: a corner poking out cuts a short one); spans: two
      opposite faces cut (a plane within ~5.8 cm of the AoI's centre always does; a
      board, which starts at the hand, does not) or three (a wall or a bench top seen
      around the board and hand that hide part of it; a large tilted board's corners can
      touch three faces, but along short chords);
    * bulge: mean residual of the points within 4 cm of the hand minus the mean residual
      of the others (signed along the normal), over the plane: a curved palm's cap sits on
      one side of the slab.
    """
    nx, ny, nz = normal[0], normal[1], normal[2]
    hand_dist = abs(nx * hand[0] + ny * hand[1] + nz * hand[2] + offset)
    k = forearm[0] * nx + forearm[1] * ny + forearm[2] * nz
    zx, zy, zz = forearm[0] - k * nx, forearm[1] - k * ny, forearm[2] - k * nz
    zn = math.sqrt(zx * zx + zy * zy + zz * zz)
    along = zn >= 0.1
    if along:
        zx, zy, zz = zx / zn, zy / zn, zz / zn
    reach = -math.inf
    # per face (lo x, lo y, lo z, hi x, hi y, hi z): the chord the plane cuts on it, as the
    # spread of the points near the face along the face-plane intersection line
    tang = np.empty((3, 3))
    for j in range(3):
        e0 = 1.0 if j == 0 else 0.0  # the face's axis, e_j
        e1 = 1.0 if j == 1 else 0.0
        e2 = 1.0 if j == 2 else 0.0
        t0, t1, t2 = ny * e2 - nz * e1, nz * e0 - nx * e2, nx * e1 - ny * e0
        tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tn < 1e-6:  # the plane is parallel to the face: any in-plane direction
            t0, t1, t2, tn = in_plane[0, 0], in_plane[1, 0], in_plane[2, 0], 1.0
        tang[j, 0], tang[j, 1], tang[j, 2] = t0 / tn, t1 / tn, t2 / tn
    c_lo = np.full(6, math.inf)
    c_hi = np.full(6, -math.inf)
    # the loop's constants as scalars (array entries would be reloaded at every point)
    hx, hy, hz = hand[0], hand[1], hand[2]
    lo0, lo1, lo2 = lo[0] + face_tol, lo[1] + face_tol, lo[2] + face_tol
    hi0, hi1, hi2 = hi[0] - face_tol, hi[1] - face_tol, hi[2] - face_tol
    a00, a10, a20 = in_plane[0, 0], in_plane[1, 0], in_plane[2, 0]
    a01, a11, a21 = in_plane[0, 1], in_plane[1, 1], in_plane[2, 1]
    e_lo0 = e_lo1 = math.inf
    e_hi0 = e_hi1 = -math.inf
    for i in range(points.shape[0]):
        if not mask[i]:
            continue
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        dx, dy, dz = x - hx, y - hy, z - hz
        if along:
            r = dx * zx + dy * zy + dz * zz
        else:
            h = dx * nx + dy * ny + dz * nz
            r = math.sqrt(max(dx * dx + dy * dy + dz * dz - h * h, 0.0))
        reach = max(reach, r)
        if x <= lo0 or x >= hi0:
            _chord(c_lo, c_hi, tang, 0, x <= lo0, x, y, z)
        if y <= lo1 or y >= hi1:
            _chord(c_lo, c_hi, tang, 1, y <= lo1, x, y, z)
        if z <= lo2 or z >= hi2:
            _chord(c_lo, c_hi, tang, 2, z <= lo2, x, y, z)
        v = x * a00 + y * a10
        v += z * a20
        e_lo0, e_hi0 = min(e_lo0, v), max(e_hi0, v)
        v = x * a01 + y * a11
        v += z * a21
        e_lo1, e_hi1 = min(e_lo1, v), max(e_hi1, v)
    faces = 0
    cut = np.zeros(6, np.bool_)
    for f in range(6):
        cut[f] = c_hi[f] - c_lo[f] >= min_chord
        faces += cut[f]
    spans = faces >= 3 or (cut[0] and cut[3]) or (cut[1] and cut[4]) or (cut[2] and cut[5])
    extent = max(e_hi0 - e_lo0, e_hi1 - e_lo1)
    return hand_dist, reach, extent, faces, spans, 0.0


@jit_inline
def _count_hidden(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    label: np.ndarray,
    board: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    origin: np.ndarray,
    behind_depth: float,
    hidden: np.ndarray,
    r_lo: int,
    r_hi: int,
    c_lo: int,
    c_hi: int,
) -> None:
    """The counting of :func:`_mark_behind`: ``hidden[a, b]``, the points of board candidate
    a that a 4-neighbour pixel of board candidate b hides (the ``board`` (N,) points, whose
    pixels lie in rows ``r_lo``–``r_hi`` and columns ``c_lo``–``c_hi``)."""
    n = points.shape[0]
    h = r_hi - r_lo + 3
    w = c_hi - c_lo + 3
    grid = np.full(h * w, -1, np.int32)  # the board candidate's point at each pixel
    dist = np.empty(n)
    for i in range(n):
        if board[i]:
            grid[(rows[i] - r_lo + 1) * w + cols[i] - c_lo + 1] = i
            dx, dy = points[i, 0] - origin[0], points[i, 1] - origin[1]
            dz = points[i, 2] - origin[2]
            dist[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
    for i in range(n):
        if not board[i]:
            continue
        a = label[i]
        p = (rows[i] - r_lo + 1) * w + cols[i] - c_lo + 1
        for q in (p - w, p - 1, p + 1, p + w):
            j = grid[q]
            if j < 0 or label[j] == a or dist[j] >= dist[i]:
                continue
            nrm = normals[a]
            gap = nrm[0] * points[j, 0] + nrm[1] * points[j, 1] + nrm[2] * points[j, 2]
            if abs(gap + offsets[a]) >= behind_depth:
                hidden[a, label[j]] += 1
                break


@jit
def _mark_behind(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    label: np.ndarray,
    info: np.ndarray,
    made: int,
    normals: np.ndarray,
    offsets: np.ndarray,
    origin: np.ndarray,
    behind_depth: float,
    behind_pixels: int,
) -> None:
    """Set ``VERDICT_BEHIND`` on the board candidates another board candidate hides: a
    point of candidate A whose 4-neighbour pixel belongs to board candidate B, nearer
    ``origin`` and at least ``behind_depth`` off A's plane (``normals``, ``offsets``) on the
    camera's side is hidden by B (measured off the plane, not along the ray, so a finger
    resting on the board seen at a slant does not count); ``behind_pixels`` such points
    make A a surface behind B. Column 7 of ``info`` gets A's largest hidden count."""
    n = points.shape[0]
    # only board candidates' points are looked at and looked up: the grid covers their
    # bounding box (padded by a pixel) and only they get a distance
    board = np.zeros(n, np.bool_)
    r_lo = c_lo = 1 << 62
    r_hi = c_hi = -1
    for i in range(n):
        if label[i] >= 0 and info[label[i], 0] == VERDICT_BOARD:
            board[i] = True
            r_lo = min(r_lo, rows[i])
            r_hi = max(r_hi, rows[i])
            c_lo = min(c_lo, cols[i])
            c_hi = max(c_hi, cols[i])
    hidden = np.zeros((made, made), np.int64)
    if r_hi >= 0:
        _count_hidden(
            points,
            rows,
            cols,
            label,
            board,
            normals,
            offsets,
            origin,
            behind_depth,
            hidden,
            r_lo,
            r_hi,
            c_lo,
            c_hi,
        )
    for a in range(made):
        worst = 0
        for b in range(made):
            worst = max(worst, hidden[a, b])
        info[a, 7] = worst
        if info[a, 0] == VERDICT_BOARD and worst >= behind_pixels:
            info[a, 0] = VERDICT_BEHIND


@jit
def _edge_on_candidate(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    eligible: np.ndarray,
    origin: np.ndarray,
    threshold: float,
    min_points: int,
    cos_grazing: float,
    min_width: float,
    link: int,
    jump: float,
    max_run: int,
    draws: np.ndarray,
    confidence: float,
    batch: int,
) -> tuple[np.ndarray, int, np.ndarray, float, np.ndarray]:
    """The largest board seen nearly edge-on among the ``eligible`` points: a component of
    thin pixels (:func:`thin_pixels`, ``max_run``, ``jump``) linked across gaps of up to
    ``link`` pixels (:func:`linked_labels`) whose plane (RANSAC on the component with the
    pre-drawn triplets ``draws`` (3, K), then a trimmed fit of its inliers: the rim of a
    palm or a finger seen grazing may join the sliver) is seen more nearly
    edge-on than ``cos_grazing`` from ``origin`` and whose slab (``threshold``) holds
    ``min_points`` of its points spread ``min_width`` or more along both in-plane axes (a
    plane, not a rim or a wire). Returns (mask (N,), count (0: none), normal, offset,
    in-plane axes (3, 2)).

    RANSAC seldom draws three points of such a sliver (tens among the AoI's hundreds), and
    a plane through the camera cannot be told from any band of pixels a few wide by its
    inliers: the sliver is found by its shape in the image instead, and its 3D points fix
    the plane (their depth noise runs along the rays, which lie nearly in it).
    """
    n = points.shape[0]
    best = np.zeros(n, np.bool_)
    normal_b, offset_b, axes_b = np.zeros(3), 0.0, np.zeros((3, 2))
    if np.count_nonzero(eligible) < min_points:  # most frames: the rounds took the board
        return best, 0, normal_b, offset_b, axes_b
    thin = thin_pixels(points, rows, cols, origin, jump, max_run, eligible)
    if np.count_nonzero(thin) < min_points:  # no component of them can be large enough
        return best, 0, normal_b, offset_b, axes_b
    labels, k = linked_labels(rows, cols, thin, link)
    size = np.zeros(k, np.int64)
    for i in range(n):
        if labels[i] >= 0:
            size[labels[i]] += 1
    n_best = 0
    for c in range(k):
        if size[c] < min_points or size[c] <= n_best:
            continue
        rest = labels == c
        n_rest = size[c]
        for _ in range(EDGE_ON_TRIES):  # planes of the component, largest first
            if n_rest < min_points or n_rest <= n_best:
                break
            idx = np.flatnonzero(rest)
            # draws % len(idx): ransac_fit reduces the triplets it scores
            found, normal, offset, inl, n_in = ransac_fit(
                points[idx], draws, 1, threshold, confidence, batch
            )
            if not found or n_in < min_points or n_in <= n_best:
                break
            comp = np.zeros(n, np.bool_)
            for j in range(idx.shape[0]):
                if inl[j]:
                    comp[idx[j]] = True
                    rest[idx[j]] = False
            n_rest -= n_in
            normal, offset, axes = trimmed_fit(points, comp, True, 1, 2.5)
            slab, _ = plane_inliers(points, normal, offset, threshold)
            m = 0
            for i in range(n):
                comp[i] = comp[i] and slab[i]
                m += comp[i]
            if m < min_points or m <= n_best:
                continue
            if not _seen_edge_on(points, comp, normal, origin, cos_grazing):
                continue
            if _narrowest_extent(points, comp, axes) < min_width:
                continue
            best, n_best = comp, m
            normal_b, offset_b, axes_b = normal, offset, axes
    return best, n_best, normal_b, offset_b, axes_b


@jit
def _narrowest_extent(points: np.ndarray, mask: np.ndarray, axes: np.ndarray) -> float:
    """The smaller of the masked points' extents along the two columns of ``axes`` (3, 2)."""
    lo0 = lo1 = math.inf
    hi0 = hi1 = -math.inf
    for i in range(points.shape[0]):
        if mask[i]:
            x, y, z = points[i, 0], points[i, 1], points[i, 2]
            v0 = x * axes[0, 0] + y * axes[1, 0] + z * axes[2, 0]
            v1 = x * axes[0, 1] + y * axes[1, 1] + z * axes[2, 1]
            lo0, hi0 = min(lo0, v0), max(hi0, v0)
            lo1, hi1 = min(lo1, v1), max(hi1, v1)
    return min(hi0 - lo0, hi1 - lo1)


@jit
def _seen_edge_on(
    points: np.ndarray,
    inliers: np.ndarray,
    normal: np.ndarray,
    origin: np.ndarray,
    cos_grazing: float,
) -> bool:
    """True when the plane of ``normal`` is seen from ``origin`` more nearly edge-on than
    ``cos_grazing``: |cos| of the angle between the normal and the ray to the centroid of
    the ``inliers``."""
    sx = sy = sz = 0.0
    m = 0
    for j in range(points.shape[0]):
        if inliers[j]:
            sx += points[j, 0]
            sy += points[j, 1]
            sz += points[j, 2]
            m += 1
    if m == 0:
        return False
    dx, dy, dz = sx / m - origin[0], sy / m - origin[1], sz / m - origin[2]
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not dn > 0.0:
        return False
    return abs(normal[0] * dx + normal[1] * dy + normal[2] * dz) / dn < cos_grazing


class BoardScene(NamedTuple):
    """Where :func:`select_board` looks for the board: the AoI box and the person, each a
    (3,) float64 array in the world frame [m]."""

    lo: np.ndarray
    """The AoI box's lower corner [m]."""
    hi: np.ndarray
    """The AoI box's upper corner [m]."""
    hand: np.ndarray
    """The tracked hand point [m]."""
    forearm: np.ndarray
    """The unit elbow→hand direction."""
    origin: np.ndarray
    """The camera's optical centre [m]."""
    known: np.ndarray
    """(m, 4) float64, surfaces rejected as larger than the AoI on earlier frames: rows
    ``(nx, ny, nz, offset)`` of planes ``n · p + offset = 0`` (m may be 0)."""


class BoardParams(NamedTuple):
    """The parameters of :func:`select_board`, scalars only (numba passes the record to the
    compiled code as it is); :func:`perception.segment.segment_board` fills it from the
    :class:`~perception.config.PerceptionConfig`."""

    threshold: float
    """RANSAC inlier slab half-width [m] (``ransac.threshold_m``)."""
    confidence: float
    """RANSAC stop confidence (``ransac.confidence``)."""
    batch: int
    """RANSAC hypotheses per batch (``ransac.batch_size``)."""
    score_points: int
    """Most points a hypothesis is scored on (``ransac.score_points``)."""
    min_plane_inliers: int
    """Fewest points of a plane's connected body (``ransac.min_inliers``)."""
    min_target_points: int
    """Fewest points of a board (``board.min_target_points``)."""
    min_extent: float
    """Smallest in-plane extent of a board [m] (``board.min_target_extent_m``)."""
    refine_rounds: int
    """LO-RANSAC re-selection rounds (``ransac.refine_rounds``)."""
    local_optimisation: bool
    """Grow the inliers with :func:`grow_board` (``ransac.local_optimisation``)."""
    selection: bool
    """Choose the board among candidates (``board.selection``); False: one plane, the paper."""
    max_hand_distance: float
    """A board's plane passes within this of the hand [m] (:func:`~perception.segment.hand_tolerances`)."""
    face_tol: float
    """Points within this of an AoI face lie on it [m] (``board.face_tolerance_m``)."""
    min_chord: float
    """Shortest chord that cuts an AoI face [m] (``board.min_cut_m``)."""
    core: int
    """Inlier 8-neighbours of a core pixel, 0: plain components (``board.core_neighbours``)."""
    hand_exclusion: float
    """Points within this of the hand join no candidate [m] (:func:`~perception.segment.hand_tolerances`)."""
    behind_depth: float
    """Depth off a candidate's plane that hides it [m] (``board.behind_depth_m``)."""
    behind_pixels: int
    """Hidden pixels that make a candidate a surface behind (``board.behind_pixels``)."""
    cos_edge_on: float
    """cos of ``board.edge_on_deg``; 0: no edge-on candidate."""
    edge_on_link: int
    """Gaps linked between thin pixels [px] (``board.edge_on_link_px``)."""
    edge_on_width: float
    """Narrowest in-plane spread of an edge-on candidate [m] (``board.edge_on_min_width_m``)."""
    thin_jump: float
    """Depth step between surfaces [m] (``board.thin_jump_m``)."""
    thin_run: int
    """Thickest thin structure [px] (``board.thin_px``)."""
    edge_on_margin: float
    """The edge-on candidate's handicap [m] (``board.edge_on_margin_m``)."""
    known_cos: float
    """cos of ``board.surface_match_deg``: a candidate's normal this close to a known
    surface's..."""
    known_dist: float
    """...and its plane within this of it at the point nearest the hand [m]
    (``board.surface_match_m``) is that surface."""


class BoardChoice(NamedTuple):
    """What :func:`select_board` found."""

    code: int
    """``SELECT_*``."""
    mask: np.ndarray
    """(N,) bool, the chosen candidate's points."""
    normal: np.ndarray
    """(3,) its plane's unit normal."""
    offset: float
    """Its plane's offset [m] (``normal · p + offset = 0``)."""
    in_plane: np.ndarray
    """(3, 2) its principal in-plane axes."""
    info: np.ndarray
    """(rounds (+ 1 with the edge-on candidate), ``INFO_COLUMNS``) per candidate made, NaN
    rows unused."""
    chosen: int
    """The chosen candidate's row of ``info``; -1 when none was made."""
    normals: np.ndarray
    """(rows of ``info``, 3) each candidate's plane normal (rows not made: zeros)."""
    offsets: np.ndarray
    """(rows of ``info``,) each candidate's plane offset [m]."""


_Choice = tuple[
    int, np.ndarray, np.ndarray, float, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray
]
"""A :class:`BoardChoice`'s fields, as the compiled code returns them (numba boxes a
NamedTuple by calling its class, ~0.5 µs; :func:`select_board` makes it)."""


class _Candidates(NamedTuple):
    """The candidates :func:`select_board` made, a row (slot) each, filled in order."""

    info: np.ndarray
    """(slots, ``INFO_COLUMNS``) per candidate, NaN rows unused."""
    label: np.ndarray
    """(N,) int64, the slot each point went to (-1: none)."""
    normals: np.ndarray
    """(slots, 3) plane normals."""
    offsets: np.ndarray
    """(slots,) plane offsets [m]."""
    axes: np.ndarray
    """(slots, 3, 2) principal in-plane axes."""
    reaches: np.ndarray
    """(slots,) reach beyond the hand [m]."""


def select_board(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    draws: np.ndarray,
    scene: BoardScene,
    params: BoardParams,
) -> BoardChoice:
    """The board among up to ``draws.shape[0]`` plane candidates of the AoI ``points``
    (N, 3), pixels ``rows``, ``cols`` (N,), with the pre-drawn RANSAC triplets ``draws``
    (rounds, 3, K).

    The plane candidates (:func:`_plane_rounds`) come first, then with ``params.selection``
    and ``params.cos_edge_on`` > 0 one candidate seen nearly edge-on
    (:func:`_edge_on_round`); each gets a verdict (``VERDICT_*``). Then a board candidate
    is *behind* (``VERDICT_BEHIND``) when another board candidate hides it:
    ``params.behind_pixels`` of its pixels have an image neighbour of that one nearer the
    camera at ``scene.origin`` and at least ``params.behind_depth`` off its plane
    (:func:`_mark_behind`; a wall or a bench top behind the board is seen around the
    board's silhouette, the held board is in front of everything but the fingers on it).
    Of the boards, the one reaching furthest beyond the hand along the in-plane
    ``scene.forearm`` direction is chosen (:func:`_choose`: the board sticks out of the
    pinch toward the robot; the palm and fingers do not).

    Points within ``params.hand_exclusion`` of the hand point take part in no candidate
    (the palm lies around the hand point; the board starts beyond the pinch).

    With ``params.selection`` False only the first candidate is made, from all the points,
    and returned as it is (the paper: the largest plane in the AoI is the board).

    The compiled kernel is :func:`_select_board`: numba reads a NamedTuple argument on
    its slow path (~3 µs a call for these two), so they travel as their fields and the
    kernel puts them together again.
    """
    return BoardChoice._make(_select_board(points, rows, cols, draws, *scene, *params))


@jit
def _select_board(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    draws: np.ndarray,
    *fields: Any,
) -> _Choice:
    """:func:`select_board`, its ``scene`` and ``params`` given as their ``fields``."""
    scene = BoardScene(*fields[:6])
    params = BoardParams(*fields[6:])

    n = points.shape[0]
    selection = params.selection
    rounds = draws.shape[0] if selection else 1
    edge_on = selection and params.cos_edge_on > 0.0
    slots = rounds + 1 if edge_on else rounds
    cands = _Candidates(
        np.full((slots, INFO_COLUMNS), np.nan),
        np.full(n, -1, np.int64),
        np.zeros((slots, 3)),
        np.zeros(slots),
        np.zeros((slots, 3, 2)),
        np.zeros(slots),
    )
    left = np.ones(n, np.bool_)
    if selection and params.hand_exclusion > 0.0:
        hand = scene.hand
        r2 = params.hand_exclusion * params.hand_exclusion
        for i in range(n):
            dx, dy, dz = points[i, 0] - hand[0], points[i, 1] - hand[1], points[i, 2] - hand[2]
            left[i] = dx * dx + dy * dy + dz * dz > r2
    eligible = left.copy()  # the edge-on candidate's: outside the hand, in no candidate
    made = _plane_rounds(points, rows, cols, draws, rounds, scene, params, left, cands)
    if edge_on:
        made = _edge_on_round(points, rows, cols, draws[0], scene, params, eligible, cands, made)
    if made == 0:
        empty = np.zeros(n, np.bool_)
        return (
            SELECT_NO_PLANE,
            empty,
            np.zeros(3),
            0.0,
            np.zeros((3, 2)),
            cands.info,
            -1,
            cands.normals,
            cands.offsets,
        )
    if selection and scene.known.shape[0] > 0:
        _mark_known(cands, made, scene, params)
    boards = 0
    for k in range(made):
        boards += cands.info[k, 0] == VERDICT_BOARD
    if selection and boards > 1:  # one board candidate cannot hide another
        _mark_behind(
            points,
            rows,
            cols,
            cands.label,
            cands.info,
            made,
            cands.normals,
            cands.offsets,
            scene.origin,
            params.behind_depth,
            params.behind_pixels,
        )
    return _choose(cands, made, selection, params.edge_on_margin)


@jit_inline
def _mark_known(cands: _Candidates, made: int, scene: BoardScene, params: BoardParams) -> None:
    """A board (or too small a board) candidate in the plane of a surface rejected as larger
    than the AoI on an earlier frame (``scene.known``) is that surface
    (``VERDICT_SPANS``, column 6 of its row: 2): its plane's normal within ``params.known_cos``
    of the surface's, and at its point nearest the hand within ``params.known_dist`` of it.
    What hides one of a bench top's cuts does not make the bench a board."""
    info, known, hand = cands.info, scene.known, scene.hand
    for k in range(made):
        if info[k, 0] != VERDICT_BOARD and info[k, 0] != VERDICT_SMALL:
            continue
        nk = cands.normals[k]
        dk = nk[0] * hand[0] + nk[1] * hand[1] + nk[2] * hand[2] + cands.offsets[k]
        # the hand projected onto the candidate's plane
        px, py, pz = hand[0] - dk * nk[0], hand[1] - dk * nk[1], hand[2] - dk * nk[2]
        for j in range(known.shape[0]):
            cos = abs(known[j, 0] * nk[0] + known[j, 1] * nk[1] + known[j, 2] * nk[2])
            if cos < params.known_cos:
                continue
            off = known[j, 0] * px + known[j, 1] * py + known[j, 2] * pz + known[j, 3]
            if abs(off) <= params.known_dist:
                info[k, 0], info[k, 6] = VERDICT_SPANS, 2.0
                break


@jit_inline
def _verdict(
    spans: bool,
    hand_dist: float,
    n_cand: int,
    extent: float,
    reach: float,
    params: BoardParams,
    edge_on: bool,
) -> int:
    """A candidate's ``VERDICT_*``: larger than the AoI (``spans``), away from the hand
    (its plane misses it by more than ``params.max_hand_distance``), too small (a plane
    candidate: ``params.min_target_points``, ``params.min_extent``; the edge-on one: the
    extent, and its reach short of ``params.hand_exclusion + params.edge_on_margin``) or
    a board."""
    if spans:
        return VERDICT_SPANS
    if hand_dist > params.max_hand_distance:
        return VERDICT_AWAY
    if edge_on:
        if extent < params.min_extent or reach < params.hand_exclusion + params.edge_on_margin:
            return VERDICT_SMALL
    elif n_cand < params.min_target_points or extent < params.min_extent:
        return VERDICT_SMALL
    return VERDICT_BOARD


@jit_inline
def _judge(
    cands: _Candidates,
    c: int,
    points: np.ndarray,
    mask: np.ndarray,
    n_cand: int,
    normal: np.ndarray,
    offset: float,
    axes: np.ndarray,
    scene: BoardScene,
    params: BoardParams,
    edge_on: bool,
) -> int:
    """Row ``c`` of ``cands``: the features (:func:`_board_features`) and the verdict
    (:func:`_verdict`) of the candidate of the ``mask``-ed ``points`` (``n_cand`` of them)
    on the plane (``normal``, ``offset``, in-plane ``axes``); returns the verdict."""
    hand_dist, reach, extent, faces, spans, _ = _board_features(
        points,
        mask,
        normal,
        offset,
        axes,
        scene.lo,
        scene.hi,
        scene.hand,
        scene.forearm,
        params.face_tol,
        params.min_chord,
    )
    verdict = _verdict(spans, hand_dist, n_cand, extent, reach, params, edge_on)
    info = cands.info
    info[c, 0], info[c, 1], info[c, 2], info[c, 3] = verdict, n_cand, hand_dist, reach
    info[c, 4], info[c, 5], info[c, 6], info[c, 7] = extent, faces, spans, 0.0
    info[c, 8] = 1.0 if edge_on else 0.0
    cands.normals[c], cands.offsets[c], cands.axes[c] = normal, offset, axes
    cands.reaches[c] = reach
    return verdict


@jit_inline
def _plane_rounds(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    draws: np.ndarray,
    rounds: int,
    scene: BoardScene,
    params: BoardParams,
    left: np.ndarray,
    cands: _Candidates,
) -> int:
    """The plane candidates of :func:`select_board`; returns how many were made.

    Round k: RANSAC (``ransac_fit``) on the points ``left`` (no earlier candidate took
    them), with the pre-drawn triplets ``draws[k] % n_left``; its inliers grown into a
    candidate (:func:`grow_board` with ``params.refine_rounds``, or with
    ``params.local_optimisation`` False the largest component of the plain RANSAC inliers
    and RANSAC's own least-squares plane; components of the inliers' core,
    :func:`core_component`, with ``params.core`` > 0); the candidate's points are removed
    (with a candidate larger than the AoI or away from the hand, every point in its
    plane's slab: the other pieces of a bench top or a wall the arm cuts apart) and the
    next round runs on the rest; a plane whose inliers have no connected body of
    ``params.min_plane_inliers`` makes no candidate, its inliers are removed and the next
    round runs (a bench top grazing the AoI's bottom face). Each candidate is judged
    (:func:`_judge`: cut by opposite faces of the box ``scene.lo``–``scene.hi``, or by
    three, along chords of ``params.min_chord`` or more, within ``params.face_tol``:
    :func:`_board_features`).
    """
    n = points.shape[0]
    threshold, min_plane_inliers = params.threshold, params.min_plane_inliers
    idx = np.empty(n, np.int64)
    label = cands.label
    made = 0
    for k in range(rounds):
        m = 0
        for i in range(n):
            if left[i]:
                idx[m] = i
                m += 1
        if m < max(min_plane_inliers, 3):
            break
        pts = np.empty((m, 3))
        r_k = np.empty(m, np.int64)
        c_k = np.empty(m, np.int64)
        for j in range(m):
            i = idx[j]
            pts[j, 0], pts[j, 1], pts[j, 2] = points[i, 0], points[i, 1], points[i, 2]
            r_k[j], c_k[j] = rows[i], cols[i]
        stride = max(1, -(-m // params.score_points))
        # draws[k] % m: ransac_fit reduces the triplets it scores
        found, normal, offset, inliers, n_in = ransac_fit(
            pts, draws[k], stride, threshold, params.confidence, params.batch
        )
        if not found or n_in < min_plane_inliers:
            break
        if params.local_optimisation:
            cand, n_cand, normal, offset, axes = grow_board(
                pts,
                r_k,
                c_k,
                inliers,
                threshold,
                min_plane_inliers,
                params.refine_rounds,
                params.core,
            )
        else:
            cand = largest_component(r_k, c_k, inliers)
            n_cand = 0
            for j in range(m):
                n_cand += cand[j]
            axes = np.zeros((3, 2))
            if n_cand >= 3:
                _, vecs = principal(pts, cand, True)
                axes = vecs[:, 1:].copy()
        if n_cand < max(min_plane_inliers, 3):
            # a plane with support but no connected body (a bench top grazing an AoI face,
            # scattered points): its inliers join no candidate, the next round goes on
            for j in range(m):
                if inliers[j]:
                    left[idx[j]] = False
            continue
        c = made  # candidates fill the rows in order; a round may make none
        verdict = _judge(cands, c, pts, cand, n_cand, normal, offset, axes, scene, params, False)
        for j in range(m):
            if cand[j]:
                left[idx[j]] = False
                label[idx[j]] = c
        if verdict == VERDICT_SPANS or verdict == VERDICT_AWAY:
            # a surface that is not the board (a bench top, a wall): its other pieces, cut
            # apart by the arm, the hand or the robot in front of it, join no later
            # candidate, so the rounds left go to other planes
            for j in range(m):
                if left[idx[j]]:
                    gap = normal[0] * pts[j, 0] + normal[1] * pts[j, 1] + normal[2] * pts[j, 2]
                    if abs(gap + offset) < threshold:
                        left[idx[j]] = False
        made += 1
    return made


@jit_inline
def _edge_on_round(
    points: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    draws: np.ndarray,
    scene: BoardScene,
    params: BoardParams,
    eligible: np.ndarray,
    cands: _Candidates,
    made: int,
) -> int:
    """The edge-on candidate of :func:`select_board`, after the plane rounds; returns the
    candidates made so far (``made``, one more when it is found).

    It is looked for among the ``eligible`` points (outside the hand exclusion) that no
    candidate took (a plane with no connected body, which removed its inliers from the
    rounds, may be its sliver): a board seen nearly edge-on (:func:`_edge_on_candidate`,
    with the triplets ``draws`` (3, K): thin pixels linked across ``params.edge_on_link``
    pixels, a plane seen more nearly edge-on than ``params.cos_edge_on``,
    ``params.edge_on_width`` wide both ways), which needs only ``params.min_plane_inliers``
    points to be a board (seen at incidence θ a surface shows cos θ of its face-on pixels).
    It is judged as the others (column 8 of its row: 1), but as the weaker evidence (tens
    of points on a plane through the camera, which noise can fake) it must reach
    ``params.edge_on_margin`` beyond the hand exclusion to be a board (:func:`_verdict`),
    and ranks by its reach less ``params.edge_on_margin`` (:func:`_choose`; where the
    hand's plane is the best other candidate, the board reaches a board's length further).
    """
    n = points.shape[0]
    label = cands.label
    for i in range(n):  # not the rounds' candidates; what their planes only removed
        eligible[i] = eligible[i] and label[i] < 0
    cand, n_cand, normal, offset, axes = _edge_on_candidate(
        points,
        rows,
        cols,
        eligible,
        scene.origin,
        params.threshold,
        max(params.min_plane_inliers, 3),
        params.cos_edge_on,
        params.edge_on_width,
        params.edge_on_link,
        params.thin_jump,
        params.thin_run,
        draws,
        params.confidence,
        params.batch,
    )
    if n_cand == 0:
        return made
    c = made
    _judge(cands, c, points, cand, n_cand, normal, offset, axes, scene, params, True)
    for i in range(n):
        if cand[i]:
            label[i] = c
    return made + 1


@jit_inline
def _choose(cands: _Candidates, made: int, selection: bool, edge_on_margin: float) -> _Choice:
    """The candidate :func:`select_board` returns among the ``made`` ones: a board before a
    too small one before a rejected one; among boards the one reaching furthest beyond the
    hand (the edge-on one less ``edge_on_margin``), among the others the largest. Without
    ``selection`` the first."""
    info = cands.info
    best = -1
    best_rank = -1  # 0 rejected, 1 too small, 2 board; ties: larger reach (boards) or size
    best_key = -math.inf
    for k in range(made):
        verdict = info[k, 0]
        if not selection:
            rank, key = 2, 0.0
        elif verdict == VERDICT_BOARD:
            rank, key = 2, cands.reaches[k] - (edge_on_margin if info[k, 8] == 1.0 else 0.0)
        elif verdict == VERDICT_SMALL:
            rank, key = 1, info[k, 1]
        else:
            rank, key = 0, info[k, 1]
        if rank > best_rank or (rank == best_rank and key > best_key):
            best, best_rank, best_key = k, rank, key
    label = cands.label
    n = label.shape[0]
    best_mask = np.zeros(n, np.bool_)
    for i in range(n):
        best_mask[i] = label[i] == best
    if best_rank == 2:
        best_code = SELECT_BOARD
    elif best_rank == 1:
        best_code = SELECT_TOO_SMALL
    else:
        best_code = SELECT_NOT_A_BOARD
    best_normal = cands.normals[best].copy()
    best_offset = cands.offsets[best]
    best_axes = cands.axes[best].copy()
    return (
        best_code,
        best_mask,
        best_normal,
        best_offset,
        best_axes,
        info,
        best,
        cands.normals,
        cands.offsets,
    )
