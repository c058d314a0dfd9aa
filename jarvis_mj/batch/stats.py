"""Statistics of episode records, shared by the batch summaries, the benchmark and the report.

* :func:`wilson_interval`: the 95% Wilson score interval of a success rate;
* :func:`fisher_p`: Fisher's exact test (two-sided) of one success count against another;
* :func:`fisher_power`: the exact power of that test for two true rates and a sample size
  (how a split is sized: ``scripts/split_power.py``);
* :func:`finite_values`, :func:`summed_counts`: a record field's finite numbers, and the sum
  of a per-record count table (``back_offs``) over the records;
* :class:`SuccessSummary`: the fields every summary of a group of records has (success rate,
  outcomes, time to handover, clearance, back-offs), which
  :class:`jarvis_mj.batch.evaluate.ScenarioSummary` (per scenario) and
  :class:`jarvis_mj.batch.benchmark.VariantSummary` (per variant) extend.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "SuccessSummary",
    "finite_values",
    "fisher_p",
    "fisher_power",
    "peak_value",
    "summed_counts",
    "wilson_interval",
]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def fisher_p(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided Fisher exact test of k1/n1 against k2/n2 successes."""
    from scipy.stats import fisher_exact

    return float(fisher_exact([[k1, n1 - k1], [k2, n2 - k2]]).pvalue)


def fisher_power(n: int, p_ours: float, p_other: float, alpha: float = 0.05) -> float:
    """The probability that Fisher's two-sided exact test of two samples of ``n`` episodes each
    finds p < ``alpha`` when their true success rates are ``p_ours`` and ``p_other``: the sum,
    over every pair of success counts, of the pair's binomial probability where the test
    rejects (exact, no simulation; pairs less likely than 1e-12 are left out)."""
    if n < 1 or not (0.0 <= p_ours <= 1.0 and 0.0 <= p_other <= 1.0):
        raise ValueError(f"need n >= 1 and rates in [0, 1]; got {n}, {p_ours}, {p_other}")
    from scipy.stats import binom, fisher_exact

    pa = binom.pmf(range(n + 1), n, p_ours)
    pb = binom.pmf(range(n + 1), n, p_other)
    power = 0.0
    for i in range(n + 1):
        if pa[i] < 1e-12:
            continue
        for j in range(n + 1):
            if pb[j] < 1e-12:
                continue
            if fisher_exact([[i, n - i], [j, n - j]]).pvalue < alpha:
                power += float(pa[i] * pb[j])
    return power


def finite_values(records: Iterable[Mapping[str, Any]], key: str) -> list[float]:
    """The finite numbers under ``key`` in the records, in order (missing, None, NaN and
    non-numbers skipped)."""
    vals = [r.get(key) for r in records]
    return [float(v) for v in vals if isinstance(v, int | float) and math.isfinite(v)]


def peak_value(records: Iterable[Mapping[str, Any]], key: str) -> float | None:
    """The largest finite number under ``key`` in the records (None when none has one)."""
    vals = finite_values(records, key)
    return max(vals) if vals else None


def summed_counts(records: Iterable[Mapping[str, Any]], key: str) -> dict[str, int]:
    """The per-record count tables under ``key`` (``{"hand_moving": 2, ...}``) summed over the
    records, by name in sorted order."""
    total: dict[str, int] = {}
    for r in records:
        for why, c in (r.get(key) or {}).items():
            total[why] = total.get(why, 0) + int(c)
    return dict(sorted(total.items()))


@dataclass(frozen=True, kw_only=True)
class SuccessSummary:
    """What every summary of a group of episode records gives.

    Attributes:
        n: episodes.
        successes: successful episodes among them.
        rate: ``successes / n`` (0 when there are none).
        ci95: its 95% Wilson interval (:func:`wilson_interval`).
        outcomes: episodes by outcome.
        mean_time_to_handover_s: mean time from reach start to release [s] (None: none).
        worst_clearance_m: the smallest robot-human clearance of any episode [m] (None: none).
        back_offs: times the controller entered BACK_OFF, by reason, over the episodes.
    """

    n: int
    successes: int
    rate: float
    ci95: tuple[float, float]
    outcomes: dict[str, int]
    mean_time_to_handover_s: float | None
    worst_clearance_m: float | None
    back_offs: dict[str, int] = field(default_factory=dict)
