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
  (k = ``extension_factor`` = 1.5), projected onto the plane (eq. 6 projects a direction,
  which only makes sense for a plane through the origin). Departure implied by "a
  constant that assures its end will reach beyond the edge": with a short forearm or a
  large board, 1.5× may end inside the board and eq. 7 would return an interior point,
  so the query is moved along the elbow→hand line to at least
  ``hand + min_reach_m · v̂_eh`` (the caller passes the AoI's far reach,
  ``aoi_offset_m + aoi_size_m``), which is beyond any board inside the AoI.
* eq. 7, nearest target point: computed by one exact O(M) argmin instead of a k-d tree
  (one query does not amortise a tree build; the result is identical — the tests check
  it against ``scipy.spatial.cKDTree``). Departure: the chosen point is then projected
  onto the fitted plane, removing its depth noise along the normal.
"""

from __future__ import annotations

import math

import numpy as np

from perception.types import CameraIntrinsics, GraspFrame, Plane

__all__ = [
    "grasp_axes",
    "grasp_frame",
    "grasp_point",
    "grasp_query_point",
    "half_pixel_m",
    "slide_onto_plane",
]

_MIN_IN_PLANE = 0.1  # |in-plane component| of v̂_eh below which the fallback is used


def _unit(v: np.ndarray) -> np.ndarray:
    return v / math.sqrt(v @ v)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two (3,) vectors (``np.cross`` costs ~10× more on one pair)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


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
    x = _unit(np.asarray(normal, float))
    if x @ (camera_origin - centroid) < 0.0:
        x = -x
    v = _unit(np.asarray(hand, float) - np.asarray(elbow, float))
    z = v - (v @ x) * x
    if math.sqrt(z @ z) < _MIN_IN_PLANE:
        z = centroid - hand
        z = z - (z @ x) * x
        if math.sqrt(z @ z) < 1e-9:
            axis = np.eye(3)[int(np.argmin(np.abs(x)))]
            z = axis - (axis @ x) * x
    z = _unit(z)
    y = _cross(z, x)
    rot = np.empty((3, 3))
    rot[:, 0] = x
    rot[:, 1] = y
    rot[:, 2] = z
    return rot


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
    elbow = np.asarray(elbow, float)
    query = plane.project(elbow + extension_factor * (np.asarray(hand, float) - elbow))
    beyond = float((target_points @ z_axis).max()) - float(query @ z_axis)
    if beyond > -margin_m:
        query = query + (beyond + margin_m) * z_axis
    return query


_MIN_RAY_SINE = math.sin(math.radians(10.0))
_MAX_EDGE_CORRECTION_M = 0.004


def slide_onto_plane(plane: Plane, points: np.ndarray, camera_origin: np.ndarray) -> np.ndarray:
    """Move each of ``points`` (N, 3) along its camera ray onto ``plane``; (N, 3) [m].

    Depth noise displaces a point along its ray, so this removes it exactly; orthogonal
    projection would leave an in-plane error of σ · tan(view angle).
    """
    rays = points - camera_origin
    along = rays @ plane.normal
    dist = points @ plane.normal + plane.offset
    # Within ~10 deg of edge-on the slide divides by a vanishing ray . normal and a few mm of
    # depth noise throw a point centimetres along its ray: project those orthogonally.
    steep = np.abs(along) > _MIN_RAY_SINE * np.sqrt(np.einsum("ij,ij->i", rays, rays))
    slid = points - (dist / np.where(steep, along, 1.0))[:, None] * rays
    return np.where(steep[:, None], slid, points - dist[:, None] * plane.normal)


def half_pixel_m(
    point: np.ndarray,
    direction: np.ndarray,
    world_from_camera: np.ndarray,
    intrinsics: CameraIntrinsics,
) -> float:
    """Half the spacing [m] of pixel-lattice lines parallel to an edge at ``point`` (3,)
    whose outward normal is ``direction`` (3,) — the mean inward offset of the outermost
    pixel sample of that edge."""
    rot = world_from_camera[:3, :3]
    x, y, z = ((point - world_from_camera[:3, 3]) @ rot).tolist()
    gx, gy, gz = (direction @ rot).tolist()
    du = intrinsics.fx * (gx * z - x * gz) / (z * z)
    dv = intrinsics.fy * (gy * z - y * gz) / (z * z)
    px_per_m = math.hypot(du, dv)
    if not px_per_m > 0.0:
        return 0.0
    return 0.5 * max(abs(du), abs(dv)) / px_per_m / px_per_m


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
    origin = world_from_camera[:3, 3]
    pts = slide_onto_plane(plane, target_points, origin)
    d = pts - query
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    i0 = int(np.argmin(dist))
    p0 = pts[i0]
    band = pts[dist <= dist[i0] + band_m]
    mean = np.ones(band.shape[0]) @ band / band.shape[0]
    outward = query - p0
    norm = math.sqrt(outward @ outward)
    if not norm > 1e-9:
        return plane.project(p0)
    g = outward / norm
    position = mean + ((p0 - mean) @ g) * g
    # At grazing views a pixel's footprint grows without bound; the correction is for the
    # sub-pixel bias of the outermost sample only, so it is capped.
    half = min(half_pixel_m(p0, g, world_from_camera, intrinsics), _MAX_EDGE_CORRECTION_M)
    position = position + half * g
    return plane.project(position)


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
    centroid = np.ones(target_points.shape[0]) @ target_points / target_points.shape[0]
    return _grasp_frame(
        plane,
        target_points,
        centroid,
        elbow,
        hand,
        world_from_camera,
        intrinsics,
        extension_factor,
        reach_margin_m,
        edge_band_m,
    )


def _grasp_frame(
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
) -> GraspFrame:
    """:func:`grasp_frame` with the board ``centroid`` (3,) already computed (Perceiver)."""
    origin = world_from_camera[:3, 3]
    rotation = grasp_axes(plane.normal, elbow, hand, origin, centroid)
    query = grasp_query_point(
        plane, elbow, hand, rotation[:, 2], target_points, extension_factor, reach_margin_m
    )
    position = grasp_point(plane, target_points, query, world_from_camera, intrinsics, edge_band_m)
    return GraspFrame(position=position, rotation=rotation)
