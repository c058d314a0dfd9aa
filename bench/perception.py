"""Perception latency and accuracy: our Perceiver vs the Open3D pipeline a user would write.

Both run in this process on the same synthetic 640×480 frames (``tests/perception/synth.py``:
a 100×80 mm board at ~1.5 m held in a hand, 1.5 mm depth noise, 2 % dropped pixels, 5 %
flying pixels). Open3D: full-frame ``PointCloud.create_from_depth_image`` → AoI crop with
an ``AxisAlignedBoundingBox`` → ``segment_plane(0.005, 3, 1000)`` → ``KDTreeFlann`` nearest
inlier to the paper's projected extended point. Errors are against the analytic truth.

``ours_first_update_s`` is the process's first update, which loads the compiled kernels
(or compiles them, ~10 s, when numba's cache next to the ``perception/_*_kernels.py`` modules is empty).

Writes ``bench/results/perception.json``. Open3D is optional (``pip install open3d``; needs
Debian's ``libusb-1.0-0``); without it the Open3D keys are null.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "perception"))

from synth import Scene, angle_deg, make_scene  # noqa: E402

from perception import Perceiver, PerceptionConfig, aoi_box  # noqa: E402

try:
    import open3d as o3d
except ImportError:  # optional extra
    o3d = None

SCENES = 40
REPEATS = 5


def machine() -> dict[str, object]:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu": model}


def open3d_pipeline(scene: Scene, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """The Open3D way: (normal (3,), grasp point (3,)) [m]."""
    frame, skel = scene.frame, scene.skeleton
    k = frame.intrinsics
    intr = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    extrinsic = np.linalg.inv(frame.world_from_camera)  # camera_from_world
    depth = o3d.geometry.Image(frame.depth_m)
    cloud = o3d.geometry.PointCloud.create_from_depth_image(
        depth, intr, extrinsic, depth_scale=1.0, depth_trunc=cfg.depth_max_m
    )
    box = aoi_box(skel.elbow, skel.hand, cfg.aoi_size_m, cfg.aoi_offset_m)
    aabb = o3d.geometry.AxisAlignedBoundingBox(
        box.center - box.half_size, box.center + box.half_size
    )
    roi = cloud.crop(aabb)
    model, inliers = roi.segment_plane(
        distance_threshold=cfg.ransac_threshold_m, ransac_n=3, num_iterations=1000
    )
    target = roi.select_by_index(inliers)
    n = np.asarray(model[:3])
    scale = np.linalg.norm(n)
    n, d = n / scale, model[3] / scale
    e = skel.elbow + cfg.extension_factor * (skel.hand - skel.elbow)
    q = e - (n @ e + d) * n
    tree = o3d.geometry.KDTreeFlann(target)
    _, idx, _ = tree.search_knn_vector_3d(q, 1)
    return n, np.asarray(target.points)[idx[0]]


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def main() -> None:
    cfg = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
    scenes = [make_scene(seed, dropout=0.02, flying_pixels=0.05) for seed in range(SCENES)]
    perceiver = Perceiver(cfg)
    ours_ms, ours_n, ours_g = [], [], []
    o3d_ms, o3d_n, o3d_g = [], [], []
    if o3d is not None:
        o3d.utility.random.seed(0)
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    # The first update loads the compiled kernels (numba's on-disk cache; compiles them
    # when there is none yet): a once-per-process cost, reported, not part of the latency.
    t0 = time.perf_counter()
    perceiver.update(scenes[0].frame, scenes[0].skeleton)
    first_update_s = time.perf_counter() - t0
    for sc in scenes:  # warm-up
        perceiver.reset()
        perceiver.update(sc.frame, sc.skeleton)
        if o3d is not None:
            open3d_pipeline(sc, cfg)
    for sc in scenes:
        truth = sc.true_grasp_point(cfg.extension_factor, cfg.grasp_reach_margin_m)
        for rep in range(REPEATS):
            perceiver.reset()  # independent scenes: no filter state carried over
            t0 = time.perf_counter()
            result = perceiver.update(sc.frame, sc.skeleton)
            ours_ms.append((time.perf_counter() - t0) * 1e3)
            if rep == 0:
                if result.ok:
                    ours_n.append(angle_deg(result.plane.normal, sc.board.normal))
                    ours_g.append(float(np.linalg.norm(result.grasp.position - truth)) * 1e3)
                else:
                    print(f"ours: {result.status.name} on a scene (counted as inf error)")
                    ours_n.append(np.inf)
                    ours_g.append(np.inf)
            if o3d is None:
                continue
            t0 = time.perf_counter()
            normal, grasp = open3d_pipeline(sc, cfg)
            o3d_ms.append((time.perf_counter() - t0) * 1e3)
            if rep == 0:
                o3d_n.append(angle_deg(normal, sc.board.normal))
                o3d_g.append(float(np.linalg.norm(grasp - truth)) * 1e3)

    out: dict[str, object] = {
        "ours_median_ms": percentile(ours_ms, 50),
        "ours_p99_ms": percentile(ours_ms, 99),
        "open3d_median_ms": percentile(o3d_ms, 50) if o3d_ms else None,
        "open3d_p99_ms": percentile(o3d_ms, 99) if o3d_ms else None,
        "speedup_vs_open3d": None,
        "ours_normal_err_deg": float(np.median(ours_n)),
        "ours_grasp_err_mm": float(np.median(ours_g)),
        "ours_normal_err_p95_deg": percentile(ours_n, 95),
        "ours_grasp_err_p95_mm": percentile(ours_g, 95),
        "open3d_normal_err_deg": float(np.median(o3d_n)) if o3d_n else None,
        "open3d_grasp_err_mm": float(np.median(o3d_g)) if o3d_g else None,
        "open3d_normal_err_p95_deg": percentile(o3d_n, 95) if o3d_n else None,
        "open3d_grasp_err_p95_mm": percentile(o3d_g, 95) if o3d_g else None,
        "ours_first_update_s": first_update_s,
        "open3d_version": o3d.__version__ if o3d is not None else None,
        "frames": len(ours_ms),
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    if o3d_ms:
        out["speedup_vs_open3d"] = out["open3d_median_ms"] / out["ours_median_ms"]
    else:
        print("note: open3d is not importable; its figures are null (pip install open3d)")
    for key, value in out.items():
        print(f"{key:28s} {value:.3f}" if isinstance(value, float) else f"{key:28s} {value}")
    path = ROOT / "bench" / "results" / "perception.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
