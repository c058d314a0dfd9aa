"""Depth camera models as data (issue 30): presets, their overrides, placement by distance,
the noise forms, rendering at every resolution, the `sensors` scenario and what the robot
knows of its camera (perception's slab and counts, the camera check, the grasp set's band)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jarvis_mj.config.scenario import Scenario, load_scenario, sensor_knowledge
from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.camera_check import CameraCheckConfig
from jarvis_mj.sim.cameras import CAMERA_MODELS, DEFAULT_CAMERA_MODEL, camera_model
from jarvis_mj.sim.scene import CameraConfig, SceneConfig, build_physics
from jarvis_mj.sim.sensors import DepthCamera, DepthNoise
from perception import Box, CameraIntrinsics, DepthFrame, Perceiver, PerceptionConfig


def _spec(toml_camera: str, extra: str = "", seed: int = 0):  # type: ignore[no-untyped-def]
    import tomllib

    text = f'name = "t"\n[scene.camera]\n{toml_camera}\n{extra}'
    return Scenario("t", tomllib.loads(text)).sample(np.random.default_rng(seed))


def test_every_preset_sets_resolution_focal_length_and_noise() -> None:
    for name, m in CAMERA_MODELS.items():
        spec = _spec(f'model = "{name}"')
        cam = spec.scene.camera
        assert (cam.model, cam.width, cam.height, cam.fy_px) == (name, m.width, m.height, m.fy_px)
        assert spec.depth_noise == m.noise
        assert m.source and m.kind in ("structured_light", "time_of_flight", "active_stereo")
        # perception knows the datasheet noise: the same sigma at 1.5 m (plus the step's spread)
        sensor = spec.perception.sensor
        assert sensor.sigma_m(1.5) == pytest.approx(
            math.hypot(m.noise.sigma_m(1.5), m.noise.quantization_at_1m_m * 2.25 / math.sqrt(12)),
            rel=0.05,
        )


def test_the_default_camera_is_the_kinect_v1_unchanged() -> None:
    assert DEFAULT_CAMERA_MODEL == "kinect_v1" == CameraConfig().model
    default = load_scenario("nominal").sample(np.random.default_rng(0))
    k = camera_model("kinect_v1")
    assert (default.scene.camera.width, default.scene.camera.height, default.scene.camera.fy_px) == (
        k.width, k.height, k.fy_px,
    )  # fmt: skip
    assert default.depth_noise == DepthNoise() == k.noise


def test_explicit_fields_override_the_preset() -> None:
    spec = _spec(
        'model = "realsense_d435"\nwidth = 424\nheight = 240\nfy_px = 216.0',
        "[depth_noise]\nsigma_at_1m_m = 0.01\n",
    )
    assert (spec.scene.camera.width, spec.scene.camera.height, spec.scene.camera.fy_px) == (
        424,
        240,
        216.0,
    )
    assert spec.depth_noise.sigma_at_1m_m == 0.01
    assert spec.depth_noise.edge_dropout == camera_model("realsense_d435").noise.edge_dropout
    # The robot still knows the datasheet's noise, not the world's.
    assert spec.perception.sensor.sigma_quadratic_m == pytest.approx(
        camera_model("realsense_d435").noise.sigma_at_1m_m
    )


def test_an_unknown_model_names_the_accepted_ones() -> None:
    with pytest.raises(
        ConfigError, match=r"scene.camera.model must be one of \['azure_kinect_nfov'"
    ):
        _spec('model = "kinect_v3"')


def test_placement_by_distance_azimuth_and_elevation() -> None:
    cam = CameraConfig(target=(0.6, 0.0, 1.0), distance_m=2.0, azimuth_deg=90.0, elevation_deg=30.0)
    assert np.allclose(cam.pos, (0.6, 2.0 * math.cos(math.radians(30)), 1.0 + 1.0))
    with pytest.raises(ConfigError, match="distance_m"):
        CameraConfig(distance_m=0.1)


def test_time_of_flight_noise_grows_slowly_and_the_default_draws_are_unchanged() -> None:
    tof = camera_model("kinect_v2").noise
    # Fankhauser et al.: 1.5 - 0.5 z + 0.3 z^2 mm
    for z in (0.8, 1.5, 3.0):
        assert tof.sigma_m(z) == pytest.approx(1e-3 * (1.5 - 0.5 * z + 0.3 * z * z))
    clean = np.full((200, 200), 2.0, dtype=np.float32)
    noisy = DepthNoise(**{**tof.__dict__, "edge_dropout": 0.0}).apply(
        clean, np.random.default_rng(0)
    )
    assert float(np.std(noisy - clean)) == pytest.approx(tof.sigma_m(2.0), rel=0.05)
    # The structured-light path draws exactly as before the time-of-flight terms existed.
    d = DepthNoise(quantization_at_1m_m=0.0, edge_dropout=0.0)
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    old = clean.copy()
    old += (rng_b.standard_normal(old.shape) * d.sigma_at_1m_m).astype(np.float32) * old * old
    assert np.array_equal(d.apply(clean, rng_a), old)


@pytest.mark.parametrize("name", ["realsense_d415", "azure_kinect_nfov_binned"])
def test_full_sensing_renders_at_the_preset_resolution(name: str) -> None:
    m = camera_model(name)
    model = build_physics(
        SceneConfig(camera=CameraConfig(model=name, width=m.width, height=m.height, fy_px=m.fy_px))
    ).compile()
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = DepthCamera(model, noise=None, sensing="full")
    frame = cam.capture(data, np.random.default_rng(0))
    assert frame.depth_m.shape == (m.height, m.width)
    assert frame.intrinsics.fy == pytest.approx(m.fy_px)
    assert np.isfinite(frame.depth_m).mean() > 0.5


def test_the_sensors_scenario_draws_every_model_at_every_distance() -> None:
    sc = load_scenario("sensors")
    seen, dist = set(), []
    for seed in range(80):
        spec = sc.sample(np.random.default_rng(seed).spawn(5)[0])
        seen.add(spec.scene.camera.model)
        dist.append(spec.scene.camera.distance_m)
    assert seen == set(CAMERA_MODELS)
    assert 0.9 <= min(dist) < 1.1 and 2.0 < max(dist) <= 2.2
    assert "sensors" in load_scenario("random").table["mix"]


# -- what the robot knows of its camera --------------------------------------------------------
def _frame(fy: float, w: int, h: int, z: float) -> tuple[DepthFrame, Box]:
    k = CameraIntrinsics(fx=fy, fy=fy, cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h)
    frame = DepthFrame(np.zeros((h, w), np.float32), k, np.eye(4), 0.0)
    return frame, Box(center=np.array([0.0, 0.0, z]), half_size=np.full(3, 0.1))


def test_perception_slab_and_counts_follow_the_calibration() -> None:
    base = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0))
    kinect = base.replace(sensor=base.sensor.replace(**sensor_knowledge("kinect_v1")))
    p = Perceiver(kinect)
    # The Kinect-like camera to about 1.48 m: the config itself (5 mm, 50 and 30 points).
    frame, box = _frame(525.0, 640, 480, 1.4)
    assert p._calibrated(frame, box, 1) is kinect
    # At 2.2 m the slab is 1.5 sigma; at QVGA there the samples are 8.4 mm apart: counts scaled.
    frame, box = _frame(525.0, 640, 480, 2.2)
    cfg = p._calibrated(frame, box, 1)
    assert cfg.ransac.threshold_m == pytest.approx(1.5 * kinect.sensor.sigma_m(2.2))
    assert cfg.ransac.threshold_m > 0.007
    assert cfg.board.min_target_points == 50  # 4.2 mm spacing: not coarser than 4.5 mm
    frame, box = _frame(262.5, 320, 240, 2.2)
    cfg = p._calibrated(frame, box, 1)
    spacing = 2.2 / 262.5
    assert cfg.board.min_target_points == max(12, math.ceil(50 * (0.0045 / spacing) ** 2)) < 50
    assert cfg.ransac.min_inliers == max(12, math.ceil(30 * (0.0045 / spacing) ** 2)) < 30
    assert p._calibrated(frame, box, 1) is cfg  # cached
    # A bare config (no sensor noise known) keeps its slab; the paper's is fixed throughout.
    assert Perceiver(base)._calibrated(*_frame(525.0, 640, 480, 2.2), 1) is base
    fixed = kinect.replace(sensor=kinect.sensor.replace(calibrated=False))
    assert Perceiver(fixed)._calibrated(*_frame(262.5, 320, 240, 2.2), 1) is fixed


def test_the_camera_check_keeps_its_meaning_at_other_cameras() -> None:
    cfg = CameraCheckConfig()
    assert cfg.for_camera(525.0, 0.0035) == cfg  # the default camera at the default place
    d415 = cfg.for_camera(989.0, 0.004)
    assert d415.cell_px == 8 and d415.search_px == round(64 * 989 / 525)
    noisy = cfg.for_camera(433.0, 0.017)
    assert min(noisy.trim_m) == pytest.approx(2.5 * 0.017) and noisy.max_rms_m == pytest.approx(
        1.5 * 0.017
    )
    assert noisy.trim_m[0] == cfg.trim_m[0]  # the coarse trims already wider than the noise


def test_the_grasp_sets_obstacle_band_starts_above_the_boards_noise() -> None:
    from planner.config import ControllerConfig
    from planner.grasp_set.chooser import _noise_aware

    gs = ControllerConfig().grasp_set
    assert _noise_aware(gs, 0.0026) is gs  # the default camera at 1.3 m: unchanged
    noisy = _noise_aware(gs, 0.01)
    assert noisy.obstacle_min_height_m == pytest.approx(3 * 0.01)
    assert _noise_aware(gs, 0.05).obstacle_min_height_m == pytest.approx(
        gs.obstacle_max_height_m - 0.01
    )
