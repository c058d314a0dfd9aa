"""``jarvis-mj perceive`` throughput (issue 32): reading a ROS 2 bag and perceiving every frame,
on one core.

The bags are the project's own: ``nominal`` seeds 0 and 1 exported with ``episode --mcap``, in
full sensing (every pixel of every 640 × 480 frame, as a real camera records them) as ``32FC1``
MCAP and as ``16UC1`` SQLite (rosbag2's default storage), and in window sensing (the pixels the
window sensor measured; NaN elsewhere) as ``32FC1`` MCAP, plus the committed test bag
(``tests/data/ros/nominal_seed0_32fc1.mcap``). Each bag is perceived ``REPEATS`` times in this
process, pinned to one core (``os.sched_setaffinity``; numba and BLAS held to one thread), with
the self-filter on; the figures are the median pass. A pass's time is reading every message
the perceiver needs (image decoding, TF, joint states) plus the self-filter and perception; the
one-time setup (the Perceiver, the robot's model) is reported apart. Goal: >= 100 frames a
second.

Writes ``bench/results/ros.json``: per bag ``{bag}_frames_per_s``, ``{bag}_read_median_ms``,
``{bag}_perceive_median_ms`` (self-filter and perception), ``{bag}_frames``,
``{bag}_mb_per_frame``, ``{bag}_setup_s``.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")

import datetime  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from loop import _machine  # noqa: E402

from jarvis_mj.episode.loop import build_episode  # noqa: E402
from jarvis_mj.ros.export import McapRecorder, Observers  # noqa: E402
from jarvis_mj.ros.perceive import BagPerception  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "ros.json"
REPEATS = 3
SEEDS = (0, 1)


def _size_mb(path: Path) -> float:
    files = [path] if path.is_file() else list(path.iterdir())
    return sum(p.stat().st_size for p in files) / 1e6


def make_bags(where: Path) -> dict[str, list[Path]]:
    """{bag kind: [one bag per seed]}, exported from ``nominal`` episodes."""
    bags: dict[str, list[Path]] = {
        "full_32fc1_mcap": [],
        "full_16uc1_sqlite": [],
        "window_32fc1_mcap": [],
    }
    for seed in SEEDS:
        full = build_episode("nominal", seed, sensing="full")
        a, b = where / f"full32_{seed}.mcap", where / f"full16_{seed}"
        full.run(Observers(McapRecorder(a), McapRecorder(b, "16UC1", storage="sqlite3")))
        bags["full_32fc1_mcap"].append(a)
        bags["full_16uc1_sqlite"].append(b)
        w = where / f"window32_{seed}.mcap"
        build_episode("nominal", seed).run(McapRecorder(w))
        bags["window_32fc1_mcap"].append(w)
    bags["committed_test_bag"] = [ROOT / "tests" / "data" / "ros" / "nominal_seed0_32fc1.mcap"]
    return bags


def measure(paths: list[Path]) -> dict[str, float]:
    passes, read, perceive, setup, frames, mb = [], [], [], [], 0, 0.0
    for _ in range(REPEATS):
        wall, n = 0.0, 0
        for path in paths:
            run = BagPerception(path)
            for _ in run.run():
                pass
            s = run.summary
            wall += s.wall_s
            n += s.frames
            read += s.read_ms[1:]  # the first frame loads the compiled kernels
            perceive += s.perceive_ms[1:]
            setup.append(s.setup_s)
        passes.append(n / wall)
        frames = n
    mb = sum(_size_mb(p) for p in paths) / frames
    return {
        "frames_per_s": float(np.median(passes)),
        "read_median_ms": float(np.median(read)),
        "perceive_median_ms": float(np.median(perceive)),
        "frames": float(frames),
        "mb_per_frame": mb,
        "setup_s": float(np.median(setup)),
    }


def main() -> None:
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    figures: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind, paths in make_bags(Path(tmp)).items():
            for key, value in measure(paths).items():
                figures[f"{kind}_{key}"] = value
    figures["repeats"] = REPEATS
    figures["cores_used"] = 1
    figures.update(_machine())
    figures["date"] = datetime.date.today().isoformat()
    for k, v in figures.items():
        print(f"{k:40s} {v}")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
