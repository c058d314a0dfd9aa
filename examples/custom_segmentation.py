"""Swap in your own board segmentation and compare success rates with the default.

The paper's segmentation heuristic (RANSAC plane, keep the inliers) "can be easily swapped
out". In ``perception`` it is one function, :func:`perception.segment_board` (RANSAC plane,
the largest *image-connected* component of the inliers, a trimmed refit). Any function
``(cloud, config, rng) -> (N,) bool mask | None`` can take its place:
``Perceiver(config, segmenter=my_function)``; the plane, the plane filter and the grasp are
then computed from your board points, and the step's time is ``timings_ms["custom_segment"]``.

The replacement shown, :func:`euclidean_segmentation`, keeps the largest cluster of RANSAC
inliers connected in *3D* (points closer than 6 mm, via a k-d tree) instead of on the image
grid.

    python examples/custom_segmentation.py                       # 3 seeds of nominal, both ways
    python examples/custom_segmentation.py --scenario boards --episodes 10

Episodes are built with ``jarvis_mj.episode.loop.build_episode`` and the perceiver replaced before
``episode.run()``; the same seeds run with both perceivers, so only the segmentation differs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; before mujoco is imported

from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from jarvis_mj.batch.evaluate import wilson_interval
from jarvis_mj.episode.loop import build_episode
from perception import (
    AoiCloud,
    Perceiver,
    PerceptionConfig,
    Segmenter,
    fit_plane_ransac,
)

CLUSTER_RADIUS_M = 0.006


def euclidean_segmentation(
    cloud: AoiCloud, config: PerceptionConfig, rng: np.random.Generator
) -> np.ndarray | None:
    """RANSAC plane, then the largest 3D-connected cluster of its inliers (k-d tree)."""
    fit = fit_plane_ransac(
        cloud.points,
        config.ransac.threshold_m,
        config.ransac.max_iterations,
        config.ransac.confidence,
        rng,
        config.ransac.batch_size,
        config.ransac.score_points,
    )
    if fit is None:
        return None
    inliers = np.flatnonzero(fit.inliers)
    pts = cloud.points[inliers]
    pairs = cKDTree(pts).query_pairs(CLUSTER_RADIUS_M, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=bool), (pairs[:, 0], pairs[:, 1])), shape=(len(pts),) * 2
    )
    _, labels = connected_components(graph, directed=False)
    mask = np.zeros(cloud.points.shape[0], dtype=bool)
    mask[inliers[labels == np.argmax(np.bincount(labels))]] = True
    return mask


def run(scenario: str, seed: int, segment: Segmenter | None, time_limit: float | None) -> bool:
    """One episode; ``segment=None`` keeps the default perceiver. Returns success."""
    episode = build_episode(scenario, seed)
    if time_limit is not None:
        episode.spec = dataclasses.replace(episode.spec, time_limit_s=time_limit)
    if segment is not None:
        # Same config and the same seeded RANSAC stream as the default perceiver got.
        old = episode.perceiver
        episode.perceiver = Perceiver(old.config, rng=old.rng, segmenter=segment)
    return episode.run().success


def main(argv: list[str] | None = None) -> int:
    """Run the same seeds with the default and the custom segmentation; print both rates."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="nominal", help="built-in name or a .toml file")
    ap.add_argument("--episodes", type=int, default=3, help="seeds 0 .. N-1")
    ap.add_argument("--time-limit", type=float, help="cut episodes short [s of sim time]")
    args = ap.parse_args(argv)

    rows = []
    for name, segment in (("default", None), ("euclidean", euclidean_segmentation)):
        t0 = time.perf_counter()
        wins = [run(args.scenario, s, segment, args.time_limit) for s in range(args.episodes)]
        k, n = sum(wins), len(wins)
        lo, hi = wilson_interval(k, n)
        rows.append((name, k, n, lo, hi, time.perf_counter() - t0))
    print(f"{args.scenario}, seeds 0-{args.episodes - 1}:")
    print("segmentation  success        95% CI      wall [s]")
    for name, k, n, lo, hi, wall in rows:
        print(
            f"{name:12s}  {k}/{n} ({100 * k / n:3.0f}%)  {100 * lo:3.0f}-{100 * hi:3.0f}%  {wall:8.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
