"""Perception per depth camera model (issue 30): accuracy and time at 0.9 m and 1.8 m, ours
against the Open3D pipeline on the same frames.

The frames are ``bench/perception.py``'s rounded-palm hand scenes (``tests/perception/synth.py``
``make_hand_scene``: a palm, a thumb and a finger pinching a random 60-160 × 50-120 mm board at
a random tilt, a far wall, full frames), the camera ``DISTANCES_M`` from the board, rendered
again with each model's resolution and focal length (``jarvis_mj.sim.cameras``) and its noise
model (``DepthNoise.apply``: σ(z), depth steps, returns lost beside edges, the range limits).
Ours runs with what the robot knows of that camera (``[perception.sensor]`` from
``jarvis_mj.config.scenario.sensor_knowledge``); Open3D is ``bench/perception.py``'s pipeline
(full-frame cloud, AoI crop, ``segment_plane`` with the fixed 5 mm threshold, nearest inlier to
the paper's projected point). Errors are against the analytic truth (normal; grasp: the far-edge
rule on the board's part inside the AoI); a frame ours finds no grasp on counts as an infinite
error and as not ``ok``.

Writes ``bench/results/cameras.json``: per model and distance ``{model}_{d}m_ours_median_ms``,
``..._open3d_median_ms``, ``..._speedup_vs_open3d``, ``..._ours_normal_err_deg``,
``..._ours_grasp_err_mm`` (medians; ``_p95`` too), the Open3D errors, ``..._ours_ok_fraction``.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "perception"))

from synth import make_hand_scene, render_hand  # noqa: E402

from jarvis_mj.config.scenario import sensor_knowledge  # noqa: E402
from jarvis_mj.sim.cameras import CAMERA_MODELS  # noqa: E402
from perception import CameraIntrinsics, DepthFrame, PerceptionConfig  # noqa: E402

_spec = importlib.util.spec_from_file_location("bench_perception", ROOT / "bench" / "perception.py")
assert _spec is not None and _spec.loader is not None
bench_perception = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_perception)

DISTANCES_M = (0.9, 1.8)
SCENES = 4 if "--quick" in sys.argv else 20  # per model and distance


def _intrinsics(name: str) -> CameraIntrinsics:
    m = CAMERA_MODELS[name]
    return CameraIntrinsics(
        fx=m.fy_px, fy=m.fy_px, cx=(m.width - 1) / 2.0, cy=(m.height - 1) / 2.0,
        width=m.width, height=m.height,
    )  # fmt: skip


def scenes_for(name: str, distance_m: float) -> list[object]:
    """The hand scenes at ``distance_m``, seen by camera model ``name`` with its noise."""
    k, noise = _intrinsics(name), CAMERA_MODELS[name].noise
    out = []
    for s in range(SCENES):
        sc = make_hand_scene(
            3000 + s, camera_distance_m=distance_m, window_only=False, noise_at_1m_m=0.0
        )
        wfc = sc.frame.world_from_camera
        walls = [sc.wall] if sc.wall is not None else []
        clean = render_hand(wfc, sc.board, sc.palm, sc.capsules, walls, intr=k)
        rng = np.random.default_rng(10_000 + s)
        depth = noise.apply(np.where(np.isfinite(clean), clean, 0.0).astype(np.float32), rng)
        frame = DepthFrame(depth.astype(np.float32), k, wfc, 0.0)
        out.append(dataclasses.replace(sc, frame=frame))
    return out


def main() -> None:
    o3d = bench_perception.o3d
    if o3d is not None:
        o3d.utility.random.seed(0)
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    base = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
    figures: dict[str, object] = {}
    for name in CAMERA_MODELS:
        cfg = base.replace(sensor=base.sensor.replace(**sensor_knowledge(name)))
        for d in DISTANCES_M:
            scenes = scenes_for(name, d)
            m = bench_perception.measure(scenes, cfg, truth_in_aoi=True)
            prefix = f"{name}_{d:.1f}m_"
            s = bench_perception.summary(m)
            for key, value in s.items():
                figures[prefix + key] = value
            figures[prefix + "ours_ok_fraction"] = float(np.mean(np.isfinite(m["g"])))
            print(
                f"{name:26s} {d:.1f} m: ours {s['ours_median_ms']:.2f} ms, normal "
                f"{s['ours_normal_err_deg']:.2f} deg, grasp {s['ours_grasp_err_mm']:.1f} mm, ok "
                f"{figures[prefix + 'ours_ok_fraction']:.2f}; open3d {s['open3d_median_ms']} ms, "
                f"grasp {s['open3d_grasp_err_mm']} mm"
            )
    figures.update(
        {
            "scenes_per_model_and_distance": SCENES,
            "repeats": bench_perception.REPEATS,
            "open3d_version": o3d.__version__ if o3d is not None else None,
            "machine": bench_perception.machine(),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
    )
    path = ROOT / "bench" / "results" / "cameras.json"
    path.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
