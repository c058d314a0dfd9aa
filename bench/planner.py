"""Benchmark: wall time of one HandoffController.step with collision avoidance active.

The perceived forearm and hand are placed next to the arm (the nominal offer), and the
controller runs the approach and grasp on the planning model kinematically (its command fed
back as the measured state), restarting from the ready pose every 300 steps.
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

from jarvis_mj.scene import SceneConfig, build_planning_model  # noqa: E402
from perception import Capsule, GraspFrame, PerceptionResult, Skeleton, Sphere, Status  # noqa: E402
from planner import HandoffController  # noqa: E402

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
    return PerceptionResult(
        status=Status.OK,
        forearm=Capsule(elbow, hand, 0.05),
        hand_sphere=Sphere(hand + 0.02 * z, 0.06),
        grasp=GraspFrame(hand + 0.108 * z, rot),
        skeleton=Skeleton(elbow, hand, 0.0),
    )


def main() -> dict[str, object]:
    controller = HandoffController(build_planning_model(SceneConfig()))
    result, dt = _offer(), controller.config.dt_s
    times, active = [], 0
    q = np.r_[controller.ready_q, 0.0]
    for k in range(STEPS + 50):
        if k % 300 == 0:
            controller.reset(controller.ready_q)
            q = np.r_[controller.ready_q, 0.0]
        t0 = time.perf_counter()
        cmd = controller.step(q, result, (k % 300) * dt)
        elapsed = time.perf_counter() - t0
        q = np.r_[cmd.arm_q_target, 0.0]
        if k >= 50:  # warm-up
            times.append(elapsed * 1e3)
            active += cmd.clearance_m < controller.config.collision_detection_distance_m
    arr = np.array(times)
    out: dict[str, object] = {
        "step_median_ms": round(float(np.median(arr)), 4),
        "step_p99_ms": round(float(np.percentile(arr, 99)), 4),
        "steps": len(times),
        "steps_with_obstacle_in_detection_range": int(active),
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
