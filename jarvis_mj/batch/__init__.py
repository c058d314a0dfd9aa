"""Batches of episodes: evaluation (``evaluate``), where they run (``executors``), the benchmark
(``benchmark``) and its report (``report``), on the statistics of ``stats`` and the figures of
``plots``."""

from __future__ import annotations

from jarvis_mj.batch.benchmark import (
    DEFAULT_SPLIT,
    Split,
    VariantSummary,
    builtin_splits,
    format_benchmark,
    iso_limits,
    load_split,
    plot_variants,
    run_benchmark,
    summarize_variant,
)
from jarvis_mj.batch.evaluate import (
    ScenarioSummary,
    Terminated,
    batch_records,
    format_table,
    read_records,
    record_key,
    record_sensing,
    record_variant,
    run_batch,
    stop_on_signals,
    summarize,
)
from jarvis_mj.batch.executors import (
    EXECUTORS,
    check_executor,
    execute,
)
from jarvis_mj.batch.plots import (
    figure_width,
    new_figure,
    require_matplotlib,
    success_bars,
)
from jarvis_mj.batch.report import (
    PLOTS,
    ScenarioComparison,
    compare,
    format_comparison,
    plot_clearance,
    plot_latency,
    plot_outcomes,
    plot_success_rate,
    plot_time_to_handover,
    write_report,
)
from jarvis_mj.batch.stats import (
    SuccessSummary,
    finite_values,
    fisher_p,
    summed_counts,
    wilson_interval,
)

__all__ = [
    "DEFAULT_SPLIT",
    "EXECUTORS",
    "PLOTS",
    "ScenarioComparison",
    "ScenarioSummary",
    "Split",
    "SuccessSummary",
    "Terminated",
    "VariantSummary",
    "batch_records",
    "builtin_splits",
    "check_executor",
    "compare",
    "execute",
    "figure_width",
    "finite_values",
    "fisher_p",
    "format_benchmark",
    "format_comparison",
    "format_table",
    "iso_limits",
    "load_split",
    "new_figure",
    "plot_clearance",
    "plot_latency",
    "plot_outcomes",
    "plot_success_rate",
    "plot_time_to_handover",
    "plot_variants",
    "read_records",
    "record_key",
    "record_sensing",
    "record_variant",
    "require_matplotlib",
    "run_batch",
    "run_benchmark",
    "stop_on_signals",
    "success_bars",
    "summarize",
    "summarize_variant",
    "summed_counts",
    "wilson_interval",
    "write_report",
]
