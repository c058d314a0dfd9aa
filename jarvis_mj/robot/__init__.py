"""What the robot knows of itself, from its own model at its measured joint state: the depth
self-filter (``self_filter``, testing the inflated ``primitives`` of its body) and the camera's
extrinsics check (``camera_check``: surface sampling, fit and monitor)."""

from __future__ import annotations

from jarvis_mj.robot.camera_check import (
    CameraCheck,
    CameraCheckConfig,
    CameraCheckResult,
    CameraMonitor,
    DepthReader,
    RobotSurface,
    pose_error,
)
from jarvis_mj.robot.primitives import (
    PRIMITIVE_KINDS,
    Primitives,
    check_primitives,
)
from jarvis_mj.robot.self_filter import (
    CAMERA_GEOM_GROUPS,
    RobotBody,
    SelfFilter,
)

__all__ = [
    "CAMERA_GEOM_GROUPS",
    "PRIMITIVE_KINDS",
    "CameraCheck",
    "CameraCheckConfig",
    "CameraCheckResult",
    "CameraMonitor",
    "DepthReader",
    "Primitives",
    "RobotBody",
    "RobotSurface",
    "SelfFilter",
    "check_primitives",
    "pose_error",
]
