"""Variants: named configurations of the robot, to measure each departure from the paper.

A variant is an overlay of the ``[perception]`` and ``[controller]`` tables of a scenario
(:class:`perception.PerceptionConfig`, :class:`planner.ControllerConfig`): it changes how the
robot perceives and acts, never the world (the person, the board, the camera, the noise). The
built-ins live in ``jarvis_mj/config/variants/*.toml``; a user's own is a TOML file of the same form::

    name = "my_variant"
    description = "What it changes and why."
    departs = "§4.2"            # optional: the row of the paper -> code table it measures

    [perception.filters]        # a section of the config is a sub-table
    plane = false

    [controller]
    use_hand_sphere = false

    [controller.grasp_set]      # a section of the config is a sub-table
    max_angle_deg = 20

``ours`` (no overlay) is the default. ``paper`` is the paper as written; each other built-in
undoes one departure, so a benchmark run (:mod:`jarvis_mj.batch.benchmark`) measures its effect.
The variant's values win over a scenario's own ``[perception]`` / ``[controller]`` entries.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jarvis_mj.config.tables import config_from_overrides
from jarvis_mj.errors import ConfigError

if TYPE_CHECKING:
    from jarvis_mj.config.scenario import EpisodeSpec

__all__ = [
    "DEFAULT_VARIANT",
    "Variant",
    "apply_variant",
    "builtin_variants",
    "load_variant",
]

DEFAULT_VARIANT = "ours"
_KEYS = {"name", "description", "departs", "perception", "controller"}


@dataclass(frozen=True)
class Variant:
    """A validated variant.

    Attributes:
        name: its name (the file's ``name``).
        ref: how to load it again: the built-in's name, or the file's path (records keep it,
            so a replay runs the same variant).
        description: what it changes.
        departs: the paper -> code row it measures ("" for ``ours``).
        perception: overlay of :class:`perception.PerceptionConfig` fields (the TOML table as
            read: a section's overlay is a sub-table).
        controller: overlay of :class:`planner.ControllerConfig` fields (likewise).
    """

    name: str
    ref: str
    description: str = ""
    departs: str = ""
    perception: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)


def builtin_variants() -> list[str]:
    """Names of the variants shipped in ``jarvis_mj/variants``, ``ours`` and ``paper`` first."""
    files = resources.files("jarvis_mj.config") / "variants"
    names = sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))
    first = [n for n in (DEFAULT_VARIANT, "paper") if n in names]
    return first + [n for n in names if n not in first]


def load_variant(name_or_path: Variant | str | Path) -> Variant:
    """A built-in variant by name, or a TOML file by path; validated now, not when it runs.

    Raises:
        ConfigError: unknown name (the built-ins are listed), a missing or malformed file, an
            unknown key or field, or a value the config rejects (named).
    """
    if isinstance(name_or_path, Variant):
        return name_or_path
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s:
        path = Path(s)
        if not path.is_file():
            raise ConfigError(f"variant file {s!r} does not exist")
        text, source, ref = path.read_text(), str(path), str(path)
    else:
        names = builtin_variants()
        if s not in names:
            raise ConfigError(
                f"unknown variant {s!r}; built-in variants: {', '.join(names)} "
                "(or a path to a variant .toml file)"
            )
        text = (resources.files("jarvis_mj.config") / "variants" / f"{s}.toml").read_text()
        source, ref = f"<builtin variant {s}>", s
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    unknown = sorted(set(table) - _KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {unknown[0]!r}; accepted keys: {', '.join(sorted(_KEYS))}"
        )
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: missing key 'name' (a non-empty string)")
    for key in ("description", "departs"):
        if not isinstance(table.get(key, ""), str):
            raise ConfigError(f"{source}: {key} must be a string; got {table[key]!r}")
    overlays = {}
    for section in ("perception", "controller"):
        overlay = table.get(section, {})
        if not isinstance(overlay, dict):
            raise ConfigError(f"{source}: [{section}] must be a table; got {overlay!r}")
        overlays[section] = dict(overlay)
    variant = Variant(
        name=name,
        ref=ref,
        description=table.get("description", ""),
        departs=table.get("departs", ""),
        **overlays,
    )
    _check(variant, source)
    return variant


def _check(variant: Variant, source: str) -> None:
    """Build both configs with the overlays, so a bad field fails when the variant loads."""
    from perception import PerceptionConfig
    from planner import ControllerConfig

    try:
        config_from_overrides(
            PerceptionConfig, variant.perception, "perception", robot_reference=(0.0, 0.0, 0.0)
        )
        config_from_overrides(ControllerConfig, variant.controller, "controller")
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def apply_variant(spec: EpisodeSpec, variant: Variant | str) -> EpisodeSpec:
    """``spec`` with the variant's ``[perception]`` and ``[controller]`` tables overlaid on its
    built configs (the variant's values win; a sub-table overlays that section only) and
    ``spec.variant`` set to the variant's ``ref``."""
    v = load_variant(variant)
    return dataclasses.replace(
        spec,
        perception=config_from_overrides(
            type(spec.perception), v.perception, "perception", spec.perception
        ),
        controller=config_from_overrides(
            type(spec.controller), v.controller, "controller", spec.controller
        ),
        variant=v.ref,
    )
