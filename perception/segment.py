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
