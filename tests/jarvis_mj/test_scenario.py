"""Scenario files: every built-in loads, sampling is seeded, bad files get one clear line."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from jarvis_mj.config.scenario import (
    builtin_names,
    config_from_overrides,
    controller_config,
    load_scenario,
    perception_config,
    sensor_knowledge,
)
from jarvis_mj.errors import ConfigError
from perception import PerceptionConfig
from planner import ControllerConfig

REQUIRED = {
    "nominal",
    "tilted",
    "boards",
    "drift",
    "noisy_skeleton",
    "noisy_depth",
    "withhold",
    "withdraw",
    "no_release",
    "random",
    "steep",
    "people",
    "cameras",
    "low_offer",
    "drift_approach",
    "sensors",
    "pinch",
}


def test_builtins_exist_and_load() -> None:
    assert REQUIRED <= set(builtin_names())
    for name in builtin_names():
        s = load_scenario(name)
        assert s.name == name and s.description


def test_sampling_is_seeded_and_within_ranges() -> None:
    s = load_scenario("tilted")
    a = s.sample(np.random.default_rng(3))
    b = s.sample(np.random.default_rng(3))
    c = s.sample(np.random.default_rng(4))
    assert a == b
    assert a != c
    for spec in (a, c):
        assert abs(spec.human.board_roll_rad) <= 0.5236 + 1e-9


def test_random_mix_draws_members_by_seed() -> None:
    s = load_scenario("random")
    drawn = {s.sample(np.random.default_rng(i)).scenario for i in range(40)}
    assert len(drawn) >= 5
    assert all(d.startswith("random/") for d in drawn)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, match",
    [
        ('name = "x"\nbogus = 1\n', "unknown field 'bogus'; accepted fields"),
        ('name = "x"\n[human]\nwave = true\n', r"unknown field human\.wave; accepted fields"),
        ('name = "x"\n[scene.board]\nshape = "hexagon"\n', r"board\.shape must be one of"),
        (
            'name = "x"\n[scene.board]\nlength_m = "long"\n',
            r"scene\.board\.length_m must be a number",
        ),
        (
            'name = "x"\n[scene.board]\nlength_m = 2.0\n',
            r"board\.length_m must be in \[0\.04, 0\.2\]",
        ),
        ('name = "x"\ntime_limit_s = -1\n', r"time_limit_s must be a number in"),
        ('name = "x"\nexpect = "maybe"\n', "expect must be one of"),
        ('name = "x"\n[randomize]\n"human.board_roll_rad" = [0.5, -0.5]\n', "low must not exceed"),
        (
            'name = "x"\n[randomize]\n"human.board_roll_rad" = [0.0, 3.0]\n',
            r"board_roll_rad must be in",
        ),
        (
            'name = "x"\n[skeleton_noise]\nlatency_frames = 1.5\n',
            r"latency_frames must be an integer",
        ),
        ('name = "x"\nmix = ["nominal", "nope"]\n', "unknown scenario 'nope'"),
        ('description = "no name"\n', "missing field 'name'"),
        ('name = "x"\n[human\n', "not valid TOML"),
    ],
)
def test_bad_files_name_the_field(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_scenario(_write(tmp_path, text))


def test_missing_file_and_unknown_name() -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario("no/such/file.toml")
    with pytest.raises(ConfigError, match="built-in scenarios: "):
        load_scenario("nominall")


# -- nested config tables (config_from_overrides), on toy configs -----------------------------
@dataclass(frozen=True, kw_only=True)
class _Pads:
    enabled: bool = True
    width_m: float = 0.01
    angles: int = 3
    offsets_m: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        if not 1 <= self.angles <= 9:
            raise ValueError(f"angles must be an integer in [1, 9]; got {self.angles!r}")


@dataclass(frozen=True, kw_only=True)
class _Toy:
    MOVED_FIELDS: ClassVar[Mapping[str, str]] = {
        "pads_width_m": "pads.width_m",
        "pads": "pads.enabled",
    }
    rate_hz: float = 30.0
    pads: _Pads = field(default_factory=lambda: _Pads(angles=5))

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be a finite number > 0; got {self.rate_hz!r}")
        if self.pads.width_m > 0.05:  # a section checked by the config that holds it
            raise ValueError(f"pads.width_m must be <= 0.05; got {self.pads.width_m!r}")


def test_sections_are_sub_tables_built_on_the_base() -> None:
    toy = config_from_overrides(
        _Toy, {"rate_hz": 10, "pads": {"angles": 7, "offsets_m": [0.0, 0.01]}}, "toy"
    )
    assert toy == _Toy(rate_hz=10, pads=_Pads(angles=7, offsets_m=(0.0, 0.01)))
    assert isinstance(toy.pads.offsets_m, tuple)  # TOML's lists become tuples
    # The section's default is the holder's (angles 5), not the section class's own (3).
    assert config_from_overrides(_Toy, {"pads": {"width_m": 0.02}}, "toy").pads.angles == 5
    # A table on top of a built config: only what it names changes, the base stays as it was.
    over = config_from_overrides(_Toy, {"pads": {"enabled": False}}, "toy", toy)
    assert over == _Toy(rate_hz=10, pads=_Pads(enabled=False, angles=7, offsets_m=(0.0, 0.01)))
    assert toy.pads.enabled is True
    assert config_from_overrides(_Toy, {}, "toy", toy) == toy
    fixed = config_from_overrides(_Toy, {"rate_hz": 10}, "toy", rate_hz=99.0)
    assert fixed.rate_hz == 99.0  # fixed fields are set last
    nested = config_from_overrides(_Pads, {"offsets_m": [[0.0, 1.0], [2.0]]}, "pads")
    assert nested.offsets_m == ((0.0, 1.0), (2.0,))


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"pads_width_m": 0.02}, "toy.pads_width_m moved to [toy.pads] width_m"),
        ({"pads": False}, "toy.pads moved to [toy.pads] enabled"),
        ({"bogus": 1}, "unknown field toy.bogus; accepted fields: pads, rate_hz"),
        (
            {"pads": {"bogus": 1}},
            "unknown field toy.pads.bogus; accepted fields: angles, enabled, offsets_m, width_m",
        ),
        ({"rate_hz": -1.0}, "toy.rate_hz must be a finite number > 0; got -1.0"),
        ({"pads": {"angles": 20}}, "toy.pads.angles must be an integer in [1, 9]; got 20"),
        ({"pads": {"width_m": 0.1}}, "toy.pads.width_m must be <= 0.05; got 0.1"),
        ({"pads": {"angles": 2, "extra": {"x": 1}}}, "unknown field toy.pads.extra"),
    ],
)
def test_nested_tables_name_the_full_path(table: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as exc:
        config_from_overrides(_Toy, table, "toy")
    assert str(exc.value).startswith(message), str(exc.value)


@dataclass(frozen=True, kw_only=True)
class _Outer:
    inner: _Pads = field(default_factory=_Pads)  # a section without MOVED_FIELDS


def test_a_section_given_as_a_value_is_named() -> None:
    with pytest.raises(ConfigError, match=r"\[pads\.inner\] must be a table; got 3"):
        config_from_overrides(_Outer, {"inner": 3}, "pads")


# -- the episode's built configs ---------------------------------------------------------------
def test_spec_carries_the_built_configs(tmp_path: Path) -> None:
    spec = load_scenario("nominal").sample(np.random.default_rng(0))
    assert isinstance(spec.perception, PerceptionConfig)
    assert isinstance(spec.controller, ControllerConfig)
    assert spec.perception.robot_reference == tuple(spec.scene.robot.base_pos)
    assert spec.controller.control_rate_hz == spec.camera_rate_hz
    # the defaults, with what the robot knows of its camera (the Kinect's datasheet noise)
    bare = PerceptionConfig(robot_reference=spec.scene.robot.base_pos)
    assert spec.perception == bare.replace(
        sensor=bare.sensor.replace(**sensor_knowledge(spec.scene.camera.model))
    )
    assert perception_config(spec) is spec.perception
    assert controller_config(spec) is spec.controller
    own = _write(tmp_path, 'name = "x"\ncamera_rate_hz = 20\n[controller]\ncontrol_rate_hz = 50\n')
    spec = load_scenario(own).sample(np.random.default_rng(0))
    assert spec.controller.control_rate_hz == 50.0  # the scenario's own rate wins
    sections = _write(tmp_path, 'name = "x"\n[perception.ransac]\nmax_iterations = 100\n')
    spec = load_scenario(sections).sample(np.random.default_rng(0))
    assert spec.perception.ransac.max_iterations == 100
    assert (
        spec.perception.ransac.threshold_m
        == PerceptionConfig(robot_reference=(0.0, 0.0, 0.0)).ransac.threshold_m
    )  # the rest of the section at its defaults


# -- the real configs' sections ------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[controller]\ngrasp_set_max_angle_deg = 20\n",
            "controller.grasp_set_max_angle_deg moved to [controller.grasp_set] max_angle_deg",
        ),
        (
            "[controller]\ngrasp_set = false\n",
            "controller.grasp_set moved to [controller.grasp_set] enabled",
        ),
        ("[controller.grasp_set]\nangles = 100\n", "controller.grasp_set.angles must be"),
        (
            "[controller.grasp_set]\nbogus = 1\n",
            "unknown field controller.grasp_set.bogus; accepted fields: ",
        ),
        (
            "[perception]\nransac_max_iterations = 100\n",
            "perception.ransac_max_iterations moved to [perception.ransac] max_iterations",
        ),
        ("[perception.ransac]\nmax_iterations = 0\n", "perception.ransac.max_iterations must be"),
        ("[perception]\nransac = 3\n", "[perception.ransac] must be a table; got 3"),
    ],
)
def test_config_sections_name_their_keys(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, f'name = "x"\n{text}')
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert f"{path}: {message}" in str(exc.value)


def test_a_variant_overlays_one_section_of_the_scenarios_config(tmp_path: Path) -> None:
    from jarvis_mj.config.variants import apply_variant, load_variant

    scenario = _write(tmp_path, 'name = "x"\n[controller.grasp_set]\nangles = 5\nflip = false\n')
    spec = load_scenario(scenario).sample(np.random.default_rng(0))
    assert (spec.controller.grasp_set.angles, spec.controller.grasp_set.flip) == (5, False)
    variant = tmp_path / "v.toml"
    variant.write_text('name = "v"\n[controller.grasp_set]\nmax_angle_deg = 20.0\nflip = true\n')
    out = apply_variant(spec, load_variant(str(variant)))
    expected = dataclasses.replace(
        spec.controller.grasp_set, max_angle_deg=20.0, flip=True
    )  # the scenario's angles kept, the variant's values win
    assert out.controller == dataclasses.replace(spec.controller, grasp_set=expected)


def test_a_scenario_loaded_again_is_a_copy_and_an_edited_file_is_validated_anew(
    tmp_path: Path,
) -> None:
    first = load_scenario("people")
    first.table["description"] = "changed by a user"
    again = load_scenario("people")
    assert again.table is not first.table and again.description != "changed by a user"
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\ntime_limit_s = 5.0\n')
    assert load_scenario(path).table["time_limit_s"] == 5.0
    path.write_text('name = "mine"\ntime_limit_s = -1.0\n')  # the same path, now invalid
    with pytest.raises(ConfigError, match="time_limit_s"):
        load_scenario(path)
