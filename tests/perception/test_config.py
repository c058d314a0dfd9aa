"""PerceptionConfig in sections: every flat field of the earlier config has a place, its
default is unchanged, each section checks its own ranges, and ``replace`` validates again."""

from __future__ import annotations

import dataclasses

import pytest

from perception import (
    AoiConfig,
    BoardConfig,
    FiltersConfig,
    ForearmConfig,
    GraspConfig,
    HandConfig,
    PerceptionConfig,
    PerceptionError,
    RansacConfig,
    SensorConfig,
)

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
SECTIONS = {
    "forearm": ForearmConfig,
    "hand": HandConfig,
    "aoi": AoiConfig,
    "ransac": RansacConfig,
    "board": BoardConfig,
    "grasp": GraspConfig,
    "filters": FiltersConfig,
    "sensor": SensorConfig,
}
NEWER_SECTIONS = {"sensor"}  # sections added after the flat config (no flat names to move)
TOP = {"robot_reference", "world_up", "depth_min_m", "depth_max_m", "seed"}
# The flat config's defaults (perception/perceiver.py before the sections), by flat name.
FLAT_DEFAULTS = {
    "forearm_radius_m": 0.05,
    "min_forearm_length_m": 0.05,
    "hand_sphere": True,
    "hand_sphere_radius_m": 0.06,
    "hand_sphere_offset_m": 0.02,
    "aoi_size_m": 0.2,
    "aoi_offset_m": 0.07,
    "aoi_max_vertical_offset_m": 0.03,
    "world_up": (0.0, 0.0, 1.0),
    "aoi_sample_spacing_m": 0.003,
    "aoi_min_samples": 500,
    "aoi_grow_m": 0.1,
    "depth_min_m": 0.2,
    "depth_max_m": 6.0,
    "ransac_threshold_m": 0.005,
    "ransac_max_iterations": 200,
    "ransac_confidence": 0.99,
    "ransac_batch_size": 32,
    "ransac_score_points": 512,
    "ransac_refine_rounds": 1,
    "ransac_local_optimisation": True,
    "board_selection": True,
    "board_candidates": 3,
    "board_max_hand_distance_m": 0.04,
    "board_face_tolerance_m": 0.008,
    "board_min_cut_m": 0.03,
    "board_hand_exclusion_m": 0.04,
    "hand_scaled_tolerances": True,
    "board_max_hand_distance_hands": 0.4,
    "board_hand_exclusion_hands": 0.25,
    "board_behind_depth_m": 0.025,
    "board_behind_pixels": 8,
    "board_core_neighbours": 6,
    "board_edge_on": True,
    "board_edge_on_margin_m": 0.03,
    "board_edge_on_deg": 80.0,
    "board_edge_on_link_px": 4,
    "board_edge_on_min_width_m": 0.015,
    "board_thin_jump_m": 0.03,
    "board_thin_px": 3,
    "board_switch_deg": 30.0,
    "board_switch_hold_s": 0.3,
    "board_switch_reach_m": 0.01,
    "board_surface_memory_s": 1.0,
    "board_surface_match_deg": 5.0,
    "board_surface_match_m": 0.015,
    "min_plane_inliers": 30,
    "min_target_points": 50,
    "min_target_extent_m": 0.03,
    "extension_factor": 1.5,
    "grasp_reach_margin_m": 0.01,
    "grasp_edge_band_m": 0.003,
    "grasp_rule": "far_edge",
    "skeleton_filter": True,
    "max_joint_jump_m": 0.15,
    "skeleton_max_burst_frames": 3,
    "skeleton_smoothing": 0.6,
    "skeleton_hold_s": 0.5,
    "plane_filter": True,
    "plane_smoothing": 0.5,
    "plane_reset_angle_deg": 10.0,
    "plane_reset_offset_m": 0.02,
    "seed": 0,
}


def _get(cfg: PerceptionConfig, path: str) -> object:
    obj: object = cfg
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def test_every_flat_field_has_a_place_and_keeps_its_default() -> None:
    moved = PerceptionConfig.MOVED_FIELDS
    assert set(moved) | TOP == set(FLAT_DEFAULTS) | {"robot_reference"}
    assert set(moved).isdisjoint(TOP) and len(moved) + len(TOP) == 64
    for old, default in FLAT_DEFAULTS.items():
        path = moved.get(old, old)
        value = _get(CFG, path)
        assert value == default and type(value) is type(default), (old, path, value)
    # the paths are distinct and name every section field exactly once
    paths = set(moved.values())
    assert len(paths) == len(moved)
    fields = {
        f"{s}.{f.name}"
        for s, kind in SECTIONS.items()
        if s not in NEWER_SECTIONS
        for f in dataclasses.fields(kind)
    }
    assert paths == fields


def test_sections_are_default_constructed_dataclass_fields() -> None:
    top = {f.name: f for f in dataclasses.fields(PerceptionConfig)}
    assert set(top) == TOP | set(SECTIONS)
    for name, kind in SECTIONS.items():
        assert top[name].default_factory is kind
        assert getattr(CFG, name) == kind()
        assert dataclasses.is_dataclass(kind)
        with pytest.raises(TypeError):
            kind(0)  # type: ignore[misc]  # keyword-only
        with pytest.raises(dataclasses.FrozenInstanceError):
            kind().x = 1  # type: ignore[attr-defined]


def test_each_section_checks_its_own_ranges_naming_the_field() -> None:
    with pytest.raises(PerceptionError, match=r"^max_iterations must be an integer >= 1; got 0$"):
        RansacConfig(max_iterations=0)
    with pytest.raises(PerceptionError, match=r"^candidates must be an integer in \[1, 8\]"):
        BoardConfig(candidates=9)
    with pytest.raises(PerceptionError, match=r"^radius_m must be a finite number > 0"):
        ForearmConfig(radius_m=0.0)
    with pytest.raises(PerceptionError, match=r"^skeleton must be a bool; got 1$"):
        FiltersConfig(skeleton=1)  # type: ignore[arg-type]
    with pytest.raises(PerceptionError, match=r"^rule must be one of 'far_edge', 'nearest_point'"):
        GraspConfig(rule="eq7")
    with pytest.raises(PerceptionError, match=r"^min_samples must be an integer >= 0"):
        AoiConfig(min_samples=-1)
    with pytest.raises(PerceptionError, match=r"^sphere_offset_m must be a finite number >= 0"):
        HandConfig(sphere_offset_m=-0.01)


def test_replace_validates_and_a_section_must_be_its_class() -> None:
    cfg = CFG.replace(ransac=CFG.ransac.replace(max_iterations=100), seed=4)
    assert cfg.ransac.max_iterations == 100 and cfg.seed == 4
    assert cfg.ransac.threshold_m == CFG.ransac.threshold_m and cfg.board == CFG.board
    with pytest.raises(PerceptionError, match="max_iterations"):
        CFG.ransac.replace(max_iterations=-1)
    with pytest.raises(PerceptionError, match=r"^ransac must be a RansacConfig; got dict"):
        CFG.replace(ransac={"max_iterations": 100})  # type: ignore[arg-type]
    with pytest.raises(PerceptionError, match=r"^depth_max_m must be > depth_min_m"):
        CFG.replace(depth_min_m=7.0)
    with pytest.raises(TypeError):
        CFG.replace(ransac_max_iterations=100)  # a flat name is no field
