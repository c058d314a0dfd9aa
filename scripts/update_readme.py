"""Regenerate the measured figures from real runs (never typed by hand).

    python scripts/update_readme.py [--episodes N] [--full-episodes K] [--fault-episodes M]
                                    [--seed S] [--skip-eval] [--keep-window] [--bench-only]

Runs ``jarvis-mj eval`` over the built-in scenarios in both sensing modes (JSON lines in
out/readme_eval.jsonl for ``--sensing window``, out/readme_eval_full.jsonl for ``--sensing
full``; seeds S, S + 1, ... (default 5000), the full render on the first K of them, default all
N) and the fault suite (out/readme_faults.jsonl), then writes, each between its markers:

* docs/figures.md, ``<!-- figures:begin -->`` / ``<!-- figures:end -->``: the success table,
  the window-vs-full comparison (Fisher's exact test per scenario, ``jarvis_mj.batch.report``)
  and the fault table;
* docs/figures.md, ``<!-- bench:begin -->`` / ``<!-- bench:end -->``: bench/results/*.json as
  tables (``scripts/bench_tables.py``);
* README.md, ``<!-- success:begin -->`` / ``<!-- success:end -->``: the success table alone.

``--skip-eval`` rebuilds all three from the JSON lines an earlier run left in out/;
``--bench-only`` rewrites only the bench tables (no records needed).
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


README = ROOT / "README.md"
FIGURES = ROOT / "docs" / "figures.md"
BENCH_NAMES = ("perception", "planner", "loop", "self_filter", "ros", "cameras", "regression")


def _fail(why: str, path: Path) -> NoReturn:
    """Stop without touching a page (its figures must come from a complete run)."""
    sys.exit(f"update_readme: {why} ({path}); README.md and docs/figures.md left unchanged")


def _between(text: str, tag: str, body: list[str], path: Path) -> str:
    """``text`` with the lines between ``<!-- tag:begin -->`` and ``<!-- tag:end -->`` replaced."""
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    if begin not in text or end not in text:
        _fail(f"no {begin} ... {end} markers", path)
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + "\n".join(body) + "\n" + end + tail


def bench_lines() -> list[str]:
    """Every bench/results/NAME.json there is, as tables."""
    from bench_tables import bench_section

    lines: list[str] = []
    for name in BENCH_NAMES:
        path = ROOT / "bench" / "results" / f"{name}.json"
        if path.exists():
            lines += bench_section(name, json.loads(path.read_text()))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--full-episodes", type=int, help="seeds of the full-render comparison")
    ap.add_argument("--fault-episodes", type=int, default=24)
    ap.add_argument("--seed", type=int, default=5000, help="the first seed of each scenario")
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument(
        "--keep-window",
        action="store_true",
        help="reuse a complete out/readme_eval.jsonl of this --episodes (same code) instead of "
        "running the window eval again",
    )
    ap.add_argument(
        "--bench-only",
        action="store_true",
        help="rewrite only docs/figures.md's bench tables from bench/results/*.json",
    )
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "scripts"))
    if args.bench_only:
        FIGURES.write_text(_between(FIGURES.read_text(), "bench", bench_lines(), FIGURES))
        print(f"updated the bench tables of {FIGURES}")
        return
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
            cmd += ["--json", str(path), "--workers", "2", "--seed", str(args.seed)]
            cmd += ["--no-progress"]
            cmd += ["--sensing", sensing]
            # No --min-success here, so a low success rate still exits 0 (it is a measured
            # figure, and goes into the table); any non-zero exit means the eval itself failed.
            proc = subprocess.run(cmd, check=False, cwd=ROOT)
            if proc.returncode != 0:
                _fail(f"`jarvis-mj eval --sensing {sensing}` exited {proc.returncode}", path)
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
    first_seed = min(int(r["seed"]) for r in records)  # the records', whatever the flags say
    full_seeds = {(r["_job"], r["seed"]) for r in full}
    same_seeds = [r for r in records if (r["_job"], r["seed"]) in full_seeds]
    success = [
        f"Success rates from `jarvis-mj eval --sensing window` ({n_per} seeded episodes per "
        f"scenario, seeds from {first_seed}; {len(records)} episodes in "
        "`out/readme_eval.jsonl`):",
        "",
        format_table(summarize(records)),
    ]
    parts = [
        *success,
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
                "(This run did not re-measure window sensing against the full render "
                "(`--full-episodes 0`); [benchmark.md](benchmark.md)'s equivalence table "
                "compares the two over 50 seeds of every built-in.)",
                "",
            ]
        ),
        f"Robustness: `jarvis-mj eval --scenario faults --episodes {args.fault_episodes} "
        "--seed 0` (goals: hand contacts 0, crashes 0):",
        "",
        faults_report.format_report(faults),
        "",
    ]
    figures = _between(FIGURES.read_text(), "figures", parts, FIGURES)
    figures = _between(figures, "bench", bench_lines(), FIGURES)
    readme = _between(README.read_text(), "success", success, README)
    FIGURES.write_text(figures)
    README.write_text(readme)
    print(f"updated {README} and {FIGURES}")


if __name__ == "__main__":
    main()
