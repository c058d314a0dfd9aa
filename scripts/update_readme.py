"""Regenerate the README's measured figures from real runs (never typed by hand).

    python scripts/update_readme.py [--episodes N] [--full-episodes K] [--fault-episodes M]
                                    [--skip-eval]

Runs ``jarvis-mj eval`` over the built-in scenarios in both sensing modes (JSON lines in
out/readme_eval.jsonl for ``--sensing window``, out/readme_eval_full.jsonl for ``--sensing
full``; the first K of the same seeds, default all N) and the fault suite (out/readme_faults.jsonl), then writes the success
table, the window-vs-full comparison (Fisher's exact test per scenario, ``jarvis_mj.batch.report``),
the fault table and the numbers in bench/results/*.json between the README's
``<!-- figures:begin -->`` and ``<!-- figures:end -->`` markers.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import NoReturn

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = [
    "nominal", "tilted", "boards", "drift", "noisy_skeleton", "noisy_depth",
    "withhold", "withdraw", "no_release", "steep", "people", "cameras", "low_offer",
    "drift_approach",
]  # fmt: skip


def _fail(why: str, path: Path) -> NoReturn:
    """Stop without touching the README (its figures must come from a complete run)."""
    sys.exit(f"update_readme: {why} ({path}); README.md left unchanged")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--full-episodes", type=int, help="seeds of the full-render comparison")
    ap.add_argument("--fault-episodes", type=int, default=24)
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument(
        "--keep-window",
        action="store_true",
        help="reuse a complete out/readme_eval.jsonl of this --episodes (same code) instead of "
        "running the window eval again",
    )
    args = ap.parse_args()
    n_full = args.episodes if args.full_episodes is None else args.full_episodes
    jsonl = ROOT / "out" / "readme_eval.jsonl"
    full_jsonl = ROOT / "out" / "readme_eval_full.jsonl"
    faults_jsonl = ROOT / "out" / "readme_faults.jsonl"
    if not args.skip_eval:
        # Never build the README from an earlier run's lines: start from empty files.
        for path in (
            (full_jsonl, faults_jsonl) if args.keep_window else (jsonl, full_jsonl, faults_jsonl)
        ):
            path.unlink(missing_ok=True)
        runs = [("window", jsonl, args.episodes), ("full", full_jsonl, n_full)]
        if args.keep_window:
            runs = runs[1:]
        for sensing, path, n in runs:
            if n == 0:
                continue
            cmd = [sys.executable, "-m", "jarvis_mj", "eval", "--episodes", str(n)]
            for s in SCENARIOS:
                cmd += ["--scenario", s]
            cmd += ["--json", str(path), "--workers", "2", "--seed", "5000", "--no-progress"]
            cmd += ["--sensing", sensing]
            # No --min-success here, so a low success rate still exits 0 (it is a measured
            # figure, and goes into the table); any non-zero exit means the eval itself failed.
            proc = subprocess.run(cmd, check=False, cwd=ROOT)
            if proc.returncode != 0:
                _fail(f"`jarvis-mj eval --sensing {sensing}` exited {proc.returncode}", path)
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    import faults_report

    if not args.skip_eval:
        try:
            faults_report.run_suite(args.fault_episodes, 2, 0, faults_jsonl)
        except subprocess.CalledProcessError as exc:
            _fail(f"the fault suite's `jarvis-mj eval` exited {exc.returncode}", faults_jsonl)
    from jarvis_mj.batch.evaluate import format_table, read_records, summarize

    records = read_records(jsonl)
    full = read_records(full_jsonl)
    faults = read_records(faults_jsonl)
    if not args.skip_eval:
        for got, path, n in ((records, jsonl, args.episodes), (full, full_jsonl, n_full)):
            expected = n * len(SCENARIOS)
            if n == 0:
                continue
            if len(got) != expected:
                _fail(f"{len(got)} episode records, expected {expected}", path)
        if len(faults) != args.fault_episodes:
            _fail(
                f"{len(faults)} fault-suite records, expected {args.fault_episodes}", faults_jsonl
            )
    elif not records or (n_full and not full) or not faults:
        files = ((jsonl, records), (full_jsonl, full), (faults_jsonl, faults))
        _fail("--skip-eval: no earlier records to use", next(p for p, r in files if not r))
    from jarvis_mj.batch import report

    n_per = len(records) // len(SCENARIOS)
    full_seeds = {(r["_job"], r["seed"]) for r in full}
    same_seeds = [r for r in records if (r["_job"], r["seed"]) in full_seeds]
    parts = [
        f"Success rates from `jarvis-mj eval --sensing window` ({n_per} seeded episodes per "
        f"scenario, seeds from 5000; {len(records)} episodes in `out/readme_eval.jsonl`):",
        "",
        format_table(summarize(records)),
        "",
        *(
            [
                "Window sensing against the full render, same scenarios and seeds (`--sensing "
                f"full`, {len(full)} episodes in `out/readme_eval_full.jsonl`, "
                f"{len(full) // len(SCENARIOS)} per scenario; old = full, new = window on the "
                "same seeds; Fisher's exact test per scenario):",
                "",
                report.format_comparison(report.compare(full, same_seeds)),
                "",
            ]
            if full
            else [
                "(This run did not re-measure window sensing against the full render: "
                "`--full-episodes 0`.)",
                "",
            ]
        ),
        f"Robustness: `jarvis-mj eval --scenario faults --episodes {args.fault_episodes} "
        "--seed 0` (goals: hand contacts 0, crashes 0):",
        "",
        faults_report.format_report(faults),
        "",
    ]
    for name in ("perception", "planner", "loop"):
        path = ROOT / "bench" / "results" / f"{name}.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        rows = [
            f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
            for k, v in data.items()
            if not isinstance(v, dict)
        ]
        machine = data.get("machine", {})
        where = (
            f"{machine.get('cores')} cores, {machine.get('cpu')}"
            if isinstance(machine, dict)
            else str(machine)
        )
        parts += [
            f"`bench/{name}.py` ({where}, {data.get('date')}):",
            "",
            "| figure | value |",
            "|---|---|",
            *rows,
            "",
        ]
    readme = ROOT / "README.md"
    text = readme.read_text()
    begin, end = "<!-- figures:begin -->", "<!-- figures:end -->"
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    readme.write_text(head + begin + "\n" + "\n".join(parts) + "\n" + end + tail)
    print(f"updated {readme}")


if __name__ == "__main__":
    main()
