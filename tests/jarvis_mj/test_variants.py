"""Variants (issue 19): named overlays of the robot's configuration, never of the world."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from jarvis_mj.batch.evaluate import batch_records, record_key, record_variant
from jarvis_mj.cli import main
from jarvis_mj.config.scenario import load_scenario
from jarvis_mj.config.variants import (
    DEFAULT_VARIANT,
    apply_variant,
    builtin_variants,
    load_variant,
)
from jarvis_mj.episode.loop import build_episode
from jarvis_mj.errors import ConfigError

DEPARTURES = {
    "no_filters",
    "no_hand_sphere",
    "nearest_point",
    "plain_ransac",
    "no_board_selection",
    "open_loop",
    "cube_aoi",
}


def test_builtins_are_ours_paper_and_one_per_departure() -> None:
    names = builtin_variants()
    assert names[:2] == ["ours", "paper"]
    assert set(names) >= DEPARTURES
    for name in names:
        v = load_variant(name)  # every overlay field exists and is valid
        assert v.name == name and v.ref == name and v.description
        assert (not v.departs) == (name == "ours")
    assert not load_variant("ours").perception and not load_variant("ours").controller


def test_paper_is_every_paper_departure_undone() -> None:
    """``paper`` switches off what each single-departure variant switches off (the speed
    scaling is a safety layer the paper's method does not define, so it stays)."""
    paper = load_variant("paper")
    for name in DEPARTURES:
        v = load_variant(name)
        assert _flat(v.perception).items() <= _flat(paper.perception).items(), name
        assert _flat(v.controller).items() <= _flat(paper.controller).items(), name


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A variant's nested tables as ``{"section.key": value}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_unknown_variant_names_what_is_accepted() -> None:
    with pytest.raises(ConfigError, match=r"unknown variant 'bogus'; built-in variants: ours"):
        load_variant("bogus")
    with pytest.raises(ConfigError, match="does not exist"):
        load_variant("nowhere/v.toml")


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ('name = "x"\nfoo = 1\n', ["unknown key 'foo'", "accepted keys"]),
        ('description = "no name"\n', ["missing key 'name'"]),
        ('name = "x"\n[perception]\nbogus = 1\n', ["perception.bogus", "accepted fields"]),
        ('name = "x"\n[controller]\nstandoff_m = -1.0\n', ["standoff_m"]),
        ('name = "x"\nperception = 3\n', ["[perception] must be a table"]),
        ('name = "x"\n[controller\n', ["not valid TOML"]),
    ],
)
def test_bad_variant_files_are_named(tmp_path: Path, text: str, needles: list[str]) -> None:
    path = tmp_path / "v.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_variant(str(path))
    for needle in needles:
        assert needle in str(exc.value)
    assert str(path) in str(exc.value)


def test_a_variant_changes_the_robot_never_the_world() -> None:
    spec = load_scenario("nominal").sample(__import__("numpy").random.default_rng(3))
    spec = dataclasses.replace(
        spec, controller=dataclasses.replace(spec.controller, standoff_m=0.12)
    )
    out = apply_variant(spec, "no_hand_sphere")
    assert out.variant == "no_hand_sphere"
    # The variant's tables overlay the scenario's built configs: its fields, nothing else.
    assert out.perception == spec.perception.replace(
        hand=spec.perception.hand.replace(sphere=False)
    )
    assert out.controller == dataclasses.replace(
        spec.controller, standoff_m=0.12, use_hand_sphere=False
    )
    for f in ("scene", "human", "depth_noise", "skeleton_noise", "faults", "time_limit_s"):
        assert getattr(out, f) == getattr(spec, f), f
    # The variant's value wins over the scenario's own entry.
    assert apply_variant(spec, "open_loop").controller.open_loop is True


def test_episode_builds_the_variants_configs() -> None:
    ep = build_episode("nominal", 1, variant="no_hand_sphere")
    assert ep.perceiver.config.hand.sphere is False
    assert ep.controller.config.use_hand_sphere is False
    assert ep.spec.variant == "no_hand_sphere"
    base = build_episode("nominal", 1)
    assert base.spec.variant == DEFAULT_VARIANT and base.perceiver.config.hand.sphere is True
    assert ep.spec.human == base.spec.human and ep.spec.scene == base.spec.scene


def test_records_carry_their_variant_and_count_once_per_variant(tmp_path: Path) -> None:
    user = tmp_path / "mine.toml"
    user.write_text('name = "mine"\n[perception.filters]\nplane = false\n')
    out = tmp_path / "r.jsonl"
    assert (
        main(
            [
                "eval",
                "--scenario",
                "withhold",
                "--episodes",
                "1",
                "--workers",
                "1",
                "--json",
                str(out),
                "--no-progress",
                "--variant",
                str(user),
            ]
        )
        == 0
    )
    (rec,) = [json.loads(line) for line in out.read_text().splitlines()]
    assert rec["variant"] == str(user) and record_variant(rec) == str(user)
    assert record_variant({"seed": 1}) == "ours"  # records from before the field
    assert record_key(rec) != record_key({**rec, "variant": "ours"})
    # A resume keeps only this variant's records: another variant's batch is not "done".
    assert len(batch_records(out, ["withhold"], 1, 0, variant=str(user))) == 1
    assert batch_records(out, ["withhold"], 1, 0, variant="ours") == []


def test_cli_rejects_a_bad_variant_before_running(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        ["eval", "--scenario", "nominal", "--json", "/tmp/never.jsonl", "--variant", "bogus"]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "unknown variant 'bogus'" in err and "ours, paper" in err
    assert not Path("/tmp/never.jsonl").exists() or Path("/tmp/never.jsonl").stat().st_size == 0
