"""Value types: validation messages, exports, and the no-mujoco/rerun rule."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from synth import INTRINSICS

import perception
from perception import (
    Box,
    CameraIntrinsics,
    DepthFrame,
    GraspFrame,
    PerceptionError,
    PerceptionResult,
    Plane,
    Skeleton,
    Status,
)

ROOT = Path(__file__).resolve().parents[2]


def test_the_design_names_are_exported() -> None:
    # That every exported name resolves is tests/test_exports.py's.
    for name in (
        "Perceiver",
        "PerceptionConfig",
        "DepthFrame",
        "CameraIntrinsics",
        "Skeleton",
        "PerceptionResult",
        "Status",
        "Capsule",
        "Box",
        "Plane",
        "GraspFrame",
        "Sphere",
    ):
        assert name in perception.__all__


def test_perception_never_imports_mujoco_or_rerun() -> None:
    code = (
        "import sys, perception\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'rerun'))\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(ROOT), "PATH": ""},
        check=False,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_perception_error_is_value_error() -> None:
    assert issubclass(PerceptionError, ValueError)


def test_depth_frame_wrong_shape_names_argument_and_shape() -> None:
    with pytest.raises(ValueError, match=r"depth_m must be a \(480, 640\) float32.*\(10,\)"):
        DepthFrame(np.zeros(10), INTRINSICS, np.eye(4), 0.0)


def test_depth_frame_wrong_dtype() -> None:
    with pytest.raises(ValueError, match=r"depth_m .*float32.*float64"):
        DepthFrame(np.zeros((480, 640)), INTRINSICS, np.eye(4), 0.0)


def test_depth_frame_transform_checked() -> None:
    depth = np.zeros((480, 640), np.float32)
    with pytest.raises(ValueError, match=r"world_from_camera must be a \(4, 4\) float64"):
        DepthFrame(depth, INTRINSICS, np.eye(3), 0.0)
    with pytest.raises(ValueError, match="world_from_camera"):
        DepthFrame(depth, INTRINSICS, np.eye(4, dtype=np.float32), 0.0)
    with pytest.raises(ValueError, match="rotation"):
        DepthFrame(depth, INTRINSICS, np.diag([2.0, 1, 1, 1]), 0.0)


def test_intrinsics_validated() -> None:
    with pytest.raises(ValueError, match="fx"):
        CameraIntrinsics(fx=0.0, fy=1.0, cx=0.0, cy=0.0, width=2, height=2)
    with pytest.raises(ValueError, match="width"):
        CameraIntrinsics(fx=1.0, fy=1.0, cx=0.0, cy=0.0, width=0, height=2)


def test_skeleton_shape_checked_nan_allowed() -> None:
    with pytest.raises(ValueError, match=r"elbow must be a \(3,\)"):
        Skeleton(elbow=np.zeros(2), hand=np.zeros(3), stamp_s=0.0)
    with pytest.raises(ValueError, match=r"hand must be a \(3,\)"):
        Skeleton(elbow=np.zeros(3), hand=np.zeros((1, 3)), stamp_s=0.0)
    s = Skeleton(elbow=[np.nan] * 3, hand=[0, 0, 0], stamp_s=0.0)
    assert not s.tracked


def test_value_types() -> None:
    box = Box(center=[0, 0, 0], half_size=[1, 2, 3])
    assert box.corners().shape == (8, 3)
    assert box.contains(np.array([[1, 2, 3], [1.1, 0, 0]])).tolist() == [True, False]
    plane = Plane(normal=[0, 0, 2], offset=-1.0, inlier_count=5)
    np.testing.assert_allclose(plane.normal, [0, 0, 1])
    np.testing.assert_allclose(plane.project([1, 2, 5]), [1, 2, 1])
    g = GraspFrame(position=[1, 2, 3], rotation=np.eye(3))
    assert g.world_from_grasp[2, 3] == 3
    r = PerceptionResult(status=Status.OK)
    assert r.ok and r.aoi_points.shape == (0, 3)
    assert not PerceptionResult(status=Status.NO_PLANE).ok


def test_the_pose_check_accepts_what_np_allclose_accepts() -> None:
    from scipy.spatial.transform import Rotation

    from perception import CameraIntrinsics, DepthFrame, PerceptionError

    k = CameraIntrinsics(fx=50.0, fy=50.0, cx=3.5, cy=2.5, width=8, height=6)
    depth = np.zeros((6, 8), dtype=np.float32)
    rng = np.random.default_rng(1)
    accepted = rejected = 0
    for i in range(600):
        t = np.eye(4)
        t[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        if i % 3 == 1:  # a little off orthonormal, on either side of the 1e-6 tolerance
            t[:3, :3] *= 1.0 + rng.uniform(-2e-6, 2e-6)
        if i % 5 == 2:
            t[:3, 0] *= -1.0  # a reflection
        if i % 7 == 3:
            t[3, rng.integers(0, 4)] += rng.uniform(-2e-5, 2e-5)
        rot = t[:3, :3]
        ok = (
            np.allclose(rot.T @ rot, np.eye(3), atol=1e-6)
            and np.linalg.det(rot) >= 0
            and np.allclose(t[3], [0.0, 0.0, 0.0, 1.0])
        )
        try:
            DepthFrame(depth_m=depth, intrinsics=k, world_from_camera=t, stamp_s=0.0)
            assert ok, t
            accepted += 1
        except PerceptionError:
            assert not ok, t
            rejected += 1
    assert accepted > 100 and rejected > 100
