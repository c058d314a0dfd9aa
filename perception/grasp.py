"""Grasp frame (paper §4.3, eqs. 2–7), with the loose ends made exact.

* eq. 2, x = n̂: the plane normal's sign is fixed so that x points toward the camera,
  ``x · (camera_origin − centroid) > 0`` (any consistent rule would do; the camera sees
  the board's front face, so this one never flips while the board is visible).
* eq. 3, z = v̂_eh: the elbow→hand direction is *not* in general orthogonal to the
  normal, which the paper silently assumes. Here z is its Gram–Schmidt component
  orthogonal to x. Named fallback when the forearm is within ``_MIN_IN_PLANE``
  (sin ≈ 0.1, i.e. ~6°) of the normal: z is the in-plane direction from the hand
  (projected on the plane) to the board centroid — "away from the hand"; if that too is
  undefined, the in-plane direction closest to the world axis least aligned with x.
* eq. 4, y = z × x, so the rotation [x y z] is orthonormal with det +1.
* eqs. 5–7: the "extended vector" is the *point* ``e* = elbow + k · (hand − elbow)``
  (k = ``grasp.extension_factor`` = 1.5), projected onto the plane (eq. 6 projects a direction,
  which only makes sense for a plane through the origin). Departure implied by "a
  constant that assures its end will reach beyond the edge": with a short forearm or a
  large board, 1.5× may end inside the board and eq. 7 would return an interior point,
  so the query is moved along the elbow→hand line to at least
  ``hand + min_reach_m · v̂_eh`` (the caller passes the AoI's far reach,
  ``aoi.offset_m + aoi.size_m``), which is beyond any board inside the AoI.
* eq. 7, nearest target point: computed by one exact O(M) argmin instead of a k-d tree
  (one query does not amortise a tree build; the result is identical — the tests check
  it against ``scipy.spatial.cKDTree``). Departure: the chosen point is then projected
  onto the fitted plane, removing its depth noise along the normal.
"""

from __future__ import annotations

import math

import numpy as np

from perception import _grasp_kernels
from perception.errors import PerceptionError
from perception.types import Box, CameraIntrinsics, GraspFrame, Plane, points_view, vector_view

__all__ = [
    "clamp_grasp",
    "grasp_axes",
    "grasp_frame",
    "grasp_frame_unchecked",
    "grasp_point",
    "grasp_query_point",
    "half_pixel_m",
    "nearest_point_grasp_unchecked",
    "refine_grasp_unchecked",
    "slide_onto_plane",
]

_MIN_IN_PLANE = 0.1  # |in-plane component| of v̂_eh below which the fallback is used


def _transform(t: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(t, dtype=np.float64)
    if arr.shape != (4, 4):
        raise PerceptionError(f"world_from_camera must be a (4, 4) array; got {arr.shape}")
    return arr


def _targets(points: np.ndarray) -> np.ndarray:
    return points_view("target_points", points, 1)


def grasp_axes(
    normal: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    camera_origin: np.ndarray,
    centroid: np.ndarray,
) -> np.ndarray:
    """Rotation (3, 3) with columns x (toward-camera normal), y = z × x, z (forearm in plane).

    Args:
        normal: (3,) plane normal (either sign).
        elbow, hand: (3,) skeleton points [m], distinct.
        camera_origin: (3,) camera position in the world [m] (fixes the normal's sign).
        centroid: (3,) board centroid [m] (sign rule and fallback direction).
    """
    return _grasp_kernels.grasp_axes(
        vector_view("normal", normal),
        vector_view("elbow", elbow),
        vector_view("hand", hand),
        vector_view("camera_origin", camera_origin),
        vector_view("centroid", centroid),
        _MIN_IN_PLANE,
    )


def grasp_query_point(
    plane: Plane,
    elbow: np.ndarray,
    hand: np.ndarray,
    z_axis: np.ndarray,
    target_points: np.ndarray,
    extension_factor: float,
    margin_m: float,
) -> np.ndarray:
    """Eqs. 5–6 with a guaranteed reach: (3,) query point on ``plane`` [m].

    ``e* = elbow + extension_factor · (hand − elbow)`` is projected onto the plane; if some
    target point (M, 3) lies beyond it along the in-plane grasp ``z_axis`` (3,), the query
    is moved along ``z_axis`` to ``margin_m`` [m] beyond the furthest one.
    """
    return _grasp_kernels.grasp_query_point(
        plane.normal,
        plane.offset,
        vector_view("elbow", elbow),
        vector_view("hand", hand),
        vector_view("z_axis", z_axis),
        _targets(target_points),
        extension_factor,
        margin_m,
    )


_MIN_RAY_SINE = math.sin(math.radians(10.0))
_MAX_EDGE_CORRECTION_M = 0.004


def slide_onto_plane(plane: Plane, points: np.ndarray, camera_origin: np.ndarray) -> np.ndarray:
    """Move each of ``points`` (N, 3) along its camera ray onto ``plane``; (N, 3) [m].

    Depth noise displaces a point along its ray, so this removes it exactly; orthogonal
    projection would leave an in-plane error of σ · tan(view angle).
    """
    return _grasp_kernels.slide_points(
        points_view("points", points),
        plane.normal,
        plane.offset,
        vector_view("camera_origin", camera_origin),
        _MIN_RAY_SINE,
    )


def half_pixel_m(
    point: np.ndarray,
    direction: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
) -> float:
    """Half the spacing [m] of pixel-lattice lines parallel to an edge at ``point`` (3,)
    whose outward normal is ``direction`` (3,) — the mean inward offset of the outermost
    pixel sample of that edge."""
    return _grasp_kernels.half_pixel_m(
        vector_view("point", point),
        vector_view("direction", direction),
        _transform(world_from_camera),
        intrinsics.fx,
        intrinsics.fy,
    )


def grasp_point(
    plane: Plane,
    target_points: np.ndarray,
    query: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
    band_m: float,
) -> np.ndarray:
    """Eq. 7 made well-conditioned: (3,) grasp point on ``plane`` [m].

    From a query beyond an edge, every edge point within a pixel or two of the true
    nearest point is almost equally near, so the paper's single nearest point jitters
    along the edge by millimetres to centimetres and sits on average half a pixel inside
    the edge. Here: (1) the target points (M, 3) are slid along their camera rays onto the
    plane (no depth noise); (2) the nearest one ``p0`` is found by exact argmin;
    (3) the points within ``d0 + band_m`` of the query (a short stretch of the facing
    edge, centred on the foot of the perpendicular) give the position *along* the edge
    (their mean), ``p0`` gives the position *across* it; (4) the result is moved outward
    by half a pixel footprint (the mean inward offset of the outermost sample).
    """
    return _grasp_kernels.grasp_point(
        plane.normal,
        plane.offset,
        _targets(target_points),
        vector_view("query", query),
        _transform(world_from_camera),
        intrinsics.fx,
        intrinsics.fy,
        band_m,
        _MIN_RAY_SINE,
        _MAX_EDGE_CORRECTION_M,
    )


def grasp_frame(
    plane: Plane,
    target_points: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
    extension_factor: float = 1.5,
    reach_margin_m: float = 0.01,
    edge_band_m: float = 0.003,
) -> GraspFrame:
    """Grasp frame (eqs. 2–7) on the board edge facing away from the hand.

    Args:
        plane: the board plane.
        target_points: (M ≥ 1, 3) board points [m].
        elbow, hand: (3,) skeleton points [m], distinct.
        world_from_camera: (4, 4) camera pose (sign of the normal, ray slide).
        intrinsics: camera intrinsics (pixel footprint).
        extension_factor: k of eq. 5.
        reach_margin_m: least reach of the query beyond the board along z [m].
        edge_band_m: width of the edge band averaged for the grasp point [m].
    """
    target_points = _targets(target_points)
    centroid = np.ones(target_points.shape[0]) @ target_points / target_points.shape[0]
    return grasp_frame_unchecked(
        plane,
        target_points,
        centroid,
        vector_view("elbow", elbow),
        vector_view("hand", hand),
        _transform(world_from_camera),
        intrinsics,
        extension_factor,
        reach_margin_m,
        edge_band_m,
    )


def grasp_frame_unchecked(
    plane: Plane,
    target_points: np.ndarray,
    centroid: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
    extension_factor: float,
    reach_margin_m: float,
    edge_band_m: float,
    stride: int = 1,
) -> GraspFrame:
    """Fast path of :func:`grasp_frame` that skips every input check and takes the board
    ``centroid`` (3,) [m] already computed (the Perceiver has it for the plane filter).
    ``stride``: pixels between the target points' samples (:attr:`perception.aoi.AoiCloud.stride`);
    the edge point's outward correction is half a sample's footprint.

    The caller guarantees float64 arrays of the shapes :func:`grasp_frame` checks:
    ``target_points`` (M ≥ 1, 3), ``elbow``, ``hand`` and ``centroid`` (3,) (the mean of
    ``target_points``, :func:`perception.ransac.centroid_unchecked`, as :func:`grasp_frame`
    computes it), ``world_from_camera`` (4, 4). Wrong shapes are not caught and may crash
    the compiled code. Other arguments and the result as :func:`grasp_frame`.
    """
    rotation, position = _grasp_kernels.grasp_frame(
        plane.normal,
        plane.offset,
        target_points,
        centroid,
        elbow,
        hand,
        world_from_camera,
        intrinsics.fx / stride,
        intrinsics.fy / stride,
        extension_factor,
        reach_margin_m,
        edge_band_m,
        _MIN_IN_PLANE,
        _MIN_RAY_SINE,
        _MAX_EDGE_CORRECTION_M,
    )
    return GraspFrame(position=position, rotation=rotation)


def nearest_point_grasp_unchecked(
    plane: Plane,
    target_points: np.ndarray,
    centroid: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    world_from_camera: np.ndarray,
    extension_factor: float,
) -> GraspFrame:
    """The paper's eq. 7 verbatim (``PerceptionConfig.grasp.rule = "nearest_point"``): the
    axes of :func:`grasp_axes`, the position the target point (M ≥ 1, 3) nearest the
    extended point ``elbow + extension_factor · (hand − elbow)`` projected onto ``plane``.

    No reach guarantee (with a short forearm or a long board the query ends inside the
    board and an interior point comes back) and no conditioning (the nearest sample, with
    its depth noise). Inputs unchecked, as :func:`grasp_frame_unchecked`.
    """
    rotation, position = _grasp_kernels.nearest_point_grasp(
        plane.normal,
        plane.offset,
        target_points,
        centroid,
        elbow,
        hand,
        world_from_camera,
        extension_factor,
        _MIN_IN_PLANE,
    )
    return GraspFrame(position=position, rotation=rotation)


def refine_grasp_unchecked(
    grasp: GraspFrame,
    plane: Plane,
    target_points: np.ndarray,
    local_points: np.ndarray,
    elbow: np.ndarray,
    hand: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
    extension_factor: float,
    reach_margin_m: float,
    edge_band_m: float,
) -> GraspFrame:
    """The far-edge grasp found on strided ``target_points`` (M, 3), its edge point found
    again among ``local_points`` (K ≥ 1, 3) [m], the board's points at full resolution
    around it (:func:`perception.aoi.crop_near_unchecked`, kept within the plane's slab).

    Coarse to fine: the axes do not depend on the sampling; the query point reaches beyond
    both sets' far edge (eqs. 5–6); the edge point, the edge band's mean and the half-pixel
    correction (now of one pixel, not one sample) come from the full-resolution points,
    as :func:`grasp_frame` with every pixel would give them. Inputs unchecked, as
    :func:`grasp_frame_unchecked`.
    """
    z_axis = np.ascontiguousarray(grasp.rotation[:, 2])
    query = _grasp_kernels.grasp_query_point(
        plane.normal,
        plane.offset,
        elbow,
        hand,
        z_axis,
        np.concatenate((target_points, local_points)),
        extension_factor,
        reach_margin_m,
    )
    position = _grasp_kernels.grasp_point(
        plane.normal,
        plane.offset,
        local_points,
        query,
        world_from_camera,
        intrinsics.fx,
        intrinsics.fy,
        edge_band_m,
        _MIN_RAY_SINE,
        _MAX_EDGE_CORRECTION_M,
    )
    return GraspFrame(position=position, rotation=grasp.rotation)


def clamp_grasp(grasp: GraspFrame, box: Box) -> GraspFrame:
    """``grasp`` with its position clamped into ``box`` (the AoI).

    The far-edge rule moves the edge point half a pixel footprint outward and slides points
    along their rays onto the plane, so a board edge on (or cut by) an AoI face can give a
    point up to a few millimetres outside the box; nothing the camera saw of the board lies
    there. Returns ``grasp`` itself when its position is inside.
    """
    c, h, p = box.center.tolist(), box.half_size.tolist(), grasp.position.tolist()
    if all(abs(p[i] - c[i]) <= h[i] for i in range(3)):  # inside (boundary included)
        return grasp
    lo = box.center - box.half_size
    hi = box.center + box.half_size
    return GraspFrame(
        position=np.minimum(np.maximum(grasp.position, lo), hi), rotation=grasp.rotation
    )
