"""The handover benchmark (issue 19): fixed splits, variants against ``ours``, tables."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jarvis_mj.batch.benchmark import (
    builtin_splits,
    format_benchmark,
    format_run,
    load_split,
    summarize_variant,
)
from jarvis_mj.cli import main
from jarvis_mj.config.scenario import builtin_names
from jarvis_mj.config.variants import load_variant
from jarvis_mj.errors import ConfigError


def test_splits_are_fixed_lists_of_builtin_scenarios() -> None:
    assert {"smoke", "standard"} <= set(builtin_splits())
    for name in builtin_splits():
        s = load_split(name)
        assert s.scenarios and set(s.scenarios) <= set(builtin_names())
        assert s.episodes >= 1 and s.size == len(s.scenarios) * s.episodes
    assert load_split("smoke").size <= 8  # small enough for the tests
    with pytest.raises(ConfigError, match="unknown split 'huge'; built-in splits: "):
        load_split("huge")


def _record(job: str, outcome: str, **kw: object) -> dict[str, object]:
    return {
        "_job": job,
        "scenario": job,
        "seed": 0,
        "outcome": outcome,
        "success": outcome == "success",
        "expect": "handover",
        **kw,
    }


def test_summary_counts_outcomes_and_tests_against_ours() -> None:
    ours = [_record("a", "success", time_to_handover_s=4.0, min_clearance_m=0.05)] * 20
    worse = [_record("a", "timeout", back_offs={"withdrawn": 2})] * 15 + [
        _record("a", "success", time_to_handover_s=6.0, peak_speed_within_10cm_m_s=0.3)
    ] * 5
    s0 = summarize_variant(load_variant("ours"), ours, ours)
    s1 = summarize_variant(load_variant("open_loop"), worse, ours)
    assert s0.p_vs_ours is None and s0.rate == 1.0 and s0.mean_time_to_handover_s == 4.0
    assert s1.successes == 5 and s1.outcomes == {"success": 5, "timeout": 15}
    assert s1.p_vs_ours is not None and s1.p_vs_ours < 1e-5
    assert s1.back_offs == {"withdrawn": 30} and s1.peak_speed_within_10cm_m_s == 0.3
    assert s1.mean_time_to_handover_s == 6.0 and s1.per_scenario == {"a": (5, 20)}
    table = format_benchmark(load_split("smoke"), [s0, s1])
    assert "| open_loop | closed loop | 20 | 25% |" in table
    assert "timeout" in table and "withdrawn 30" in table


def test_smoke_split_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bm"
    argv = [
        "benchmark",
        "--split",
        "smoke",
        "--variant",
        "no_hand_sphere",
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    split = load_split("smoke")
    for name in ("ours", "no_hand_sphere"):  # ours always runs: the others are tested against it
        records = [json.loads(line) for line in (out / f"{name}.jsonl").read_text().splitlines()]
        assert len(records) == split.size
        assert {r["variant"] for r in records} == {name}
        assert all("peak_speed_within_30cm_m_s" in r and "back_offs" in r for r in records)
    summary = json.loads((out / "summary.json").read_text())
    assert [v["variant"] for v in summary["variants"]] == ["ours", "no_hand_sphere"]
    assert summary["split"]["name"] == "smoke"
    md = (out / "benchmark.md").read_text()
    assert "| variant | departs | n | success |" in md and "Success per scenario" in md
    assert (out / "success_by_variant.png").stat().st_size > 1000
    assert "tables, plots and records" in printed
    run = summary["run"]
    assert run["episodes_run"] == run["episodes"] == 2 * split.size and run["wall_s"] > 0
    assert f"Wall time: {2 * split.size} episodes in" in format_run(run)
    # Resuming a finished benchmark runs nothing and gives the same tables.
    assert main([*argv, "--resume"]) == 0
    assert (out / "benchmark.md").read_text() == md
    again = json.loads((out / "summary.json").read_text())["run"]
    assert again["episodes_run"] == 0 and again["episodes"] == 2 * split.size
    assert f"{2 * split.size} more kept from an earlier run" in format_run(again)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--split", "huge"], "unknown split 'huge'"),
        (["--variant", "bogus"], "unknown variant 'bogus'"),
        (["--variant", "nowhere.toml"], "variant file 'nowhere.toml' does not exist"),
    ],
)
def test_bad_benchmark_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    assert main(["benchmark", "--out", str(tmp_path / "o"), *argv]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
