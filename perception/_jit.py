"""The decorators every compiled perception loop uses (numba ``njit``, cached on disk).

Each stage keeps its compiled loops in a private module beside it, imported only by that
stage (a loop two stages need lives with the lower one, the stage above imports it):

* :mod:`perception._aoi_kernels` – ROI window and crop/deprojection (:mod:`perception.aoi`);
* :mod:`perception._ransac_kernels` – RANSAC scoring, plane moments, closed-form 3×3
  eigenproblem, trimmed refit (:mod:`perception.ransac`);
* :mod:`perception._segment_kernels` – 8-connected components, board growing, extent
  (:mod:`perception.segment`; uses the RANSAC kernels);
* :mod:`perception._grasp_kernels` – grasp axes, query point, edge search
  (:mod:`perception.grasp`).

Each kernel replaces a chain of small numpy calls whose per-call overhead (1–10 µs each,
~60 of them a frame) was most of the pipeline's cost. The kernels do not check their
inputs (no bounds checks either): the public functions of the stage modules check them
first, or document that their caller does (the ``*_unchecked`` fast paths).

Rules kept by every kernel: no randomness (the caller's seeded generator draws the
RANSAC samples and passes them in), no ``fastmath`` (IEEE arithmetic, so a seed gives
the same result on every run), single-threaded (the episode workers are the parallelism).
Compiled code is cached next to the kernel modules (``perception/__pycache__``), so only
the first import on a machine pays the compile (~10 s); set ``NUMBA_DISABLE_JIT=1`` to
run them as Python (slow, for debugging). numba invalidates a kernel's cache only when
*its own* file changes: a kernel calling one from another file keeps the old callee
compiled in until its file changes or ``perception/__pycache__`` is cleared (today
``_segment_kernels``' ``grow_board``, ``select_board`` and the edge-on search call RANSAC
kernels: clear the cache after editing ``_ransac_kernels.py``).
"""

from __future__ import annotations

from numba import njit

jit = njit(cache=True, nogil=True, error_model="numpy")
"""``@jit``: numba ``njit`` cached on disk, GIL released, numpy's error model (0/0 is NaN,
no ``ZeroDivisionError``), no ``fastmath``."""

jit_inline = njit(cache=True, nogil=True, error_model="numpy", inline="always")
"""``@jit_inline``: ``@jit`` for the steps of one kernel, inlined into it (in numba's IR:
the same arithmetic): a kernel written as a few named steps compiles as one function,
as fast as it was written in one piece (``_segment_kernels.select_board``'s steps)."""
