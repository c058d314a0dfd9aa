"""The regression test of grasp success rates: a seeded batch across the built-in scenarios.

Thresholds (issue 5): nominal >= 95%; tilted, boards, drift, noisy_skeleton, noisy_depth >= 90%;
withhold and no_release 100% correct behaviour; zero hand_contact anywhere. The measured table
is printed (run pytest with -s to see it, or read the JSON lines in the temp dir).
"""

from __future__ import annotations

import os
from pathlib import Path

from jarvis_mj.evaluate import format_table, run_batch, summarize

EPISODES = int(os.environ.get("JARVIS_REGRESSION_EPISODES", "10"))
THRESHOLDS = {
    "nominal": 0.95,
    "tilted": 0.90,
    "boards": 0.90,
    "drift": 0.90,
    "noisy_skeleton": 0.90,
    "noisy_depth": 0.90,
    "withhold": 1.0,
    "no_release": 1.0,
    "withdraw": 0.90,
}


def test_success_rates(tmp_path: Path) -> None:
    records = run_batch(
        list(THRESHOLDS), EPISODES, tmp_path / "regression.jsonl", workers=2, seed=1000,
        progress=False,
    )  # fmt: skip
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
    failing = {s.scenario: s.rate for s in summaries if s.rate < THRESHOLDS[s.scenario]}
    assert not failing, f"below threshold: {failing}\n{table}"
