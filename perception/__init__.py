"""Jarvis perception: forearm obstacle and board grasp from a depth frame and a skeleton.

numpy/scipy with numba-compiled inner loops, each stage's in a private module beside it
(``perception/_aoi_kernels.py``, ``_ransac_kernels.py``, ``_segment_kernels.py``,
``_grasp_kernels.py``; the shared decorator and rules in ``_jit.py``); never imports
mujoco or rerun, so it runs unchanged on a real sensor.
See ``perception/README.md`` for the paper → code map.
"""

from perception.aoi import AoiCloud, aoi_box, aoi_pixel_window, crop_aoi, project_points
from perception.config import (
    GRASP_RULES,
    AoiConfig,
    BoardConfig,
    FiltersConfig,
    ForearmConfig,
    GraspConfig,
    HandConfig,
    PerceptionConfig,
    RansacConfig,
    SensorConfig,
)
from perception.errors import PerceptionError
from perception.filters import PlaneFilter
from perception.grasp import grasp_axes, grasp_frame, grasp_point, grasp_query_point
from perception.perceiver import Perceiver
from perception.ransac import (
    PlaneFit,
    fit_plane_lstsq,
    fit_plane_ransac,
    fit_plane_trimmed,
    principal_axes,
)
from perception.segment import (
    BoardSegment,
    Segmenter,
    hand_tolerances,
    largest_component,
    planar_extent,
    segment_board,
)
from perception.skeleton import (
    SkeletonFilter,
    forearm_capsule,
    hand_length,
    hand_offered,
    hand_sphere,
    is_degenerate,
)
from perception.types import (
    Box,
    CameraIntrinsics,
    Capsule,
    DepthFrame,
    GraspFrame,
    PerceptionResult,
    Plane,
    Skeleton,
    Sphere,
    Status,
)

__all__ = [
    "GRASP_RULES",
    "AoiCloud",
    "AoiConfig",
    "BoardConfig",
    "BoardSegment",
    "Box",
    "CameraIntrinsics",
    "Capsule",
    "DepthFrame",
    "FiltersConfig",
    "ForearmConfig",
    "GraspConfig",
    "GraspFrame",
    "HandConfig",
    "Perceiver",
    "PerceptionConfig",
    "PerceptionError",
    "PerceptionResult",
    "Plane",
    "PlaneFilter",
    "PlaneFit",
    "RansacConfig",
    "Segmenter",
    "SensorConfig",
    "Skeleton",
    "SkeletonFilter",
    "Sphere",
    "Status",
    "aoi_box",
    "aoi_pixel_window",
    "crop_aoi",
    "fit_plane_lstsq",
    "fit_plane_ransac",
    "fit_plane_trimmed",
    "forearm_capsule",
    "grasp_axes",
    "grasp_frame",
    "grasp_point",
    "grasp_query_point",
    "hand_length",
    "hand_offered",
    "hand_sphere",
    "hand_tolerances",
    "is_degenerate",
    "largest_component",
    "planar_extent",
    "principal_axes",
    "project_points",
    "segment_board",
]
