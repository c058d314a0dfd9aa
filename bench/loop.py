"""Closed-loop cost: one episode against the bare physics + renders it needs, recording overhead,
and eval throughput with 1 and 2 workers. Ratios are measured side by side in one run.

Writes bench/results/loop.json with overhead_ratio (episode wall / bare physics + render),
realtime_factor (sim seconds per wall second), recording_overhead_ratio (with / without Rerun),
workers2_speedup (episodes per second with 2 workers / with 1), ray2_episodes_per_s (2 Ray
workers on a local instance, its start-up included).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
# This folder holds planner.py and perception.py: keep them from shadowing the packages.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from jarvis_mj.episode import build_episode  # noqa: E402
from jarvis_mj.evaluate import run_batch  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "loop.json"


def _machine() -> dict[str, object]:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu": cpu}


def bare_cost(scenario: str, seed: int, sim_s: float) -> float:
    """Wall time of the same physics steps and depth renders, with no perception or control."""
    ep = build_episode(scenario, seed)
    m, d = ep.model, ep.data
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    step = 0
    while d.time < sim_s:
        if step % ep.steps_per_cycle == 0:
            ep.camera.capture(d, rng)
        mujoco.mj_step(m, d)
        step += 1
    return time.perf_counter() - t0


def episode_cost(scenario: str, seed: int, record: bool) -> tuple[float, float]:
    ep = build_episode(scenario, seed)
    observer = None
    if record:
        from jarvis_mj.viz import Recorder

        observer = Recorder(rrd_path=Path(tempfile.mkdtemp()) / "bench.rrd")
    t0 = time.perf_counter()
    result = ep.run(observer)
    return time.perf_counter() - t0, result.sim_s


def throughput(workers: int, episodes: int, executor: str = "process") -> float:
    """Episodes per second of a nominal batch (Ray: including starting the local instance)."""
    out = Path(tempfile.mkdtemp()) / f"{executor}{workers}.jsonl"
    t0 = time.perf_counter()
    run_batch(["nominal"], episodes, out, workers=workers, progress=False, executor=executor)
    return episodes / (time.perf_counter() - t0)


def main() -> None:
    quick = "--quick" in sys.argv
    reps = 1 if quick else 3
    walls, sims, bares, recs = [], [], [], []
    for i in range(reps):
        wall, sim = episode_cost("nominal", i, record=False)
        walls.append(wall)
        sims.append(sim)
        bares.append(bare_cost("nominal", i, sim))
        recs.append(episode_cost("nominal", i, record=True)[0])
    wall, sim, bare, rec = (float(np.median(x)) for x in (walls, sims, bares, recs))
    n = 2 if quick else 6
    eps1 = throughput(1, n)
    eps2 = throughput(2, n)
    try:
        import ray  # noqa: F401

        eps_ray = throughput(2, n, executor="ray")
    except ImportError:
        eps_ray = None
    figures = {
        "episode_wall_s": wall,
        "episode_sim_s": sim,
        "bare_physics_render_s": bare,
        "overhead_ratio": wall / bare,
        "realtime_factor": sim / wall,
        "recording_wall_s": rec,
        "recording_overhead_ratio": rec / wall,
        "workers1_episodes_per_s": eps1,
        "workers2_episodes_per_s": eps2,
        "workers2_speedup": eps2 / eps1,
        "ray2_episodes_per_s": eps_ray,
        "machine": _machine(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    for k, v in figures.items():
        print(f"{k:28s} {v:.3f}" if isinstance(v, float) else f"{k:28s} {v}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
