"""Closed-loop cost in both sensing modes, side by side in one run: one episode against the
physics and sensing inside it, where the rest of the time goes, recording overhead, and eval
throughput with 1 and 2 workers.

Writes bench/results/loop.json. For each mode (``window_*``, ``full_*``): ``overhead_ratio``
(episode wall / the physics steps + sensing of the same episode, timed inside it),
``realtime_factor`` (sim seconds per wall second, one worker), ``workers2_speedup``
(steady-state episodes per second with 2 workers / with 1, each worker's first episode and
its start-up left out), and the wall time per camera cycle of each part of the loop
(``*_ms_per_cycle``; ``self_filter`` and ``camera_check`` are inside ``perceive`` and
``sense``). The unprefixed
keys (``overhead_ratio``, ``realtime_factor``, ``workers2_speedup``,
``recording_overhead_ratio``) are the default mode's (window); ``window_speedup_vs_full`` is
the full mode's episode wall over the window mode's; ``episode_build_s`` is the wall time of
``build_episode`` (models compiled, person sampled, controller and perception set up) of a
process's later episodes, ``build_share`` its share of an episode's build and run;
``ray2_episodes_per_s`` is 2 Ray workers on a local instance, its start-up included. ``window_uncached_*`` time the window cast without the static-cell
cache and bounding-box culling (``DepthCamera.set_ray_cache(False)``; the same depth), and
``window_ray_cache_sense_speedup`` is its sensing cost over the cached one's;
``window_multiray_*`` time the cached cast with the moving geoms cast by ``mj_multiRay``
rather than the compiled ray tests (``set_ray_cache(True, compiled=False)``; the same depth),
``window_compiled_sense_speedup`` its sensing cost over the default's. Goals (issue 29):
realtime factor >= 10 on one worker, 2-worker speed-up >= 1.9.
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
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
# This folder holds planner.py and perception.py: keep them from shadowing the packages.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402

from jarvis_mj.batch.evaluate import run_batch  # noqa: E402
from jarvis_mj.episode.loop import Episode, build_episode  # noqa: E402
from jarvis_mj.episode.scoring import Scorer  # noqa: E402
from jarvis_mj.sim.world import World  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "loop.json"
WARMUP = 2  # records left out of a throughput: one per worker of the largest pool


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


_PARTS = {
    "sense": (Episode, "sense"),
    "perceive": (Episode, "perceive"),
    "plan": (Episode, "plan"),
    "score_cycle": (Scorer, "on_cycle"),
    "physics_step": (World, "step"),
    "score_step": (Scorer, "on_step"),
    # Inside the parts above (not added to them again): the robot's self mask (in perceive)
    # and the camera check from its own arm, with its rays in window sensing (in sense).
    "self_filter": (Episode, "self_mask"),
    "camera_check": (Episode, "_check_camera"),
}
_NESTED = ("self_filter", "camera_check")
_PARTS_S = tuple(f"{k}_s" for k in _PARTS)


def timed_episode(
    scenario: str, seed: int, sensing: str, ray_cache: bool = True, compiled: bool = True
) -> tuple[float, float, dict[str, float]]:
    """Wall and sim time of one episode, and the wall time [s] of each part of the loop in it
    (timers around the methods; ``other_s`` is the rest: the loop itself, observers' hooks).
    ``ray_cache`` False: window sensing casts every ray against every geom (the same depth);
    ``compiled`` False: the moving geoms by ``mj_multiRay``, not the compiled ray tests."""
    totals = dict.fromkeys(_PARTS, 0.0)
    originals = {}
    for name, (cls, attr) in _PARTS.items():
        fn = getattr(cls, attr)
        originals[name] = fn

        def timed(*args: Any, _fn: Any = fn, _name: str = name, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return _fn(*args, **kwargs)
            finally:
                totals[_name] += time.perf_counter() - t0

        setattr(cls, attr, timed)
    try:
        t0 = time.perf_counter()
        ep = build_episode(scenario, seed, sensing=sensing)
        build = time.perf_counter() - t0
        ep.camera.set_ray_cache(ray_cache, compiled)
        t0 = time.perf_counter()
        result = ep.run()
        wall = time.perf_counter() - t0
    finally:
        for name, (cls, attr) in _PARTS.items():
            setattr(cls, attr, originals[name])
    parts = {f"{k}_s": v for k, v in totals.items()}
    parts["other_s"] = wall - sum(v for k, v in totals.items() if k not in _NESTED)
    parts["cycles"] = float(max(result.cycles, 1))
    parts["build_s"] = build
    return wall, result.sim_s, parts


def episode_cost(scenario: str, seed: int, sensing: str, record: bool) -> tuple[float, float]:
    """Wall and sim time of one episode (with a Rerun recorder when ``record``)."""
    ep = build_episode(scenario, seed, sensing=sensing)
    observer = None
    if record:
        from jarvis_mj.viz import Recorder

        observer = Recorder(rrd_path=Path(tempfile.mkdtemp()) / "bench.rrd")
    t0 = time.perf_counter()
    result = ep.run(observer)
    return time.perf_counter() - t0, result.sim_s


def throughput(workers: int, episodes: int, sensing: str, executor: str = "process") -> float:
    """Steady-state episodes per second of a nominal batch: the records after the first
    ``WARMUP`` (which carry each worker's start-up: spawn, imports, kernel cache) over the time
    they took. Ray: including starting the local instance, over the whole batch."""
    out = Path(tempfile.mkdtemp()) / f"{executor}{workers}.jsonl"
    stamps: list[float] = []
    t0 = time.perf_counter()
    run_batch(
        ["nominal"], episodes, out, workers=workers, progress=False, executor=executor,
        sensing=sensing, on_record=lambda _: stamps.append(time.perf_counter()),
    )  # fmt: skip
    if executor == "ray":
        return episodes / (time.perf_counter() - t0)
    # Counted from the WARMUP-th record on, whatever the worker count: then every worker has
    # finished its first episode, and 1 and 2 workers are timed on the same seeds.
    return (episodes - WARMUP) / (stamps[-1] - stamps[WARMUP - 1])


def measure(sensing: str, reps: int, n: int) -> dict[str, float]:
    """One mode's figures; the overhead is measured inside the same episodes (timers around
    sensing and the physics step), so the sensing cost is the episode's own (a window that
    holds the gripper costs more than one that does not)."""
    walls, sims, bases, recs, parts = [], [], [], [], []
    plain: list[tuple[float, float, dict[str, float]]] = []
    multi: list[tuple[float, float, dict[str, float]]] = []
    main_runs: list[tuple[float, float, dict[str, float]]] = []
    for i in range(reps):
        runs: list[tuple[list[tuple[float, float, dict[str, float]]], dict[str, bool]]] = [
            (main_runs, {})
        ]
        if sensing == "window":  # the other casts of the same depth, on the same episode
            runs += [(plain, {"ray_cache": False}), (multi, {"compiled": False})]
        # Each seed's casts in a turned order (the host's speed drifts over a run; each
        # cast takes each place equally often).
        for k in range(len(runs)):
            into, kwargs = runs[(i + k) % len(runs)]
            into.append(timed_episode("nominal", i, sensing, **kwargs))
    for wall, sim, part in main_runs:
        walls.append(wall)
        sims.append(sim)
        bases.append(part["sense_s"] + part["physics_step_s"])
        parts.append(part)
    # Recording last: the recorder's background threads would slow the timed episodes above.
    for i in range(reps):
        recs.append(episode_cost("nominal", i, sensing, record=True)[0])
    wall, sim, base, rec = (float(np.median(x)) for x in (walls, sims, bases, recs))
    eps1 = throughput(1, n, sensing)
    eps2 = throughput(2, n, sensing)
    cycles = float(np.median([p["cycles"] for p in parts]))
    per_cycle = {
        f"{k.removesuffix('_s')}_ms_per_cycle": 1e3
        * float(np.median([p[k] for p in parts]))
        / cycles
        for k in (*_PARTS_S, "other_s")
    }
    out: dict[str, float] = {}
    if sensing == "window":
        plain_sense = float(np.median([p["sense_s"] / p["cycles"] for _, _, p in plain]))
        out["uncached_sense_ms_per_cycle"] = 1e3 * plain_sense
        out["uncached_realtime_factor"] = float(np.median([s / w for w, s, _ in plain]))
        out["ray_cache_sense_speedup"] = 1e3 * plain_sense / per_cycle["sense_ms_per_cycle"]
        multi_sense = float(np.median([p["sense_s"] / p["cycles"] for _, _, p in multi]))
        out["multiray_sense_ms_per_cycle"] = 1e3 * multi_sense
        out["multiray_realtime_factor"] = float(np.median([s / w for w, s, _ in multi]))
        out["compiled_sense_speedup"] = 1e3 * multi_sense / per_cycle["sense_ms_per_cycle"]
    build = float(np.median([p["build_s"] for p in parts]))
    return {
        **out,
        "episode_build_s": build,
        "build_share": build / (build + wall),
        "episode_wall_s": wall,
        "episode_sim_s": sim,
        "physics_sensing_s": base,
        "overhead_ratio": wall / base,
        "realtime_factor": sim / wall,
        "recording_wall_s": rec,
        "recording_overhead_ratio": rec / wall,
        "workers1_episodes_per_s": eps1,
        "workers2_episodes_per_s": eps2,
        "workers2_speedup": eps2 / eps1,
        **per_cycle,
    }


def main() -> None:
    quick = "--quick" in sys.argv
    reps = 1 if quick else 3
    n = 3 if quick else 8
    modes = {sensing: measure(sensing, reps, n) for sensing in ("window", "full")}
    try:
        import ray  # noqa: F401

        eps_ray: float | None = throughput(2, n, "window", executor="ray")
    except ImportError:
        eps_ray = None
    window = modes["window"]
    figures: dict[str, Any] = {
        "overhead_ratio": window["overhead_ratio"],
        "realtime_factor": window["realtime_factor"],
        "workers2_speedup": window["workers2_speedup"],
        "recording_overhead_ratio": window["recording_overhead_ratio"],
        "window_speedup_vs_full": modes["full"]["episode_wall_s"] / window["episode_wall_s"],
        **{f"{mode}_{k}": v for mode, figs in modes.items() for k, v in figs.items()},
        "ray2_episodes_per_s": eps_ray,
        "machine": _machine(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    for k, v in figures.items():
        print(f"{k:40s} {v:.3f}" if isinstance(v, float) else f"{k:40s} {v}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
