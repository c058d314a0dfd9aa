"""Board segmentation: the largest connected component of the plane inliers (paper §4.2).

The paper "filters out any point not on that plane". Plane inliers alone also collect
stray points that happen to lie in the plane's slab (a coplanar finger tip, clutter,
flying pixels). Departure: keep only the largest 8-connected component of inlier pixels
on the AoI's image window (``scipy.ndimage.label``). Pixels of one surface are image
neighbours; a surface elsewhere in the slab is separated by non-inlier pixels.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["largest_component", "planar_extent"]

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
    out = np.zeros(rows.shape[0], dtype=bool)
    if not np.any(keep):
        return out
    grid = np.zeros(shape, dtype=bool)
    grid[rows[keep], cols[keep]] = True
    labels, count = ndimage.label(grid, structure=_EIGHT)
    if count == 1:
        return keep.copy()
    point_labels = labels[rows, cols]
    sizes = np.bincount(point_labels[keep], minlength=count + 1)
    sizes[0] = 0
    out = point_labels == int(np.argmax(sizes))
    return out & keep


def planar_extent(points: np.ndarray, in_plane_axes: np.ndarray) -> float:
    """Largest extent [m] of (N, 3) ``points`` along two in-plane axes (3, 2).

    Pass the plane fit's principal in-plane axes (the last two scatter eigenvectors),
    so the extent is measured along the board's own length and width (max − min of each).
    """
    if points.shape[0] < 2:
        return 0.0
    proj = points @ in_plane_axes
    return float(np.max(proj.max(axis=0) - proj.min(axis=0)))
