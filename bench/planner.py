"""Benchmark: wall time of one HandoffController.step with collision avoidance active.

The perceived forearm and hand are placed next to the arm (the nominal offer, with the board's
points as perception gives them: a 100 x 80 mm board sampled every 4 mm; the AoI's points: the
board and 600 points on the hand's upper half), and the controller runs the approach and grasp on the planning model kinematically (its command fed back as the
measured state), restarting from the ready pose every 300 steps. The same run is made with
the grasp set (``ControllerConfig.grasp_set.enabled``) on (the default: ``step_*``) and off
(``no_grasp_set_step_*``); ``grasp_set_search_*`` is the wall time of one scoring of the set
(the cycles that score it are inside ``step_*`` too).
Writes ``bench/results/planner.json``.
"""

from __future__ import annotations

import sys
from pathlib import Path

# ``python bench/planner.py`` puts bench/ first on sys.path, where this file would shadow the
# ``planner`` package: put the repository root there instead.
_ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT / "bench"]
sys.path.insert(0, str(_ROOT))

import datetime  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from jarvis_mj.sim.scene import SceneConfig, build_planning_model  # noqa: E402
from perception import Capsule, GraspFrame, PerceptionResult, Skeleton, Sphere, Status  # noqa: E402
from planner import ControllerConfig, GraspSetConfig, HandoffController  # noqa: E402

STEPS = 3000


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _offer() -> PerceptionResult:
    elbow, hand = np.array([0.98, 0.2, 1.13]), np.array([0.70, 0.10, 1.10])
    z = (hand - elbow) / np.linalg.norm(hand - elbow)
    x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    y = np.cross(z, x)
    grid = np.arange(-0.05, 0.0501, 0.004)
    a, b = (m.ravel() for m in np.meshgrid(grid, grid[np.abs(grid) <= 0.04]))
    edge = hand + 0.108 * z
    points = edge + (a[:, None] - 0.05) * z + b[:, None] * y
    # The AoI as perception gives it: the board and the near side of the hand holding it
    # (the grasp set checks that no finger is between a member's pads: BoardEdges(obstacles=)).
    k = np.arange(1200) + 0.5
    polar, azimuth = np.arccos(1.0 - 2.0 * k / k.size), np.pi * (1.0 + 5.0**0.5) * k
    shell = np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)]
    )
    fingers = hand + 0.02 * z + 0.05 * shell[shell[:, 2] > 0.0]  # the upper half
    return PerceptionResult(
        status=Status.OK,
        target_points=points,
        aoi_points=np.vstack([points, fingers]),
        forearm=Capsule(elbow, hand, 0.05),
        hand_sphere=Sphere(hand + 0.02 * z, 0.06),
        grasp=GraspFrame(hand + 0.108 * z, rot),
        skeleton=Skeleton(elbow, hand, 0.0),
    )


def _run(config: ControllerConfig) -> tuple[np.ndarray, int, list[float]]:
    controller = HandoffController(build_planning_model(SceneConfig()), config)
    result, dt = _offer(), controller.config.dt_s
    times, active, searches = [], 0, []
    q = np.r_[controller.ready_q, 0.0]
    for k in range(STEPS + 50):
        if k % 300 == 0:
            controller.reset(controller.ready_q)
            q = np.r_[controller.ready_q, 0.0]
        chooser = controller.grasp_set
        before = None if chooser is None else chooser.search_count
        t0 = time.perf_counter()
        cmd = controller.step(q, result, (k % 300) * dt)
        elapsed = time.perf_counter() - t0
        if chooser is not None and chooser.search_count != before and k >= 50:
            searches.append(chooser.last_search_ms)
        q = np.r_[cmd.arm_q_target, 0.0]
        if k >= 50:  # warm-up
            times.append(elapsed * 1e3)
            active += cmd.clearance_m < controller.config.collision_detection_distance_m
    return np.array(times), int(active), searches


def main() -> dict[str, object]:
    off, _, _ = _run(ControllerConfig(grasp_set=GraspSetConfig(enabled=False)))
    arr, active, searches = _run(ControllerConfig())
    s = np.array(searches) if searches else np.zeros(1)
    out: dict[str, object] = {
        "step_median_ms": round(float(np.median(arr)), 4),
        "step_p99_ms": round(float(np.percentile(arr, 99)), 4),
        "no_grasp_set_step_median_ms": round(float(np.median(off)), 4),
        "no_grasp_set_step_p99_ms": round(float(np.percentile(off, 99)), 4),
        "grasp_set_search_median_ms": round(float(np.median(s)), 4),
        "grasp_set_search_p99_ms": round(float(np.percentile(s, 99)), 4),
        "grasp_set_searches": len(searches),
        "steps": len(arr),
        "steps_with_obstacle_in_detection_range": active,
        "machine": f"{os.cpu_count()} cores, {_cpu_model()}",
        "date": datetime.date.today().isoformat(),
    }
    print(json.dumps(out, indent=2))
    results = _ROOT / "bench" / "results"
    results.mkdir(parents=True, exist_ok=True)
    (results / "planner.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
