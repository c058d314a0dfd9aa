"""One handover episode, watched live in the Rerun viewer (or saved to an .rrd file).

    python examples/live_episode.py                        # opens the Rerun viewer
    python examples/live_episode.py --rrd out/live.rrd     # no display: save, view later with
                                                           #   rerun out/live.rrd
    python examples/live_episode.py --scenario tilted --seed 3 --time-limit 5

The same thing as ``jarvis-mj episode --spawn``, spelled out: build the episode (world,
sensors, perception, controller, scorer: all seeded), attach a recorder, run it.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; before mujoco is imported

from jarvis_mj.episode.loop import build_episode
from jarvis_mj.viz import Recorder


def main(argv: list[str] | None = None) -> int:
    """Run one episode with a Rerun recorder; print its outcome."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="nominal", help="built-in name or a .toml file")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rrd", type=Path, help="save the recording here instead of spawning a viewer")
    ap.add_argument("--time-limit", type=float, help="cut the episode short [s of sim time]")
    ap.add_argument(
        "--sensing",
        choices=["window", "full"],
        default="full",
        help="full: the whole depth image in the viewer; window: what the fast mode measures",
    )
    args = ap.parse_args(argv)

    # Same scenario + seed + sensing => the same episode, so a failure seen here can be replayed.
    episode = build_episode(args.scenario, args.seed, sensing=args.sensing)
    if args.time_limit is not None:
        # The episode spec is plain data; replace fields before running (the scorer follows).
        episode.spec = dataclasses.replace(episode.spec, time_limit_s=args.time_limit)

    # spawn=True starts the viewer and streams to it; rrd_path writes a file instead.
    recorder = Recorder(rrd_path=args.rrd, spawn=args.rrd is None)
    # The recorder only observes (results are identical without it); it closes itself at the end.
    result = episode.run(recorder)

    print(
        f"{result.scenario} seed {result.seed}: {result.outcome} ({result.reason}); "
        f"min clearance {1000 * result.min_clearance_m:.0f} mm, {result.cycles} camera cycles"
    )
    if args.rrd is not None:
        print(f"recording: {args.rrd}  (view with: rerun {args.rrd})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
