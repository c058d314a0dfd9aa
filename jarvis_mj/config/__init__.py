"""Configuration as data: scenarios (``scenario``, TOML in ``scenarios/``), the robot's variants
(``variants``, ``variants/``), the benchmark's splits (``splits``, ``splits/``) and how a TOML
table becomes a config dataclass, its sections as sub-tables (``tables``)."""

from __future__ import annotations

from jarvis_mj.config.scenario import (
    EpisodeSpec,
    Scenario,
    builtin_names,
    controller_config,
    load_scenario,
    perception_config,
    realisation_problem,
)
from jarvis_mj.config.splits import (
    DEFAULT_SPLIT,
    Split,
    builtin_splits,
    load_split,
)
from jarvis_mj.config.tables import (
    build_dataclass,
    config_from_overrides,
    moved_fields,
)
from jarvis_mj.config.variants import (
    DEFAULT_VARIANT,
    Variant,
    apply_variant,
    builtin_variants,
    load_variant,
)

__all__ = [
    "DEFAULT_SPLIT",
    "DEFAULT_VARIANT",
    "EpisodeSpec",
    "Scenario",
    "Split",
    "Variant",
    "apply_variant",
    "build_dataclass",
    "builtin_names",
    "builtin_splits",
    "builtin_variants",
    "config_from_overrides",
    "controller_config",
    "load_scenario",
    "load_split",
    "load_variant",
    "moved_fields",
    "perception_config",
    "realisation_problem",
]
