"""The one root exception of ``jarvis_mj`` and its kinds."""

from __future__ import annotations

__all__ = ["ConfigError", "JarvisError", "RenderError"]


class JarvisError(Exception):
    """Root of every error raised by ``jarvis_mj``."""


class ConfigError(JarvisError, ValueError):
    """A scenario, config field or CLI flag is invalid; the message names it and what is accepted."""


class RenderError(JarvisError, RuntimeError):
    """Headless rendering is unavailable (no EGL/OSMesa); the message says what to install."""
