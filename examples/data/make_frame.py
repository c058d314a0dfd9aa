"""Regenerate ``examples/data/kinect_frame.npz`` from a real rendered episode frame.

Runs ``nominal`` seed 0 until perception reports OK on a frame taken after the offer has
settled (``--after-s``, 2 s of sim time by default), then saves that frame
as a real Kinect user would have it: what the sensor and the skeleton tracker delivered, and
the calibration. Keys of the .npz:

* ``depth_mm`` (H, W) uint16: z-depth in millimetres, 0 = no return (Kinect-native);
* ``intrinsics`` (6,) float64: fx, fy, cx, cy [px], width, height [px];
* ``world_from_camera`` (4, 4) float64: the OpenCV optical frame (x right, y down, z forward)
  in the world frame;
* ``elbow``, ``hand`` (3,) float64: the tracker's (noisy) points, world frame [m];
* ``robot_reference`` (3,) float64: the robot base, what the "offered" cue measures to [m];
* ``stamp_s`` float64: capture time [s].

    python examples/data/make_frame.py [--out examples/data/kinect_frame.npz]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; before mujoco is imported

from jarvis_mj.episode.loop import build_episode
from perception import Status

HERE = Path(__file__).resolve().parent


class _Captured(Exception):
    """Raised by the observer to stop the episode once the frame is taken."""


class _FirstOkFrame:
    """Episode observer: keep the first OK frame from ``after_s`` on, then stop the episode."""

    def __init__(self, after_s: float) -> None:
        self.after_s = after_s
        self.saved: dict[str, Any] | None = None

    def on_start(self, episode: Any) -> None:
        """Nothing to do at the start."""

    def on_event(self, episode: Any, text: str) -> None:
        """Events are not needed here."""

    def on_end(self, episode: Any, result: Any) -> None:
        """The episode ended without an OK frame; ``saved`` stays None."""

    def on_cycle(self, episode: Any, frame: Any, result: Any, command: Any) -> None:
        """Save the frame (and the raw skeleton read with it) on the first OK result."""
        if frame is None or result is None or result.status is not Status.OK:
            return
        if frame.stamp_s < self.after_s:
            return
        k, skel = frame.intrinsics, episode.last_skeleton
        depth_mm = np.nan_to_num(frame.depth_m * 1000.0, nan=0.0, posinf=0.0, neginf=0.0)
        self.saved = {
            "depth_mm": np.clip(np.round(depth_mm), 0, 65535).astype(np.uint16),
            "intrinsics": np.array([k.fx, k.fy, k.cx, k.cy, k.width, k.height], dtype=np.float64),
            "world_from_camera": np.asarray(frame.world_from_camera, dtype=np.float64),
            "elbow": np.asarray(skel.elbow, dtype=np.float64),
            "hand": np.asarray(skel.hand, dtype=np.float64),
            "robot_reference": np.asarray(episode.perceiver.config.robot_reference),
            "stamp_s": np.float64(frame.stamp_s),
        }
        raise _Captured


def main(argv: list[str] | None = None) -> int:
    """Render the frame and write the .npz (compressed)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=HERE / "kinect_frame.npz")
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--after-s", type=float, default=2.0, help="earliest frame time [s]")
    args = ap.parse_args(argv)

    episode = build_episode(args.scenario, args.seed, sensing="full")  # the whole image
    grab = _FirstOkFrame(args.after_s)
    try:
        episode.run(grab)
    except _Captured:
        episode.camera.close()
    if grab.saved is None:
        raise SystemExit("perception never reported OK in this episode; try another seed")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **grab.saved)
    print(
        f"{args.out}: {args.out.stat().st_size / 1024:.0f} KiB, t = {grab.saved['stamp_s']:.2f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
