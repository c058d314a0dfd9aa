"""The regression test of grasp success rates: a seeded batch across the built-in scenarios.

Each scenario has a threshold and an episode count (:data:`CASES`); it fails when its success
rate is below the threshold, i.e. when fewer than ``ceil(threshold * n)`` of its ``n``
episodes succeed. Zero ``hand_contact`` and zero crashes anywhere. The measured table is
printed (pytest ``-s``) and written to ``regression_table.md`` (in ``$JARVIS_REGRESSION_OUT``
or the test's temp dir). The batch runs in the default (window) sensing mode.

Thresholds. Issue 5's goals are nominal >= 95%; tilted, boards, drift, noisy_skeleton,
noisy_depth, withdraw >= 90%; withhold and no_release 100% correct behaviour; issues 15-18 add
cameras, drift_approach, steep and people >= 95%, low_offer >= 90%. Measured (docs/figures.md, "Success
rates and robustness", plus this batch; "measured" below); steep's 0.975 is 156 of 160 over seeds 1000-1039,
5000-5039, 7000-7039 and 9000-9039 (window sensing, the defaults: the shallow pinch on, the
wrist branch off). A 0.95 threshold over 40 would fail a system at 0.975 by chance 8% of the
time, so steep, like boards, is guarded a little below its goal, where the current code clears
with room (:data:`GOALS` keeps the goals; docs/limits.md says which are unmet).

How many episodes (issue 14). A system whose true rate is 15 points below a threshold passes
with probability ``P(K >= ceil(threshold * n))``, ``K ~ Binomial(n, threshold - 0.15)``:

* nominal, 0.95 over 20 (true 0.80): passes with P(K >= 19) = 0.069, fails with 93%;
* drift, noisy_*, withdraw: 0.90 over 20 (true 0.75): P(K >= 18) = 0.091, fails with 91%;
* drift_approach: as nominal;
* tilted, low_offer: as drift;
* boards: 0.90 over 40 (true 0.75): P(K >= 36) = 0.016, fails with 98%;
* steep: 0.925 over 40 (true 0.775): P(K >= 37) = 0.012, fails with 99%;
* cameras, people: 0.95 over 40 (true 0.80): P(K >= 38) = 0.008, fails with 99% (over 20 a
  system at their measured 0.986 would fail by chance with 3%, at 0.98 with 6%);
* withhold, no_release, 1.0 over 15 (true 0.85): P(K = 15) = 0.087, fails with 91%.

``test_the_batch_has_the_power_it_claims`` recomputes them. A system at its measured rate is
not flagged by chance: ``test_a_system_at_its_measured_rate_passes`` bounds that probability
(<= 5%; 0.7% for a 0.98 scenario at 0.90). At 10 episodes, the earlier size, a system at 0.75
passed a 0.90 threshold 24% of the time. The 350 episodes take about 9 minutes on 2 cores;
the batch is marked ``slow`` (``pytest -m "not slow"`` skips it locally; CI runs it).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from jarvis_mj.batch.evaluate import format_table, run_batch, summarize

SHORTFALL = 0.15  # the drop below a threshold the batch must catch ...
POWER = 0.90  # ... with at least this probability
FALSE_ALARM = 0.05  # the most a system at its measured rate may fail by chance
# scenario: (threshold, episodes, success rate measured: docs/figures.md's 30 seeds (5000-5029)
# and this batch's own seeds (1000+), window sensing, the code of 2026-12-16's last session)
CASES: dict[str, tuple[float, int, float]] = {
    "nominal": (0.95, 20, 1.00),
    "tilted": (0.90, 20, 0.98),
    "boards": (0.90, 40, 0.971),
    "drift": (0.90, 20, 1.00),
    "noisy_skeleton": (0.90, 20, 1.00),
    "noisy_depth": (0.90, 20, 1.00),
    "withhold": (1.0, 15, 1.00),
    "no_release": (1.0, 15, 1.00),
    "withdraw": (0.90, 20, 1.00),
    "steep": (0.925, 40, 0.975),
    "people": (0.95, 40, 0.986),
    "cameras": (0.95, 40, 0.986),
    "low_offer": (0.90, 20, 0.986),
    "drift_approach": (0.95, 20, 1.00),
}
WITHDRAWING = {"withdraw"}  # the scenarios whose person pulls the board back
GOALS = {s: 0.90 for s in CASES} | {
    "nominal": 0.95,
    "withhold": 1.0,
    "no_release": 1.0,
    "steep": 0.95,
    "people": 0.95,
    "cameras": 0.95,
    "drift_approach": 0.95,
}


def _needed(threshold: float, n: int) -> int:
    return math.ceil(threshold * n - 1e-9)  # successes needed to pass


def fail_probability(threshold: float, n: int, true_rate: float) -> float:
    """P(a scenario fails) over ``n`` episodes when its true success rate is ``true_rate``."""
    from scipy.stats import binom

    return float(binom.cdf(_needed(threshold, n) - 1, n, true_rate))


def test_the_batch_has_the_power_it_claims() -> None:
    for name, (threshold, n, _) in CASES.items():
        assert fail_probability(threshold, n, threshold - SHORTFALL) >= POWER, name
    # The earlier 10 episodes could not tell a 0.75 system from a 0.90 one.
    assert fail_probability(0.90, 10, 0.75) < POWER


def test_a_system_at_its_measured_rate_passes() -> None:
    for name, (threshold, n, measured) in CASES.items():
        assert threshold <= GOALS[name]
        assert fail_probability(threshold, n, measured) <= FALSE_ALARM, name


@pytest.mark.slow
def test_success_rates(tmp_path: Path) -> None:
    records = []
    for n in sorted({n for _, n, _ in CASES.values()}):
        names = [s for s, (_, k, _) in CASES.items() if k == n]
        records += run_batch(
            names, n, tmp_path / f"regression_{n}.jsonl", workers=2, seed=1000, progress=False
        )
    summaries = summarize(records)
    table = format_table(summaries)
    print("\n" + table)
    (Path(os.environ.get("JARVIS_REGRESSION_OUT", tmp_path)) / "regression_table.md").write_text(
        table + "\n"
    )
    crashes = [r for r in records if r["outcome"] == "crash"]
    assert not crashes, crashes[0].get("traceback")
    contacts = [r for r in records if r["outcome"] == "hand_contact"]
    assert not contacts, [(r["scenario"], r["seed"], r["reason"]) for r in contacts]
    # The robot's own arm hiding the board is never read as the person pulling back (issue 15):
    # only a scenario whose person withdraws may back off for that reason.
    withdrawn = [
        (r["_job"], r["seed"])
        for r in records
        if r["_job"] not in WITHDRAWING and (r.get("back_offs") or {}).get("withdrawn")
    ]
    assert not withdrawn, f"'withdrawn' back-offs where nobody withdraws: {withdrawn}"
    assert {r.get("sensing") for r in records} == {"window"}  # the default mode is tested
    failing = {s.scenario: s.rate for s in summaries if s.rate < CASES[s.scenario][0]}
    assert not failing, f"below threshold: {failing}\n{table}"
