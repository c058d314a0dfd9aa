"""The batches' statistics (jarvis_mj.batch.stats) and where their old names still import."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

from jarvis_mj.batch import benchmark, evaluate, plots, report, stats
from jarvis_mj.config import splits


def test_wilson_interval_known_values() -> None:
    assert stats.wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = stats.wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert stats.wilson_interval(10, 10)[1] == 1.0 and stats.wilson_interval(0, 10)[0] == 0.0


def test_fisher_p_is_symmetric_and_one_for_equal_rates() -> None:
    assert stats.fisher_p(5, 10, 5, 10) == pytest.approx(1.0)
    assert stats.fisher_p(10, 10, 0, 10) == pytest.approx(stats.fisher_p(0, 10, 10, 10))
    assert stats.fisher_p(10, 10, 0, 10) < 1e-4


def test_finite_values_and_summed_counts() -> None:
    records = [
        {"x": 1, "b": {"hand_moving": 2}},
        {"x": None, "b": None},
        {"x": math.nan, "b": {"unreachable": 1, "hand_moving": 1}},
        {"x": True, "y": 3.5},
        {"x": "2"},
    ]
    assert stats.finite_values(records, "x") == [1.0, 1.0]  # True is an int, as before
    assert stats.finite_values(records, "y") == [3.5]
    counts = stats.summed_counts(records, "b")
    assert counts == {"hand_moving": 3, "unreachable": 1} and list(counts) == sorted(counts)


def test_old_places_still_import_the_same_objects() -> None:
    assert evaluate.wilson_interval is stats.wilson_interval
    assert benchmark.wilson_interval is stats.wilson_interval
    assert report.fisher_p is stats.fisher_p
    assert report.require_matplotlib is plots.require_matplotlib
    assert report.plot_variants is benchmark.plot_variants
    for name in ("DEFAULT_SPLIT", "Split", "builtin_splits", "load_split"):
        assert getattr(benchmark, name) is getattr(splits, name), name
    assert issubclass(evaluate.ScenarioSummary, stats.SuccessSummary)
    assert issubclass(benchmark.VariantSummary, stats.SuccessSummary)


def test_benchmark_does_not_import_the_report() -> None:
    """The report builds on the benchmark (its plot), never the other way round."""
    tree = ast.parse(Path(benchmark.__file__).read_text())
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "jarvis_mj.batch.report" not in modules


def test_fisher_power_is_the_rejection_rate_of_simulated_samples() -> None:
    import numpy as np

    from jarvis_mj.batch.stats import fisher_p, fisher_power

    rng = np.random.default_rng(0)
    n, p1, p2 = 20, 0.9, 0.5
    exact = fisher_power(n, p1, p2)
    hits = [
        fisher_p(int(rng.binomial(n, p1)), n, int(rng.binomial(n, p2)), n) < 0.05
        for _ in range(2000)
    ]
    assert abs(float(np.mean(hits)) - exact) < 0.035, (np.mean(hits), exact)
    assert fisher_power(n, 0.7, 0.7) < 0.05  # no effect: at most the test's size
    assert fisher_power(40, p1, p2) > exact  # more episodes, more power
