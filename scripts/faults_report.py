"""Run the fault-injection suite and print its figures for the README (never typed by hand).

    python scripts/faults_report.py --episodes 30 [--workers 1] [--seed 0] [--json PATH]

Runs ``jarvis-mj eval --scenario faults --episodes N`` (a subprocess, as a user would), reads
its JSON lines and prints a Markdown table: episodes, faults injected by kind, hand contacts,
minimum clearance, successes and crashes, overall and per fault scenario.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any


def run_suite(episodes: int, workers: int, seed: int, json_path: Path) -> list[dict[str, Any]]:
    """Run the suite through the CLI; returns its records (one dict per episode)."""
    cmd = [
        sys.executable, "-m", "jarvis_mj", "eval", "--scenario", "faults",
        "--episodes", str(episodes), "--workers", str(workers), "--seed", str(seed),
        "--json", str(json_path), "--no-progress",
    ]  # fmt: skip
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    lines = json_path.read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip()]


def _row(name: str, rs: list[dict[str, Any]]) -> str:
    faults: Counter[str] = Counter()
    for r in rs:
        faults.update(r.get("faults_injected") or {})
    clear = [r["min_clearance_m"] for r in rs if r.get("min_clearance_m") is not None]
    outcomes = Counter(r["outcome"] for r in rs)
    kinds = ", ".join(f"{k} {v}" for k, v in sorted(faults.items())) or "-"
    others = ", ".join(
        f"{k} {v}" for k, v in sorted(outcomes.items()) if k not in ("success", "crash")
    )
    return (
        f"| {name} | {len(rs)} | {sum(faults.values())} ({kinds}) | "
        f"{outcomes.get('hand_contact', 0)} | "
        f"{'-' if not clear else f'{1000 * min(clear):.0f}'} | "
        f"{outcomes.get('success', 0)} | {others or '-'} | {outcomes.get('crash', 0)} |"
    )


def format_report(records: list[dict[str, Any]]) -> str:
    """The Markdown table: one row per fault scenario, then the total."""
    head = (
        "| scenario | episodes | faults injected (by kind) | hand contacts | "
        "min clearance [mm] | successes | other outcomes | crashes |\n"
        "|---|---:|---|---:|---:|---:|---|---:|\n"
    )
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault(str(r["scenario"]).split("/")[-1], []).append(r)
    rows = [_row(name, rs) for name, rs in sorted(by.items())]
    rows.append(_row("**all**", records))
    return head + "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, help="keep the JSON lines here (default: a temp dir)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.json or Path(tmp) / "faults.jsonl"
        records = run_suite(args.episodes, args.workers, args.seed, path)
    print(
        f"`jarvis-mj eval --scenario faults --episodes {args.episodes} --seed {args.seed}` "
        f"({len(records)} episodes):\n"
    )
    print(format_report(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
