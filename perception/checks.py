"""Range checks of configuration fields: one way for every package.

``perception``, ``planner`` and ``jarvis_mj`` validate their keyword-only config dataclasses
in ``__post_init__`` with :func:`check_ranges`, each raising its own error class (perception is
the package the other two build on, so the helper lives here). A field's accepted values are
a :class:`Range`; the message names the field (``section.field`` when a section is given), the
accepted values and the value it got.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["Range", "check_ranges", "check_vector"]


@dataclass(frozen=True)
class Range:
    """Accepted values of a number: ``lo`` to ``hi`` (open ends excluded), finite, and an
    integer when ``integer``. Booleans are never numbers here."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def accepts(self, value: object) -> bool:
        if isinstance(value, bool | np.bool_):
            return False
        kinds = (int, np.integer) if self.integer else (int, float, np.integer, np.floating)
        if not isinstance(value, kinds):
            return False
        v = float(value)  # type: ignore[arg-type]
        if not math.isfinite(v):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    def describe(self) -> str:
        """``in [lo, hi]``, ``a finite number > lo``, ``an integer >= lo``, ..."""
        what = "an integer" if self.integer else "a finite number"
        lo_sign = ">" if self.lo_open else ">="
        hi_sign = "<" if self.hi_open else "<="
        if math.isinf(self.lo) and math.isinf(self.hi):
            return what
        if math.isinf(self.hi):
            return f"{what} {lo_sign} {self.lo}"
        if math.isinf(self.lo):
            return f"{what} {hi_sign} {self.hi}"
        lo, hi = self.lo, self.hi  # as written where the range is declared
        bounds = f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"
        return f"an integer in {bounds}" if self.integer else f"in {bounds}"


def check_ranges(
    obj: object,
    ranges: Mapping[str, Range],
    error: type[Exception],
    section: str = "",
) -> None:
    """Raise ``error`` naming the first field of ``obj`` outside its :class:`Range`."""
    prefix = f"{section}." if section else ""
    for name, accepted in ranges.items():
        value = getattr(obj, name)
        if not accepted.accepts(value):
            raise error(f"{prefix}{name} must be {accepted.describe()}; got {value!r}")


def check_vector(
    name: str, value: object, length: int, error: type[Exception]
) -> tuple[float, ...]:
    """``value`` as a tuple of ``length`` finite floats, or raise ``error`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(0, np.nan)
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise error(f"{name} must be {length} finite numbers; got {value!r}")
    return tuple(float(v) for v in arr)
