"""Perception latency and accuracy: our Perceiver vs the Open3D pipeline a user would write.

Both run in this process on the same synthetic 640×480 frames (``tests/perception/synth.py``):
the unprefixed keys on ``make_scene`` frames (a 100×80 mm board at ~1.5 m held in a hand of
spheres, 1.5 mm depth noise, 2 % dropped pixels, 5 % flying pixels); the ``*_hand_0.9m_*`` and
``*_hand_1.5m_*`` keys on ``make_hand_scene`` frames (issue 18: a rounded palm, thumb and finger
pinching a random 60–160 × 50–120 mm board at a random tilt, the camera 0.9 or 1.5 m away,
Kinect-like noise 1.5 mm·z², full frames with a far wall; grasp truth the far-edge rule on the
board's part inside the AoI); the ``*_adult_hand_*`` keys on ``make_adult_hand_scene`` frames
(issue 17: an adult's flat palm, the thumb on the board and the fingers curled under it, the
board's plane 4–5 cm from the palm centre, statures 1.50–1.95 m, left and right hands, a
100×80 mm board, the camera 0.9–1.5 m away, full frames). Open3D: full-frame ``PointCloud.create_from_depth_image`` → AoI crop with
an ``AxisAlignedBoundingBox`` → ``segment_plane(0.005, 3, 1000)`` → ``KDTreeFlann`` nearest
inlier to the paper's projected extended point. Errors are against the analytic truth.

``ours_first_update_s`` is the process's first update, which loads the compiled kernels
(or compiles them, ~10 s, when numba's cache next to the ``perception/_*_kernels.py`` modules is empty).

Writes ``bench/results/perception.json``. Open3D is optional (``pip install open3d``; needs
Debian's ``libusb-1.0-0``); without it the Open3D keys are null.

``--baseline REV`` also times the ``perception/`` package of git revision ``REV`` (exported
into a temporary folder as ``perception_baseline``) on the same frames, the runners of each
frame in every order in turn (whichever runs right after another finds the frame in the CPU's
caches: an identical copy of ours, always run second, measured 15-22% faster): the
``baseline_*`` keys, ``speedup_*vs_baseline`` (its median over ours) and
``baseline_*differences`` (frames whose status, plane, target point count or grasp
differ from ours; 0 when the two compute the same).
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import datetime
import importlib
import itertools
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "perception"))

from synth import Scene, angle_deg, make_adult_hand_scene, make_hand_scene, make_scene  # noqa: E402

from perception import Box, Perceiver, PerceptionConfig, aoi_box  # noqa: E402

try:
    import open3d as o3d
except ImportError:  # optional extra
    o3d = None

SCENES = 40
REPEATS = 6  # every order of up to three runners once (measure's orders)
DISTANCES_M = (0.9, 1.5)
HAND_SCENES = 30  # per distance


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


def _aoi(cfg: PerceptionConfig, elbow: np.ndarray, hand: np.ndarray) -> Box:
    """The AoI the Perceiver crops for this (filter-free) skeleton."""
    return aoi_box(
        elbow,
        hand,
        cfg.aoi.size_m,
        cfg.aoi.offset_m,
        np.array(cfg.world_up),
        cfg.aoi.max_vertical_offset_m,
    )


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
    box = _aoi(cfg, skel.elbow, skel.hand)
    aabb = o3d.geometry.AxisAlignedBoundingBox(
        box.center - box.half_size, box.center + box.half_size
    )
    roi = cloud.crop(aabb)
    model, inliers = roi.segment_plane(
        distance_threshold=cfg.ransac.threshold_m, ransac_n=3, num_iterations=1000
    )
    target = roi.select_by_index(inliers)
    n = np.asarray(model[:3])
    scale = np.linalg.norm(n)
    n, d = n / scale, model[3] / scale
    e = skel.elbow + cfg.grasp.extension_factor * (skel.hand - skel.elbow)
    q = e - (n @ e + d) * n
    tree = o3d.geometry.KDTreeFlann(target)
    _, idx, _ = tree.search_knn_vector_3d(q, 1)
    return n, np.asarray(target.points)[idx[0]]


def load_baseline(rev: str) -> ModuleType:
    """The ``perception/`` package of git revision ``rev``, imported as
    ``perception_baseline`` from a temporary folder (its own absolute imports renamed)."""
    folder = Path(tempfile.mkdtemp(prefix="perception_baseline_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    tar = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "perception"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=tar, check=True)
    package = folder / "perception_baseline"
    (folder / "perception").rename(package)
    for path in package.glob("*.py"):
        text = re.sub(r"\b(from|import) perception\b", r"\1 perception_baseline", path.read_text())
        path.write_text(text)
    sys.path.insert(0, str(folder))
    return importlib.import_module("perception_baseline")


def _as_baseline(value: object, baseline: ModuleType) -> object:
    """``value`` (a config, a frame, a skeleton, their fields) as the baseline package's
    types (the fields the baseline's class has)."""
    cls = type(value)
    if dataclasses.is_dataclass(value) and cls.__module__.startswith("perception."):
        module = importlib.import_module(cls.__module__.replace("perception", baseline.__name__, 1))
        target = getattr(module, cls.__name__)
        known = {f.name for f in dataclasses.fields(target) if f.init}
        fields = {
            f.name: _as_baseline(getattr(value, f.name), baseline)
            for f in dataclasses.fields(value)
            if f.init and f.name in known
        }
        return target(**fields)
    return value


def _same_result(a: object, b: object) -> bool:
    """Whether two PerceptionResults agree: status, plane, target point count, grasp."""
    if a.status.name != b.status.name:  # type: ignore[attr-defined]
        return False
    if a.target_points.shape != b.target_points.shape:  # type: ignore[attr-defined]
        return False
    for name, attrs in (("plane", ("normal", "offset")), ("grasp", ("position", "rotation"))):
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None):
            return False
        if x is not None and not all(np.array_equal(getattr(x, f), getattr(y, f)) for f in attrs):
            return False
    return True


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def measure(
    scenes: list[Scene],
    cfg: PerceptionConfig,
    truth_in_aoi: bool,
    baseline: ModuleType | None = None,
) -> dict[str, list[float]]:
    """Interleaved timings and errors of ours, Open3D and the ``baseline`` package on
    ``scenes``."""
    perceiver = Perceiver(cfg)
    keys = ("ms", "n", "g", "o_ms", "o_n", "o_g", "b_ms", "b_diff")
    out: dict[str, list[float]] = {k: [] for k in keys}
    old = None
    inputs: list[tuple[object, object]] = []
    if baseline is not None:
        old = baseline.Perceiver(_as_baseline(cfg, baseline))
        inputs = [
            (_as_baseline(sc.frame, baseline), _as_baseline(sc.skeleton, baseline)) for sc in scenes
        ]
    for k, sc in enumerate(scenes):  # warm-up
        perceiver.reset()
        perceiver.update(sc.frame, sc.skeleton)
        if o3d is not None:
            open3d_pipeline(sc, cfg)
        if old is not None:
            old.reset()
            old.update(*inputs[k])
    results: dict[str, object] = {}  # this repeat's results, by runner
    for k, sc in enumerate(scenes):
        if truth_in_aoi:
            box = _aoi(cfg, sc.skeleton.elbow, sc.skeleton.hand)
            truth = sc.true_grasp_point_in(
                box, cfg.grasp.extension_factor, cfg.grasp.reach_margin_m
            )
        else:
            truth = sc.true_grasp_point(cfg.grasp.extension_factor, cfg.grasp.reach_margin_m)

        def run_ours(rep: int, sc: Scene = sc, truth: np.ndarray = truth) -> None:
            perceiver.reset()  # independent scenes: no filter state carried over
            t0 = time.perf_counter()
            result = perceiver.update(sc.frame, sc.skeleton)
            out["ms"].append((time.perf_counter() - t0) * 1e3)
            results["ours"] = result
            if rep == 0:
                if result.ok:
                    out["n"].append(angle_deg(result.plane.normal, sc.board.normal))
                    out["g"].append(float(np.linalg.norm(result.grasp.position - truth)) * 1e3)
                else:
                    print(f"ours: {result.status.name} on a scene (counted as inf error)")
                    out["n"].append(np.inf)
                    out["g"].append(np.inf)

        def run_baseline(rep: int, k: int = k) -> None:
            assert old is not None
            old.reset()
            t0 = time.perf_counter()
            results["baseline"] = old.update(*inputs[k])
            out["b_ms"].append((time.perf_counter() - t0) * 1e3)

        def run_open3d(rep: int, sc: Scene = sc, truth: np.ndarray = truth) -> None:
            t0 = time.perf_counter()
            normal, grasp = open3d_pipeline(sc, cfg)
            out["o_ms"].append((time.perf_counter() - t0) * 1e3)
            if rep == 0:
                out["o_n"].append(angle_deg(normal, sc.board.normal))
                out["o_g"].append(float(np.linalg.norm(grasp - truth)) * 1e3)

        runners = [run_ours]
        if old is not None:
            runners.append(run_baseline)
        if o3d is not None:
            runners.append(run_open3d)
        # The runner that goes right after another finds the frame in the CPU's caches (run
        # second, an identical copy of ours measured 15-22% faster): the repeats take every
        # order of the runners in turn, so each follows each other equally often.
        orders = list(itertools.permutations(runners))
        for rep in range(REPEATS):
            for run in orders[rep % len(orders)]:
                run(rep)
            if old is not None and rep == 0:
                out["b_diff"].append(
                    0.0 if _same_result(results["ours"], results["baseline"]) else 1.0
                )
    return out


def summary(m: dict[str, list[float]], prefix: str = "") -> dict[str, object]:
    """The JSON keys of one measurement, named with ``prefix``."""
    p = prefix
    res: dict[str, object] = {
        f"ours_{p}median_ms": percentile(m["ms"], 50),
        f"ours_{p}p99_ms": percentile(m["ms"], 99),
        f"open3d_{p}median_ms": percentile(m["o_ms"], 50) if m["o_ms"] else None,
        f"open3d_{p}p99_ms": percentile(m["o_ms"], 99) if m["o_ms"] else None,
        f"speedup_{p}vs_open3d": None,
        f"ours_{p}normal_err_deg": float(np.median(m["n"])),
        f"ours_{p}grasp_err_mm": float(np.median(m["g"])),
        f"ours_{p}normal_err_p95_deg": percentile(m["n"], 95),
        f"ours_{p}grasp_err_p95_mm": percentile(m["g"], 95),
        f"open3d_{p}normal_err_deg": float(np.median(m["o_n"])) if m["o_n"] else None,
        f"open3d_{p}grasp_err_mm": float(np.median(m["o_g"])) if m["o_g"] else None,
        f"open3d_{p}normal_err_p95_deg": percentile(m["o_n"], 95) if m["o_n"] else None,
        f"open3d_{p}grasp_err_p95_mm": percentile(m["o_g"], 95) if m["o_g"] else None,
    }
    if m["o_ms"]:
        res[f"speedup_{p}vs_open3d"] = percentile(m["o_ms"], 50) / percentile(m["ms"], 50)
    if m["b_ms"]:
        res[f"baseline_{p}median_ms"] = percentile(m["b_ms"], 50)
        res[f"baseline_{p}p99_ms"] = percentile(m["b_ms"], 99)
        res[f"speedup_{p}vs_baseline"] = percentile(m["b_ms"], 50) / percentile(m["ms"], 50)
        res[f"baseline_{p}differences"] = int(sum(m["b_diff"]))
    return res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="also time perception/ of this git revision on the same frames",
    )
    args = parser.parse_args()
    baseline = load_baseline(args.baseline) if args.baseline else None
    cfg = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
    scenes = [make_scene(seed, dropout=0.02, flying_pixels=0.05) for seed in range(SCENES)]
    if o3d is not None:
        o3d.utility.random.seed(0)
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    # The first update loads the compiled kernels (numba's on-disk cache; compiles them
    # when there is none yet): a once-per-process cost, reported, not part of the latency.
    t0 = time.perf_counter()
    Perceiver(cfg).update(scenes[0].frame, scenes[0].skeleton)
    first_update_s = time.perf_counter() - t0
    base = measure(scenes, cfg, truth_in_aoi=False, baseline=baseline)
    out: dict[str, object] = summary(base)
    # Rounded-palm hand scenes (issue 18) at each camera distance, full frames with a far
    # wall, Kinect-like noise 1.5 mm z^2, random 60-160 x 50-120 mm boards and tilts.
    for dist in DISTANCES_M:
        hand = [
            make_hand_scene(1000 + s, camera_distance_m=dist, window_only=False)
            for s in range(HAND_SCENES)
        ]
        out.update(
            summary(measure(hand, cfg, truth_in_aoi=True, baseline=baseline), f"hand_{dist:.1f}m_")
        )
    # Adult hands (issue 17): statures 1.50-1.95 m, every third one left-handed.
    rng = np.random.default_rng(17)
    adult = [
        make_adult_hand_scene(
            2000 + s, float(rng.uniform(1.50, 1.95)), left=s % 3 == 2, window_only=False
        )
        for s in range(HAND_SCENES)
    ]
    out.update(summary(measure(adult, cfg, truth_in_aoi=True, baseline=baseline), "adult_hand_"))
    out.update(
        {
            "ours_first_update_s": first_update_s,
            "open3d_version": o3d.__version__ if o3d is not None else None,
            "baseline_rev": args.baseline,
            "frames": len(base["ms"]),
            "hand_frames_per_distance": HAND_SCENES * REPEATS,
            "machine": machine(),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
    )
    if o3d is None:
        print("note: open3d is not importable; its figures are null (pip install open3d)")
    for key, value in out.items():
        print(f"{key:36s} {value:.3f}" if isinstance(value, float) else f"{key:36s} {value}")
    path = ROOT / "bench" / "results" / "perception.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
