"""Board segmentation: the largest connected component of the plane inliers (paper §4.2).

The paper "filters out any point not on that plane". Plane inliers alone also collect
stray points that happen to lie in the plane's slab (a coplanar finger tip, clutter,
flying pixels). Departure: keep only the largest 8-connected component of inlier pixels
on the AoI's image window (one-pass union–find,
:func:`perception._segment_kernels.largest_component`; the tests check it against
``scipy.ndimage.label``). Pixels of one surface are image neighbours; a surface elsewhere
in the slab is separated by non-inlier pixels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from perception import _segment_kernels
from perception.errors import PerceptionError
from perception.skeleton import hand_length
from perception.types import Box, Status, index_view, points_view

if TYPE_CHECKING:
    from perception.aoi import AoiCloud
    from perception.config import PerceptionConfig

__all__ = [
    "BoardSegment",
    "Segmenter",
    "hand_tolerances",
    "largest_component",
    "planar_extent",
    "segment_board",
]


@dataclass(frozen=True, eq=False)
class BoardSegment:
    """The board's points among an AoI cloud's, with the plane fitted to them.

    Attributes:
        mask: (N,) bool over ``cloud.points``.
        normal, offset: the board plane ``normal · p + offset = 0`` (unit normal).
        in_plane: (3, 2) the plane's principal in-plane axes.
        status: ``OK``, or ``NOT_A_BOARD`` when no candidate is a board (the mask is then
            the largest rejected one, published as the result's target points).
        candidates: (k, 9) per plane candidate :func:`segment_board` made (NaN rows: not
            made; the last row, with ``config.board.edge_on``, is the edge-on one):
            verdict (``perception._segment_kernels.VERDICT_*``), points, hand distance [m],
            reach beyond the hand [m], extent [m], AoI faces touched, spans (0/1; 2: in
            the plane of a known surface, ``known_surfaces`` of :func:`segment_board`),
            pixels hidden by another candidate, seen edge-on (0/1).
        planes: (k, 4) each candidate's plane ``(nx, ny, nz, offset)`` (rows of
            ``candidates``; not made: zeros), or None.
        chosen: the row of ``candidates`` the mask is (-1: not reported).
        edge_on: the board is the edge-on candidate (``config.board.edge_on``): a board
            that needs ``config.ransac.min_inliers`` points, not ``board.min_target_points``.
    """

    mask: np.ndarray
    normal: np.ndarray
    offset: float
    in_plane: np.ndarray
    status: Status = Status.OK
    candidates: np.ndarray | None = None
    edge_on: bool = False
    chosen: int = -1
    planes: np.ndarray | None = None


Segmenter = Callable[
    ["AoiCloud", "PerceptionConfig", np.random.Generator], np.ndarray | BoardSegment | None
]
"""A board segmentation step: ``(cloud, config, rng)`` -> a (N,) bool mask of the board's
points (or a :class:`BoardSegment`), or None when there is no board. Pass one as
``Perceiver(config, segmenter=...)``; the paper's heuristic is :func:`segment_board`."""


# No known surfaces (writable: numba compiles a read-only array as another type).
_NO_SURFACES = np.zeros((0, 4))


def largest_component(
    rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], keep: np.ndarray
) -> np.ndarray:
    """Mask of the points in the largest 8-connected component of the kept pixels.

    Args:
        rows, cols: (N,) pixel indices of the points within a window of ``shape`` [px].
        shape: (rows, cols) of the window [px].
        keep: (N,) bool, the points eligible (the plane inliers).

    Returns:
        (N,) bool, True for the points of the largest component (all False if none kept).
    """
    n = np.shape(rows)[0] if np.ndim(rows) == 1 else -1
    rows = index_view("rows", rows, n)
    cols = index_view("cols", cols, n)
    keep = index_view("keep", keep, n, np.bool_)
    for name, idx, size in (("rows", rows, shape[0]), ("cols", cols, shape[1])):
        if n and not (0 <= int(idx.min()) and int(idx.max()) < size):
            raise PerceptionError(
                f"{name} must lie in [0, {size}) (the window shape {tuple(shape)}); "
                f"got [{int(idx.min())}, {int(idx.max())}]"
            )
    return _segment_kernels.largest_component(rows, cols, keep)


def planar_extent(points: np.ndarray, in_plane_axes: np.ndarray) -> float:
    """Largest extent [m] of (N, 3) ``points`` along two in-plane axes (3, 2).

    Pass the plane fit's principal in-plane axes (the last two scatter eigenvectors),
    so the extent is measured along the board's own length and width (max − min of each).
    """
    points = points_view("points", points)
    axes = np.ascontiguousarray(in_plane_axes, dtype=np.float64)
    if axes.ndim != 2 or axes.shape[0] != 3:
        raise PerceptionError(f"in_plane_axes must be a (3, k) array; got {axes.shape}")
    if points.shape[0] < 2:
        return 0.0
    return _segment_kernels.planar_extent(points, axes)


def board_points_unchecked(
    points: np.ndarray, mask: np.ndarray, in_plane_axes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """(the board's points (M, 3), their centroid (3,), :func:`planar_extent`) of the AoI
    ``points`` (N, 3) float64 under the (N,) bool ``mask``, in one compiled pass.

    The caller guarantees the shapes and dtypes (the Perceiver passes a
    :class:`BoardSegment`'s, which :func:`segment_board` made); with M = 0 the centroid is
    NaN and the extent 0.
    """
    return _segment_kernels.board_points(points, mask, in_plane_axes)


def hand_tolerances(
    config: PerceptionConfig, elbow: np.ndarray | None, hand: np.ndarray | None
) -> tuple[float, float]:
    """(plane-to-hand tolerance, hand exclusion radius) [m] of the board choice for a person
    tracked at ``elbow`` and ``hand`` (3,) [m]: ``config.board.max_hand_distance_m`` and
    ``config.board.hand_exclusion_m``, or with ``config.board.hand_scaled_tolerances`` the larger
    of each and its multiple of the person's hand length
    (:func:`perception.skeleton.hand_length`)."""
    dist, excl = config.board.max_hand_distance_m, config.board.hand_exclusion_m
    if config.board.hand_scaled_tolerances and elbow is not None and hand is not None:
        hl = hand_length(elbow, hand)
        dist = max(dist, config.board.max_hand_distance_hands * hl)
        excl = max(excl, config.board.hand_exclusion_hands * hl)
    return dist, excl


def segment_board(
    cloud: AoiCloud,
    config: PerceptionConfig,
    rng: np.random.Generator,
    lap: Callable[[str], None] | None = None,
    *,
    box: Box | None = None,
    elbow: np.ndarray | None = None,
    hand: np.ndarray | None = None,
    camera_origin: np.ndarray | None = None,
    known_surfaces: np.ndarray | None = None,
) -> BoardSegment | None:
    """The default :data:`Segmenter`: the paper's plane (§4.2), made to pick the board.

    RANSAC plane on the AoI points, the largest image-connected component of its inliers,
    a trimmed least-squares refit, then local optimisation as in LO-RANSAC (a hypothesis
    from three noisy points is tilted enough to leave the far part of a 10 cm board outside
    the slab, so the inliers are re-selected with the refined plane while the board grows);
    ``config.ransac.local_optimisation`` False skips the refit and re-selection (plain
    RANSAC: the component of the best hypothesis' inliers, RANSAC's least-squares plane).

    With ``config.board.selection`` and the AoI ``box``, ``elbow`` and ``hand`` given (the
    Perceiver passes them), up to ``config.board.candidates`` such planes are made, each
    from the points the earlier ones did not take, and the board is chosen among them
    (:func:`perception._segment_kernels.select_board`): a candidate cut by opposite faces
    of the AoI, or by three, along chords of ``config.board.min_cut_m`` or more, is larger than the AoI (a bench top, a wall, a torso); one
    whose plane passes further than ``config.board.max_hand_distance_m`` from the hand is
    held by nobody (with ``config.board.hand_scaled_tolerances`` both hand tolerances grow with
    the person's hand: :func:`hand_tolerances`); of the rest, the board is the one reaching furthest beyond the hand
    toward the robot (the palm and fingers end at the pinch). When every candidate is
    rejected the segment comes back with ``status`` ``NOT_A_BOARD``. A board candidate that
    another one hides (``config.board.behind_pixels`` of its pixels next to that one's,
    ``config.board.behind_depth_m`` nearer the camera at ``camera_origin``) is a surface
    behind the board (a wall, a bench top) and is rejected too.
    With ``config.board.edge_on``, one more candidate is looked for among the points left: a
    board seen within ``90 - config.board.edge_on_deg`` degrees of edge-on, which shows a
    sliver of pixels one or two wide that the sensor's dropout next to depth jumps breaks
    apart, too few points for RANSAC to draw three of (``BoardSegment.edge_on``;
    :func:`perception._segment_kernels.thin_pixels`).
    With selection, a board candidate in the plane of one of ``known_surfaces`` ((m, 4)
    rows ``(nx, ny, nz, offset)``: surfaces rejected as larger than the AoI on earlier frames,
    the Perceiver's memory, ``config.board.surface_memory_s``) is rejected as that surface:
    normals within ``config.board.surface_match_deg``, planes within
    ``config.board.surface_match_m`` at the point nearest the hand.
    ``lap(stage)`` (if given) is called after the "ransac" and "segment" stages.
    """
    selection = config.board.selection and box is not None and elbow is not None
    selection = selection and hand is not None and camera_origin is not None
    rounds = config.board.candidates if selection else 1
    n = cloud.points.shape[0]
    if n < 3:
        return None
    # All rounds' triplets up front (a frame uses the same amount of the stream whatever
    # the data); round k takes them modulo the number of points left.
    # 31-bit integers, the top bits of the generator's raw 64-bit words (4 µs a frame;
    # ``rng.integers`` took 28).
    raw = rng.bit_generator.random_raw(rounds * 3 * config.ransac.max_iterations)
    np.right_shift(raw, np.uint64(33), out=raw)  # in place: no second array
    draws = raw.view(np.int64).reshape(rounds, 3, config.ransac.max_iterations)
    if box is not None and elbow is not None and hand is not None and camera_origin is not None:
        lo, hi = box.center - box.half_size, box.center + box.half_size
        forearm = np.asarray(hand, np.float64) - np.asarray(elbow, np.float64)
        forearm = forearm / math.sqrt(float(forearm @ forearm))
        hand_v = np.asarray(hand, np.float64)
        origin = np.ascontiguousarray(camera_origin, np.float64)
    else:
        lo = hi = hand_v = forearm = origin = np.zeros(3)
    max_hand_distance, hand_exclusion = hand_tolerances(config, elbow, hand)
    edge_on = config.board.edge_on and config.board.edge_on_deg < 90.0
    cos_edge_on = math.cos(math.radians(config.board.edge_on_deg)) if edge_on else 0.0
    board = config.board
    params = _segment_kernels.BoardParams(
        threshold=config.ransac.threshold_m,
        confidence=config.ransac.confidence,
        batch=config.ransac.batch_size,
        score_points=config.ransac.score_points,
        min_plane_inliers=config.ransac.min_inliers,
        min_target_points=board.min_target_points,
        min_extent=board.min_target_extent_m,
        refine_rounds=config.ransac.refine_rounds,
        local_optimisation=config.ransac.local_optimisation,
        selection=selection,
        max_hand_distance=max_hand_distance,
        face_tol=board.face_tolerance_m,
        min_chord=board.min_cut_m,
        core=board.core_neighbours if selection else 0,
        hand_exclusion=hand_exclusion,
        behind_depth=board.behind_depth_m,
        behind_pixels=board.behind_pixels,
        cos_edge_on=cos_edge_on,
        edge_on_link=board.edge_on_link_px,
        edge_on_width=board.edge_on_min_width_m,
        thin_jump=board.thin_jump_m,
        thin_run=board.thin_px,
        edge_on_margin=board.edge_on_margin_m,
        known_cos=math.cos(math.radians(board.surface_match_deg)),
        known_dist=board.surface_match_m,
    )
    if selection and known_surfaces is not None and len(known_surfaces):
        known = np.ascontiguousarray(known_surfaces, np.float64).reshape(-1, 4)
    else:
        known = _NO_SURFACES
    scene = _segment_kernels.BoardScene(
        lo=lo, hi=hi, hand=hand_v, forearm=forearm, origin=origin, known=known
    )
    code, mask, normal, offset, in_plane, info, chosen, normals, offsets = (
        _segment_kernels.select_board(cloud.points, cloud.rows, cloud.cols, draws, scene, params)
    )
    if lap is not None:
        lap("ransac")
    if code == _segment_kernels.SELECT_NO_PLANE:
        return None
    status = Status.NOT_A_BOARD if code == _segment_kernels.SELECT_NOT_A_BOARD else Status.OK
    return BoardSegment(
        mask=mask,
        normal=normal,
        offset=float(offset),
        in_plane=in_plane,
        status=status,
        candidates=info,
        edge_on=bool(info[chosen, 8] == 1.0),
        chosen=int(chosen),
        planes=np.column_stack((normals, offsets)),
    )
