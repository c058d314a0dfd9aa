"""Run the perception module on a saved depth frame: no simulator, as with a real Kinect.

``perception`` needs no simulator (numpy, scipy, numba); all it needs is a depth image with
the camera's calibration and the skeleton tracker's elbow and hand for the same instant. This script loads them from
``examples/data/kinect_frame.npz`` (a frame rendered once by ``examples/data/make_frame.py``;
replace it with your own sensor's data in the same layout) and prints what perception found.

    python examples/kinect_frame.py [--frame PATH.npz]

With a live Kinect, build the same ``DepthFrame`` and ``Skeleton`` from each sensor callback and
call ``perceiver.update`` on every frame: the skeleton and plane filters carry across frames.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

# Only the perception package: this script never imports mujoco or the simulator.
from perception import (
    CameraIntrinsics,
    DepthFrame,
    Perceiver,
    PerceptionConfig,
    PerceptionResult,
    Skeleton,
)

DEFAULT_FRAME = Path(__file__).resolve().parent / "data" / "kinect_frame.npz"


def load_frame(path: Path) -> tuple[DepthFrame, Skeleton, np.ndarray]:
    """The depth frame, the skeleton and the robot reference point saved in ``path``."""
    data = np.load(path)
    fx, fy, cx, cy, width, height = data["intrinsics"].tolist()
    intrinsics = CameraIntrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=int(width), height=int(height))
    stamp = float(data["stamp_s"])
    frame = DepthFrame(
        # A Kinect delivers uint16 millimetres with 0 = no return; perception wants float32
        # meters (0 still means no return).
        depth_m=data["depth_mm"].astype(np.float32) / 1000.0,
        intrinsics=intrinsics,
        world_from_camera=data["world_from_camera"],  # your extrinsic calibration
        stamp_s=stamp,
    )
    skeleton = Skeleton(elbow=data["elbow"], hand=data["hand"], stamp_s=stamp)
    return frame, skeleton, data["robot_reference"]


def perceive(path: Path = DEFAULT_FRAME) -> PerceptionResult:
    """Run a fresh :class:`perception.Perceiver` on the saved frame."""
    frame, skeleton, robot_reference = load_frame(path)
    # robot_reference: the point the "hand offered" cue measures to (the robot base), world [m].
    perceiver = Perceiver(PerceptionConfig(robot_reference=tuple(robot_reference)))
    return perceiver.update(frame, skeleton)


def main(argv: list[str] | None = None) -> int:
    """Print the status, the board plane and the grasp frame."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--frame", type=Path, default=DEFAULT_FRAME, help="an .npz as make_frame.py writes"
    )
    args = ap.parse_args(argv)

    result = perceive(args.frame)
    np.set_printoptions(precision=3, suppress=True)
    print(f"status: {result.status.name}")
    print(
        f"AoI points: {result.aoi_points.shape[0]}, board points: {result.target_points.shape[0]}"
    )
    if result.forearm is not None:
        print(f"forearm capsule: elbow {result.forearm.p0} -> hand {result.forearm.p1} m")
    if result.plane is not None:
        print(f"plane normal: {result.plane.normal}, offset {result.plane.offset:.3f} m")
    if result.grasp is not None:
        print(f"grasp position: {result.grasp.position} m (world)")
        print("grasp rotation (columns = grasp x (closing), y, z (approach) in world):")
        print(result.grasp.rotation)
    print(f"time: {result.timings_ms.get('total', float('nan')):.2f} ms")
    return 0 if result.grasp is not None else 1


if __name__ == "__main__":
    raise SystemExit(main())
