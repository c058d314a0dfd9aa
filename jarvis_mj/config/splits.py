"""Benchmark splits: TOML files that fix the protocol's episodes (``jarvis_mj/config/splits``).

A split names built-in scenarios, the first seed, the number of seeds per scenario and the
sensing mode::

    name = "standard"
    description = "..."
    scenarios = ["nominal", "tilted", ...]
    seed = 1000
    episodes = 40
    sensing = "window"          # optional (jarvis_mj.sim.sensors.SENSING_MODES)

Every variant of a benchmark run (:mod:`jarvis_mj.batch.benchmark`) runs the same episodes.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources

from jarvis_mj.config.scenario import builtin_names
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.sensors import DEFAULT_SENSING, SENSING_MODES

__all__ = ["DEFAULT_SPLIT", "Split", "builtin_splits", "load_split"]

DEFAULT_SPLIT = "standard"
_SPLIT_KEYS = {"name", "description", "scenarios", "seed", "episodes", "sensing"}


@dataclass(frozen=True)
class Split:
    """A fixed set of episodes: each scenario with seeds ``seed`` .. ``seed + episodes - 1``."""

    name: str
    description: str
    scenarios: tuple[str, ...]
    seed: int
    episodes: int
    sensing: str = DEFAULT_SENSING

    @property
    def size(self) -> int:
        """Episodes per variant."""
        return len(self.scenarios) * self.episodes


def builtin_splits() -> list[str]:
    """Names of the splits shipped in ``jarvis_mj/config/splits``."""
    files = resources.files("jarvis_mj.config") / "splits"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_split(name: str) -> Split:
    """A built-in split by name, validated (its scenarios must be built-ins).

    Raises:
        ConfigError: an unknown name (the built-ins are listed) or a malformed split file.
    """
    names = builtin_splits()
    if name not in names:
        raise ConfigError(f"unknown split {name!r}; built-in splits: {', '.join(names)}")
    source = f"<builtin split {name}>"
    table = tomllib.loads(
        (resources.files("jarvis_mj.config") / "splits" / f"{name}.toml").read_text()
    )
    unknown = sorted(set(table) - _SPLIT_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key {unknown[0]!r}; accepted: {sorted(_SPLIT_KEYS)}")
    scenarios = table.get("scenarios")
    known = builtin_names()
    if not isinstance(scenarios, list) or not scenarios or not all(s in known for s in scenarios):
        raise ConfigError(f"{source}: scenarios must be a list of built-in scenarios: {known}")
    for key in ("seed", "episodes"):
        v = table.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "seed" else 1):
            raise ConfigError(f"{source}: {key} must be a non-negative integer; got {v!r}")
    sensing = table.get("sensing", DEFAULT_SENSING)
    if sensing not in SENSING_MODES:
        raise ConfigError(f"{source}: sensing must be one of {list(SENSING_MODES)}")
    return Split(
        name=table.get("name", name),
        description=str(table.get("description", "")),
        scenarios=tuple(scenarios),
        seed=table["seed"],
        episodes=table["episodes"],
        sensing=sensing,
    )
