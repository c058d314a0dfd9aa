"""The regression test of grasp success rates: a seeded, sequential batch across the scenarios.

Each scenario has a threshold and a stopping rule (:data:`CASES`). Its episodes run in seed order
(1000, 1001, ...) and it stops as soon as its verdict is decided: with ``f`` failures so far it
passes once it has ``design[f]`` successes, and it fails at its ``len(design)``-th failure
(:func:`verdict`). Zero ``hand_contact`` and zero crashes anywhere, and no robot point within
30 cm of the person as fast as the least ISO/TS 15066 transient speed limit (issue 31). The
measured table is printed (``pytest -s -n 0``: xdist's workers do not pass it on) and written
to ``regression_table.md``, with the records as ``regression.jsonl`` (in
``$JARVIS_REGRESSION_OUT`` or the test's temp dir). The batch runs in the default (window)
sensing mode.

Thresholds. Issue 5's goals are nominal >= 95%; tilted, boards, drift, noisy_skeleton,
noisy_depth, withdraw >= 90%; withhold and no_release 100% correct behaviour; issues 15-18 add
cameras, drift_approach, steep and people >= 95%, low_offer >= 90%. Measured (docs/figures.md, "Success
rates and robustness", plus this batch; "measured" below); steep's 0.975 is 156 of 160 over seeds 1000-1039,
5000-5039, 7000-7039 and 9000-9039 (window sensing, the defaults: the shallow pinch on, the
wrist branch off). Steep, like boards, is guarded a little below its goal (0.925), where the
current code clears with room (:data:`GOALS` keeps the goals; docs/limits.md says which are unmet).

The stopping rules (issue 29; issue 14 sized the earlier fixed batch). Each rule is a
walk over (successes, failures); :func:`fail_probability` sums it exactly (no simulation), and
:func:`expected_episodes` counts the episodes it runs on average. Each rule was chosen (the
fewest expected episodes at the measured rate) so that:

* a system 15 points below the threshold fails with at least :data:`POWER` (91%; the fixed
  batch's worst scenario had 90.9%);
* a system at its measured rate fails by chance with at most :data:`FALSE_ALARM` (5%), no more
  than with the fixed batch's count or 1%, and at min(measured, 98%) no more than with the
  fixed count or 2%.

Against the fixed batch of :data:`FIXED_EPISODES` (350 episodes, pass at ``ceil(threshold * n)``
successes), power at 15 points below / false alarm at the measured rate / expected episodes:

* nominal, drift_approach: 0.95, (11, 29, 44): 93.1% -> 91.0% / 0 -> 0 / 20 -> 11;
* tilted: 0.90, (9, 18, 29, 41): 90.9% -> 91.0% / 0.7% -> 0.5% / 20 -> 11.3;
* boards: 0.90, (10, 17, 23, 31): 98.4% -> 91.1% / 0.6% -> 1.0% / 40 -> 12.7;
* drift, noisy_*, withdraw, low_offer: 0.90, (9, 18, 29): 90.9% -> 91.0% / (low_offer)
  0.3% -> 0.5% / 20 -> 9 (low_offer 10.4);
* steep: 0.925, (10, 22, 32, 42): 98.8% -> 91.0% / 1.7% -> 1.3% / 40 -> 14.0;
* people, cameras: 0.95, (12, 22, 35): 99.2% -> 91.0% / 1.8% -> 0.9% / 40 -> 14.1;
* withhold, no_release: 1.0, (15,): 15 in a row, as before (91.3%).

So about 164 episodes where the fixed batch ran 350, and the chance that some scenario of a
system at its measured rates fails by chance is lower (7.0% summed over the scenarios -> 5.0%).
A scenario with failures runs longer (at most 46 episodes), which a passing system rarely does;
its seeds are always 1000 onwards, so a given code runs the same episodes.
``test_the_batch_has_the_power_it_claims``, ``test_a_system_at_its_measured_rate_passes`` and
``test_the_rules_take_half_the_episodes_of_the_fixed_batch`` recompute all of it;
``test_the_walk_is_exact`` checks the sums against scipy's binomial and against every
sequence of a small rule. At 10 episodes, the size before issue 14, a system at 0.75 passed a
0.90 threshold 24% of the time. ``bench/regression.py`` times this batch against the fixed one
side by side, on the same seeds and workers (``bench/results/regression.json``, shown in
docs/figures.md); it is marked ``slow`` (``pytest -m "not slow"`` skips it locally; CI runs it), and the
suite starts it first (tests/conftest.py) so that the other tests use the cores it leaves.
"""

from __future__ import annotations

import collections
import itertools
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from jarvis_mj.batch.benchmark import lowest_transient_speed_limit_m_s
from jarvis_mj.batch.evaluate import format_table, run_batch, summarize

SHORTFALL = 0.15  # the drop below a threshold the batch must catch ...
POWER = 0.91  # ... with at least this probability
FALSE_ALARM = 0.05  # the most a system at its measured rate may fail by chance
SEED = 1000
# scenario: (threshold, success rate measured: docs/figures.md's 30 seeds (5000-5029) and this
# batch's own seeds (1000+), window sensing, the code of 2026-12-16's last session; the stopping
# rule: with f failures the scenario passes at design[f] successes, it fails at len(design))
CASES: dict[str, tuple[float, float, tuple[int, ...]]] = {
    "nominal": (0.95, 1.00, (11, 29, 44)),
    "tilted": (0.90, 0.98, (9, 18, 29, 41)),
    "boards": (0.90, 0.971, (10, 17, 23, 31)),
    "drift": (0.90, 1.00, (9, 18, 29)),
    "noisy_skeleton": (0.90, 1.00, (9, 18, 29)),
    "noisy_depth": (0.90, 1.00, (9, 18, 29)),
    "withhold": (1.0, 1.00, (15,)),
    "no_release": (1.0, 1.00, (15,)),
    "withdraw": (0.90, 1.00, (9, 18, 29)),
    "steep": (0.925, 0.975, (10, 22, 32, 42)),
    "people": (0.95, 0.986, (12, 22, 35)),
    "cameras": (0.95, 0.986, (12, 22, 35)),
    "low_offer": (0.90, 0.986, (9, 18, 29)),
    "drift_approach": (0.95, 1.00, (11, 29, 44)),
}
# The fixed batch this one replaced (issue 14): n episodes, passing at ceil(threshold * n).
FIXED_EPISODES = {s: 20 for s in CASES} | {
    "boards": 40,
    "steep": 40,
    "people": 40,
    "cameras": 40,
    "withhold": 15,
    "no_release": 15,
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


def verdict(design: tuple[int, ...], successes: Sequence[bool]) -> tuple[bool | None, int]:
    """A scenario's verdict from its episodes in seed order: ``(passed, episodes it took)`` once
    decided (episodes after that are not counted), else ``(None, successes still needed to
    pass)``. With ``f`` failures it passes at ``design[f]`` successes; it fails at its
    ``len(design)``-th failure."""
    s = f = 0
    for i, ok in enumerate(successes, 1):
        s, f = (s + 1, f) if ok else (s, f + 1)
        if f == len(design):
            return False, i
        if s >= design[f]:
            return True, i
    return None, design[f] - s


def _walk(design: tuple[int, ...], rate: float) -> tuple[float, float]:
    """(P(pass), expected episodes) of a rule for a system whose episodes succeed with ``rate``:
    the probability of reaching each undecided (successes, failures) state, summed exactly."""
    assert all(a <= b for a, b in itertools.pairwise(design)), design
    reach = [[0.0] * m for m in design]  # reach[f][s]: P(s successes and f failures, undecided)
    passed = episodes = 0.0
    for f, m in enumerate(design):
        for s in range(m):
            p = 1.0 if (s, f) == (0, 0) else 0.0
            if s:
                p += reach[f][s - 1] * rate  # a success
            if f and s < design[f - 1]:
                p += reach[f - 1][s] * (1 - rate)  # a failure
            reach[f][s] = p
            episodes += p  # each undecided state runs one more episode
        passed += reach[f][m - 1] * rate
    return passed, episodes


def fail_probability(design: tuple[int, ...], rate: float) -> float:
    """P(a scenario fails) under ``design`` when its true success rate is ``rate``."""
    return 1.0 - _walk(design, rate)[0]


def expected_episodes(design: tuple[int, ...], rate: float) -> float:
    """How many episodes ``design`` runs on average at a true success rate ``rate``."""
    return _walk(design, rate)[1]


def fixed(threshold: float, n: int) -> tuple[int, ...]:
    """The fixed batch's rule as a stopping rule: pass at ``ceil(threshold * n)`` of ``n``
    successes, i.e. fail at the ``n - needed + 1``-th failure (stopped once decided)."""
    needed = math.ceil(threshold * n - 1e-9)
    return (needed,) * (n - needed + 1)


def test_the_walk_is_exact() -> None:
    from scipy.stats import binom

    # A fixed count, stopped once decided, is the binomial tail.
    for n, threshold, rate in [(20, 0.95, 0.8), (40, 0.90, 0.75), (15, 1.0, 0.85), (10, 0.9, 0.75)]:
        needed = math.ceil(threshold * n - 1e-9)
        assert fail_probability(fixed(threshold, n), rate) == pytest.approx(
            binom.cdf(needed - 1, n, rate), abs=1e-12
        )
    # Every sequence of a small rule, run through verdict(): the same probabilities and mean.
    design, rate = (3, 5, 6), 0.7
    longest = design[-1] + len(design) - 1
    passed = mean = 0.0
    for seq in itertools.product((True, False), repeat=longest):
        ok, took = verdict(design, seq)
        assert ok is not None  # the longest walk always decides
        p = math.prod(rate if x else 1 - rate for x in seq)
        passed += p * ok
        mean += p * took
    assert passed == pytest.approx(_walk(design, rate)[0], abs=1e-12)
    assert mean == pytest.approx(expected_episodes(design, rate), abs=1e-12)
    # Undecided: the successes still needed to pass.
    assert verdict((9, 18), [True] * 5) == (None, 4)
    assert verdict((9, 18), [True] * 5 + [False]) == (None, 13)
    assert verdict((9, 18), [True] * 9 + [False]) == (True, 9)
    assert verdict((9, 18), [False, True, False, True]) == (False, 3)


def test_the_batch_has_the_power_it_claims() -> None:
    for name, (threshold, _, design) in CASES.items():
        assert fail_probability(design, threshold - SHORTFALL) >= POWER, name
    # The earlier 10 episodes could not tell a 0.75 system from a 0.90 one.
    assert fail_probability(fixed(0.90, 10), 0.75) < POWER


def test_a_system_at_its_measured_rate_passes() -> None:
    for name, (threshold, measured, design) in CASES.items():
        assert threshold <= GOALS[name]
        assert fail_probability(design, measured) <= FALSE_ALARM, name


def test_the_rules_take_half_the_episodes_of_the_fixed_batch() -> None:
    """At the measured rates the rules run at most half the fixed batch's episodes, with no
    more false alarms (each scenario, and the batch summed), at the measured rate and at
    min(measured, 0.98), and at least the fixed batch's worst power."""
    new_n = old_n = new_alarms = old_alarms = 0.0
    worst_old_power = 1.0
    for name, (threshold, measured, design) in CASES.items():
        old = fixed(threshold, FIXED_EPISODES[name])
        for rate, floor in ((measured, 0.01), (min(measured, 0.98), 0.02)):
            assert fail_probability(design, rate) <= max(fail_probability(old, rate), floor), name
        new_alarms += fail_probability(design, measured)
        old_alarms += fail_probability(old, measured)
        new_n += expected_episodes(design, measured)
        old_n += FIXED_EPISODES[name]
        worst_old_power = min(worst_old_power, fail_probability(old, threshold - SHORTFALL))
    assert old_n == 350
    assert new_n <= old_n / 2, new_n
    assert new_alarms <= old_alarms, (new_alarms, old_alarms)
    assert POWER >= worst_old_power


def test_the_rounds_run_each_scenario_until_its_verdict(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """:func:`run_sequential` against a stand-in for ``run_batch`` (same resume contract):
    every seed from 1000 on runs once, a scenario stops at its verdict, and failures extend it."""
    failing_seeds = {"boards": {1003}, "steep": {1000, 1004}, "tilted": {1001, 1002, 1005, 1006}}
    ran: list[tuple[str, int]] = []
    calls: list[list[str]] = []

    def fake_run_batch(names, n, path, *, seed, resume, **_):  # type: ignore[no-untyped-def]
        assert resume and seed == SEED and path == tmp_path / "r.jsonl"
        assert set(n) == set(names)  # one batch a round, each scenario its own count
        calls.append(names)
        out = []
        for name in names:
            for s in range(seed, seed + n[name]):
                if (name, s) not in ran:
                    ran.append((name, s))
                ok = s not in failing_seeds.get(name, set())
                out.append({"_job": name, "seed": s, "success": ok})
        return out

    monkeypatch.setattr(sys.modules[__name__], "run_batch", fake_run_batch)
    verdicts, records = run_sequential(tmp_path / "r.jsonl")
    assert len(ran) == len(set(ran)) == len(records)
    assert verdicts == {s: s != "tilted" for s in CASES}
    counts = collections.Counter(job for job, _ in ran)
    for name, (_, _, design) in CASES.items():
        if name not in failing_seeds:
            assert counts[name] == design[0], name  # all succeed: the first pass boundary
    assert counts["boards"] == 17 + 1  # one failure: 17 successes
    assert counts["steep"] == 32 + 2  # two failures in the first round: 32 successes
    assert counts["tilted"] == 9  # its 4th failure, 7th seed, in the first round's 9
    assert calls == [list(CASES), ["boards", "steep"]]  # one batch a round


def _workers() -> int:
    """Every core this process may use (2 on the CI machine); xdist's other workers share them."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_sequential(path: Path) -> tuple[dict[str, bool], list[dict[str, Any]]]:
    """Run each scenario's seeds in rounds until its verdict is decided: each round runs, for
    every undecided scenario, the episodes it still needs to pass, in one ``run_batch`` (one
    set of worker processes: a worker's first episode costs several seconds more than the
    rest); the file is resumed between rounds, so no episode runs twice. Returns the verdicts
    and every record run, in :data:`CASES` order by seed."""
    path.unlink(missing_ok=True)  # a file left by an earlier run is not resumed
    records: dict[tuple[str, int], dict[str, Any]] = {}
    verdicts: dict[str, bool] = {}
    want = {name: design[0] for name, (_, _, design) in CASES.items()}  # episodes to have run
    while want:
        for r in run_batch(
            list(want), want, path, workers=_workers(), seed=SEED, resume=True, progress=False
        ):
            records.setdefault((r["_job"], r["seed"]), r)  # a crash stays reported
        want = {}
        for name, (_, _, design) in CASES.items():
            if name in verdicts:
                continue
            run = sorted((seed, r["success"]) for (job, seed), r in records.items() if job == name)
            assert [seed for seed, _ in run] == list(range(SEED, SEED + len(run))), name
            ok, more = verdict(design, [bool(x) for _, x in run])
            if ok is None:
                want[name] = len(run) + more
            else:
                verdicts[name] = ok
    order = list(CASES)
    return verdicts, sorted(records.values(), key=lambda r: (order.index(r["_job"]), r["seed"]))


@pytest.mark.slow
@pytest.mark.xdist_group("batch")  # with test_signals' timed tests, which run after it
def test_success_rates(tmp_path: Path) -> None:
    out = Path(os.environ.get("JARVIS_REGRESSION_OUT", tmp_path))
    verdicts, records = run_sequential(out / "regression.jsonl")
    summaries = summarize(records)
    table = format_table(summaries)
    print("\n" + table)
    (out / "regression_table.md").write_text(table + "\n")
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
    # Slow near the person (issue 31): in every episode the fastest robot point within 30 cm
    # of the person stays below the least ISO/TS 15066 transient speed limit against this robot.
    limit = lowest_transient_speed_limit_m_s()
    fast = [
        (r["_job"], r["seed"], r["peak_speed_within_30cm_m_s"])
        for r in records
        if (r.get("peak_speed_within_30cm_m_s") or 0.0) >= limit
    ]
    assert not fast, f"faster than {limit:.2f} m/s within 30 cm of the person: {fast}"
    assert {r.get("sensing") for r in records} == {"window"}  # the default mode is tested
    assert set(verdicts) == set(CASES)
    failing = {s.scenario: f"{s.successes}/{s.n}" for s in summaries if not verdicts[s.scenario]}
    assert not failing, f"failed its stopping rule: {failing}\n{table}"
