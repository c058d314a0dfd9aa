"""The regression test's cost against the fixed batch it replaced, side by side in one run.

The regression test (``tests/jarvis_mj/test_regression.py``) stops each scenario as soon as its
stopping rule decides it; the fixed batch of issue 14 ran a set count per scenario
(``FIXED_EPISODES``, 350 episodes, passing at ``ceil(threshold * n)`` successes). This runs
both on the same seeds (1000 onwards) with the same workers, one after the other in one
process, and reports each one's wall time, CPU time (this process and its worker processes),
episodes and verdicts, with the power each rule has by construction
(computed exactly by the test module's :func:`fail_probability`). Goal (issue 29): the
regression test keeps or raises its power in half the fixed batch's time.

Writes ``bench/results/regression.json``: ``sequential_*`` and ``fixed_*`` (``wall_s``,
``cpu_s``, ``episodes``, ``passed``, ``power_min``: the least, over the scenarios, chance to
fail a system 15 points below its threshold), ``time_ratio`` and ``cpu_ratio`` (sequential
over fixed), ``workers`` (the cores this process may use, as the test takes), ``machine``
and ``date``.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
# This folder holds planner.py and perception.py: keep them from shadowing the packages.
sys.path[0] = str(ROOT)
sys.path.insert(1, str(ROOT / "tests" / "jarvis_mj"))
sys.path.insert(2, str(ROOT / "bench"))  # after the root, so the packages are not shadowed

import test_regression as reg  # noqa: E402
from loop import _machine  # noqa: E402

from jarvis_mj.batch.evaluate import run_batch  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "regression.json"


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (the pool's workers
    are joined when each batch ends)."""
    own, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _timed(run: Any) -> tuple[Any, float, float]:
    t0, c0 = time.perf_counter(), _cpu_s()
    out = run()
    return out, time.perf_counter() - t0, _cpu_s() - c0


def fixed_verdicts(records: list[dict[str, Any]]) -> dict[str, bool]:
    """The fixed batch's verdicts: its rule (``test_regression.fixed``: pass at
    ``ceil(threshold * n)`` of ``FIXED_EPISODES[name]``) walked over each scenario's episodes in
    seed order (``test_regression.verdict``)."""
    out = {}
    for name, (threshold, _, _) in reg.CASES.items():
        run = sorted((r["seed"], bool(r["success"])) for r in records if r["_job"] == name)
        passed, _ = reg.verdict(reg.fixed(threshold, reg.FIXED_EPISODES[name]), [x for _, x in run])
        out[name] = bool(passed)
    return out


def main() -> None:
    workers = reg._workers()  # what run_sequential uses
    with tempfile.TemporaryDirectory() as tmp:
        (seq_verdicts, seq_records), seq_wall, seq_cpu = _timed(
            lambda: reg.run_sequential(Path(tmp) / "sequential.jsonl")
        )
        print(f"sequential: {len(seq_records)} episodes in {seq_wall:.0f} s ({seq_cpu:.0f} CPU-s)")
        fixed_records, fixed_wall, fixed_cpu = _timed(
            lambda: run_batch(
                list(reg.CASES),
                reg.FIXED_EPISODES,
                Path(tmp) / "fixed.jsonl",
                workers=workers,
                seed=reg.SEED,
                progress=False,
            )
        )
        print(f"fixed: {len(fixed_records)} episodes in {fixed_wall:.0f} s ({fixed_cpu:.0f} CPU-s)")
    power = {
        "sequential": min(
            reg.fail_probability(design, threshold - reg.SHORTFALL)
            for threshold, _, design in reg.CASES.values()
        ),
        "fixed": min(
            reg.fail_probability(
                reg.fixed(threshold, reg.FIXED_EPISODES[name]), threshold - reg.SHORTFALL
            )
            for name, (threshold, _, _) in reg.CASES.items()
        ),
    }
    figures: dict[str, object] = {
        "sequential_wall_s": seq_wall,
        "sequential_cpu_s": seq_cpu,
        "sequential_episodes": len(seq_records),
        "sequential_passed": all(seq_verdicts.values()),
        "sequential_power_min": power["sequential"],
        "fixed_wall_s": fixed_wall,
        "fixed_cpu_s": fixed_cpu,
        "fixed_episodes": len(fixed_records),
        "fixed_passed": all(fixed_verdicts(fixed_records).values()),
        "fixed_power_min": power["fixed"],
        "time_ratio": seq_wall / fixed_wall,
        "cpu_ratio": seq_cpu / fixed_cpu,
        "workers": workers,
        "machine": _machine(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    for key, value in figures.items():
        print(f"{key}: {value}")
    RESULTS.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
