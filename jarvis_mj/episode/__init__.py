"""One episode: the closed loop (``loop``), fault injection (``faults``), ground-truth scoring
(``scoring``) and safety figures (``safety``).

The loop's public names are importable from here (``from jarvis_mj.episode import
run_episode``); they load on first use, so importing ``jarvis_mj.episode.faults`` alone does not
build the loop's imports.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from jarvis_mj.episode.loop import (
        DEFAULT_SENSING,
        WINDOW_MARGIN_PX,
        Episode,
        EpisodeObserver,
        build_episode,
        controller_config,
        perception_config,
        run_episode,
    )

__all__ = [
    "DEFAULT_SENSING",
    "WINDOW_MARGIN_PX",
    "Episode",
    "EpisodeObserver",
    "build_episode",
    "controller_config",
    "perception_config",
    "run_episode",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("jarvis_mj.episode.loop"), name)
    raise AttributeError(f"module 'jarvis_mj.episode' has no attribute {name!r}")
