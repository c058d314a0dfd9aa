#!/usr/bin/env bash
# Evaluate examples/custom_scenario.toml (a round 90 mm board, the person standing to the
# robot's left) next to `nominal`, and write a report with plots.
#
#   examples/custom_scenario.sh                      # 10 seeds each -> out/custom/report/report.md
#   EPISODES=3 WORKERS=1 examples/custom_scenario.sh
#   examples/custom_scenario.sh --compare out/custom/old.jsonl   # extra flags go to `eval`
#
# Environment: EPISODES (seeds per scenario, default 10), WORKERS (processes, default: all
# cores), OUT (output folder, default out/custom), JARVIS (the jarvis-mj executable).
set -euo pipefail
cd "$(dirname "$0")/.."                         # the repository root

EPISODES="${EPISODES:-10}"
WORKERS="${WORKERS:-$(nproc)}"
OUT="${OUT:-out/custom}"
JARVIS="${JARVIS:-.venv/bin/jarvis-mj}"         # made by `make demo` / `make test`
[ -x "$JARVIS" ] || JARVIS="jarvis-mj"          # or an installed one on PATH
export MUJOCO_GL="${MUJOCO_GL:-egl}"            # headless rendering

# --json: one JSON line per episode, written as each finishes.
# --report: $OUT/report/report.md with the summary table and PNG plots.
"$JARVIS" eval \
    --scenario nominal \
    --scenario examples/custom_scenario.toml \
    --episodes "$EPISODES" --workers "$WORKERS" \
    --json "$OUT/results.jsonl" \
    --report "$OUT/report" \
    "$@"
