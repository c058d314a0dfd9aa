"""Root exception of the perception package.

Only programming errors raise (wrong array shapes or dtypes, out-of-range
configuration values). Bad *data* (holes, NaN skeleton, nothing in the AoI)
never raises: :meth:`perception.Perceiver.update` returns a
:class:`perception.Status` instead.
"""

from __future__ import annotations

__all__ = ["PerceptionError"]


class PerceptionError(ValueError):
    """A perception input or configuration is malformed (wrong shape, dtype or range).

    Subclasses :class:`ValueError`, so ``except ValueError`` catches it too.
    """
