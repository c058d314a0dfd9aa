"""The modules' old flat names (``jarvis_mj.scenario``, ``jarvis_mj.scoring``, ...) before
``jarvis_mj/`` was split into subpackages by concern; each still imports, as the module at its
new place (the same module object), so code written against the old names keeps working."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
from types import ModuleType

#: old name -> new name
MOVED: dict[str, str] = {
    f"jarvis_mj.{old}": f"jarvis_mj.{new}"
    for old, new in {
        "scene": "sim.scene",
        "body": "sim.body",
        "human": "sim.human",
        "world": "sim.world",
        "sensors": "sim.sensors",
        "self_filter": "robot.self_filter",
        "camera_check": "robot.camera_check",
        "faults": "episode.faults",
        "scoring": "episode.scoring",
        "safety": "episode.safety",
        "scenario": "config.scenario",
        "variants": "config.variants",
        "evaluate": "batch.evaluate",
        "executors": "batch.executors",
        "benchmark": "batch.benchmark",
        "report": "batch.report",
    }.items()
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.target)

    def exec_module(self, module: ModuleType) -> None:
        """The target module ran when it was imported; nothing more to do."""


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds an old module name and loads it as the module at its new place."""

    def find_spec(self, fullname, path=None, target=None):  # type: ignore[no-untyped-def]
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new))


def install() -> None:
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedFinder())
