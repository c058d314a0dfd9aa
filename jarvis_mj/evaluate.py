"""Batch evaluation: seeded episodes in worker processes, JSON lines written as they finish.

An interrupted run keeps every episode it finished; ``resume=True`` skips the (scenario, seed)
pairs already in the file. The summary per scenario gives the success rate with a 95% Wilson
interval, failure-mode counts, time to handover, worst clearance and latency percentiles.
"""

from __future__ import annotations

import functools
import json
import math
import os
import traceback
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jarvis_mj.errors import ConfigError
from jarvis_mj.executors import check_executor, execute
from jarvis_mj.scenario import load_scenario
from jarvis_mj.scoring import OUTCOMES
from jarvis_mj.sensors import DEFAULT_SENSING, SENSING_MODES

__all__ = [
    "ScenarioSummary",
    "format_table",
    "read_records",
    "record_sensing",
    "run_batch",
    "summarize",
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


def _run_one(
    job: tuple[str, int], record_failures: str | None = None, sensing: str = DEFAULT_SENSING
) -> dict[str, Any]:
    scenario, seed = job
    from jarvis_mj.episode import run_episode

    try:
        record = run_episode(scenario, seed, sensing=sensing).to_dict()
        if record_failures and not record["success"]:
            # Same scenario + seed + sensing => the same episode: replay it, recorder on.
            from jarvis_mj.viz import Recorder

            safe = Path(scenario).stem.replace("/", "_")
            path = Path(record_failures) / f"{safe}_seed{seed}.rrd"
            run_episode(scenario, seed, Recorder(rrd_path=path), sensing=sensing)
            record["rrd"] = str(path)
        return record
    except Exception as exc:  # a crash is a result to report, never a lost episode
        return {
            "scenario": scenario,
            "seed": seed,
            "sensing": sensing,
            "outcome": "crash",
            "success": False,
            "reason": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=5),
        }


def record_sensing(record: dict[str, Any]) -> str:
    """The sensing mode a record was measured with (records from before the field: full)."""
    return str(record.get("sensing", "full"))


def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of a JSON-lines file (a torn last line from a killed run is skipped)."""
    records: list[dict[str, Any]] = []
    if not path.exists():
        return records
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def _jobs(scenarios: Iterable[str], episodes: int, seed: int) -> list[tuple[str, int]]:
    return [(s, seed + i) for s in scenarios for i in range(episodes)]


def run_batch(
    scenarios: list[str],
    episodes: int,
    json_path: Path,
    workers: int | None = None,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    on_record: Any = None,
    record_failures: Path | None = None,
    executor: str = "process",
    address: str | None = None,
    sensing: str = DEFAULT_SENSING,
) -> list[dict[str, Any]]:
    """Run ``episodes`` seeds (``seed``, ``seed + 1``, ...) of each scenario.

    Each finished episode is appended to ``json_path`` at once, whichever executor
    (``jarvis_mj.executors``: "process" pool or "ray") ran it. Returns all records of this
    batch (including those found in the file when resuming: only those of the same
    ``sensing``, so a resumed batch is the batch that was asked for).
    """
    if sensing not in SENSING_MODES:
        raise ConfigError(f"--sensing must be one of {list(SENSING_MODES)}; got {sensing!r}")
    if episodes < 1:
        raise ConfigError(f"--episodes must be at least 1; got {episodes}")
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1; got {workers}")
    check_executor(executor, address)
    for s in scenarios:
        load_scenario(s)  # fail fast, naming the bad file or field
    keys = {(s, sd) for s, sd in _jobs(scenarios, episodes, seed)}
    json_path.parent.mkdir(parents=True, exist_ok=True)
    done: list[dict[str, Any]] = []
    if resume:
        done = [r for r in read_records(json_path) if (r.get("_job"), r.get("seed")) in keys]
        done = [r for r in done if r.get("outcome") != "crash" and record_sensing(r) == sensing]
    elif json_path.exists():
        json_path.unlink()
    finished = {(r["_job"], r["seed"]) for r in done}
    todo = [j for j in _jobs(scenarios, episodes, seed) if j not in finished]
    results = list(done)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="episodes", unit="ep", leave=False)
    with json_path.open("a") as out:
        run = functools.partial(
            _run_one,
            record_failures=None if record_failures is None else str(record_failures),
            sensing=sensing,
        )
        for job, result in execute(todo, run, workers, executor, address):
            record = {**result, "_job": job[0]}
            out.write(json.dumps(record, sort_keys=True) + "\n")
            out.flush()
            results.append(record)
            if on_record is not None:
                on_record(record)
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{record['_job']}#{record['seed']}: {record['outcome']}")
    if bar is not None:
        bar.close()
    return results


@dataclass(frozen=True)
class ScenarioSummary:
    scenario: str
    n: int
    successes: int
    rate: float
    ci95: tuple[float, float]
    outcomes: dict[str, int]
    mean_time_to_handover_s: float | None
    worst_clearance_m: float | None
    perception_p50_ms: float | None
    perception_p99_ms: float | None
    ik_p50_ms: float | None
    ik_p99_ms: float | None


def _mean(xs: list[float]) -> float | None:
    return sum(xs) / len(xs) if xs else None


def summarize(records: list[dict[str, Any]]) -> list[ScenarioSummary]:
    """One summary per scenario (by the name it was run as), in first-seen order."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(r.get("_job", r["scenario"]), []).append(r)
    out = []
    for name, rs in by.items():
        k = sum(1 for r in rs if r.get("success"))
        counts = {o: 0 for o in (*OUTCOMES, "crash")}
        for r in rs:
            counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
        tth = [r["time_to_handover_s"] for r in rs if r.get("time_to_handover_s") is not None]
        clear = [r["min_clearance_m"] for r in rs if r.get("min_clearance_m") is not None]

        def pct(key: str, which: str, rs: list[dict[str, Any]] = rs) -> float | None:
            vals = [r[key][which] for r in rs if r.get(key) and r[key].get(which) is not None]
            if not vals:
                return None
            return max(vals) if which == "p99" else sorted(vals)[len(vals) // 2]

        out.append(
            ScenarioSummary(
                scenario=name,
                n=len(rs),
                successes=k,
                rate=k / len(rs),
                ci95=wilson_interval(k, len(rs)),
                outcomes={o: c for o, c in counts.items() if c},
                mean_time_to_handover_s=_mean(tth),
                worst_clearance_m=min(clear) if clear else None,
                perception_p50_ms=pct("perception_ms", "p50"),
                perception_p99_ms=pct("perception_ms", "p99"),
                ik_p50_ms=pct("ik_ms", "p50"),
                ik_p99_ms=pct("ik_ms", "p99"),
            )
        )
    return out


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_table(summaries: list[ScenarioSummary]) -> str:
    """A Markdown table of the summaries."""
    head = (
        "| scenario | n | success | 95% CI | failures | time to handover [s] | "
        "worst clearance [mm] | perception p50/p99 [ms] | IK p50/p99 [ms] |\n"
        "|---|---:|---:|---|---|---:|---:|---:|---:|\n"
    )
    rows = []
    for s in summaries:
        fails = ", ".join(f"{o} {c}" for o, c in s.outcomes.items() if o != "success") or "-"
        clear = None if s.worst_clearance_m is None else 1000 * s.worst_clearance_m
        rows.append(
            f"| {s.scenario} | {s.n} | {100 * s.rate:.0f}% | "
            f"{100 * s.ci95[0]:.0f}-{100 * s.ci95[1]:.0f}% | {fails} | "
            f"{_f(s.mean_time_to_handover_s, '.2f')} | {_f(clear, '.0f')} | "
            f"{_f(s.perception_p50_ms, '.2f')}/{_f(s.perception_p99_ms, '.2f')} | "
            f"{_f(s.ik_p50_ms, '.2f')}/{_f(s.ik_p99_ms, '.2f')} |"
        )
    return head + "\n".join(rows)
