"""Board segmentation: the largest connected component of the plane inliers (paper §4.2).

The paper "filters out any point not on that plane". Plane inliers alone also collect
stray points that happen to lie in the plane's slab (a coplanar finger tip, clutter,
flying pixels). Departure: keep only the largest 8-connected component of inlier pixels
on the AoI's image window (one-pass union–find,
:func:`perception._segment_kernels.largest_component`; the tests check it against
``scipy.ndimage.label``). Pixels of one surface are image neighbours; a surface elsewhere
in the slab is separated by non-inlier pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from perception import _segment_kernels
from perception.errors import PerceptionError
from perception.ransac import fit_plane_ransac_unchecked
from perception.types import index_view, points_view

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
    n = np.shape(rows)[0] if np.ndim(rows) == 1 else -1
    rows = index_view("rows", rows, n)
    cols = index_view("cols", cols, n)
    keep = index_view("keep", keep, n, np.bool_)
    for name, idx, size in (("rows", rows, shape[0]), ("cols", cols, shape[1])):
        if n and not (0 <= int(idx.min()) and int(idx.max()) < size):
            raise PerceptionError(
                f"{name} must lie in [0, {size}) (the window shape {tuple(shape)}); "
                f"got [{int(idx.min())}, {int(idx.max())}]"
            )
    return _segment_kernels.largest_component(rows, cols, keep)


def planar_extent(points: np.ndarray, in_plane_axes: np.ndarray) -> float:
    """Largest extent [m] of (N, 3) ``points`` along two in-plane axes (3, 2).

    Pass the plane fit's principal in-plane axes (the last two scatter eigenvectors),
    so the extent is measured along the board's own length and width (max − min of each).
    """
    points = points_view("points", points)
    axes = np.ascontiguousarray(in_plane_axes, dtype=np.float64)
    if axes.ndim != 2 or axes.shape[0] != 3:
        raise PerceptionError(f"in_plane_axes must be a (3, k) array; got {axes.shape}")
    if points.shape[0] < 2:
        return 0.0
    return _segment_kernels.planar_extent(points, axes)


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
    fit = fit_plane_ransac_unchecked(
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
    board, n_board, normal, offset, in_plane = _segment_kernels.grow_board(
        cloud.points,
        cloud.rows,
        cloud.cols,
        fit.inliers,
        config.ransac_threshold_m,
        config.min_plane_inliers,
        config.ransac_refine_rounds,
    )
    if n_board < config.min_plane_inliers:
        return None
    return BoardSegment(mask=board, normal=normal, offset=float(offset), in_plane=in_plane)
