"""jarvis-mj: a MuJoCo closed-loop human-to-robot handoff cell (the Jarvis perception paper)."""

from __future__ import annotations

import os

# Headless rendering by default; a user's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from jarvis_mj import _moved

# `import jarvis_mj.scenario` and the other flat names of before the subpackages still work.
_moved.install()

__version__ = "0.1.0"

__all__ = ["__version__"]
