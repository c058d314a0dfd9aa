"""The planner's root exception."""

from __future__ import annotations

__all__ = ["PlannerError"]


class PlannerError(ValueError):
    """Invalid planner configuration or input (a ``ValueError``: bad values, not bad luck).

    Domain outcomes (an unreachable target, a person who does not let go) never raise: they
    show up as a :class:`~planner.types.Phase` change with a named ``Command.reason``.
    """
