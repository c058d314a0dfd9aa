"""Scenario files: every built-in loads, sampling is seeded, bad files get one clear line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jarvis_mj.config.scenario import builtin_names, load_scenario
from jarvis_mj.errors import ConfigError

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
