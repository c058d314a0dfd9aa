"""The one root exception of ``jarvis_mj`` and its kinds."""

from __future__ import annotations

__all__ = ["ConfigError", "JarvisError", "RenderError", "check_ranges"]


class JarvisError(Exception):
    """Root of every error raised by ``jarvis_mj``."""


class ConfigError(JarvisError, ValueError):
    """A scenario, config field or CLI flag is invalid; the message names it and what is accepted."""


class RenderError(JarvisError, RuntimeError):
    """Headless rendering is unavailable (no EGL/OSMesa); the message says what to install."""


def check_ranges(section: str, obj: object, ranges: tuple[tuple[str, float, float], ...]) -> None:
    """Raise :class:`ConfigError` naming ``section.field`` unless each field is a number in
    its closed range ``[lo, hi]`` (booleans are not numbers here)."""
    for name, lo, hi in ranges:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise ConfigError(f"{section}.{name} must be in [{lo}, {hi}]; got {v!r}")
