"""Perception parameters: :class:`PerceptionConfig` and its sections.

The top level holds what belongs to the whole pipeline (the robot reference, the world's up
direction, the depth range, the seed); each stage's parameters are a section, a frozen
keyword-only dataclass of its own:

* :class:`ForearmConfig` (``forearm``) and :class:`HandConfig` (``hand``) – the obstacles
  published for the planner (paper §3);
* :class:`AoiConfig` (``aoi``) – the area of interest and its crop (§4.1);
* :class:`RansacConfig` (``ransac``) – the plane fit (§4.2);
* :class:`BoardConfig` (``board``) – which plane is the board (issue 18) and its size tests;
* :class:`GraspConfig` (``grasp``) – the grasp frame (§4.3);
* :class:`FiltersConfig` (``filters``) – the skeleton and plane filters (§5);
* :class:`SensorConfig` (``sensor``) – the depth camera's noise, and how the slab and the
  point counts follow the calibration (issue 30).

Vary a config with ``replace``, a section with its own::

    cfg = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
    paper = cfg.replace(grasp=cfg.grasp.replace(rule="nearest_point"))

Each section checks its own ranges when it is made (messages name the field); the checks
across sections (``depth_max_m`` > ``depth_min_m``) are the top level's.
:attr:`PerceptionConfig.MOVED_FIELDS` maps each flat field name of the earlier, flat
config to its place now (``"ransac_max_iterations"`` -> ``"ransac.max_iterations"``).
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import ClassVar, Self

import numpy as np

from perception.checks import Range, check_ranges
from perception.errors import PerceptionError
from perception.types import as_vector

__all__ = [
    "GRASP_RULES",
    "AoiConfig",
    "BoardConfig",
    "FiltersConfig",
    "ForearmConfig",
    "GraspConfig",
    "HandConfig",
    "PerceptionConfig",
    "RansacConfig",
    "SensorConfig",
]

GRASP_RULES = ("far_edge", "nearest_point")
"""Accepted values of :attr:`GraspConfig.rule`."""

_POSITIVE = Range(0, lo_open=True)
_NON_NEGATIVE = Range(0)
_UNIT = Range(0, 1, lo_open=True)


def _check_bools(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        if not isinstance(getattr(obj, name), bool):
            raise PerceptionError(f"{name} must be a bool; got {getattr(obj, name)!r}")


class _Section:
    """``replace(**changes)`` for the frozen dataclasses here."""

    def replace(self, **changes: object) -> Self:
        """A copy with ``changes`` (field name -> value), validated again."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ForearmConfig(_Section):
    """The forearm obstacle (paper §3: a cylinder about the elbow→hand segment)."""

    radius_m: float = 0.05
    """Radius of the forearm capsule published for the planner [m]."""
    min_length_m: float = 0.05
    """Shorter elbow→hand segments are DEGENERATE_SKELETON [m]."""

    _RANGES: ClassVar[Mapping[str, Range]] = {"radius_m": _POSITIVE, "min_length_m": _POSITIVE}

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)


@dataclasses.dataclass(frozen=True, kw_only=True)
class HandConfig(_Section):
    """The hand sphere: an obstacle about the fingers, which the paper leaves out (§3)."""

    sphere: bool = True
    """Publish the hand sphere (True: ours; False: the forearm cylinder alone, the paper)."""
    sphere_radius_m: float = 0.06
    """Radius of the hand sphere [m]."""
    sphere_offset_m: float = 0.02
    """Hand-sphere centre beyond the hand along elbow→hand [m]."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "sphere_radius_m": _POSITIVE,
        "sphere_offset_m": _NON_NEGATIVE,
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        _check_bools(self, ("sphere",))


@dataclasses.dataclass(frozen=True, kw_only=True)
class AoiConfig(_Section):
    """The area of interest, a cube extended from the hand (paper §4.1), and its crop."""

    size_m: float = 0.2
    """Edge of the AoI cube [m]."""
    offset_m: float = 0.07
    """AoI centre beyond the hand along elbow→hand [m] (with a steep forearm the box also
    holds the cube of ``max_vertical_offset_m``)."""
    max_vertical_offset_m: float = 0.03
    """When the vertical part (along ``world_up``) of the AoI centre's move beyond the hand
    exceeds this [m], the AoI also holds the cube whose move is capped here: a box taller
    than the cube by the excess (:func:`perception.aoi.aoi_box`); ``offset_m`` or more:
    the paper's cube, "extended from the hand along the elbow-hand line" (§4.1). A board's
    plane passes within ~0.4 hand lengths (~7 cm) of the hand point, above or below it,
    whatever the forearm's pitch: in low offers by standing people (forearm 50–60° down)
    the paper's cube sank 6 cm and left the board, held flat above the palm, outside its
    top face (low_offer seeds 1006, 1012). Moving the cube instead cut off boards that do
    extend along a pitched forearm (people seed 5011: the grasp 5 cm short of the edge,
    the board dropped; removing the vertical part altogether: synthetic 1.5 m frames'
    normal p95 1.27° -> 1.72°)."""
    sample_spacing_m: float = 0.003
    """The AoI crop samples every k-th pixel, k the integer stride whose footprint at the
    AoI's depth is nearest this (:func:`perception.aoi.sample_stride`) [m]; 0 reads every
    pixel. Near the camera the cube covers more pixels than the board needs: at 0.9 m from
    the Kinect-like camera (1.7 mm a pixel) 3 mm samples every other pixel, a quarter of
    the points, about the density the AoI has at 1.5 m (2.9 mm), where the accuracy goals
    are met too; beyond 1.05 m every pixel is read. The grasp's edge point is then found
    again among every pixel near it (coarse to fine)."""
    grow_m: float = 0.1
    """An AoI face the board cuts (its points on the cube's face spread at least
    ``board.min_cut_m`` along it) is moved this far out on the next frames, while the board
    still reaches it, and the crop reads the board beyond it [m]; a frame without a board
    taken returns the next one to the cube; 0: the paper's cube alone. Only with
    ``board.selection`` (a board chosen as held) and the built-in segmentation: the paper's
    largest plane can be a bench top, and the AoI grown along it took in more bench
    (``no_board_selection`` on the ``large`` split: 113 of 238 against 219).
    The cube reaches ~0.1 m plus the offset's horizontal part beyond the hand, and the
    built-in boards run to 0.16 m, held at an edge with the palm centre ~5 cm behind it: in
    a low offer (the forearm 50-60 degrees down, the offset mostly vertical) the cube's face
    cut a 100 mm board 25-32 mm short of its far edge, the grasp set took the cut for the
    edge, and the pads went in 33-40 mm deeper than planned, onto the fingers curled under
    the board (``low_offer`` seeds 3018 and 3027, 8 and 11 N). With 0.1 m the AoI reaches
    ~0.23 m past the hand point in such an offer, past a 0.16 m board held at its edge."""
    min_samples: int = 500
    """A strided crop with fewer points than this is read again at every pixel: the
    target covers few pixels (seen at a grazing angle, or mostly outside the image), so
    every pixel is cheap and each one counts."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "size_m": _POSITIVE,
        "offset_m": _NON_NEGATIVE,
        "sample_spacing_m": _NON_NEGATIVE,
        "max_vertical_offset_m": _NON_NEGATIVE,
        "grow_m": _NON_NEGATIVE,
        "min_samples": Range(0, integer=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RansacConfig(_Section):
    """The plane fit: RANSAC (paper §4.2, eq. 1) and its local optimisation (ours)."""

    threshold_m: float = 0.005
    """Inlier slab half-width about a plane [m]."""
    max_iterations: int = 200
    """Most hypotheses drawn (the adaptive stop at ``confidence`` usually ends sooner)."""
    confidence: float = 0.99
    """Probability of having drawn an all-inlier triplet at which RANSAC stops, (0, 1)."""
    batch_size: int = 32
    """Hypotheses scored per matrix product (between stop checks)."""
    score_points: int = 512
    """Hypotheses are scored on an evenly strided subset of at most this many points."""
    refine_rounds: int = 1
    """Most rounds of re-selecting the inliers with the refined plane (0 turns it off); they
    stop when the board stops growing. One round: on 240 synthetic hand frames (0.9 m,
    1.5 m and mixed distances) rounds 2 and 3 changed no p95 normal or grasp error by
    0.01° or 0.01 mm, and cost about a tenth of the frame at 1.5 m."""
    local_optimisation: bool = True
    """True (ours): the plane is refit on the inliers' largest connected component by
    MAD-trimmed least squares and the inliers re-selected with it (``refine_rounds``,
    as in LO-RANSAC). False: plain RANSAC as the paper uses it (§4.2): the hypothesis with
    most inliers, one least-squares refit of its inliers, no re-selection; the board is the
    largest connected component of those inliers."""
    min_inliers: int = 30
    """Fewer plane inliers (or a largest connected component smaller than this) is NO_PLANE."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "threshold_m": _POSITIVE,
        "confidence": Range(0, 1, lo_open=True, hi_open=True),
        "max_iterations": Range(1, integer=True),
        "batch_size": Range(1, integer=True),
        "score_points": Range(3, integer=True),
        "refine_rounds": Range(0, integer=True),
        "min_inliers": Range(3, integer=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        _check_bools(self, ("local_optimisation",))


@dataclasses.dataclass(frozen=True, kw_only=True)
class BoardConfig(_Section):
    """Which plane is the board (issue 18: :func:`perception.segment.segment_board`) and the
    size a board needs (``TARGET_TOO_SMALL`` below it)."""

    selection: bool = True
    """True (ours): up to ``candidates`` planes are segmented, each from the points the
    earlier ones left, and the board chosen among them: not cut by opposite AoI faces (or three),
    its plane within ``max_hand_distance_m`` of the hand, the one reaching
    furthest beyond the hand toward the robot; none such is ``NOT_A_BOARD``. False: the
    paper's heuristic (§4.2), the largest plane in the AoI is the board."""
    candidates: int = 3
    """Most plane candidates segmented per frame with ``selection`` (1-8)."""
    min_target_points: int = 50
    """A board component with fewer points is TARGET_TOO_SMALL."""
    min_target_extent_m: float = 0.03
    """A board component smaller than this in its largest in-plane extent is TARGET_TOO_SMALL."""
    max_hand_distance_m: float = 0.04
    """A board is held: its plane passes within this of the hand point [m] (a bench top or a
    wall further away is nobody's board)."""
    face_tolerance_m: float = 0.008
    """Points within this of an AoI face lie on it [m]."""
    min_cut_m: float = 0.03
    """A candidate cuts an AoI face when its points on the face spread this far along the
    line where its plane meets the face [m]; cutting opposite faces, or three, makes it
    larger than the AoI (a bench top, a wall), not a board."""
    hand_exclusion_m: float = 0.04
    """With ``selection``, AoI points within this of the hand point join no plane
    candidate: the palm lies around the hand point, the board starts beyond the pinch
    (the simulated hand's pinch is 3.9 cm from its hand point) [m]; 0 turns it off."""
    hand_scaled_tolerances: bool = True
    """True (ours): the hand tolerances of the board choice grow with the person's hand,
    whose length is estimated from the tracked elbow→hand segment
    (:func:`perception.skeleton.hand_length`: Drillis & Contini's forearm 0.146 H and hand
    0.108 H, Winter 2009, Fig. 4.1): the plane-to-hand tolerance is the larger of
    ``max_hand_distance_m`` and ``max_hand_distance_hands`` hand lengths, the hand
    exclusion the larger of ``hand_exclusion_m`` and ``hand_exclusion_hands`` hand
    lengths. False: the fixed metre values alone."""
    max_hand_distance_hands: float = 0.4
    """With ``hand_scaled_tolerances``, a board's plane may pass this many hand lengths from
    the hand point. An adult pinches a board in the thumb–index web, at the palm's radial
    edge: half the hand breadth (hand breadth ≈ 0.45 hand length, ANSUR II means, Gordon et al.
    2014) plus a finger's thickness (≈ 0.05 hand length) from the palm centre, 0.27 hand
    lengths (4.4 cm for a 1.50 m person, 5.8 cm at 1.95 m); 0.4 leaves ~2.5–3 cm for the
    tracker's error on the hand point."""
    hand_exclusion_hands: float = 0.25
    """With ``hand_scaled_tolerances``, AoI points within this many hand lengths of the hand
    point join no plane candidate: the palm's half breadth (0.225 hand lengths, ANSUR II
    means) about its centre, so a larger palm's flat faces do not become candidates; the
    board's near edge, in the web beyond the knuckles, is further (about 0.4 hand lengths)."""
    behind_depth_m: float = 0.025
    """A pixel of one board candidate next to a pixel of another that is nearer the camera
    and this far off the first one's plane is hidden by it [m] (a finger resting on a
    board, 9 mm thick, is nearer than this to it; a wall behind the board is further)."""
    behind_pixels: int = 8
    """A board candidate that this many of its pixels show hidden by another is a surface
    behind it (a wall, a bench top), not the board."""
    core_neighbours: int = 6
    """With ``selection``, a candidate is the connected component of the inliers with
    at least this many inlier 8-neighbours (its core), grown back by one pixel: the thin
    band where a palm's rim or a wrist crosses the board's slab does not join them
    (0-8; 0: plain components)."""
    edge_on: bool = True
    """With ``selection``, also look for a board seen nearly edge-on (True: ours). At
    incidence θ a board shows cos θ of its face-on pixels: a 12 × 7.5 cm board 2° from
    edge-on at 1.2 m from the Kinect-like camera is a sliver of about 40-60 pixels, one or
    two wide, broken by the sensor's dropout next to depth jumps. RANSAC seldom draws three
    of them among the AoI's hundreds of points, and any band of pixels a few wide is a
    plane through the camera within ``ransac.threshold_m``, so a plane test cannot tell the
    sliver from the hand. The sliver is found by its shape instead: pixels on a structure
    at most ``thin_px`` thick (depth steps of ``thin_jump_m`` or more on both
    sides, or no return), linked across gaps of ``edge_on_link_px``; its 3D points fix
    the plane (depth noise runs along the rays, which lie nearly in it). It is a candidate
    when its plane is seen more than ``edge_on_deg`` from face-on and spreads
    ``edge_on_min_width_m`` both ways, and a board (``ransac.min_inliers`` points
    are enough) by the same tests as the others."""
    edge_on_margin_m: float = 0.03
    """The edge-on candidate is the weaker evidence (tens of points on a plane through the
    camera, which heavy depth noise can fake: noisy_depth seed 5000 took such a band for a
    board seen 47° from face-on): it must reach this far beyond the hand exclusion to be a
    board, and this much beyond the other boards to be chosen [m]. Where it is the board,
    the best other candidate is a plane of the hand, a board's length shorter."""
    edge_on_deg: float = 80.0
    """An edge-on candidate's plane is seen at least this far from face-on [deg]."""
    edge_on_link_px: int = 4
    """Thin pixels this close in both image directions are linked [px]. The slivers of the
    steep scenario's edge-on boards (88-89° from face-on, 50 % edge dropout) had gaps of
    up to 3-5 pixels."""
    edge_on_min_width_m: float = 0.015
    """An edge-on candidate spreads at least this far along both in-plane axes [m] (the
    rim of a curved surface, a cable: one axis only)."""
    thin_jump_m: float = 0.03
    """Neighbour pixels whose distances from the camera differ by this much lie on different
    surfaces, for the thin-pixel test [m]."""
    thin_px: int = 3
    """A structure at most this many pixels thick along one image direction is thin."""
    switch_deg: float = 30.0
    """With ``selection``: a frame whose board is turned more than this from the board
    taken within ``switch_hold_s`` [deg], and reaches ``switch_reach_m`` less far
    beyond the hand, has missed the board: NOT_A_BOARD (a person turns a board by a few
    degrees a frame at most)."""
    switch_hold_s: float = 0.3
    """How long the last board taken holds against another surface [s] (0: off); a board
    missed for longer lets the next one be taken."""
    switch_reach_m: float = 0.01
    """A surface reaching this much less far than the last board is not it [m]."""
    surface_memory_s: float = 1.0
    """With ``selection``, a plane rejected as larger than the AoI (cut by opposite faces, or
    by three: a bench top, a wall, a torso) is remembered this long after it was last seen so
    [s]; a candidate in a remembered plane (``surface_match_deg``, ``surface_match_m``) is
    rejected as well. What hides one of a bench top's cuts (the gripper coming in over it,
    the board itself) does not make the bench a board: in a low offer the bench runs 5-8 cm
    under the hand, within the plane-to-hand tolerance, and reaches further toward the robot
    than the board does. The plane of the board last taken is never remembered. 0: off."""
    surface_match_deg: float = 5.0
    """A candidate is in a remembered plane when their normals are within this [deg]..."""
    surface_match_m: float = 0.015
    """...and the candidate's plane, at the point nearest the hand, lies within this of it [m]
    (a bench seen again moves by the depth noise and the plane fit's error, a few mm; a board
    held over it is centimetres above)."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "min_target_extent_m": _NON_NEGATIVE,
        "candidates": Range(1, 8, integer=True),
        "core_neighbours": Range(0, 8, integer=True),
        "edge_on_deg": Range(45.0, 90.0),
        "edge_on_margin_m": Range(0.0, 1.0),
        "switch_deg": Range(0.0, 90.0),
        "switch_hold_s": Range(0.0, 10.0),
        "switch_reach_m": Range(0.0, 1.0),
        "surface_memory_s": Range(0.0, 60.0),
        "surface_match_deg": Range(0.0, 45.0),
        "surface_match_m": Range(0.0, 0.5),
        "edge_on_link_px": Range(1, 16, integer=True),
        "edge_on_min_width_m": Range(0.0, 1.0),
        "thin_jump_m": Range(0.0, 1.0, lo_open=True),
        "thin_px": Range(1, 8, integer=True),
        "behind_depth_m": _POSITIVE,
        "behind_pixels": Range(1, integer=True),
        "max_hand_distance_m": _POSITIVE,
        "face_tolerance_m": _NON_NEGATIVE,
        "min_cut_m": _POSITIVE,
        "hand_exclusion_m": _NON_NEGATIVE,
        "max_hand_distance_hands": _NON_NEGATIVE,
        "hand_exclusion_hands": _NON_NEGATIVE,
        "min_target_points": Range(3, integer=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        _check_bools(self, ("selection", "hand_scaled_tolerances"))


@dataclasses.dataclass(frozen=True, kw_only=True)
class GraspConfig(_Section):
    """The grasp frame on the board (paper §4.3)."""

    extension_factor: float = 1.5
    """k of eq. 5: the query point extends elbow→hand to ``elbow + k (hand − elbow)``."""
    reach_margin_m: float = 0.01
    """The grasp query reaches at least this far beyond the board along grasp z [m]."""
    edge_band_m: float = 0.003
    """Edge points within this of the nearest one are averaged into the grasp point [m]."""
    rule: str = "far_edge"
    """``"far_edge"`` (ours): the query point reaches beyond the board's far edge and the edge
    point is conditioned (slid onto the plane, edge band mean, half a pixel outward; see
    ``perception/README.md``). ``"nearest_point"``: the paper's eq. 7 verbatim, the target
    point nearest the extended point ``elbow + extension_factor (hand − elbow)`` projected
    on the plane. Either way the grasp point is kept inside the AoI."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "reach_margin_m": _POSITIVE,
        "edge_band_m": _NON_NEGATIVE,
        "extension_factor": Range(1),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        if self.rule not in GRASP_RULES:
            accepted = ", ".join(repr(r) for r in GRASP_RULES)
            raise PerceptionError(f"rule must be one of {accepted}; got {self.rule!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensorConfig(_Section):
    """What the robot knows of its depth camera beyond the intrinsics (issue 30): the axial
    noise its datasheet gives, ``σ(z) = sigma_const_m + sigma_linear_m·z +
    sigma_quadratic_m·z²`` [m] (structured light and stereo: the z² term; time of flight: the
    constant and linear terms), and how the thresholds follow the calibration.

    Each frame (:meth:`perception.Perceiver.update`), with z the AoI's optical depth:

    * the RANSAC slab half-width is ``max(ransac.threshold_m, threshold_sigmas·σ(z))``: the
      fixed 5 mm was set on the Kinect-like camera at 1.2-1.5 m (1.5-2.3 σ there); at 2.2 m
      that camera's noise is 7 mm and a 5 mm slab breaks the board into pieces;
    * the point counts (``board.min_target_points``, ``ransac.min_inliers``) are board areas at
      the sampling they were set for: when the AoI's samples lie farther apart than
      ``coarsest_spacings`` × ``aoi.sample_spacing_m`` (a low-resolution or distant camera:
      8.4 mm at 2.2 m from a 320 × 240 Kinect), each count is scaled by the ratio of the
      point densities, down to ``min_points``.

    All zeros (the default of a bare ``PerceptionConfig``): the slab stays ``threshold_m``.
    Episodes fill the noise in from their camera model (``jarvis_mj.sim.cameras``).
    ``calibrated`` False: neither applies (the paper's fixed threshold and counts).
    """

    calibrated: bool = True
    sigma_const_m: float = 0.0
    sigma_linear_m: float = 0.0
    sigma_quadratic_m: float = 0.0
    threshold_sigmas: float = 1.5
    coarsest_spacings: float = 1.5
    min_points: int = 12

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "sigma_const_m": _NON_NEGATIVE,
        "sigma_linear_m": Range(-0.05, 0.05),
        "sigma_quadratic_m": _NON_NEGATIVE,
        "threshold_sigmas": _NON_NEGATIVE,
        "coarsest_spacings": Range(1.0),
        "min_points": Range(3, integer=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        _check_bools(self, ("calibrated",))

    def sigma_m(self, z_m: float) -> float:
        """The axial noise at optical depth ``z_m`` [m]."""
        z = float(z_m)
        return max(
            self.sigma_const_m + self.sigma_linear_m * z + self.sigma_quadratic_m * z * z, 0.0
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class FiltersConfig(_Section):
    """The skeleton and plane filters across frames (paper §5: a Kalman filter on the points,
    a filter on the plane coefficients; :class:`perception.skeleton.SkeletonFilter`,
    :class:`perception.filters.PlaneFilter`)."""

    skeleton: bool = True
    """Filter the skeleton (True: ours; False: each raw skeleton as it comes, the paper)."""
    skeleton_max_jump_m: float = 0.15
    """Per-update joint displacement above which a skeleton is an outlier [m]."""
    skeleton_max_burst_frames: int = 3
    """Outlier bursts up to this long are rejected; a jump persisting longer is re-acquired."""
    skeleton_smoothing: float = 0.6
    """EMA weight of a new accepted skeleton sample, (0, 1]; 1 = no smoothing."""
    skeleton_hold_s: float = 0.5
    """Longest hold-over of the last accepted skeleton (through dropouts and outliers) [s]."""
    plane: bool = True
    """Filter the board plane (True: ours; False: each frame's plane as measured, the paper)."""
    plane_smoothing: float = 0.5
    """EMA weight of a new plane, (0, 1]; 1 = no smoothing."""
    plane_reset_angle_deg: float = 10.0
    """A measured normal turned more than this from the filtered one restarts the filter [deg]."""
    plane_reset_offset_m: float = 0.02
    """A new board centroid further than this from the filtered plane restarts the filter [m]."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "skeleton_hold_s": _POSITIVE,
        "skeleton_max_jump_m": _POSITIVE,
        "plane_reset_angle_deg": _POSITIVE,
        "plane_reset_offset_m": _POSITIVE,
        "skeleton_smoothing": _UNIT,
        "plane_smoothing": _UNIT,
        "skeleton_max_burst_frames": Range(0, integer=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self, self._RANGES, PerceptionError)
        _check_bools(self, ("skeleton", "plane"))


_SECTIONS: Mapping[str, type[_Section]] = {
    "forearm": ForearmConfig,
    "hand": HandConfig,
    "aoi": AoiConfig,
    "ransac": RansacConfig,
    "board": BoardConfig,
    "grasp": GraspConfig,
    "filters": FiltersConfig,
}
"""The sections of :class:`PerceptionConfig`: field name -> class."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerceptionConfig(_Section):
    """Perception parameters, in sections; units in the field names. Vary with
    :meth:`replace` (a section with its own ``replace``)."""

    robot_reference: tuple[float, float, float]
    """World point the "offered" cue measures distances to (e.g. the robot base) [m]."""
    world_up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """The world frame's up direction (against gravity; the robot knows it from its base
    mounting), for ``aoi.max_vertical_offset_m``."""
    depth_min_m: float = 0.2
    """Nearest depth the camera returns [m]; nearer is no return."""
    depth_max_m: float = 6.0
    """Furthest depth the camera returns [m]; further is no return."""
    seed: int = 0
    """Seed of the RANSAC generator when the Perceiver is not given one."""
    forearm: ForearmConfig = dataclasses.field(default_factory=ForearmConfig)
    hand: HandConfig = dataclasses.field(default_factory=HandConfig)
    aoi: AoiConfig = dataclasses.field(default_factory=AoiConfig)
    ransac: RansacConfig = dataclasses.field(default_factory=RansacConfig)
    board: BoardConfig = dataclasses.field(default_factory=BoardConfig)
    grasp: GraspConfig = dataclasses.field(default_factory=GraspConfig)
    filters: FiltersConfig = dataclasses.field(default_factory=FiltersConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)

    MOVED_FIELDS: ClassVar[Mapping[str, str]] = types.MappingProxyType(
        {
            "forearm_radius_m": "forearm.radius_m",
            "min_forearm_length_m": "forearm.min_length_m",
            "hand_sphere": "hand.sphere",
            "hand_sphere_radius_m": "hand.sphere_radius_m",
            "hand_sphere_offset_m": "hand.sphere_offset_m",
            "aoi_size_m": "aoi.size_m",
            "aoi_offset_m": "aoi.offset_m",
            "aoi_max_vertical_offset_m": "aoi.max_vertical_offset_m",
            "aoi_sample_spacing_m": "aoi.sample_spacing_m",
            "aoi_min_samples": "aoi.min_samples",
            "aoi_grow_m": "aoi.grow_m",
            "ransac_threshold_m": "ransac.threshold_m",
            "ransac_max_iterations": "ransac.max_iterations",
            "ransac_confidence": "ransac.confidence",
            "ransac_batch_size": "ransac.batch_size",
            "ransac_score_points": "ransac.score_points",
            "ransac_refine_rounds": "ransac.refine_rounds",
            "ransac_local_optimisation": "ransac.local_optimisation",
            "min_plane_inliers": "ransac.min_inliers",
            "board_selection": "board.selection",
            "board_candidates": "board.candidates",
            "min_target_points": "board.min_target_points",
            "min_target_extent_m": "board.min_target_extent_m",
            "board_max_hand_distance_m": "board.max_hand_distance_m",
            "board_face_tolerance_m": "board.face_tolerance_m",
            "board_min_cut_m": "board.min_cut_m",
            "board_hand_exclusion_m": "board.hand_exclusion_m",
            "hand_scaled_tolerances": "board.hand_scaled_tolerances",
            "board_max_hand_distance_hands": "board.max_hand_distance_hands",
            "board_hand_exclusion_hands": "board.hand_exclusion_hands",
            "board_behind_depth_m": "board.behind_depth_m",
            "board_behind_pixels": "board.behind_pixels",
            "board_core_neighbours": "board.core_neighbours",
            "board_edge_on": "board.edge_on",
            "board_edge_on_margin_m": "board.edge_on_margin_m",
            "board_edge_on_deg": "board.edge_on_deg",
            "board_edge_on_link_px": "board.edge_on_link_px",
            "board_edge_on_min_width_m": "board.edge_on_min_width_m",
            "board_thin_jump_m": "board.thin_jump_m",
            "board_thin_px": "board.thin_px",
            "board_switch_deg": "board.switch_deg",
            "board_switch_hold_s": "board.switch_hold_s",
            "board_switch_reach_m": "board.switch_reach_m",
            "board_surface_memory_s": "board.surface_memory_s",
            "board_surface_match_deg": "board.surface_match_deg",
            "board_surface_match_m": "board.surface_match_m",
            "extension_factor": "grasp.extension_factor",
            "grasp_reach_margin_m": "grasp.reach_margin_m",
            "grasp_edge_band_m": "grasp.edge_band_m",
            "grasp_rule": "grasp.rule",
            "skeleton_filter": "filters.skeleton",
            "max_joint_jump_m": "filters.skeleton_max_jump_m",
            "skeleton_max_burst_frames": "filters.skeleton_max_burst_frames",
            "skeleton_smoothing": "filters.skeleton_smoothing",
            "skeleton_hold_s": "filters.skeleton_hold_s",
            "plane_filter": "filters.plane",
            "plane_smoothing": "filters.plane_smoothing",
            "plane_reset_angle_deg": "filters.plane_reset_angle_deg",
            "plane_reset_offset_m": "filters.plane_reset_offset_m",
        }
    )
    """Each field of the earlier flat config that moved into a section -> its dotted path
    now (``"ransac_max_iterations"`` -> ``"ransac.max_iterations"``); the TOML loader names
    the new place of an old key with it."""

    _RANGES: ClassVar[Mapping[str, Range]] = {
        "depth_min_m": _POSITIVE,
        "depth_max_m": _POSITIVE,
        "seed": Range(0, integer=True),
    }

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
        for name, kind in _SECTIONS.items():
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise PerceptionError(
                    f"{name} must be a {kind.__name__}; got {type(value).__name__} {value!r}"
                )
        check_ranges(self, self._RANGES, PerceptionError)
        if not self.depth_max_m > self.depth_min_m:
            raise PerceptionError(f"depth_max_m must be > depth_min_m; got {self.depth_max_m!r}")
