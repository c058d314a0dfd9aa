"""The perception pipeline: :class:`Perceiver` (paper §3–4.3), its parameters a
:class:`~perception.config.PerceptionConfig`.

One :meth:`Perceiver.update` per depth frame, each stage a method of its own:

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
6. grasp frame (the far-edge rule or eq. 7 verbatim, ``grasp.rule``), its point kept
   inside the AoI → ``OK``.

Bad data never raises; only malformed inputs (shapes, dtypes, types) do.
"""

from __future__ import annotations

import copy
import math
import time
from typing import NamedTuple

import numpy as np

from perception._segment_kernels import VERDICT_SPANS
from perception.aoi import (
    AoiCloud,
    aoi_box,
    check_self_mask,
    crop_aoi_unchecked,
    crop_near_unchecked,
    occlusion_unchecked,
)
from perception.config import PerceptionConfig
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
)

__all__ = ["Perceiver"]

_REFINE_RADIUS_SPACINGS = 5.0
"""The coarse-to-fine grasp search reads every pixel within this many sample spacings of
the strided grasp point (15 mm with 3 mm): at a slanted far edge the sample nearest the
query point can be several samples along the edge from the pixel nearest it."""
_MAX_SURFACES = 8
"""Most surfaces remembered as larger than the AoI (``board.surface_memory_s``): a bench top,
a wall, a torso and some to spare; the oldest goes first."""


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
            max_jump_m=config.filters.skeleton_max_jump_m,
            hold_s=config.filters.skeleton_hold_s,
            smoothing=config.filters.skeleton_smoothing,
            max_burst_frames=config.filters.skeleton_max_burst_frames,
        )
        self._plane_filter = PlaneFilter(
            smoothing=config.filters.plane_smoothing,
            reset_angle_deg=config.filters.plane_reset_angle_deg,
            reset_offset_m=config.filters.plane_reset_offset_m,
        )
        self._frame_config = config  # the config of the frame being perceived (_calibrated)
        self._frame_sigma = 0.0  # and the depth noise at its AoI [m]
        self._calibrated_configs: dict[tuple[float, int, int], PerceptionConfig] = {}
        # the last board taken: (normal (3,), reach beyond the hand [m], stamp [s])
        self._last_board: tuple[np.ndarray, float, float] | None = None
        # How far each AoI face is moved out (lo x, y, z, hi x, y, z) [m]: the faces the
        # last board taken cut (``aoi.grow_m``).
        self._grow = np.zeros(6)
        # Planes rejected as larger than the AoI: ((nx, ny, nz, offset), stamp [s]) each, and
        # the plane of the board last taken with its stamp (``board.surface_memory_s``).
        self._surfaces: list[tuple[np.ndarray, float]] = []
        self._taken: tuple[np.ndarray, float] | None = None

    def reset(self) -> None:
        """Clear the skeleton and plane filters, the memory of the board and of the surfaces
        larger than the AoI (and reseed the generator if owned)."""
        self._skeleton_filter.reset()
        self._plane_filter.reset()
        self._last_board = None
        self._grow = np.zeros(6)
        self._surfaces = []
        self._taken = None
        if self._own_rng:
            self.rng = np.random.default_rng(self.config.seed)

    def _filtered(
        self, skeleton: Skeleton, skeleton_filter: SkeletonFilter
    ) -> tuple[Skeleton | None, bool]:
        """Stage 1: the skeleton perception uses (filtered, when configured), and whether the
        raw one was rejected."""
        if self.config.filters.skeleton:
            return skeleton_filter.update(skeleton)
        return (skeleton, False) if skeleton.tracked else (None, True)

    def _board_lost(self, seg: BoardSegment, stamp_s: float) -> bool:
        """True when this frame's board is another surface than the one taken a moment ago:
        turned more than ``board.switch_deg`` from it and reaching less far beyond the hand,
        within ``board.switch_hold_s`` of it (a board nearly edge-on to the camera is
        missed on some frames, the gripper hiding part of its sliver, and a plane of the
        hand is then the best candidate). A person turns a board by a few degrees a frame;
        a surface that reaches further is taken at once (the board reaches furthest)."""
        cfg = self.config
        if not cfg.board.selection or cfg.board.switch_hold_s <= 0.0:
            return False
        info = seg.candidates
        if info is None or not 0 <= seg.chosen < info.shape[0]:
            return False
        reach = float(info[seg.chosen, 3])
        last = self._last_board
        if last is not None and 0.0 <= stamp_s - last[2] <= cfg.board.switch_hold_s:
            cos = abs(float(seg.normal @ last[0]))
            turned = cos < math.cos(math.radians(cfg.board.switch_deg))
            if turned and reach < last[1] - cfg.board.switch_reach_m:
                return True
        self._last_board = (np.array(seg.normal, dtype=float), reach, float(stamp_s))
        return False

    def _same_plane(self, a: np.ndarray, b: np.ndarray, point: np.ndarray) -> bool:
        """Planes ``a`` and ``b`` ((nx, ny, nz, offset) each) are one surface
        (``board.surface_match_deg``, ``board.surface_match_m``): their normals that close,
        and ``b`` at its point nearest ``point`` (3,) that near ``a``."""
        cfg = self.config.board
        na, nb = a[:3], b[:3]
        if abs(float(na @ nb)) < math.cos(math.radians(cfg.surface_match_deg)):
            return False
        foot = point - (float(nb @ point) + float(b[3])) * nb
        return abs(float(na @ foot) + float(a[3])) <= cfg.surface_match_m

    def _known_surfaces(self, stamp_s: float) -> np.ndarray | None:
        """(m, 4) the remembered surfaces larger than the AoI still within
        ``board.surface_memory_s`` of ``stamp_s``; None: none (or the memory is off)."""
        memory = self.config.board.surface_memory_s
        rows = [p for p, t in self._surfaces if 0.0 <= stamp_s - t <= memory]
        return np.array(rows) if rows else None

    def _remember_surfaces(self, seg: BoardSegment, hand: np.ndarray, stamp_s: float) -> None:
        """Remember this frame's candidates rejected as larger than the AoI (natively or as a
        known surface), except one in the plane of the board taken within the last
        ``board.surface_memory_s`` (a board cut by opposite faces on a frame stays a board)."""
        cfg = self.config.board
        if not cfg.selection or cfg.surface_memory_s <= 0.0:
            return
        info, planes = seg.candidates, seg.planes
        if info is None or planes is None:
            return
        memory = cfg.surface_memory_s
        kept = [(p, t) for p, t in self._surfaces if 0.0 <= stamp_s - t <= memory]
        taken = self._taken
        if taken is not None and not 0.0 <= stamp_s - taken[1] <= memory:
            taken = None
        for k in np.flatnonzero(info[:, 0] == VERDICT_SPANS).tolist():
            plane = planes[k]
            if taken is not None and self._same_plane(taken[0], plane, hand):
                continue
            kept = [(p, t) for p, t in kept if not self._same_plane(p, plane, hand)]
            kept.append((plane.copy(), float(stamp_s)))
        self._surfaces = kept[-_MAX_SURFACES:]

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
        if skel is None or is_degenerate(skel.elbow, skel.hand, cfg.forearm.min_length_m):
            return None
        if not hand_offered(skel.elbow, skel.hand, self._reference):
            return None
        return self._grown(self._cube(skel))

    def _cube(self, skel: Skeleton) -> Box:
        """The AoI about the hand of ``skel`` before any face is moved out (the paper's cube,
        ``aoi.max_vertical_offset_m`` applied)."""
        cfg = self.config
        return aoi_box(
            skel.elbow,
            skel.hand,
            cfg.aoi.size_m,
            cfg.aoi.offset_m,
            self._up,
            cfg.aoi.max_vertical_offset_m,
        )

    def _grown(self, cube: Box) -> Box:
        """``cube`` with the faces the last board cut moved out (``aoi.grow_m``)."""
        grow = self._grow
        if not grow.any():
            return cube
        lo = cube.center - cube.half_size - grow[:3]
        hi = cube.center + cube.half_size + grow[3:]
        return Box(center=0.5 * (lo + hi), half_size=0.5 * (hi - lo))

    def _grow_faces(self, cube: Box, points: np.ndarray) -> None:
        """Move out, for the next frame, each face of ``cube`` that the board ``points``
        (M, 3) [m] cut: those within ``board.face_tolerance_m`` of it or beyond spread at
        least ``board.min_cut_m`` along it (a corner poking out is no cut); the others stay
        the cube's. A grown face the board still reaches past the cube is grown again."""
        cfg = self.config
        grow = np.zeros(6)
        # Only along a board the selection chose as held (``board.selection``, the built-in
        # segmentation): the paper's largest plane can be the bench top, and growing along
        # it takes in more bench (``no_board_selection`` on the large split: 113 of 238).
        chosen = cfg.board.selection and self.segmenter is None
        if chosen and cfg.aoi.grow_m > 0.0 and points.shape[0]:
            tol, chord = cfg.board.face_tolerance_m, cfg.board.min_cut_m
            lo = (cube.center - cube.half_size + tol).tolist()
            hi = (cube.center + cube.half_size - tol).tolist()
            for j in range(3):  # most frames: no point near any face, six reductions in all
                # (a column's reduction: numpy's along axis 0 of (M, 3) costs ten times as much)
                col = points[:, j]
                for f, hit in ((j, float(col.min()) <= lo[j]), (j + 3, float(col.max()) >= hi[j])):
                    if not hit:
                        continue
                    on = points[col <= lo[j] if f == j else col >= hi[j]]
                    spread = max(float(np.ptp(on[:, k])) for k in range(3)) if len(on) else 0.0
                    if spread >= chord:
                        grow[f] = cfg.aoi.grow_m
        self._grow = grow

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
        :data:`_REFINE_RADIUS_SPACINGS` × ``aoi.sample_spacing_m`` of it that lie in the
        plane's RANSAC slab (:func:`perception.grasp.refine_grasp_unchecked`); unchanged
        when fewer than 3 such pixels are seen."""
        cfg = self.config
        spacing = cfg.aoi.sample_spacing_m
        local = crop_near_unchecked(
            frame,
            box,
            grasp.position,
            _REFINE_RADIUS_SPACINGS * spacing,
            cfg.depth_min_m,
            cfg.depth_max_m,
            self_mask,
        )
        local = local[np.abs(local @ plane.normal + plane.offset) < cfg.ransac.threshold_m]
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
            cfg.grasp.extension_factor,
            cfg.grasp.reach_margin_m,
            cfg.grasp.edge_band_m,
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
        clock = _StageClock()
        _check_update_args(frame, skeleton, self_mask)
        found: dict[str, object] = {}  # the result's fields, as the stages find them

        skel = self._skeleton_stage(skeleton, found)
        clock.lap("skeleton")
        if skel is None:
            return clock.result(Status.NO_SKELETON, found)
        boxes = self._arm_stage(skel, found)
        if isinstance(boxes, Status):
            return clock.result(boxes, found)
        cube, box = boxes
        # This frame's AoI holds the faces grown: a frame without a board taken leaves the
        # next one the cube (a face grown onto something that is no board is not kept).
        self._grow = np.zeros(6)

        found["camera_position"] = np.array(frame.world_from_camera[:3, 3], dtype=float)
        found["occlusion"] = occlusion_unchecked(frame, box)
        cloud = self._crop_stage(frame, box, self_mask)
        clock.lap("crop")
        if cloud is None:
            return clock.result(Status.AOI_OUT_OF_VIEW, found)
        found["aoi_points"] = cloud.points
        if cloud.points.shape[0] < 3:
            return clock.result(Status.EMPTY_AOI, found)

        self._frame_config = self._calibrated(frame, box, cloud.stride)
        found["depth_sigma_m"] = self._frame_sigma
        seg = self._segment_stage(frame, cloud, box, skel, clock)
        if isinstance(seg, BoardSegment):
            self._remember_surfaces(seg, skel.hand, frame.stamp_s)
        stage = "segment" if self.segmenter is None else "custom_segment"
        board = None if seg is None else self._board_of(cloud, seg)
        if board is None:
            clock.lap(stage)
            return clock.result(Status.NO_PLANE, found)
        found["target_points"] = board.points
        clock.lap(stage)
        measured = Plane(normal=board.normal, offset=board.offset, inlier_count=board.n_points)
        stop = self._board_stage(seg, board, frame.stamp_s)
        if stop is not None:
            return clock.result(stop, found | {"plane": measured})
        plane = self._plane_stage(measured, board)
        found["plane"] = plane
        self._grow_faces(cube, board.points)
        self._taken = (np.append(board.normal, board.offset), float(frame.stamp_s))

        grasp = self._grasp_stage(frame, box, plane, board, skel, cloud.stride, self_mask)
        clock.lap("grasp")
        return clock.result(Status.OK, found | {"grasp": grasp})

    def _skeleton_stage(self, skeleton: Skeleton, found: dict[str, object]) -> Skeleton | None:
        """Stage 1: the skeleton filter; the skeleton used (None: NO_SKELETON)."""
        skel, rejected = self._filtered(skeleton, self._skeleton_filter)
        found["skeleton_rejected"] = rejected
        if skel is not None:
            found["skeleton"] = skel
        return skel

    def _arm_stage(self, skel: Skeleton, found: dict[str, object]) -> tuple[Box, Box] | Status:
        """Stages 2-3: the forearm capsule (published for every later status), the length
        check (``DEGENERATE_SKELETON``), the hand sphere, the AoI box and the "mine!" cue
        (``HAND_NOT_OFFERED``). Returns (the cube, the AoI: the cube with the faces the last
        board cut moved out), or the status to stop with."""
        cfg = self.config
        elbow, hand = skel.elbow, skel.hand
        forearm: Capsule = forearm_capsule(elbow, hand, cfg.forearm.radius_m)
        found["forearm"] = forearm
        if is_degenerate(elbow, hand, cfg.forearm.min_length_m):
            return Status.DEGENERATE_SKELETON
        sphere: Sphere | None = None
        if cfg.hand.sphere:
            sphere = hand_sphere(elbow, hand, cfg.hand.sphere_radius_m, cfg.hand.sphere_offset_m)
        found["hand_sphere"] = sphere
        cube = self._cube(skel)
        box = self._grown(cube)
        found["aoi"] = box
        if not hand_offered(elbow, hand, self._reference):
            self._grow = np.zeros(6)  # "mine!": the offer is over
            return Status.HAND_NOT_OFFERED
        return cube, box

    def _crop_stage(
        self, frame: DepthFrame, box: Box, self_mask: np.ndarray | None
    ) -> AoiCloud | None:
        """Stage 4: the AoI's points, strided by ``aoi.sample_spacing_m`` (read again at
        every pixel when fewer than ``aoi.min_samples``); None: the AoI is out of view."""
        cfg = self.config
        depth_min, depth_max = cfg.depth_min_m, cfg.depth_max_m
        cloud = crop_aoi_unchecked(
            frame, box, depth_min, depth_max, self_mask, cfg.aoi.sample_spacing_m
        )
        if cloud is not None and cloud.stride > 1 and cloud.points.shape[0] < cfg.aoi.min_samples:
            cloud = crop_aoi_unchecked(frame, box, depth_min, depth_max, self_mask)
        return cloud

    def _segment_stage(
        self,
        frame: DepthFrame,
        cloud: AoiCloud,
        box: Box,
        skel: Skeleton,
        clock: _StageClock,
    ) -> np.ndarray | BoardSegment | None:
        """Stage 5a: the board among the AoI's points: the paper's plane made to pick the
        board (:func:`perception.segment.segment_board`), or the segmenter the user swapped
        in. None: no plane."""
        if self.segmenter is None:
            return segment_board(
                cloud,
                self._frame_config,
                self.rng,
                clock.lap,
                box=box,
                elbow=skel.elbow,
                hand=skel.hand,
                camera_origin=frame.world_from_camera[:3, 3].copy(),
                known_surfaces=self._known_surfaces(frame.stamp_s),
            )
        return self.segmenter(cloud, self._frame_config, self.rng)

    def _calibrated(self, frame: DepthFrame, box: Box, stride: int) -> PerceptionConfig:
        """The config this frame's segmentation uses (``config.sensor``): the RANSAC slab no
        thinner than ``sensor.threshold_sigmas`` noise deviations at the AoI's optical depth,
        and the point counts scaled by the density of a sampling coarser than
        ``sensor.coarsest_spacings`` design spacings. ``config`` itself when neither applies
        (the Kinect-like camera up to about 1.5 m)."""
        cfg = self.config
        sensor = cfg.sensor
        t = frame.world_from_camera
        z = float((box.center - t[:3, 3]) @ t[:3, 2])  # the AoI centre's optical depth
        self._frame_sigma = 0.0
        if not (sensor.calibrated and z > 0.0):
            return cfg
        self._frame_sigma = sensor.sigma_m(z)
        threshold = max(cfg.ransac.threshold_m, sensor.threshold_sigmas * sensor.sigma_m(z))
        k = frame.intrinsics
        spacing = stride * z / math.sqrt(k.fx * k.fy)  # [m] between the AoI's samples
        coarsest = sensor.coarsest_spacings * cfg.aoi.sample_spacing_m
        scale = 1.0 if spacing <= coarsest or coarsest <= 0.0 else (coarsest / spacing) ** 2

        def scaled(count: int) -> int:
            return (
                count
                if scale >= 1.0
                else min(count, max(sensor.min_points, math.ceil(count * scale)))
            )

        key = (threshold, scaled(cfg.board.min_target_points), scaled(cfg.ransac.min_inliers))
        if key == (cfg.ransac.threshold_m, cfg.board.min_target_points, cfg.ransac.min_inliers):
            return cfg
        found = self._calibrated_configs.get(key)
        if found is None:
            if len(self._calibrated_configs) > 256:
                self._calibrated_configs.clear()
            found = cfg.replace(
                ransac=cfg.ransac.replace(threshold_m=key[0], min_inliers=key[2]),
                board=cfg.board.replace(min_target_points=key[1]),
            )
            self._calibrated_configs[key] = found
        return found

    def _board_of(self, cloud: AoiCloud, seg: np.ndarray | BoardSegment) -> _Board | None:
        """Stage 5b: the board's points, centroid, extent and plane from the segmenter's
        answer (a mask or a :class:`BoardSegment`); None (NO_PLANE) with fewer than
        ``ransac.min_inliers`` points.

        Raises:
            PerceptionError: a custom segmenter's answer is not a mask over the AoI points.
        """
        mask = seg.mask if isinstance(seg, BoardSegment) else np.asarray(seg)
        if mask.shape != (cloud.points.shape[0],) or mask.dtype != np.bool_:
            raise PerceptionError(
                f"segmenter must return a ({cloud.points.shape[0]},) bool mask over the AoI "
                f"points, a BoardSegment or None; got {mask.dtype} {mask.shape}"
            )
        min_inliers = self._frame_config.ransac.min_inliers
        if self.segmenter is None and isinstance(seg, BoardSegment):
            # segment_board's own arrays: one compiled pass, no checks needed
            normal, offset, in_plane = seg.normal, seg.offset, seg.in_plane
            target, centroid, extent = board_points_unchecked(cloud.points, mask, in_plane)
            if target.shape[0] < min_inliers:
                return None
        else:
            target = cloud.points[mask]
            if target.shape[0] < min_inliers:
                return None
            if isinstance(seg, BoardSegment):
                normal, offset, in_plane = seg.normal, seg.offset, seg.in_plane
            else:
                normal, offset, in_plane = fit_plane_trimmed(target)
            extent = planar_extent(target, in_plane)
            centroid = centroid_unchecked(target)
        return _Board(target, centroid, extent, normal, offset)

    def _board_stage(
        self, seg: np.ndarray | BoardSegment | None, board: _Board, stamp_s: float
    ) -> Status | None:
        """Stage 5c: is it a board? ``NOT_A_BOARD`` when the segmenter found none, or another
        surface than the board taken a moment ago (:meth:`_board_lost`); ``TARGET_TOO_SMALL``
        below ``board.min_target_points`` (``ransac.min_inliers`` seen edge-on) or
        ``board.min_target_extent_m``; None: a board."""
        cfg = self._frame_config
        if isinstance(seg, BoardSegment) and seg.status is Status.NOT_A_BOARD:
            return Status.NOT_A_BOARD
        if isinstance(seg, BoardSegment) and self._board_lost(seg, stamp_s):
            return Status.NOT_A_BOARD
        edge_on = isinstance(seg, BoardSegment) and seg.edge_on
        min_points = cfg.ransac.min_inliers if edge_on else cfg.board.min_target_points
        if board.n_points < min_points or board.extent < cfg.board.min_target_extent_m:
            return Status.TARGET_TOO_SMALL
        return None

    def _plane_stage(self, measured: Plane, board: _Board) -> Plane:
        """Stage 5d: the plane filter (``filters.plane``), at the board's centroid."""
        if self.config.filters.plane:
            return self._plane_filter.update(measured, board.centroid)
        return measured

    def _grasp_stage(
        self,
        frame: DepthFrame,
        box: Box,
        plane: Plane,
        board: _Board,
        skel: Skeleton,
        stride: int,
        self_mask: np.ndarray | None,
    ) -> GraspFrame:
        """Stage 6: the grasp frame by ``grasp.rule`` (eq. 7 verbatim or the far-edge rule,
        coarse to fine on a strided crop), its point kept inside the AoI."""
        cfg = self.config
        elbow, hand, target = skel.elbow, skel.hand, board.points
        if cfg.grasp.rule == "nearest_point":
            grasp = nearest_point_grasp_unchecked(
                plane,
                target,
                board.centroid,
                elbow,
                hand,
                frame.world_from_camera,
                cfg.grasp.extension_factor,
            )
        else:
            grasp = grasp_frame_unchecked(
                plane,
                target,
                board.centroid,
                elbow,
                hand,
                frame.world_from_camera,
                frame.intrinsics,
                cfg.grasp.extension_factor,
                cfg.grasp.reach_margin_m,
                cfg.grasp.edge_band_m,
                stride=stride,
            )
            if stride > 1:  # coarse to fine: the edge point from every pixel near it
                grasp = self._refined(frame, box, plane, target, grasp, elbow, hand, self_mask)
        return clamp_grasp(grasp, box)


class _Board(NamedTuple):
    """The board's points found by stage 5b, and the plane fitted to them."""

    points: np.ndarray
    """(M, 3) the board's points [m]."""
    centroid: np.ndarray
    """(3,) their centroid [m]."""
    extent: float
    """Their largest in-plane extent [m]."""
    normal: np.ndarray
    """(3,) the plane's unit normal."""
    offset: float
    """The plane's offset: ``normal · p + offset = 0`` [m]."""

    @property
    def n_points(self) -> int:
        """M, the number of the board's points."""
        return int(self.points.shape[0])


class _StageClock:
    """Wall time of each stage of one :meth:`Perceiver.update` [ms], and its result."""

    def __init__(self) -> None:
        self._start = self._last = time.perf_counter()
        self.timings_ms: dict[str, float] = {}

    def lap(self, stage: str) -> None:
        """Record the time since the last lap (or the start) as ``stage``'s."""
        now = time.perf_counter()
        self.timings_ms[stage] = (now - self._last) * 1e3
        self._last = now

    def result(self, status: Status, fields: dict[str, object]) -> PerceptionResult:
        """The update's result with ``fields``, the timings and their ``"total"``."""
        self.timings_ms["total"] = (time.perf_counter() - self._start) * 1e3
        return PerceptionResult(status=status, timings_ms=self.timings_ms, **fields)  # type: ignore[arg-type]


def _check_update_args(frame: DepthFrame, skeleton: Skeleton, self_mask: np.ndarray | None) -> None:
    """Raise PerceptionError on malformed :meth:`Perceiver.update` arguments."""
    if not isinstance(frame, DepthFrame):
        raise PerceptionError(f"frame must be a DepthFrame; got {type(frame).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise PerceptionError(f"skeleton must be a Skeleton; got {type(skeleton).__name__}")
    check_self_mask(self_mask, frame.depth_m.shape)
