"""Batch reports: PNG plots and a Markdown page from episode records, and old-vs-new comparison.

:func:`write_report` turns the records of a batch (the JSON lines ``jarvis-mj eval --json``
writes, see :class:`jarvis_mj.episode.scoring.EpisodeResult`) into ``out_dir/report.md`` and, next to
it, these plots (one bar, box or group per scenario, by the name the scenario was run as):

* ``success_rate.png`` — success rate with its 95% Wilson interval as error bars;
* ``outcomes.png`` — outcome counts stacked per scenario (success at the bottom, then each
  failure mode);
* ``clearance.png`` — distribution of each episode's minimum clearance to the true human;
* ``time_to_handover.png`` — time from reach start to release, episodes that released only;
* ``latency.png`` — perception and IK latency, p50 and p99 (as in the table).

Given a ``baseline`` (an earlier batch's records), the page gets a comparison table per scenario:
old vs new success rate with intervals, the difference, Fisher's exact test (two-sided) and a
verdict (``better`` / ``worse`` when p < 0.05, else ``no significant change``), plus the
changes in median and worst clearance and in latency (:func:`compare`, :func:`format_comparison`).

The figures come from :mod:`jarvis_mj.batch.plots` (the only module that imports matplotlib);
the plotting functions return the :class:`matplotlib.figure.Figure` so callers and tests can
inspect or save it. The statistics (Wilson intervals, Fisher's test) come from
:mod:`jarvis_mj.batch.stats`.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jarvis_mj.batch.benchmark import plot_variants
from jarvis_mj.batch.evaluate import ScenarioSummary, format_table, summarize
from jarvis_mj.batch.plots import figure_width, new_figure, require_matplotlib, success_bars
from jarvis_mj.batch.stats import finite_values, fisher_p
from jarvis_mj.episode.scoring import OUTCOMES
from jarvis_mj.errors import JarvisError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "PLOTS",
    "ScenarioComparison",
    "compare",
    "fisher_p",
    "format_comparison",
    "plot_clearance",
    "plot_latency",
    "plot_outcomes",
    "plot_success_rate",
    "plot_time_to_handover",
    "plot_variants",
    "require_matplotlib",
    "write_report",
]

SIGNIFICANCE = 0.05
"""Fisher's exact test p-value below which a change in success rate is called significant."""

_OUTCOME_ORDER = (*OUTCOMES, "crash")
_OUTCOME_COLORS = {
    "success": "#3a9d5d",
    "hand_contact": "#d64541",
    "drop": "#f39c12",
    "timeout": "#7f8c8d",
    "took_withheld": "#8e44ad",
    "crash": "#2c3e50",
}

Records = Sequence[dict[str, Any]]


# -- helpers -------------------------------------------------------------------------------
def _job(record: dict[str, Any]) -> str:
    """The scenario name as run (the ``_job`` field), as :func:`evaluate.summarize` groups."""
    return str(record.get("_job", record.get("scenario", "?")))


def _label(job: str) -> str:
    """Axis label of a scenario: a file's stem (``examples/x.toml`` -> ``x``), else the name."""
    return Path(job).stem if job.endswith(".toml") else job


def _by_scenario(records: Records) -> dict[str, list[dict[str, Any]]]:
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(_job(r), []).append(r)
    return by


# -- plots -----------------------------------------------------------------------------------
def plot_success_rate(summaries: Sequence[ScenarioSummary]) -> Figure:
    """One bar per scenario: success rate [%] with the 95% Wilson interval as error bars."""
    labels = [f"{_label(s.scenario)}\n{s.successes}/{s.n}" for s in summaries]
    return success_bars(
        summaries, labels, "#4a7ab5", "Success rate (error bars: 95% Wilson interval)"
    )


def plot_outcomes(records: Records) -> Figure:
    """Outcome counts stacked per scenario: one bar segment per (scenario, outcome seen)."""
    by = _by_scenario(records)
    names = list(by)
    seen = {r.get("outcome", "crash") for r in records}
    outcomes = [o for o in _OUTCOME_ORDER if o in seen]
    outcomes += sorted(seen - set(outcomes))  # anything unknown, last
    fig = new_figure(figure_width(len(names)), 3.8)
    ax = fig.add_subplot()
    x = list(range(len(names)))
    bottom = [0] * len(names)
    for outcome in outcomes:
        counts = [sum(1 for r in by[n] if r.get("outcome") == outcome) for n in names]
        ax.bar(
            x,
            counts,
            bottom=bottom,
            label=outcome,
            color=_OUTCOME_COLORS.get(outcome, "#bbbbbb"),
            edgecolor="white",
        )
        bottom = [b + c for b, c in zip(bottom, counts, strict=True)]
    ax.set_xticks(x, [_label(n) for n in names], rotation=20, ha="right")
    ax.set_ylabel("episodes")
    # After new_figure, which reports a missing matplotlib.
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title("Outcomes per scenario")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return fig


def _box_per_scenario(records: Records, key: str, scale: float, ylabel: str, title: str) -> Figure:
    by = _by_scenario(records)
    names = list(by)
    data = [[scale * v for v in finite_values(by[n], key)] for n in names]
    fig = new_figure(figure_width(len(names)), 3.8)
    ax = fig.add_subplot()
    x = list(range(1, len(names) + 1))
    filled = [(i, d) for i, d in zip(x, data, strict=True) if d]
    if filled:
        ax.boxplot(
            [d for _, d in filled],
            positions=[i for i, _ in filled],
            widths=0.5,
            showmeans=True,
            patch_artist=True,
            boxprops={"facecolor": "#cfe0f3"},
        )
    labels = [f"{_label(n)}\nn={len(d)}" for n, d in zip(names, data, strict=True)]
    ax.set_xticks(x, labels, rotation=20, ha="right")
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return fig


def plot_clearance(records: Records) -> Figure:
    """Box per scenario of the episodes' minimum clearance robot-human [mm] (triangle: mean)."""
    return _box_per_scenario(
        records,
        "min_clearance_m",
        1000.0,
        "min clearance to the human [mm]",
        "Minimum robot-human clearance per episode",
    )


def plot_time_to_handover(records: Records) -> Figure:
    """Box per scenario of the time from reach start to release [s] (released episodes only)."""
    return _box_per_scenario(
        records,
        "time_to_handover_s",
        1.0,
        "time to handover [s]",
        "Time to handover (episodes where the person let go)",
    )


def plot_latency(summaries: Sequence[ScenarioSummary]) -> Figure:
    """Two panels (perception, IK), each with a p50 and a p99 bar per scenario [ms].

    The values are the table's: p50 is the median of the episodes' p50, p99 the worst p99.
    A missing value is drawn as a zero-height bar so every scenario keeps its slot.
    """
    fig = new_figure(figure_width(len(summaries)) + 2.0, 3.8)
    x = list(range(len(summaries)))
    w = 0.38
    for k, (title, p50s, p99s) in enumerate(
        (
            (
                "perception",
                [s.perception_p50_ms for s in summaries],
                [s.perception_p99_ms for s in summaries],
            ),
            ("IK", [s.ik_p50_ms for s in summaries], [s.ik_p99_ms for s in summaries]),
        )
    ):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.bar([i - w / 2 for i in x], [v or 0.0 for v in p50s], w, label="p50", color="#4a7ab5")
        ax.bar([i + w / 2 for i in x], [v or 0.0 for v in p99s], w, label="p99", color="#e07b39")
        ax.set_xticks(x, [_label(s.scenario) for s in summaries], rotation=20, ha="right")
        ax.set_ylabel("latency per cycle [ms]")
        ax.set_title(f"{title} latency")
        ax.set_ylim(0, 1.25 * max([v or 0.0 for v in p99s + p50s] + [0.1]))
        ax.legend(fontsize=8, loc="upper right", ncols=2)
        ax.grid(axis="y", alpha=0.3)
    return fig


PLOTS: dict[str, tuple[str, str, Callable[[Any], Figure]]] = {
    "success_rate.png": ("Success rate", "summaries", plot_success_rate),
    "outcomes.png": ("Outcomes", "records", plot_outcomes),
    "clearance.png": ("Minimum clearance to the human", "records", plot_clearance),
    "time_to_handover.png": ("Time to handover", "records", plot_time_to_handover),
    "latency.png": ("Perception and IK latency", "summaries", plot_latency),
}
"""File name -> (section title, input kind, plotting function) of the report's plots."""


# -- comparison ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioComparison:
    """One scenario in an old batch vs a new one (``None`` where a side lacks the scenario)."""

    scenario: str
    old: ScenarioSummary | None
    new: ScenarioSummary | None
    verdict: str
    """``better``, ``worse``, ``no significant change``, ``only in old`` or ``only in new``."""
    diff: float | None = None
    """New minus old success rate (fraction)."""
    p_value: float | None = None
    """Fisher's exact test, two-sided, on the 2x2 table of successes and failures."""
    median_clearance_delta_m: float | None = None
    worst_clearance_delta_m: float | None = None
    perception_p50_delta_ms: float | None = None
    perception_p99_delta_ms: float | None = None
    ik_p50_delta_ms: float | None = None
    ik_p99_delta_ms: float | None = None


def _delta(new: float | None, old: float | None) -> float | None:
    return None if new is None or old is None else new - old


def _median_clearance(records: list[dict[str, Any]]) -> float | None:
    vals = finite_values(records, "min_clearance_m")
    return statistics.median(vals) if vals else None


def compare(
    old_records: Records, new_records: Records, alpha: float = SIGNIFICANCE
) -> list[ScenarioComparison]:
    """Compare two batches scenario by scenario (new batch's order, then old-only scenarios)."""
    old_by, new_by = _by_scenario(old_records), _by_scenario(new_records)
    old_sum = {s.scenario: s for s in summarize(list(old_records))}
    new_sum = {s.scenario: s for s in summarize(list(new_records))}
    names = list(new_by) + [n for n in old_by if n not in new_by]
    out = []
    for name in names:
        o, n = old_sum.get(name), new_sum.get(name)
        if o is None or n is None:
            out.append(
                ScenarioComparison(name, o, n, "only in new" if o is None else "only in old")
            )
            continue
        p = fisher_p(n.successes, n.n, o.successes, o.n)
        diff = n.rate - o.rate
        if p < alpha:
            verdict = "better" if diff > 0 else "worse"
        else:
            verdict = "no significant change"
        out.append(
            ScenarioComparison(
                scenario=name,
                old=o,
                new=n,
                diff=diff,
                p_value=p,
                verdict=verdict,
                median_clearance_delta_m=_delta(
                    _median_clearance(new_by[name]), _median_clearance(old_by[name])
                ),
                worst_clearance_delta_m=_delta(n.worst_clearance_m, o.worst_clearance_m),
                perception_p50_delta_ms=_delta(n.perception_p50_ms, o.perception_p50_ms),
                perception_p99_delta_ms=_delta(n.perception_p99_ms, o.perception_p99_ms),
                ik_p50_delta_ms=_delta(n.ik_p50_ms, o.ik_p50_ms),
                ik_p99_delta_ms=_delta(n.ik_p99_ms, o.ik_p99_ms),
            )
        )
    return out


def _rate(s: ScenarioSummary | None) -> str:
    if s is None:
        return "-"
    return (
        f"{100 * s.rate:.0f}% ({s.successes}/{s.n}, {100 * s.ci95[0]:.0f}-{100 * s.ci95[1]:.0f}%)"
    )


def _signed(v: float | None, scale: float, fmt: str) -> str:
    return "-" if v is None else format(scale * v, "+" + fmt)


def format_comparison(rows: Sequence[ScenarioComparison]) -> str:
    """A Markdown table of :func:`compare`'s rows (success in % with 95% Wilson intervals)."""
    head = (
        "| scenario | old success (k/n, 95% CI) | new success (k/n, 95% CI) | change | "
        "p (Fisher) | verdict | median / worst clearance change [mm] | "
        "perception p50 / p99 change [ms] | IK p50 / p99 change [ms] |\n"
        "|---|---|---|---:|---:|---|---:|---:|---:|\n"
    )
    lines = []
    for c in rows:
        p = "-" if c.p_value is None else f"{c.p_value:.3f}"
        lines.append(
            f"| {c.scenario} | {_rate(c.old)} | {_rate(c.new)} | "
            f"{_signed(c.diff, 100, '.0f')}{'' if c.diff is None else ' pt'} | {p} | "
            f"**{c.verdict}** | "
            f"{_signed(c.median_clearance_delta_m, 1000, '.1f')} / "
            f"{_signed(c.worst_clearance_delta_m, 1000, '.1f')} | "
            f"{_signed(c.perception_p50_delta_ms, 1, '.2f')} / "
            f"{_signed(c.perception_p99_delta_ms, 1, '.2f')} | "
            f"{_signed(c.ik_p50_delta_ms, 1, '.2f')} / {_signed(c.ik_p99_delta_ms, 1, '.2f')} |"
        )
    return head + "\n".join(lines)


# -- the page --------------------------------------------------------------------------------
def write_report(
    records: Records,
    out_dir: Path | str,
    baseline: Records | None = None,
    title: str = "jarvis-mj batch report",
) -> Path:
    """Write the plots and ``out_dir/report.md`` (table, plots, comparison); returns its path.

    Args:
        records: episode records of the batch (e.g. ``evaluate.read_records(path)``).
        out_dir: folder for ``report.md`` and the PNGs (created; existing files replaced).
        baseline: records of an earlier batch to compare against, or None.
        title: the page's heading.

    Raises:
        JarvisError: no records, or matplotlib is missing.
    """
    records = list(records)
    if not records:
        raise JarvisError("no episode records to report on")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summaries = summarize(records)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    seeds = sorted({int(r["seed"]) for r in records if isinstance(r.get("seed"), int)})
    seed_text = f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "no seeds"
    md = [
        f"# {title}",
        "",
        f"{len(records)} episodes in {len(summaries)} scenarios ({seed_text}); written {stamp}.",
        "",
        "## Summary",
        "",
        format_table(summaries),
        "",
        "Success rates carry 95% Wilson score intervals. Time to handover is the mean over "
        "episodes where the person let go; worst clearance is the smallest robot-human distance "
        "in any episode; latency p50 is the median of the episodes' medians, p99 the worst "
        "episode's p99.",
        "",
    ]
    if baseline is not None:
        rows = compare(baseline, records)
        md += [
            "## Compared with the baseline",
            "",
            format_comparison(rows),
            "",
            f"Verdict: Fisher's exact test (two-sided) on successes vs failures; `better` or "
            f"`worse` when p < {SIGNIFICANCE}, else `no significant change`. Changes are new "
            "minus old (clearance: positive = more room to the person).",
            "",
        ]
    inputs: dict[str, Any] = {"records": records, "summaries": summaries}
    for name, (section, kind, plot) in PLOTS.items():
        fig = plot(inputs[kind])
        fig.savefig(out / name, dpi=110)
        md += [f"## {section}", "", f"![{section}]({name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(md))
    return path
