"""A pixel window of a depth image, ``(row0, row1, col0, col1)`` [px] (rows ``row0 <= r < row1``,
columns ``col0 <= c < col1``), and its one check.

The simulated camera measures a window (:class:`jarvis_mj.sim.sensors.DepthCamera`) and the
robot's self-filter masks one (:class:`jarvis_mj.robot.self_filter.SelfFilter`); both take it
from :func:`perception.aoi_pixel_window`. It lives here, beside :mod:`jarvis_mj.errors`, so
that neither the simulated world nor the robot's own knowledge imports the other.
"""

from __future__ import annotations

from jarvis_mj.errors import ConfigError

__all__ = ["PixelWindow", "checked_window"]

PixelWindow = tuple[int, int, int, int]
"""(row0, row1, col0, col1) [px] of an image, half-open."""


def checked_window(window: object, height: int, width: int) -> PixelWindow:
    """``window`` as four ints, or ConfigError unless it is (row0, row1, col0, col1) with
    ``0 <= row0 < row1 <= height`` and ``0 <= col0 < col1 <= width`` [px]."""
    try:
        r0, r1, c0, c1 = (int(v) for v in window)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ConfigError(f"window must be (row0, row1, col0, col1); got {window!r}") from None
    if not (0 <= r0 < r1 <= height and 0 <= c0 < c1 <= width):
        raise ConfigError(
            f"window must lie in the {height} x {width} image with row0 < row1, col0 < col1; "
            f"got {window!r}"
        )
    return r0, r1, c0, c1
