"""Batch reports: plots with one bar/box per scenario, a Markdown page whose links resolve,
old-vs-new comparison verdicts, and the CLI's ``--compare`` check before the batch."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
from matplotlib.container import BarContainer

from jarvis_mj.batch import report
from jarvis_mj.batch.evaluate import summarize, wilson_interval
from jarvis_mj.cli import main
from jarvis_mj.errors import JarvisError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def record(job: str, seed: int, outcome: str, **over: Any) -> dict[str, Any]:
    """A record with the fields of ``EpisodeResult.to_dict()`` plus ``_job``."""
    success = outcome == "success"
    if outcome == "crash":  # what evaluate._run_one writes for a crashed episode
        return {"scenario": job, "seed": seed, "outcome": "crash", "success": False, "_job": job}
    base: dict[str, Any] = {
        "scenario": job,
        "seed": seed,
        "outcome": outcome,
        "success": success,
        "expect": "handover",
        "time_to_handover_s": 4.0 + 0.1 * seed if success else None,
        "min_clearance_m": 0.03 + 0.001 * seed,
        "grasp_error_m": 0.005 if success else None,
        "hold_drift_m": 0.0003 if success else None,
        "perception_ms": {"p50": 1.0 + 0.01 * seed, "p99": 2.5},
        "ik_ms": {"p50": 0.8, "p99": 1.6 + 0.01 * seed},
        "sim_s": 7.0,
        "wall_s": 6.0,
        "final_phase": "HOLD" if success else "BACK_OFF",
        "reason": outcome,
        "faults_injected": {},
        "cycles": 210,
        "_job": job,
    }
    return {**base, **over}


@pytest.fixture
def records() -> list[dict[str, Any]]:
    """Three scenarios: a (2 success, 1 hand_contact), b (timeout, drop), c.toml (a crash)."""
    return [
        record("a", 0, "success"),
        record("a", 1, "success"),
        record("a", 2, "hand_contact"),
        record("b", 0, "timeout"),
        record("b", 1, "drop"),
        record("examples/c.toml", 0, "crash"),
    ]


def test_success_plot_has_a_bar_with_error_bars_per_scenario(records: list) -> None:
    fig = report.plot_success_rate(summarize(records))
    (ax,) = fig.axes
    heights = [p.get_height() for p in ax.patches]
    assert heights == pytest.approx([100 * 2 / 3, 0.0, 0.0])
    (bars,) = [c for c in ax.containers if isinstance(c, BarContainer)]
    _, _, (whiskers,) = bars.errorbar.lines
    spans = [y for seg in whiskers.get_segments() for y in (seg[0][1], seg[1][1])]
    expected = [wilson_interval(2, 3), wilson_interval(0, 2), wilson_interval(0, 1)]
    assert spans == pytest.approx([100 * v for interval in expected for v in interval])
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["a\n2/3", "b\n0/2", "c\n0/1"]  # a .toml path is shown by its stem


def test_outcome_plot_stacks_one_segment_per_scenario_and_outcome(records: list) -> None:
    fig = report.plot_outcomes(records)
    (ax,) = fig.axes
    seen = ["success", "hand_contact", "drop", "timeout", "crash"]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == seen
    assert len(ax.patches) == 3 * len(seen)
    totals = [0.0, 0.0, 0.0]
    for container in ax.containers:
        for i, bar in enumerate(container):
            totals[i] += bar.get_height()
    assert totals == [3, 2, 1]


def test_box_plots_have_a_box_per_scenario_with_data(records: list) -> None:
    clear = report.plot_clearance(records).axes[0]
    assert len(clear.patches) == 2  # c has no clearance (crashed)
    assert [t.get_text() for t in clear.get_xticklabels()] == ["a\nn=3", "b\nn=2", "c\nn=0"]
    medians = [line.get_ydata()[0] for line in clear.lines if line.get_color() == "C1"]
    assert medians == pytest.approx([31.0, 30.5])  # mm
    tth = report.plot_time_to_handover(records).axes[0]
    assert len(tth.patches) == 1  # only a has handovers


def test_latency_plot_has_p50_and_p99_bars_per_scenario(records: list) -> None:
    fig = report.plot_latency(summarize(records))
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert len(ax.patches) == 2 * 3
    perception = fig.axes[0]
    assert perception.patches[0].get_height() == pytest.approx(1.01)  # a: median of p50
    assert perception.patches[3].get_height() == pytest.approx(2.5)  # a: worst p99


def test_report_page_links_existing_non_trivial_plots(records: list, tmp_path: Path) -> None:
    path = report.write_report(records, tmp_path / "rep")
    assert path == tmp_path / "rep" / "report.md"
    text = path.read_text()
    assert "| scenario | n | success |" in text  # evaluate.format_table
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert sorted(links) == sorted(report.PLOTS)
    for link in links:
        png = path.parent / link
        assert png.read_bytes()[:8] == PNG_MAGIC
        assert png.stat().st_size > 5_000
    assert "Compared with the baseline" not in text


def test_comparison_verdicts(records: list) -> None:
    old = [record("x", s, "hand_contact") for s in range(10)] + [
        record("y", s, "success") for s in range(10)
    ]
    new = (
        [record("x", s, "success", min_clearance_m=0.04) for s in range(10)]
        + [record("y", s, "success" if s else "timeout") for s in range(10)]
        + [record("z", 0, "success")]
    )
    rows = {c.scenario: c for c in report.compare(old, new)}
    assert list(rows) == ["x", "y", "z"]
    x = rows["x"]
    assert (x.verdict, x.diff) == ("better", 1.0)
    assert x.p_value == pytest.approx(1.0825e-5, rel=1e-3)  # Fisher's exact, 10/10 vs 0/10
    assert x.median_clearance_delta_m == pytest.approx(0.04 - 0.0345)
    assert x.worst_clearance_delta_m == pytest.approx(0.01)
    assert rows["y"].verdict == "no significant change"  # 9/10 vs 10/10
    assert rows["z"].verdict == "only in new"
    worse = report.compare(new, old)
    assert [c.verdict for c in worse] == [
        "worse",
        "no significant change",
        "only in old",
    ]
    table = report.format_comparison(worse)
    assert "| x | 100% (10/10, 72-100%) | 0% (0/10, 0-28%) | -100 pt |" in table
    assert table.count("\n") == 2 + 2  # header, rule, three rows


def test_report_with_baseline_has_the_comparison(records: list, tmp_path: Path) -> None:
    old = [record("a", s, "success") for s in range(3)]
    text = report.write_report(records, tmp_path, baseline=old).read_text()
    assert "## Compared with the baseline" in text
    assert "| a | 100% (3/3," in text
    assert "only in new" in text


def test_report_needs_records(tmp_path: Path) -> None:
    with pytest.raises(JarvisError, match="no episode records"):
        report.write_report([], tmp_path)


def test_cli_rejects_a_missing_compare_file_before_the_batch(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new.jsonl"
    argv = ["eval", "--scenario", "nominal", "--episodes", "1", "--workers", "1"]
    code = main([*argv, "--json", str(out), "--compare", str(tmp_path / "nope.jsonl")])
    assert code == 2
    assert "--compare: no episode records" in capsys.readouterr().err
    assert not out.exists()  # nothing ran
