"""The handover benchmark: fixed splits, named variants, one table per variant.

A split (:mod:`jarvis_mj.config.splits`, ``jarvis_mj/config/splits/*.toml``) fixes the protocol's episodes: a list of built-in
scenarios, the first seed and the number of seeds per scenario, and the sensing mode. Every
variant (:mod:`jarvis_mj.config.variants`) runs the same episodes, so each departure from the paper is
measured against ``ours`` on the same people, boards and noise. ``docs/benchmark.md`` is the
protocol (time limits, the release rule, the outcomes after HandoverSim, the safety figures).

:func:`run_benchmark` reuses the batch evaluation (:func:`jarvis_mj.batch.evaluate.run_batch`: a
process pool or Ray, a progress bar, each record written as it finishes, ``resume``), one
JSON-lines file per variant in the output folder, then writes ``benchmark.md``,
``summary.json`` and the plots next to them.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from jarvis_mj.batch.evaluate import run_batch
from jarvis_mj.batch.plots import require_matplotlib, success_bars
from jarvis_mj.batch.stats import (
    SuccessSummary,
    finite_values,
    fisher_p,
    peak_value,
    summed_counts,
    wilson_interval,
)
from jarvis_mj.config.splits import DEFAULT_SPLIT, Split, builtin_splits, load_split
from jarvis_mj.config.variants import DEFAULT_VARIANT, Variant, builtin_variants, load_variant
from jarvis_mj.errors import ConfigError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "DEFAULT_SPLIT",
    "Split",
    "VariantSummary",
    "builtin_splits",
    "cell_robot_mass_kg",
    "format_benchmark",
    "format_run",
    "iso_limits",
    "load_split",
    "lowest_transient_speed_limit_m_s",
    "plot_variants",
    "run_benchmark",
    "summarize_variant",
]


@dataclass(frozen=True, kw_only=True)
class VariantSummary(SuccessSummary):
    """One variant over a split: HandoverSim's columns, ours, and the safety figures.

    Rates are fractions of the split's episodes (the success summary,
    :class:`jarvis_mj.batch.stats.SuccessSummary`: its time to handover the mean over the
    successful handovers); ``p_vs_ours`` is Fisher's exact test (two sided) of its successes
    against ``ours`` on the same episodes (None for ``ours``).
    """

    variant: str
    departs: str
    median_clearance_m: float | None
    median_grasp_error_m: float | None
    peak_speed_within_10cm_m_s: float | None
    peak_speed_within_30cm_m_s: float | None
    peak_contact_force_n: float | None
    p_vs_ours: float | None
    per_scenario: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Scenario -> (successes, episodes)."""


def summarize_variant(
    variant: Variant,
    records: Sequence[dict[str, Any]],
    ours: Sequence[dict[str, Any]] | None = None,
) -> VariantSummary:
    """The summary of one variant's records (and its test against ``ours``' records)."""
    n = len(records)
    k = sum(1 for r in records if r.get("success"))
    outcomes: dict[str, int] = {}
    per: dict[str, tuple[int, int]] = {}
    for r in records:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
        job = str(r.get("_job", r.get("scenario")))
        s, m = per.get(job, (0, 0))
        per[job] = (s + bool(r.get("success")), m + 1)
    handovers = [r for r in records if r.get("success") and r.get("expect") == "handover"]
    tth = finite_values(handovers, "time_to_handover_s")
    clear = finite_values(records, "min_clearance_m")
    grasp = finite_values(records, "grasp_error_m")

    p = None
    if ours is not None and variant.ref != DEFAULT_VARIANT:
        k0 = sum(1 for r in ours if r.get("success"))
        p = fisher_p(k, n, k0, len(ours))
    return VariantSummary(
        variant=variant.name,
        departs=variant.departs,
        n=n,
        successes=k,
        rate=k / n if n else 0.0,
        ci95=wilson_interval(k, n),
        outcomes=dict(sorted(outcomes.items())),
        mean_time_to_handover_s=statistics.fmean(tth) if tth else None,
        median_clearance_m=statistics.median(clear) if clear else None,
        worst_clearance_m=min(clear) if clear else None,
        median_grasp_error_m=statistics.median(grasp) if grasp else None,
        peak_speed_within_10cm_m_s=peak_value(records, "peak_speed_within_10cm_m_s"),
        peak_speed_within_30cm_m_s=peak_value(records, "peak_speed_within_30cm_m_s"),
        peak_contact_force_n=peak_value(records, "peak_contact_force_n"),
        back_offs=summed_counts(records, "back_offs"),
        p_vs_ours=p,
        per_scenario=per,
    )


def _pct(count: int, n: int) -> str:
    return f"{100 * count / n:.0f}%" if n else "-"


def _num(v: float | None, scale: float, fmt: str) -> str:
    return "-" if v is None else format(scale * v, fmt)


def format_benchmark(split: Split, summaries: Sequence[VariantSummary]) -> str:
    """The benchmark's Markdown tables: results (HandoverSim's columns, then ours), safety,
    success per scenario, back-offs."""
    lines = [
        f"Split `{split.name}`: {', '.join(split.scenarios)}; seeds {split.seed}-"
        f"{split.seed + split.episodes - 1} ({split.episodes} per scenario, {split.size} "
        f"episodes per variant), {split.sensing} sensing.",
        "",
        "| variant | departs | n | success | 95% CI | p vs ours | hand contact | drop | "
        "timeout | mean time to handover [s] | took withheld | median / worst clearance [mm] | "
        "median grasp error [mm] |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        o = s.outcomes
        p = "-" if s.p_vs_ours is None else f"{s.p_vs_ours:.2g}"
        lines.append(
            f"| {s.variant} | {s.departs or '-'} | {s.n} | {_pct(s.successes, s.n)} | "
            f"{100 * s.ci95[0]:.0f}-{100 * s.ci95[1]:.0f}% | {p} | "
            f"{_pct(o.get('hand_contact', 0), s.n)} | {_pct(o.get('drop', 0), s.n)} | "
            f"{_pct(o.get('timeout', 0), s.n)} | {_num(s.mean_time_to_handover_s, 1, '.2f')} | "
            f"{_pct(o.get('took_withheld', 0), s.n)} | "
            f"{_num(s.median_clearance_m, 1e3, '.0f')} / {_num(s.worst_clearance_m, 1e3, '.0f')} | "
            f"{_num(s.median_grasp_error_m, 1e3, '.1f')} |"
        )
    crashes = sum(s.outcomes.get("crash", 0) for s in summaries)
    if crashes:
        lines += ["", f"**{crashes} crash records** (see the JSON lines)."]
    lines += [
        "",
        "Safety, from ground truth (largest over the split's episodes; see docs/benchmark.md "
        "for the ISO/TS 15066 limits):",
        "",
        "| variant | peak speed within 10 cm [m/s] | peak speed within 30 cm [m/s] | "
        "peak contact force [N] |",
        "|---|---:|---:|---:|",
    ]
    for s in summaries:
        lines.append(
            f"| {s.variant} | {_num(s.peak_speed_within_10cm_m_s, 1, '.2f')} | "
            f"{_num(s.peak_speed_within_30cm_m_s, 1, '.2f')} | "
            f"{_num(s.peak_contact_force_n, 1, '.0f')} |"
        )
    lines += [
        "",
        "Success per scenario:",
        "",
        "| variant | " + " | ".join(split.scenarios) + " |",
        "|---|" + "---:|" * len(split.scenarios),
    ]
    for s in summaries:
        cells = []
        for sc in split.scenarios:
            k, n = s.per_scenario.get(sc, (0, 0))
            cells.append(f"{k}/{n}")
        lines.append(f"| {s.variant} | " + " | ".join(cells) + " |")
    lines += ["", "Back-offs by reason (times entered, all episodes):", ""]
    lines += ["| variant | back-offs |", "|---|---|"]
    for s in summaries:
        b = ", ".join(f"{k} {v}" for k, v in s.back_offs.items()) or "-"
        lines.append(f"| {s.variant} | {b} |")
    return "\n".join(lines) + "\n"


def plot_variants(summaries: Sequence[VariantSummary]) -> Figure:
    """One bar per benchmark variant: success rate [%] with its 95% Wilson interval; the bar
    label carries the count and Fisher's p against ``ours``."""
    colors = ["#3a9d5d" if s.p_vs_ours is None else "#4a7ab5" for s in summaries]
    labels = [
        f"{s.variant}\n{s.successes}/{s.n}"
        + ("" if s.p_vs_ours is None else f"\np={s.p_vs_ours:.2g}")
        for s in summaries
    ]
    return success_bars(
        summaries, labels, colors, "Success by variant (error bars: 95% Wilson interval)"
    )


def cell_robot_mass_kg() -> float:
    """The cell's robot's effective mass for a transient contact (ISO/TS 15066 eq. A.5): from
    the model's link masses, with the gripper and a default board as payload [kg]."""
    from jarvis_mj.episode.safety import robot_effective_mass_kg
    from jarvis_mj.sim.scene import SceneConfig, SceneNames, build_physics

    names = SceneNames()
    model = build_physics(SceneConfig()).compile()
    return robot_effective_mass_kg(
        model, names.robot_prefix, f"{names.robot_prefix}gripper/", (names.board_body,)
    )


def lowest_transient_speed_limit_m_s() -> float:
    """The least of the ISO/TS 15066 transient speed limits of the regions a handover exposes
    (hands, lower arms, upper arms) against the cell's robot [m/s]."""
    from jarvis_mj.episode.safety import ISO_TS_15066_REGIONS, transient_speed_limit_m_s

    mass = cell_robot_mass_kg()
    return min(transient_speed_limit_m_s(r, mass) for r in ISO_TS_15066_REGIONS)


def iso_limits() -> str:
    """The ISO/TS 15066 limits table for the cell's robot (:func:`cell_robot_mass_kg`)."""
    from jarvis_mj.episode.safety import iso_limits_table

    return iso_limits_table(cell_robot_mass_kg())


def format_run(run: dict[str, Any]) -> str:
    """One line: how long the invocation that wrote a summary took, and on what."""
    minutes = run["wall_s"] / 60.0
    workers = f"{run['workers']} workers" if run["workers"] else "a worker per core"
    kept = run["episodes"] - run["episodes_run"]
    resumed = f"; {kept} more kept from an earlier run" if kept else ""
    return (
        f"Wall time: {run['episodes_run']} episodes in {minutes:.1f} min on {run['cores']} "
        f"cores ({workers}, {run['executor']} executor{resumed}), finished {run['finished']}."
    )


def run_benchmark(
    split: Split | str,
    variants: Sequence[Variant | str] | None,
    out_dir: Path,
    workers: int | None = None,
    executor: str = "process",
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
    plots: bool = True,
) -> list[VariantSummary]:
    """Run every variant on the split's episodes; write ``out_dir/<variant>.jsonl`` (as each
    episode finishes), ``benchmark.md``, ``summary.json`` and, with ``plots``, the PNGs.

    ``variants`` defaults to every built-in; ``ours`` always runs (first), since every other
    variant is tested against it.

    Raises:
        ConfigError: an unknown split or variant (naming what is accepted), two variants of the
            same name, a results file another batch holds.
    """
    split = load_split(split) if isinstance(split, str) else split
    chosen = [load_variant(v) for v in (variants or builtin_variants())]
    if all(v.ref != DEFAULT_VARIANT for v in chosen):
        chosen.insert(0, load_variant(DEFAULT_VARIANT))
    chosen.sort(key=lambda v: v.ref != DEFAULT_VARIANT)  # ours first, the order kept otherwise
    seen: set[str] = set()
    for v in chosen:
        if v.name in seen:
            raise ConfigError(f"two variants are named {v.name!r}: each needs its own name")
        seen.add(v.name)
    if plots:
        require_matplotlib()
    out_dir.mkdir(parents=True, exist_ok=True)
    by_variant: dict[str, list[dict[str, Any]]] = {}
    t0 = time.perf_counter()
    ran: list[int] = []  # one entry per episode this invocation runs (not kept by --resume)
    for v in chosen:
        if progress:
            print(f"variant {v.name}: {split.size} episodes -> {out_dir / f'{v.name}.jsonl'}")
        by_variant[v.name] = run_batch(
            list(split.scenarios),
            split.episodes,
            out_dir / f"{v.name}.jsonl",
            workers=workers,
            seed=split.seed,
            resume=resume,
            progress=progress,
            executor=executor,
            address=address,
            sensing=split.sensing,
            variant=v.ref,
            on_record=lambda _: ran.append(1),
        )
    ours = by_variant[chosen[0].name]
    summaries = [summarize_variant(v, by_variant[v.name], ours) for v in chosen]
    total = sum(len(r) for r in by_variant.values())
    run = {
        "wall_s": time.perf_counter() - t0,
        "episodes_run": len(ran),
        "episodes": total,
        "workers": workers,
        "executor": executor,
        "cores": os.cpu_count(),
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    (out_dir / "benchmark.md").write_text(
        f"# Benchmark: split `{split.name}`\n\n{split.description}\n\n"
        + format_benchmark(split, summaries)
        + "\nISO/TS 15066:2016 limits (Annex A; see docs/benchmark.md):\n\n"
        + iso_limits()
    )
    (out_dir / "summary.json").write_text(
        json.dumps(
            {"split": asdict(split), "variants": [asdict(s) for s in summaries], "run": run},
            indent=2,
            sort_keys=True,
        )
        + "\n"
    )
    if plots:
        plot_variants(summaries).savefig(out_dir / "success_by_variant.png", dpi=110)
    return summaries
