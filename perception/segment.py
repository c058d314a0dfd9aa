"""Board segmentation: the largest connected component of the plane inliers (paper §4.2).

The paper "filters out any point not on that plane". Plane inliers alone also collect
stray points that happen to lie in the plane's slab (a coplanar finger tip, clutter,
flying pixels). Departure: keep only the largest 8-connected component of inlier pixels
on the AoI's image window (``scipy.ndimage.label``). Pixels of one surface are image
neighbours; a surface elsewhere in the slab is separated by non-inlier pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from perception.ransac import fit_plane_ransac, fit_plane_trimmed

if TYPE_CHECKING:
    from perception.aoi import AoiCloud
    from perception.perceiver import PerceptionConfig

__all__ = ["BoardSegment", "Segmenter", "largest_component", "planar_extent", "segment_board"]


@dataclass(frozen=True, eq=False)
class BoardSegment:
    """The board's points among an AoI cloud's, with the plane fitted to them.

    Attributes:
        mask: (N,) bool over ``cloud.points``.
        normal, offset: the board plane ``normal · p + offset = 0`` (unit normal).
        in_plane: (3, 2) the plane's principal in-plane axes.
    """

    mask: np.ndarray
    normal: np.ndarray
    offset: float
    in_plane: np.ndarray


Segmenter = Callable[
    ["AoiCloud", "PerceptionConfig", np.random.Generator], np.ndarray | BoardSegment | None
]
"""A board segmentation step: ``(cloud, config, rng)`` -> a (N,) bool mask of the board's
points (or a :class:`BoardSegment`), or None when there is no board. Pass one as
``Perceiver(config, segmenter=...)``; the paper's heuristic is :func:`segment_board`."""

_EIGHT = np.ones((3, 3), dtype=bool)


def largest_component(
    rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], keep: np.ndarray
) -> np.ndarray:
    """Mask of the points in the largest 8-connected component of the kept pixels.

    Args:
        rows, cols: (N,) pixel indices of the points within a window of ``shape`` [px].
        shape: (rows, cols) of the window [px].
        keep: (N,) bool, the points eligible (the plane inliers).

    Returns:
        (N,) bool, True for the points of the largest component (all False if none kept).
    """
    kr, kc = rows[keep], cols[keep]
    if kr.shape[0] == 0:
        return np.zeros(rows.shape[0], dtype=bool)
    # Label only the kept pixels' bounding box (the board is a fraction of the window).
    r0, c0 = int(kr.min()), int(kc.min())
    grid = np.zeros((int(kr.max()) - r0 + 1, int(kc.max()) - c0 + 1), dtype=bool)
    kr -= r0
    kc -= c0
    grid[kr, kc] = True
    labels, count = ndimage.label(grid, structure=_EIGHT)
    if count == 1:
        return keep.copy()
    kept_labels = labels[kr, kc]
    sizes = np.bincount(kept_labels, minlength=count + 1)
    sizes[0] = 0
    out = np.zeros(rows.shape[0], dtype=bool)
    out[np.flatnonzero(keep)[kept_labels == int(np.argmax(sizes))]] = True
    return out


def planar_extent(points: np.ndarray, in_plane_axes: np.ndarray) -> float:
    """Largest extent [m] of (N, 3) ``points`` along two in-plane axes (3, 2).

    Pass the plane fit's principal in-plane axes (the last two scatter eigenvectors),
    so the extent is measured along the board's own length and width (max − min of each).
    """
    if points.shape[0] < 2:
        return 0.0
    proj = in_plane_axes.T @ points.T  # (2, N): contiguous rows reduce fast
    return float(np.max(proj.max(axis=1) - proj.min(axis=1)))


def segment_board(
    cloud: AoiCloud,
    config: PerceptionConfig,
    rng: np.random.Generator,
    lap: Callable[[str], None] | None = None,
) -> BoardSegment | None:
    """The paper's segmentation (§4.2) as the default :data:`Segmenter`.

    RANSAC plane on the AoI points, the largest image-connected component of its inliers,
    a trimmed least-squares refit, then local optimisation as in LO-RANSAC: a hypothesis
    from three noisy points is tilted enough to leave the far part of a 10 cm board outside
    the slab, so the inliers are re-selected with the refined plane while the board grows.
    ``lap(stage)`` (if given) is called after the "ransac" and "segment" stages.
    """
    fit = fit_plane_ransac(
        cloud.points,
        config.ransac_threshold_m,
        config.ransac_max_iterations,
        config.ransac_confidence,
        rng,
        config.ransac_batch_size,
        config.ransac_score_points,
    )
    if lap is not None:
        lap("ransac")
    if fit is None or np.count_nonzero(fit.inliers) < config.min_plane_inliers:
        return None
    board = largest_component(cloud.rows, cloud.cols, cloud.shape, fit.inliers)
    n_board = int(np.count_nonzero(board))
    if n_board < config.min_plane_inliers:
        return None
    normal, offset, in_plane = fit_plane_trimmed(cloud.points[board])
    for _ in range(config.ransac_refine_rounds):
        again = np.abs(cloud.points @ normal + offset) < config.ransac_threshold_m
        grown = largest_component(cloud.rows, cloud.cols, cloud.shape, again)
        n_grown = int(np.count_nonzero(grown))
        if n_grown <= n_board:
            break
        board, n_board = grown, n_grown
        normal, offset, in_plane = fit_plane_trimmed(cloud.points[board])
    return BoardSegment(mask=board, normal=normal, offset=offset, in_plane=in_plane)
