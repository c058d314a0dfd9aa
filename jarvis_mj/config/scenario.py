"""Scenarios: TOML files of plain data, validated field by field, sampled per seed.

A scenario file has these top-level keys (every one optional except ``name``)::

    name, description, expect ("handover" | "keep"), time_limit_s, camera_rate_hz,
    hold_duration_s, mix (list of scenario names: each episode runs one, drawn by seed),
    [scene.robot] [scene.human] [scene.board] [scene.camera]   -> jarvis_mj.sim.scene configs
    [human]                                                     -> jarvis_mj.sim.human.HumanBehaviour
    [depth_noise] [skeleton_noise]                              -> jarvis_mj.sim.sensors
    [perception] [controller]                                   -> PerceptionConfig / ControllerConfig
        (their sections as sub-tables: [controller.grasp_set], [perception.ransac], ...)
    [faults]                                                    -> jarvis_mj.episode.faults.FaultConfig
    [randomize]  "dotted.path" = [low, high] | {choice = [...]}

``[randomize]`` draws from the episode's generator: ``[low, high]`` is uniform (element-wise
for vectors, given as ``[[lows...], [highs...]]``), ``{choice = [...]}`` picks one.
Every error names the file, the field and what is accepted.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from jarvis_mj.config.tables import _coerce, build_dataclass, config_from_overrides
from jarvis_mj.episode.faults import FaultConfig
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.human import HumanBehaviour, offer_problem
from jarvis_mj.sim.scene import (
    BoardConfig,
    CameraConfig,
    HumanConfig,
    RobotConfig,
    SceneConfig,
    build_person_check,
)
from jarvis_mj.sim.sensors import DepthNoise, SkeletonNoise
from perception import PerceptionConfig
from planner import ControllerConfig

__all__ = [
    "EpisodeSpec",
    "Scenario",
    "builtin_names",
    "config_from_overrides",
    "controller_config",
    "load_scenario",
    "perception_config",
    "realisation_problem",
]

MAX_DRAWS = 50  # draws tried per episode before a scenario is found unrealisable
# Fields of a person-relative offer: their ranges are checked together at load (all corners).
_JOINT_FIELDS = ("human.offer_reach_frac", "human.offer_height_frac", "human.offer_lateral_frac")

_TOP_KEYS = {
    "name",
    "description",
    "expect",
    "time_limit_s",
    "camera_rate_hz",
    "hold_duration_s",
    "mix",
    "scene",
    "human",
    "depth_noise",
    "skeleton_noise",
    "perception",
    "controller",
    "faults",
    "randomize",
}
_SCENE_SECTIONS = {
    "robot": RobotConfig,
    "human": HumanConfig,
    "board": BoardConfig,
    "camera": CameraConfig,
}
_EXPECT = ("handover", "keep")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode's concrete, sampled configuration: every config built and validated."""

    scenario: str
    expect: str
    time_limit_s: float
    camera_rate_hz: float
    hold_duration_s: float
    scene: SceneConfig
    human: HumanBehaviour
    depth_noise: DepthNoise
    skeleton_noise: SkeletonNoise
    perception: PerceptionConfig
    """Built when the scenario is sampled: its ``[perception]`` table on the defaults, with
    ``robot_reference`` the robot's base position (``scene.robot.base_pos``) [m]."""
    controller: ControllerConfig
    """Built when the scenario is sampled: its ``[controller]`` table on the defaults, with
    ``control_rate_hz`` the camera rate unless the table sets it [Hz]."""
    faults: FaultConfig
    variant: str = "ours"  # the named configuration applied (jarvis_mj.config.variants)


def perception_config(spec: EpisodeSpec) -> PerceptionConfig:
    """The perception config of an episode (``spec.perception``): the scenario's
    ``[perception]`` table, the robot's base as ``robot_reference``, any variant on top."""
    return spec.perception


def controller_config(spec: EpisodeSpec) -> ControllerConfig:
    """The controller config of an episode (``spec.controller``): the scenario's
    ``[controller]`` table, running at the camera rate unless it says otherwise, any variant
    on top."""
    return spec.controller


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: its raw table plus where it came from."""

    name: str
    table: dict[str, Any] = field(repr=False)
    source: str = "<builtin>"

    @property
    def description(self) -> str:
        return str(self.table.get("description", ""))

    @property
    def mix(self) -> tuple[str, ...]:
        return tuple(self.table.get("mix", ()))

    def sample(self, rng: np.random.Generator) -> EpisodeSpec:
        """Draw this episode's configuration from ``rng`` (a mix first picks its member)."""
        if self.mix:
            member = load_scenario(self.mix[int(rng.integers(len(self.mix)))])
            spec = member.sample(rng)
            return dataclasses.replace(spec, scenario=f"{self.name}/{member.name}")
        # A draw the person cannot realise is redrawn from the same stream (deterministic for
        # the seed); a first draw that can be realised is used as it is.
        problem = ""
        for _ in range(MAX_DRAWS):
            table = copy.deepcopy(self.table)
            for path, rule in sorted(table.pop("randomize", {}).items()):
                _set_path(table, path, _draw(rule, rng, f"randomize.{path}"))
            try:
                spec = _spec_from_table(self.name, table, self.source)
            except ConfigError as exc:  # a combination of drawn values that is not valid
                problem = str(exc)
                continue
            found = realisation_problem(spec)
            if found is None:
                return spec
            problem = found
        raise ConfigError(
            f"{self.source}: no realisable draw in {MAX_DRAWS} tries for this seed; last: {problem}"
        )


def sensor_knowledge(model: str) -> dict[str, float]:
    """``[perception.sensor]``'s noise fields for a camera model (:mod:`jarvis_mj.sim.cameras`):
    its datasheet noise, the depth step's own spread (``step / sqrt(12)``) folded into the z²
    term."""
    from jarvis_mj.sim.cameras import camera_model

    n = camera_model(model).noise
    quadratic = math.hypot(n.sigma_at_1m_m, n.quantization_at_1m_m / math.sqrt(12.0))
    return {
        "sigma_const_m": n.sigma_const_m,
        "sigma_linear_m": n.sigma_linear_m,
        "sigma_quadratic_m": quadratic,
    }


def realisation_problem(spec: EpisodeSpec) -> str | None:
    """Why the sampled person cannot do what ``spec`` asks (None when they can): the offer out
    of reach, an impossible reach speed, the arm or the board inside the bench
    (:func:`jarvis_mj.sim.human.offer_problem`, on a robot-less model of the cell)."""
    model = build_person_check(spec.scene).compile()
    problem = offer_problem(model, spec.human)
    return None if problem is None else f"human: {problem}"


def _draw(rule: Any, rng: np.random.Generator, where: str) -> Any:
    if isinstance(rule, dict):
        if set(rule) != {"choice"} or not isinstance(rule["choice"], list) or not rule["choice"]:
            raise ConfigError(f"{where} must be [low, high] or {{choice = [...]}}; got {rule!r}")
        return rule["choice"][int(rng.integers(len(rule["choice"])))]
    if isinstance(rule, list) and len(rule) == 2:
        lo, hi = (np.asarray(v, dtype=float) for v in rule)
        if lo.shape != hi.shape or np.any(lo > hi):
            raise ConfigError(f"{where}: low must not exceed high (same shape); got {rule!r}")
        value = np.asarray(rng.uniform(lo, hi))
        return value.tolist() if value.ndim else float(value)
    raise ConfigError(f"{where} must be [low, high] or {{choice = [...]}}; got {rule!r}")


def _set_path(table: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    node = table
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"randomize.{path}: {p} is not a table")
    last = parts[-1]
    if isinstance(value, dict) and isinstance(node.get(last), dict):
        node[last] = {**node[last], **value}  # a drawn table sets its fields, keeps the rest
    else:
        node[last] = value


def _spec_from_table(name: str, table: dict[str, Any], source: str) -> EpisodeSpec:
    where = f"{source}"
    unknown = sorted(set(table) - _TOP_KEYS)
    if unknown:
        raise ConfigError(
            f"{where}: unknown field {unknown[0]!r}; accepted fields: {', '.join(sorted(_TOP_KEYS))}"
        )
    expect = table.get("expect", "handover")
    if expect not in _EXPECT:
        raise ConfigError(f"{where}: expect must be one of {list(_EXPECT)}; got {expect!r}")

    def number(key: str, default: float, lo: float, hi: float) -> float:
        v = table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise ConfigError(f"{where}: {key} must be a number in [{lo}, {hi}]; got {v!r}")
        return float(v)

    scene_table = table.get("scene", {})
    if not isinstance(scene_table, dict):
        raise ConfigError(f"{where}: [scene] must be a table")
    unknown = sorted(set(scene_table) - set(_SCENE_SECTIONS) - {"timestep_s"})
    if unknown:
        raise ConfigError(
            f"{where}: unknown section scene.{unknown[0]}; accepted: "
            f"{', '.join(sorted(_SCENE_SECTIONS))}, timestep_s"
        )
    # A camera model fills in the camera's resolution and focal length and the depth noise;
    # the scenario's own fields override them.
    camera_table = scene_table.get("camera", {})
    preset = None
    if isinstance(camera_table, dict) and "model" in camera_table:
        from jarvis_mj.sim.cameras import camera_model

        try:
            preset = camera_model(camera_table["model"])
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        scene_table = {**scene_table, "camera": {**preset.camera_fields(), **camera_table}}
    scene_kwargs: dict[str, Any] = {
        k: build_dataclass(cls, scene_table.get(k, {}), f"scene.{k}")
        for k, cls in _SCENE_SECTIONS.items()
    }
    if "timestep_s" in scene_table:
        scene_kwargs["timestep_s"] = _coerce(scene_table["timestep_s"], float, "scene.timestep_s")
    try:
        scene = SceneConfig(**scene_kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{where}: scene: {exc}") from None
    for section in ("perception", "controller"):
        if not isinstance(table.get(section, {}), dict):
            raise ConfigError(f"{where}: [{section}] must be a table")
    try:
        time_limit_s = number("time_limit_s", 15.0, 1.0, 600.0)
        camera_rate_hz = number("camera_rate_hz", 30.0, 5.0, 120.0)
        hold_duration_s = number("hold_duration_s", 1.0, 0.1, 30.0)
        human = build_dataclass(HumanBehaviour, table.get("human", {}), "human")
        noise_table = table.get("depth_noise", {})
        if preset is not None and isinstance(noise_table, dict):
            noise_table = {**preset.noise_fields(), **noise_table}
        depth_noise = build_dataclass(DepthNoise, noise_table, "depth_noise")
        skeleton_noise = build_dataclass(
            SkeletonNoise, table.get("skeleton_noise", {}), "skeleton_noise"
        )
        faults = build_dataclass(FaultConfig, table.get("faults", {}), "faults")
        # The perception and controller configs are built (and checked) now, not when an
        # episode runs: perception measures from the robot's base, the controller runs at the
        # camera rate (a scenario's own control_rate_hz wins).
        # The robot knows its camera's datasheet noise (the preset's, not this scenario's
        # [depth_noise], which stands for the world); a [perception.sensor] table overrides it.
        perception_table = dict(table.get("perception", {}))
        sensor_table = perception_table.get("sensor", {})
        if isinstance(sensor_table, dict):
            perception_table["sensor"] = {**sensor_knowledge(scene.camera.model), **sensor_table}
        perception = config_from_overrides(
            PerceptionConfig,
            perception_table,
            "perception",
            robot_reference=tuple(scene.robot.base_pos),
        )
        controller = config_from_overrides(
            ControllerConfig,
            {"control_rate_hz": camera_rate_hz, **table.get("controller", {})},
            "controller",
        )
        return EpisodeSpec(
            scenario=name,
            expect=expect,
            time_limit_s=time_limit_s,
            camera_rate_hz=camera_rate_hz,
            hold_duration_s=hold_duration_s,
            scene=scene,
            human=human,
            depth_noise=depth_noise,
            skeleton_noise=skeleton_noise,
            perception=perception,
            controller=controller,
            faults=faults,
        )
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def builtin_names() -> list[str]:
    """Names of the scenarios shipped in ``jarvis_mj/scenarios``."""
    files = resources.files("jarvis_mj.config") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


_VALIDATED: dict[tuple[str, str], Scenario] = {}  # (source, text) -> the scenario it validated to
_VALIDATED_KEPT = 256


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path; validated now, not at run time.

    The validation samples the defaults and both ends of every range (tens of ms); a process
    that loads the same text again (every episode of a batch does) gets a copy of the
    scenario it validated then, so a file edited meanwhile is read and validated anew.
    """
    text: str
    source: str
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s or Path(s).is_file():
        path = Path(s)
        if not path.is_file():
            raise ConfigError(f"scenario file {s!r} does not exist")
        text, source = path.read_text(), str(path)
    else:
        names = builtin_names()
        if s not in names:
            raise ConfigError(f"unknown scenario {s!r}; built-in scenarios: {', '.join(names)}")
        text = (resources.files("jarvis_mj.config") / "scenarios" / f"{s}.toml").read_text()
        source = f"<builtin {s}>"
    known = _VALIDATED.get((source, text))
    if known is not None:
        return dataclasses.replace(known, table=copy.deepcopy(known.table))
    scenario = _validated(text, source)
    if len(_VALIDATED) >= _VALIDATED_KEPT:
        del _VALIDATED[next(iter(_VALIDATED))]
    _VALIDATED[(source, text)] = dataclasses.replace(scenario, table=copy.deepcopy(scenario.table))
    return scenario


def _validated(text: str, source: str) -> Scenario:
    """The scenario ``text`` (read from ``source``) holds, validated (:func:`load_scenario`)."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: missing field 'name' (a non-empty string)")
    scenario = Scenario(name=name, table=table, source=source)
    mix = table.get("mix", [])
    if not isinstance(mix, list) or not all(isinstance(m, str) for m in mix):
        raise ConfigError(f"{source}: mix must be a list of scenario names; got {mix!r}")
    if mix:
        for member in mix:
            if member == name:
                raise ConfigError(f"{source}: mix must not name the scenario itself")
            try:
                load_scenario(member)
            except ConfigError as exc:
                raise ConfigError(f"{source}: mix: {exc}") from None
    else:
        rnd = table.get("randomize", {})
        if not isinstance(rnd, dict):
            raise ConfigError(f"{source}: [randomize] must be a table")
        # Validate the defaults and both ends of every range now, so a bad file fails at once.
        base = {k: v for k, v in table.items() if k != "randomize"}
        _spec_from_table(name, copy.deepcopy(base), source)
        for path, rule in rnd.items():
            _draw(rule, np.random.default_rng(0), f"{source}: randomize.{path}")
            for pick in (0, -1):
                probe = copy.deepcopy(base)
                value = rule["choice"][pick] if isinstance(rule, dict) else rule[pick]
                _set_path(probe, path, value)
                _spec_from_table(name, probe, f"{source} (randomize.{path})")
        joint = [p for p in _JOINT_FIELDS if isinstance(rnd.get(p), list)]
        corners = itertools.product((0, -1), repeat=len(joint)) if len(joint) > 1 else ()
        for corner in corners:
            probe = copy.deepcopy(base)
            for key, pick in zip(joint, corner, strict=True):
                _set_path(probe, key, rnd[key][pick])
            _spec_from_table(name, probe, f"{source} (randomize {', '.join(joint)} together)")
    return scenario
