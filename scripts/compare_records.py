"""Compare two JSON-lines files of episode records, record by record.

    python scripts/compare_records.py BEFORE.jsonl AFTER.jsonl

Records are matched by (scenario, seed, sensing); the wall-clock fields (``perception_ms``,
``ik_ms``, ``wall_s``) and eval's bookkeeping (``_job``, ``rrd``) are ignored. Prints each
record that differs with the fields that differ, then a count; exits 1 when any differs. A
refactoring that must not change behaviour shows 0 differences.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

IGNORED = {"perception_ms", "ik_ms", "wall_s", "_job", "rrd"}


def load(path: Path) -> dict[tuple[str, int, str], dict[str, Any]]:
    out = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            key = (r["scenario"], r["seed"], r.get("sensing", "full"))
            out[key] = {k: v for k, v in r.items() if k not in IGNORED}
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    a, b = (load(Path(p)) for p in argv)
    common = sorted(set(a) & set(b))
    differ = 0
    for key in common:
        if a[key] != b[key]:
            differ += 1
            fields = sorted(f for f in set(a[key]) | set(b[key]) if a[key].get(f) != b[key].get(f))
            print("differs", key, {f: (a[key].get(f), b[key].get(f)) for f in fields})
    print(
        f"{len(common)} compared, {differ} differ; only in the first: {len(set(a) - set(b))}, "
        f"only in the second: {len(set(b) - set(a))}"
    )
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
