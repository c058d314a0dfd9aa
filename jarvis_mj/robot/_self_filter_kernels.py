"""Compiled loop of the self-filter (:mod:`jarvis_mj.robot.self_filter`).

* :func:`mask_window` – each pixel of a window deprojected with the believed calibration,
  kept to the AoI box, and tested against the inflated primitives (their bounding sphere
  first), in one pass.

No input checks: :func:`jarvis_mj.robot.self_filter.mask_from_primitives` and
:meth:`~jarvis_mj.robot.self_filter.SelfFilter.mask` check, then call this.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["mask_window"]


@njit(cache=True, nogil=True)
def mask_window(depth, r0, r1, c0, c1, intr, wfc, kind, center, rot, size, radius, lo, hi, out):  # type: ignore[no-untyped-def]
    """Set ``out[r, c]`` (H, W) bool for the pixels of rows ``r0:r1``, columns ``c0:c1`` of
    ``depth`` (H, W) [m] whose point (intrinsics ``intr`` = (fx, fy, cx, cy) [px], pose ``wfc``
    (4, 4)) lies in the box ``lo``..``hi`` (3,) [m] and inside one of the primitives (``kind``
    (K,), ``center`` (K, 3), ``rot`` (K, 3, 3), ``size`` (K, 3), ``radius`` (K,) [m])."""
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    n = kind.shape[0]
    for r in range(r0, r1):
        for c in range(c0, c1):
            z = depth[r, c]
            if not (z > 0.0) or math.isinf(z):
                continue
            xc = (c - cx) / fx * z
            yc = (r - cy) / fy * z
            px = wfc[0, 0] * xc + wfc[0, 1] * yc + wfc[0, 2] * z + wfc[0, 3]
            py = wfc[1, 0] * xc + wfc[1, 1] * yc + wfc[1, 2] * z + wfc[1, 3]
            pz = wfc[2, 0] * xc + wfc[2, 1] * yc + wfc[2, 2] * z + wfc[2, 3]
            if not (lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]):
                continue
            for i in range(n):
                dx = px - center[i, 0]
                dy = py - center[i, 1]
                dz = pz - center[i, 2]
                rb = radius[i]
                if dx * dx + dy * dy + dz * dz > rb * rb:
                    continue
                lx = rot[i, 0, 0] * dx + rot[i, 1, 0] * dy + rot[i, 2, 0] * dz
                ly = rot[i, 0, 1] * dx + rot[i, 1, 1] * dy + rot[i, 2, 1] * dz
                lz = rot[i, 0, 2] * dx + rot[i, 1, 2] * dy + rot[i, 2, 2] * dz
                k = kind[i]
                s0, s1, s2 = size[i, 0], size[i, 1], size[i, 2]
                inside = False
                if k == 0:
                    inside = lx * lx + ly * ly + lz * lz <= s0 * s0
                elif k == 1:
                    zc = min(max(lz, -s1), s1) - lz
                    inside = lx * lx + ly * ly + zc * zc <= s0 * s0
                elif k == 2:
                    inside = lx * lx + ly * ly <= s0 * s0 and abs(lz) <= s1
                else:
                    inside = abs(lx) <= s0 and abs(ly) <= s1 and abs(lz) <= s2
                if inside:
                    out[r, c] = True
                    break
