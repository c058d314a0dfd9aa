"""The perception pipeline: :class:`PerceptionConfig` and :class:`Perceiver` (paper §3–4.3).

One :meth:`Perceiver.update` per depth frame:

1. skeleton filter (:class:`~perception.skeleton.SkeletonFilter`) → ``NO_SKELETON``;
2. forearm length check → ``DEGENERATE_SKELETON``; forearm capsule and hand sphere
   (published for every later status: the planner must avoid the arm whatever the cue);
3. AoI box; the "mine!" cue → ``HAND_NOT_OFFERED``;
4. ROI crop/deprojection → ``AOI_OUT_OF_VIEW`` / ``EMPTY_AOI``;
5. plane candidates (RANSAC, the largest connected component of the inliers, trimmed
   refit and re-selection; again on the points left) and the board among them
   (:func:`perception.segment.segment_board`) → ``NO_PLANE`` (no coherent surface),
   ``NOT_A_BOARD`` (planes, but each larger than the AoI or away from the hand) or
   ``TARGET_TOO_SMALL``; optional plane filter;
6. grasp frame (the far-edge rule or eq. 7 verbatim, ``grasp_rule``), its point kept
   inside the AoI → ``OK``.

Bad data never raises; only malformed inputs (shapes, dtypes, types) do.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np

from perception.aoi import aoi_box, check_self_mask, crop_aoi_unchecked, crop_near_unchecked
from perception.checks import Range, check_ranges
from perception.errors import PerceptionError
from perception.filters import PlaneFilter
from perception.grasp import (
    clamp_grasp,
    grasp_frame_unchecked,
    nearest_point_grasp_unchecked,
    refine_grasp_unchecked,
)
from perception.ransac import centroid_unchecked, fit_plane_trimmed
from perception.segment import (
    BoardSegment,
    Segmenter,
    board_points_unchecked,
    planar_extent,
    segment_board,
)
from perception.skeleton import (
    SkeletonFilter,
    forearm_capsule,
    hand_offered,
    hand_sphere,
    is_degenerate,
)
from perception.types import (
    Box,
    Capsule,
    DepthFrame,
    GraspFrame,
    PerceptionResult,
    Plane,
    Skeleton,
    Sphere,
    Status,
    as_vector,
)

__all__ = ["GRASP_RULES", "Perceiver", "PerceptionConfig"]

GRASP_RULES = ("far_edge", "nearest_point")
"""Accepted values of :attr:`PerceptionConfig.grasp_rule`."""


_REFINE_RADIUS_SPACINGS = 5.0
"""The coarse-to-fine grasp search reads every pixel within this many sample spacings of
the strided grasp point (15 mm with 3 mm): at a slanted far edge the sample nearest the
query point can be several samples along the edge from the pixel nearest it."""

_POSITIVE = Range(0, lo_open=True)
_NON_NEGATIVE = Range(0)
_UNIT = Range(0, 1, lo_open=True)
_RANGES: dict[str, Range] = {
    "forearm_radius_m": _POSITIVE,
    "min_forearm_length_m": _POSITIVE,
    "hand_sphere_radius_m": _POSITIVE,
    "aoi_size_m": _POSITIVE,
    "depth_min_m": _POSITIVE,
    "depth_max_m": _POSITIVE,
    "ransac_threshold_m": _POSITIVE,
    "skeleton_hold_s": _POSITIVE,
    "max_joint_jump_m": _POSITIVE,
    "plane_reset_angle_deg": _POSITIVE,
    "plane_reset_offset_m": _POSITIVE,
    "grasp_reach_margin_m": _POSITIVE,
    "hand_sphere_offset_m": _NON_NEGATIVE,
    "aoi_offset_m": _NON_NEGATIVE,
    "aoi_sample_spacing_m": _NON_NEGATIVE,
    "aoi_max_vertical_offset_m": _NON_NEGATIVE,
    "min_target_extent_m": _NON_NEGATIVE,
    "grasp_edge_band_m": _NON_NEGATIVE,
    "skeleton_smoothing": _UNIT,
    "plane_smoothing": _UNIT,
    "ransac_confidence": Range(0, 1, lo_open=True, hi_open=True),
    "extension_factor": Range(1),
    "ransac_max_iterations": Range(1, integer=True),
    "ransac_batch_size": Range(1, integer=True),
    "ransac_score_points": Range(3, integer=True),
    "ransac_refine_rounds": Range(0, integer=True),
    "board_candidates": Range(1, 8, integer=True),
    "board_core_neighbours": Range(0, 8, integer=True),
    "board_edge_on_deg": Range(45.0, 90.0),
    "board_edge_on_margin_m": Range(0.0, 1.0),
    "board_switch_deg": Range(0.0, 90.0),
    "board_switch_hold_s": Range(0.0, 10.0),
    "board_switch_reach_m": Range(0.0, 1.0),
    "board_edge_on_link_px": Range(1, 16, integer=True),
    "board_edge_on_min_width_m": Range(0.0, 1.0),
    "board_thin_jump_m": Range(0.0, 1.0, lo_open=True),
    "board_thin_px": Range(1, 8, integer=True),
    "board_behind_depth_m": _POSITIVE,
    "board_behind_pixels": Range(1, integer=True),
    "board_max_hand_distance_m": _POSITIVE,
    "board_face_tolerance_m": _NON_NEGATIVE,
    "board_min_cut_m": _POSITIVE,
    "board_hand_exclusion_m": _NON_NEGATIVE,
    "board_max_hand_distance_hands": _NON_NEGATIVE,
    "board_hand_exclusion_hands": _NON_NEGATIVE,
    "min_plane_inliers": Range(3, integer=True),
    "aoi_min_samples": Range(0, integer=True),
    "min_target_points": Range(3, integer=True),
    "skeleton_max_burst_frames": Range(0, integer=True),
    "seed": Range(0, integer=True),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerceptionConfig:
    """Perception parameters; units in the field names. Vary with ``dataclasses.replace``."""

    robot_reference: tuple[float, float, float]
    """World point the "offered" cue measures distances to (e.g. the robot base) [m]."""
    forearm_radius_m: float = 0.05
    min_forearm_length_m: float = 0.05
    """Shorter elbow→hand segments are DEGENERATE_SKELETON [m]."""
    hand_sphere: bool = True
    hand_sphere_radius_m: float = 0.06
    hand_sphere_offset_m: float = 0.02
    """Hand-sphere centre beyond the hand along elbow→hand [m]."""
    aoi_size_m: float = 0.2
    aoi_offset_m: float = 0.07
    """AoI centre beyond the hand along elbow→hand [m] (with a steep forearm the box also
    holds the cube of ``aoi_max_vertical_offset_m``)."""
    aoi_max_vertical_offset_m: float = 0.03
    """When the vertical part (along ``world_up``) of the AoI centre's move beyond the hand
    exceeds this [m], the AoI also holds the cube whose move is capped here: a box taller
    than the cube by the excess (:func:`perception.aoi.aoi_box`); ``aoi_offset_m`` or more:
    the paper's cube, "extended from the hand along the elbow-hand line" (§4.1). A board's
    plane passes within ~0.4 hand lengths (~7 cm) of the hand point, above or below it,
    whatever the forearm's pitch: in low offers by standing people (forearm 50–60° down)
    the paper's cube sank 6 cm and left the board, held flat above the palm, outside its
    top face (low_offer seeds 1006, 1012). Moving the cube instead cut off boards that do
    extend along a pitched forearm (people seed 5011: the grasp 5 cm short of the edge,
    the board dropped; removing the vertical part altogether: synthetic 1.5 m frames'
    normal p95 1.27° -> 1.72°)."""
    world_up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """The world frame's up direction (against gravity; the robot knows it from its base
    mounting), for ``aoi_max_vertical_offset_m``."""
    aoi_sample_spacing_m: float = 0.003
    """The AoI crop samples every k-th pixel, k the integer stride whose footprint at the
    AoI's depth is nearest this (:func:`perception.aoi.sample_stride`) [m]; 0 reads every
    pixel. Near the camera the cube covers more pixels than the board needs: at 0.9 m from
    the Kinect-like camera (1.7 mm a pixel) 3 mm samples every other pixel, a quarter of
    the points, about the density the AoI has at 1.5 m (2.9 mm), where the accuracy goals
    are met too; beyond 1.05 m every pixel is read. The grasp's edge point is then found
    again among every pixel near it (coarse to fine)."""
    aoi_min_samples: int = 500
    """A strided crop with fewer points than this is read again at every pixel: the
    target covers few pixels (seen at a grazing angle, or mostly outside the image), so
    every pixel is cheap and each one counts."""
    depth_min_m: float = 0.2
    depth_max_m: float = 6.0
    ransac_threshold_m: float = 0.005
    ransac_max_iterations: int = 200
    ransac_confidence: float = 0.99
    ransac_batch_size: int = 32
    ransac_score_points: int = 512
    """Hypotheses are scored on an evenly strided subset of at most this many points."""
    ransac_refine_rounds: int = 1
    """Most rounds of re-selecting the inliers with the refined plane (0 turns it off); they
    stop when the board stops growing. One round: on 240 synthetic hand frames (0.9 m,
    1.5 m and mixed distances) rounds 2 and 3 changed no p95 normal or grasp error by
    0.01° or 0.01 mm, and cost about a tenth of the frame at 1.5 m."""
    ransac_local_optimisation: bool = True
    """True (ours): the plane is refit on the inliers' largest connected component by
    MAD-trimmed least squares and the inliers re-selected with it (``ransac_refine_rounds``,
    as in LO-RANSAC). False: plain RANSAC as the paper uses it (§4.2): the hypothesis with
    most inliers, one least-squares refit of its inliers, no re-selection; the board is the
    largest connected component of those inliers."""
    board_selection: bool = True
    """True (ours): up to ``board_candidates`` planes are segmented, each from the points the
    earlier ones left, and the board chosen among them: not cut by opposite AoI faces (or three),
    its plane within ``board_max_hand_distance_m`` of the hand, the one reaching
    furthest beyond the hand toward the robot; none such is ``NOT_A_BOARD``. False: the
    paper's heuristic (§4.2), the largest plane in the AoI is the board."""
    board_candidates: int = 3
    """Most plane candidates segmented per frame with ``board_selection`` (1-8)."""
    board_max_hand_distance_m: float = 0.04
    """A board is held: its plane passes within this of the hand point [m] (a bench top or a
    wall further away is nobody's board)."""
    board_face_tolerance_m: float = 0.008
    """Points within this of an AoI face lie on it [m]."""
    board_min_cut_m: float = 0.03
    """A candidate cuts an AoI face when its points on the face spread this far along the
    line where its plane meets the face [m]; cutting opposite faces, or three, makes it
    larger than the AoI (a bench top, a wall), not a board."""
    board_hand_exclusion_m: float = 0.04
    """With ``board_selection``, AoI points within this of the hand point join no plane
    candidate: the palm lies around the hand point, the board starts beyond the pinch
    (the simulated hand's pinch is 3.9 cm from its hand point) [m]; 0 turns it off."""
    hand_scaled_tolerances: bool = True
    """True (ours): the hand tolerances of the board choice grow with the person's hand,
    whose length is estimated from the tracked elbow→hand segment
    (:func:`perception.skeleton.hand_length`: Drillis & Contini's forearm 0.146 H and hand
    0.108 H, Winter 2009, Fig. 4.1): the plane-to-hand tolerance is the larger of
    ``board_max_hand_distance_m`` and ``board_max_hand_distance_hands`` hand lengths, the hand
    exclusion the larger of ``board_hand_exclusion_m`` and ``board_hand_exclusion_hands`` hand
    lengths. False: the fixed metre values alone."""
    board_max_hand_distance_hands: float = 0.4
    """With ``hand_scaled_tolerances``, a board's plane may pass this many hand lengths from
    the hand point. An adult pinches a board in the thumb–index web, at the palm's radial
    edge: half the hand breadth (hand breadth ≈ 0.45 hand length, ANSUR II means, Gordon et al.
    2014) plus a finger's thickness (≈ 0.05 hand length) from the palm centre, 0.27 hand
    lengths (4.4 cm for a 1.50 m person, 5.8 cm at 1.95 m); 0.4 leaves ~2.5–3 cm for the
    tracker's error on the hand point."""
    board_hand_exclusion_hands: float = 0.25
    """With ``hand_scaled_tolerances``, AoI points within this many hand lengths of the hand
    point join no plane candidate: the palm's half breadth (0.225 hand lengths, ANSUR II
    means) about its centre, so a larger palm's flat faces do not become candidates; the
    board's near edge, in the web beyond the knuckles, is further (about 0.4 hand lengths)."""
    board_behind_depth_m: float = 0.025
    """A pixel of one board candidate next to a pixel of another that is nearer the camera
    and this far off the first one's plane is hidden by it [m] (a finger resting on a
    board, 9 mm thick, is nearer than this to it; a wall behind the board is further)."""
    board_behind_pixels: int = 8
    """A board candidate that this many of its pixels show hidden by another is a surface
    behind it (a wall, a bench top), not the board."""
    board_core_neighbours: int = 6
    """With ``board_selection``, a candidate is the connected component of the inliers with
    at least this many inlier 8-neighbours (its core), grown back by one pixel: the thin
    band where a palm's rim or a wrist crosses the board's slab does not join them
    (0-8; 0: plain components)."""
    board_edge_on: bool = True
    """With ``board_selection``, also look for a board seen nearly edge-on (True: ours). At
    incidence θ a board shows cos θ of its face-on pixels: a 12 × 7.5 cm board 2° from
    edge-on at 1.2 m from the Kinect-like camera is a sliver of about 40-60 pixels, one or
    two wide, broken by the sensor's dropout next to depth jumps. RANSAC seldom draws three
    of them among the AoI's hundreds of points, and any band of pixels a few wide is a
    plane through the camera within ``ransac_threshold_m``, so a plane test cannot tell the
    sliver from the hand. The sliver is found by its shape instead: pixels on a structure
    at most ``board_thin_px`` thick (depth steps of ``board_thin_jump_m`` or more on both
    sides, or no return), linked across gaps of ``board_edge_on_link_px``; its 3D points fix
    the plane (depth noise runs along the rays, which lie nearly in it). It is a candidate
    when its plane is seen more than ``board_edge_on_deg`` from face-on and spreads
    ``board_edge_on_min_width_m`` both ways, and a board (``min_plane_inliers`` points
    are enough) by the same tests as the others."""
    board_edge_on_margin_m: float = 0.03
    """The edge-on candidate is the weaker evidence (tens of points on a plane through the
    camera, which heavy depth noise can fake: noisy_depth seed 5000 took such a band for a
    board seen 47° from face-on): it must reach this far beyond the hand exclusion to be a
    board, and this much beyond the other boards to be chosen [m]. Where it is the board,
    the best other candidate is a plane of the hand, a board's length shorter."""
    board_edge_on_deg: float = 80.0
    """An edge-on candidate's plane is seen at least this far from face-on [deg]."""
    board_edge_on_link_px: int = 4
    """Thin pixels this close in both image directions are linked [px]. The slivers of the
    steep scenario's edge-on boards (88-89° from face-on, 50 % edge dropout) had gaps of
    up to 3-5 pixels."""
    board_edge_on_min_width_m: float = 0.015
    """An edge-on candidate spreads at least this far along both in-plane axes [m] (the
    rim of a curved surface, a cable: one axis only)."""
    board_thin_jump_m: float = 0.03
    """Neighbour pixels whose distances from the camera differ by this much lie on different
    surfaces, for the thin-pixel test [m]."""
    board_thin_px: int = 3
    """A structure at most this many pixels thick along one image direction is thin."""
    board_switch_deg: float = 30.0
    """With ``board_selection``: a frame whose board is turned more than this from the board
    taken within ``board_switch_hold_s`` [deg], and reaches ``board_switch_reach_m`` less far
    beyond the hand, has missed the board: NOT_A_BOARD (a person turns a board by a few
    degrees a frame at most)."""
    board_switch_hold_s: float = 0.3
    """How long the last board taken holds against another surface [s] (0: off); a board
    missed for longer lets the next one be taken."""
    board_switch_reach_m: float = 0.01
    """A surface reaching this much less far than the last board is not it [m]."""
    min_plane_inliers: int = 30
    """Fewer plane inliers (or a largest connected component smaller than this) is NO_PLANE."""
    min_target_points: int = 50
    """A board component with fewer points is TARGET_TOO_SMALL."""
    min_target_extent_m: float = 0.03
    """A board component smaller than this in its largest in-plane extent is TARGET_TOO_SMALL."""
    extension_factor: float = 1.5
    grasp_reach_margin_m: float = 0.01
    """The grasp query reaches at least this far beyond the board along grasp z [m]."""
    grasp_edge_band_m: float = 0.003
    """Edge points within this of the nearest one are averaged into the grasp point [m]."""
    grasp_rule: str = "far_edge"
    """``"far_edge"`` (ours): the query point reaches beyond the board's far edge and the edge
    point is conditioned (slid onto the plane, edge band mean, half a pixel outward; see
    ``perception/README.md``). ``"nearest_point"``: the paper's eq. 7 verbatim, the target
    point nearest the extended point ``elbow + extension_factor (hand − elbow)`` projected
    on the plane. Either way the grasp point is kept inside the AoI."""
    skeleton_filter: bool = True
    max_joint_jump_m: float = 0.15
    """Per-update joint displacement above which a skeleton is an outlier [m]."""
    skeleton_max_burst_frames: int = 3
    """Outlier bursts up to this long are rejected; a jump persisting longer is re-acquired."""
    skeleton_smoothing: float = 0.6
    """EMA weight of a new accepted skeleton sample, (0, 1]; 1 = no smoothing."""
    skeleton_hold_s: float = 0.5
    plane_filter: bool = True
    plane_smoothing: float = 0.5
    """EMA weight of a new plane, (0, 1]; 1 = no smoothing."""
    plane_reset_angle_deg: float = 10.0
    plane_reset_offset_m: float = 0.02
    seed: int = 0
    """Seed of the RANSAC generator when the Perceiver is not given one."""

    def __post_init__(self) -> None:
        ref = as_vector("robot_reference", self.robot_reference)
        if not np.all(np.isfinite(ref)):
            raise PerceptionError(f"robot_reference must be finite [m]; got {ref}")
        object.__setattr__(self, "robot_reference", tuple(float(v) for v in ref))
        up = as_vector("world_up", self.world_up)
        up_norm = float(np.linalg.norm(up))
        if not (np.all(np.isfinite(up)) and abs(up_norm - 1.0) < 1e-6):
            raise PerceptionError(f"world_up must be a finite unit (3,) vector; got {up}")
        object.__setattr__(self, "world_up", tuple(float(v) for v in up))

        check_ranges(self, _RANGES, PerceptionError)
        if not self.depth_max_m > self.depth_min_m:
            raise PerceptionError(f"depth_max_m must be > depth_min_m; got {self.depth_max_m!r}")
        for name in (
            "hand_sphere",
            "skeleton_filter",
            "plane_filter",
            "ransac_local_optimisation",
            "board_selection",
            "hand_scaled_tolerances",
        ):
            if not isinstance(getattr(self, name), bool):
                raise PerceptionError(f"{name} must be a bool; got {getattr(self, name)!r}")
        if self.grasp_rule not in GRASP_RULES:
            accepted = ", ".join(repr(r) for r in GRASP_RULES)
            raise PerceptionError(f"grasp_rule must be one of {accepted}; got {self.grasp_rule!r}")


class Perceiver:
    """Stateful perception pipeline (skeleton and plane filters carry across frames).

    Args:
        config: parameters.
        rng: generator for RANSAC; default ``np.random.default_rng(config.seed)``.
        segmenter: the board segmentation step (:data:`perception.segment.Segmenter`);
            default :func:`perception.segment.segment_board`, the paper's heuristic. Its
            time is reported as ``timings_ms["custom_segment"]``.
    """

    def __init__(
        self,
        config: PerceptionConfig,
        rng: np.random.Generator | None = None,
        segmenter: Segmenter | None = None,
    ) -> None:
        if not isinstance(config, PerceptionConfig):
            raise PerceptionError(f"config must be a PerceptionConfig; got {type(config).__name__}")
        if segmenter is not None and not callable(segmenter):
            raise PerceptionError(f"segmenter must be callable or None; got {segmenter!r}")
        self.config = config
        self.segmenter = segmenter
        self._own_rng = rng is None
        self.rng = np.random.default_rng(config.seed) if rng is None else rng
        self._reference = np.array(config.robot_reference)
        self._up = np.array(config.world_up)
        self._skeleton_filter = SkeletonFilter(
            max_jump_m=config.max_joint_jump_m,
            hold_s=config.skeleton_hold_s,
            smoothing=config.skeleton_smoothing,
            max_burst_frames=config.skeleton_max_burst_frames,
        )
        self._plane_filter = PlaneFilter(
            smoothing=config.plane_smoothing,
            reset_angle_deg=config.plane_reset_angle_deg,
            reset_offset_m=config.plane_reset_offset_m,
        )
        # the last board taken: (normal (3,), reach beyond the hand [m], stamp [s])
        self._last_board: tuple[np.ndarray, float, float] | None = None

    def reset(self) -> None:
        """Clear the skeleton and plane filters (and reseed the generator if owned)."""
        self._skeleton_filter.reset()
        self._plane_filter.reset()
        self._last_board = None
        if self._own_rng:
            self.rng = np.random.default_rng(self.config.seed)

    def _filtered(
        self, skeleton: Skeleton, skeleton_filter: SkeletonFilter
    ) -> tuple[Skeleton | None, bool]:
        """Stage 1: the skeleton perception uses (filtered, when configured), and whether the
        raw one was rejected."""
        if self.config.skeleton_filter:
            return skeleton_filter.update(skeleton)
        return (skeleton, False) if skeleton.tracked else (None, True)

    def _board_lost(self, seg: BoardSegment, stamp_s: float) -> bool:
        """True when this frame's board is another surface than the one taken a moment ago:
        turned more than ``board_switch_deg`` from it and reaching less far beyond the hand,
        within ``board_switch_hold_s`` of it (a board nearly edge-on to the camera is
        missed on some frames, the gripper hiding part of its sliver, and a plane of the
        hand is then the best candidate). A person turns a board by a few degrees a frame;
        a surface that reaches further is taken at once (the board reaches furthest)."""
        cfg = self.config
        if not cfg.board_selection or cfg.board_switch_hold_s <= 0.0:
            return False
        info = seg.candidates
        if info is None or not 0 <= seg.chosen < info.shape[0]:
            return False
        reach = float(info[seg.chosen, 3])
        last = self._last_board
        if last is not None and 0.0 <= stamp_s - last[2] <= cfg.board_switch_hold_s:
            cos = abs(float(seg.normal @ last[0]))
            turned = cos < math.cos(math.radians(cfg.board_switch_deg))
            if turned and reach < last[1] - cfg.board_switch_reach_m:
                return True
        self._last_board = (np.array(seg.normal, dtype=float), reach, float(stamp_s))
        return False

    def expected_aoi(self, skeleton: Skeleton) -> Box | None:
        """The AoI the next :meth:`update` with this raw ``skeleton`` will crop, computed
        without changing any state (the skeleton filter runs on a copy).

        A sensor that measures only what perception reads (a window of the depth image) asks
        this before capturing. None when the update will crop nothing: no skeleton, a
        degenerate one, or the hand not offered.
        """
        if not isinstance(skeleton, Skeleton):
            raise PerceptionError(f"skeleton must be a Skeleton; got {type(skeleton).__name__}")
        cfg = self.config
        # The filter replaces its state objects on update (never mutates them): a shallow
        # copy is an independent filter.
        skel, _ = self._filtered(skeleton, copy.copy(self._skeleton_filter))
        if skel is None or is_degenerate(skel.elbow, skel.hand, cfg.min_forearm_length_m):
            return None
        if not hand_offered(skel.elbow, skel.hand, self._reference):
            return None
        return aoi_box(
            skel.elbow,
            skel.hand,
            cfg.aoi_size_m,
            cfg.aoi_offset_m,
            self._up,
            cfg.aoi_max_vertical_offset_m,
        )

    def _refined(
        self,
        frame: DepthFrame,
        box: Box,
        plane: Plane,
        target: np.ndarray,
        grasp: GraspFrame,
        elbow: np.ndarray,
        hand: np.ndarray,
        self_mask: np.ndarray | None,
    ) -> GraspFrame:
        """``grasp``, found on the strided crop's board points ``target``, with its edge
        point found again among the full-resolution pixels within
        :data:`_REFINE_RADIUS_SPACINGS` × ``aoi_sample_spacing_m`` of it that lie in the
        plane's RANSAC slab (:func:`perception.grasp.refine_grasp_unchecked`); unchanged
        when fewer than 3 such pixels are seen."""
        cfg = self.config
        spacing = cfg.aoi_sample_spacing_m
        local = crop_near_unchecked(
            frame,
            box,
            grasp.position,
            _REFINE_RADIUS_SPACINGS * spacing,
            cfg.depth_min_m,
            cfg.depth_max_m,
            self_mask,
        )
        local = local[np.abs(local @ plane.normal + plane.offset) < cfg.ransac_threshold_m]
        if local.shape[0] < 3:
            return grasp
        return refine_grasp_unchecked(
            grasp,
            plane,
            target,
            np.ascontiguousarray(local),
            elbow,
            hand,
            frame.world_from_camera,
            frame.intrinsics,
            cfg.extension_factor,
            cfg.grasp_reach_margin_m,
            cfg.grasp_edge_band_m,
        )

    def update(
        self, frame: DepthFrame, skeleton: Skeleton, self_mask: np.ndarray | None = None
    ) -> PerceptionResult:
        """Run the pipeline on one frame.

        Args:
            frame: the depth frame.
            skeleton: raw tracker output for the same instant (world frame).
            self_mask: optional (H, W) bool, True on pixels of the robot's own body.

        Returns:
            The result; ``result.status`` says how far the pipeline got.

        Raises:
            PerceptionError (a ValueError): malformed arguments only.
        """
        t_start = time.perf_counter()
        if not isinstance(frame, DepthFrame):
            raise PerceptionError(f"frame must be a DepthFrame; got {type(frame).__name__}")
        if not isinstance(skeleton, Skeleton):
            raise PerceptionError(f"skeleton must be a Skeleton; got {type(skeleton).__name__}")
        check_self_mask(self_mask, frame.depth_m.shape)
        cfg = self.config
        timings: dict[str, float] = {}
        clock = [t_start]

        def lap(stage: str) -> None:
            now = time.perf_counter()
            timings[stage] = (now - clock[0]) * 1e3
            clock[0] = now

        def done(status: Status, **fields: object) -> PerceptionResult:
            timings["total"] = (time.perf_counter() - t_start) * 1e3
            return PerceptionResult(status=status, timings_ms=timings, **fields)  # type: ignore[arg-type]

        # 1. skeleton
        skel, rejected = self._filtered(skeleton, self._skeleton_filter)
        lap("skeleton")
        if skel is None:
            return done(Status.NO_SKELETON, skeleton_rejected=rejected)
        elbow, hand = skel.elbow, skel.hand
        common: dict[str, object] = {"skeleton": skel, "skeleton_rejected": rejected}
        forearm: Capsule = forearm_capsule(elbow, hand, cfg.forearm_radius_m)
        common["forearm"] = forearm
        if is_degenerate(elbow, hand, cfg.min_forearm_length_m):
            return done(Status.DEGENERATE_SKELETON, **common)
        sphere: Sphere | None = None
        if cfg.hand_sphere:
            sphere = hand_sphere(elbow, hand, cfg.hand_sphere_radius_m, cfg.hand_sphere_offset_m)
        common["hand_sphere"] = sphere
        box = aoi_box(
            elbow, hand, cfg.aoi_size_m, cfg.aoi_offset_m, self._up, cfg.aoi_max_vertical_offset_m
        )
        common["aoi"] = box
        if not hand_offered(elbow, hand, self._reference):
            return done(Status.HAND_NOT_OFFERED, **common)

        # 2. ROI crop
        cloud = crop_aoi_unchecked(
            frame, box, cfg.depth_min_m, cfg.depth_max_m, self_mask, cfg.aoi_sample_spacing_m
        )
        if cloud is not None and cloud.stride > 1 and cloud.points.shape[0] < cfg.aoi_min_samples:
            cloud = crop_aoi_unchecked(frame, box, cfg.depth_min_m, cfg.depth_max_m, self_mask)
        lap("crop")
        if cloud is None:
            return done(Status.AOI_OUT_OF_VIEW, **common)
        common["aoi_points"] = cloud.points
        if cloud.points.shape[0] < 3:
            return done(Status.EMPTY_AOI, **common)

        # 3. plane and board: the paper's heuristic, or the segmenter the user swapped in
        if self.segmenter is None:
            seg: np.ndarray | BoardSegment | None = segment_board(
                cloud,
                cfg,
                self.rng,
                lap,
                box=box,
                elbow=elbow,
                hand=hand,
                camera_origin=frame.world_from_camera[:3, 3].copy(),
            )
        else:
            seg = self.segmenter(cloud, cfg, self.rng)
        stage = "segment" if self.segmenter is None else "custom_segment"
        if seg is None:
            lap(stage)
            return done(Status.NO_PLANE, **common)
        mask = seg.mask if isinstance(seg, BoardSegment) else np.asarray(seg)
        if mask.shape != (cloud.points.shape[0],) or mask.dtype != np.bool_:
            raise PerceptionError(
                f"segmenter must return a ({cloud.points.shape[0]},) bool mask over the AoI "
                f"points, a BoardSegment or None; got {mask.dtype} {mask.shape}"
            )
        if self.segmenter is None and isinstance(seg, BoardSegment):
            # segment_board's own arrays: one compiled pass, no checks needed
            normal, offset, in_plane = seg.normal, seg.offset, seg.in_plane
            target, centroid, extent = board_points_unchecked(cloud.points, mask, in_plane)
        else:
            target = cloud.points[mask]
            if target.shape[0] >= cfg.min_plane_inliers:
                if isinstance(seg, BoardSegment):
                    normal, offset, in_plane = seg.normal, seg.offset, seg.in_plane
                else:
                    normal, offset, in_plane = fit_plane_trimmed(target)
                extent = planar_extent(target, in_plane)
                centroid = centroid_unchecked(target)
        if target.shape[0] < cfg.min_plane_inliers:
            lap(stage)
            return done(Status.NO_PLANE, **common)
        common["target_points"] = target
        lap(stage)
        measured = Plane(normal=normal, offset=offset, inlier_count=target.shape[0])
        if isinstance(seg, BoardSegment) and seg.status is Status.NOT_A_BOARD:
            return done(Status.NOT_A_BOARD, plane=measured, **common)
        if isinstance(seg, BoardSegment) and self._board_lost(seg, frame.stamp_s):
            return done(Status.NOT_A_BOARD, plane=measured, **common)
        edge_on = isinstance(seg, BoardSegment) and seg.edge_on
        min_points = cfg.min_plane_inliers if edge_on else cfg.min_target_points
        if target.shape[0] < min_points or extent < cfg.min_target_extent_m:
            return done(Status.TARGET_TOO_SMALL, plane=measured, **common)
        plane = self._plane_filter.update(measured, centroid) if cfg.plane_filter else measured
        common["plane"] = plane

        # 4. grasp (eq. 7 verbatim or the far-edge rule), kept inside the AoI
        if cfg.grasp_rule == "nearest_point":
            grasp = nearest_point_grasp_unchecked(
                plane, target, centroid, elbow, hand, frame.world_from_camera, cfg.extension_factor
            )
        else:
            grasp = grasp_frame_unchecked(
                plane,
                target,
                centroid,
                elbow,
                hand,
                frame.world_from_camera,
                frame.intrinsics,
                cfg.extension_factor,
                cfg.grasp_reach_margin_m,
                cfg.grasp_edge_band_m,
                stride=cloud.stride,
            )
            if cloud.stride > 1:  # coarse to fine: the edge point from every pixel near it
                grasp = self._refined(frame, box, plane, target, grasp, elbow, hand, self_mask)
        grasp = clamp_grasp(grasp, box)
        lap("grasp")
        return done(Status.OK, grasp=grasp, **common)
