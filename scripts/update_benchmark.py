"""Regenerate the benchmark tables of docs/benchmark.md and docs/figures.md from a real run.

    python scripts/update_benchmark.py [--split large] [--resume] [--skip-run]

Runs ``jarvis-mj benchmark --split SPLIT`` with every built-in variant into out/benchmark
(``--resume`` goes on from an interrupted run; ``--skip-run`` only re-reads a finished one),
then writes its tables between ``<!-- benchmark:begin -->`` / ``<!-- benchmark:end -->`` in
docs/benchmark.md and the departures table (each variant's success and hand contacts against
``ours``, Fisher's test, and the run's wall time) between ``<!-- departures:begin -->`` /
``<!-- departures:end -->`` in docs/figures.md and README.md.
Nothing is typed by hand; an incomplete run leaves both files unchanged.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jarvis_mj.batch.benchmark import format_run  # noqa: E402
from jarvis_mj.batch.stats import fisher_p  # noqa: E402


def _replace(path: Path, tag: str, body: str) -> None:
    text = path.read_text()
    pattern = re.compile(rf"(<!-- {tag}:begin -->\n).*?(<!-- {tag}:end -->)", re.S)
    if not pattern.search(text):
        sys.exit(f"update_benchmark: no {tag} markers in {path}")
    path.write_text(pattern.sub(lambda m: m.group(1) + body + m.group(2), text))


def departures_table(summary: dict, docs: str = "") -> str:
    """Markdown: one row per variant, its success and the difference from ``ours``
    (``docs``: the path from the page to the docs folder, for the link)."""
    variants = summary["variants"]
    ours = variants[0]
    split = summary["split"]
    rows = [
        f"Split `{split['name']}` ({len(split['scenarios'])} scenarios x {split['episodes']} "
        f"seeds = {ours['n']} episodes per variant; `jarvis-mj benchmark`, "
        f"[benchmark.md]({docs}benchmark.md) has every column):",
        "",
        "| variant | departure undone | success | 95% CI | vs ours | p (Fisher) | hand contact "
        "| p (Fisher) | timeout | worst clearance [mm] |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    ours_contacts = ours["outcomes"].get("hand_contact", 0)
    for v in variants:
        n = v["n"]
        diff = "-" if v is ours else f"{100 * (v['rate'] - ours['rate']):+.0f} pts"
        p = "-" if v["p_vs_ours"] is None else f"{v['p_vs_ours']:.2g}"
        contacts = v["outcomes"].get("hand_contact", 0)
        p_contact = "-" if v is ours else f"{fisher_p(contacts, n, ours_contacts, ours['n']):.2g}"
        worst = "-" if v["worst_clearance_m"] is None else f"{1e3 * v['worst_clearance_m']:.0f}"
        rows.append(
            f"| `{v['variant']}` | {v['departs'] or '-'} | {v['successes']}/{n} "
            f"({100 * v['rate']:.0f}%) | {100 * v['ci95'][0]:.0f}-{100 * v['ci95'][1]:.0f}% | "
            f"{diff} | {p} | {contacts} | {p_contact} | "
            f"{v['outcomes'].get('timeout', 0)} | {worst} |"
        )
    if "run" in summary:
        rows += ["", format_run(summary["run"])]
    return "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--split", default="large")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--skip-run", action="store_true")
    args = ap.parse_args()
    out = ROOT / "out" / "benchmark"
    if not args.skip_run:
        cmd = [sys.executable, "-m", "jarvis_mj", "benchmark", "--split", args.split,
               "--out", str(out), "--workers", "2", "--no-progress"]  # fmt: skip
        if args.resume:
            cmd.append("--resume")
        proc = subprocess.run(cmd, check=False, cwd=ROOT)
        if proc.returncode != 0:
            sys.exit(f"update_benchmark: the benchmark exited {proc.returncode}; files unchanged")
    summary = json.loads((out / "summary.json").read_text())
    if summary["split"]["name"] != args.split:
        sys.exit(f"update_benchmark: {out} holds split {summary['split']['name']!r}")
    md = (out / "benchmark.md").read_text()
    body = md.split("\n", 1)[1].lstrip("\n")  # without its title
    _replace(ROOT / "docs" / "benchmark.md", "benchmark", body)
    _replace(ROOT / "docs" / "figures.md", "departures", departures_table(summary))
    _replace(ROOT / "README.md", "departures", departures_table(summary, "docs/"))
    print("docs/benchmark.md, docs/figures.md and README.md updated from", out)


if __name__ == "__main__":
    main()
