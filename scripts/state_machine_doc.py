"""Write docs/state_machine.md from the transition table (planner/transitions.py) and its
guards and actions (planner/handoff.py)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from planner.handoff import markdown  # noqa: E402

if __name__ == "__main__":
    out = ROOT / "docs" / "state_machine.md"
    out.write_text(markdown())
    print(f"wrote {out}")
