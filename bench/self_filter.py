"""Cost of the robot self-filter (issue 15) and of the camera check, on the frames of real
episodes.

The self mask is timed per perceived frame inside episodes (``Episode.self_filter_ms``: the
AoI, the robot's model posed at the measured joints, the primitives near the AoI and the mask
kernel over the window), in both sensing modes and on the ``cameras`` scenario (the camera around
the cell); each episode's first frame (the kernel's cache load) is left out. Goal: median added
cost <= 0.5 ms a frame. The camera check (its rays included in window sensing) runs at the start
and every ``recheck_s``: its cost per check and per cycle.

Writes bench/results/self_filter.json: ``{mode}_median_ms``, ``{mode}_p99_ms``,
``{mode}_masked_fraction`` (frames with robot pixels in the AoI), ``{mode}_check_first_ms``,
``{mode}_recheck_median_ms``, ``{mode}_check_ms_per_cycle``, ``{mode}_check_rays_first``;
unprefixed ``median_ms`` / ``p99_ms`` are the window mode's (the default).
"""

from __future__ import annotations

import datetime
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from loop import _machine

from jarvis_mj.episode.loop import build_episode

RESULTS = Path(__file__).resolve().parent / "results" / "self_filter.json"


def measure(sensing: str, episodes: int) -> dict[str, float]:
    sf, first, rest, per_cycle, rays, masked = [], [], [], [], [], []
    for seed in range(episodes):
        ep = build_episode("cameras", 2000 + seed, sensing=sensing)
        masks: list[bool] = []
        perceive = ep.perceive

        def perceive_and_note(frame, skeleton, _p=perceive, _m=masks, _ep=ep):  # type: ignore[no-untyped-def]
            out = _p(frame, skeleton)
            _m.append(_ep.last_self_mask is not None)
            return out

        ep.perceive = perceive_and_note  # type: ignore[method-assign]
        rec = ep.run()
        sf.extend(ep.self_filter_ms[1:])
        masked.append(float(np.mean(masks)) if masks else 0.0)
        mon = ep.camera_monitor
        assert mon is not None
        first.append(mon.check_ms[0])
        rays.append(mon.rays[0])
        rest.extend(mon.check_ms[1:])
        per_cycle.append(sum(mon.check_ms) / max(rec.cycles, 1))
    arr = np.asarray(sf)
    return {
        f"{sensing}_median_ms": float(np.median(arr)),
        f"{sensing}_p99_ms": float(np.percentile(arr, 99)),
        f"{sensing}_frames": float(arr.size),
        f"{sensing}_masked_fraction": float(np.mean(masked)),
        f"{sensing}_check_first_ms": float(np.median(first)),
        f"{sensing}_check_rays_first": float(np.median(rays)),
        f"{sensing}_recheck_median_ms": float(np.median(rest)) if rest else float("nan"),
        f"{sensing}_check_ms_per_cycle": float(np.median(per_cycle)),
    }


def main() -> None:
    episodes = 2 if "--quick" in sys.argv else 6
    os.environ.setdefault("MUJOCO_GL", "egl")
    figures: dict[str, object] = {}
    for sensing in ("window", "full"):
        figures.update(measure(sensing, episodes))
    figures["median_ms"] = figures["window_median_ms"]
    figures["p99_ms"] = figures["window_p99_ms"]
    figures["episodes_per_mode"] = episodes
    figures.update(_machine())
    figures["date"] = datetime.date.today().isoformat()
    for k, v in figures.items():
        print(f"{k:32s} {v}")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
