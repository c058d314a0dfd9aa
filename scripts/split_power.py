"""How many episodes a benchmark split needs: the exact power of Fisher's test per size.

    python scripts/split_power.py [--write]

For the effect the benchmark must find (a drop from ``ours``' 96% to 89%, the `standard`
split's `ours` and `paper` rates) and the standard's and the large split's sizes, prints the
power (:func:`jarvis_mj.batch.stats.fisher_power`, exact) and the smallest multiple of the
split's 14 scenarios that reaches 80%; ``--write`` puts the table between
``<!-- power:begin -->`` / ``<!-- power:end -->`` in docs/benchmark.md.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jarvis_mj.batch.stats import fisher_power  # noqa: E402
from jarvis_mj.config.splits import load_split  # noqa: E402

P_OURS, P_OTHER, ALPHA, GOAL = 0.96, 0.89, 0.05, 0.80


def table() -> str:
    scenarios = len(load_split("large").scenarios)
    rows = [
        f"Power of Fisher's two-sided exact test at p < {ALPHA} to tell {P_OURS:.0%} from "
        f"{P_OTHER:.0%} (`python scripts/split_power.py`; exact sums over both samples' "
        "binomial outcomes):",
        "",
        "| episodes a variant | seeds per scenario | power |",
        "|---:|---:|---:|",
    ]
    sizes = {load_split("standard").size, load_split("large").size}
    per = 1
    found = None
    while found is None:
        n = per * scenarios
        power = fisher_power(n, P_OURS, P_OTHER, ALPHA)
        if power >= GOAL:
            found = n
        if n in sizes or power >= GOAL or per % 4 == 0:
            rows.append(f"| {n} | {per} | {power:.1%} |")
        per += 1
    rows += ["", f"The smallest size with {GOAL:.0%} power: {found} episodes a variant."]
    return "\n".join(rows) + "\n"


def main() -> None:
    body = table()
    print(body)
    if "--write" in sys.argv:
        path = ROOT / "docs" / "benchmark.md"
        text = path.read_text()
        pattern = re.compile(r"(<!-- power:begin -->\n).*?(<!-- power:end -->)", re.S)
        if not pattern.search(text):
            sys.exit(f"split_power: no power markers in {path}")
        path.write_text(pattern.sub(lambda m: m.group(1) + body + m.group(2), text))
        print(f"updated {path}")


if __name__ == "__main__":
    main()
