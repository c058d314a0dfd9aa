"""Sensors: rendered depth against analytic geometry, the noise model, the skeleton tracker."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from jarvis_mj.sim.human import HumanBehaviour, HumanScript, place_board_in_hand
from jarvis_mj.sim.scene import SceneNames, build_physics
from jarvis_mj.sim.sensors import DepthCamera, DepthNoise, SkeletonNoise, SkeletonTracker

WALL_Z = 1.234  # [m] distance of the wall from the camera
BOX_X = 0.1  # [m] the box's left edge, right of the optical axis
BOX_Z = 0.9  # [m] the box's front face


def _analytic_model() -> mujoco.MjModel:
    """A camera at the origin looking down world -x... simpler: looking along world -z."""
    xml = f"""
    <mujoco>
      <visual><global offwidth="640" offheight="480"/><map znear="0.01" zfar="50"/></visual>
      <worldbody>
        <camera name="cam" pos="0 0 0" xyaxes="1 0 0 0 1 0" fovy="{math.degrees(2 * math.atan(240 / 525))}"
          resolution="640 480"/>
        <geom type="box" size="5 5 0.01" pos="0 0 {-(WALL_Z + 0.01)}"/>
        <geom type="box" size="0.3 0.3 0.005" pos="{BOX_X + 0.3} 0.3 {-(BOX_Z + 0.005)}"/>
      </worldbody>
    </mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


@pytest.fixture(scope="module")
def analytic() -> tuple[DepthCamera, mujoco.MjData]:
    model = _analytic_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return DepthCamera(model, camera="cam", geom_groups=(0,)), data


def test_depth_of_a_plane_at_known_distance(analytic) -> None:  # type: ignore[no-untyped-def]
    cam, data = analytic
    frame = cam.capture(data)
    z = frame.depth_m
    assert z.dtype == np.float32 and z.shape == (480, 640)
    # Left half of the image (no box): the wall, at the same z-depth everywhere (z, not range).
    wall = z[:, :200]
    assert np.max(np.abs(wall - WALL_Z)) < 1e-3


def test_depth_at_a_box_edge(analytic) -> None:  # type: ignore[no-untyped-def]
    cam, data = analytic
    frame = cam.capture(data)
    k = frame.intrinsics
    # Optical frame: x right, y down. The box spans world x in [BOX_X, ...], y in [0, 0.6]:
    # world +y is image up, so the box is in the upper half. Its left edge at depth BOX_Z sits
    # at u = cx + fx * BOX_X / BOX_Z.
    u_edge = k.cx + k.fx * BOX_X / BOX_Z
    v = int(k.cy - 60)  # a row inside the box's vertical extent
    u_back = k.cx + k.fx * BOX_X / (BOX_Z + 0.01)
    left, right = math.floor(u_back - 1.5), math.ceil(u_edge + 1.5)
    assert abs(frame.depth_m[v, right] - BOX_Z) < 1e-3
    assert abs(frame.depth_m[v, left] - WALL_Z) < 1e-3


def test_world_from_camera_is_the_optical_frame(analytic) -> None:  # type: ignore[no-untyped-def]
    cam, data = analytic
    pose = cam.capture(data).world_from_camera
    # The MuJoCo camera looks along world -z with +y up: optical z = world -z, optical y = -y.
    np.testing.assert_allclose(pose[:3, 2], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(pose[:3, 1], [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(pose[:3, :3]), 1.0)


def test_noise_grows_with_depth_squared() -> None:
    rng = np.random.default_rng(0)
    noise = DepthNoise(quantization_at_1m_m=0.0, edge_dropout=0.0)
    for depth in (1.0, 2.0):
        clean = np.full((200, 200), depth, np.float32)
        noisy = noise.apply(clean, rng)
        assert np.std(noisy - clean) == pytest.approx(0.0015 * depth**2, rel=0.05)


def test_noise_drops_edges_and_out_of_range() -> None:
    rng = np.random.default_rng(0)
    clean = np.full((50, 50), 1.0, np.float32)
    clean[:, 25:] = 2.0
    clean[:5, :] = 6.0  # beyond range
    noisy = DepthNoise(edge_dropout=1.0).apply(clean, rng)
    assert np.all(noisy[:5] == 0)
    assert np.all(noisy[10:, 24:26] == 0)
    assert np.all(noisy[10:, 10] > 0)


def _world() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = build_physics().compile()
    data = mujoco.MjData(model)
    script = HumanScript(model, HumanBehaviour())
    names = SceneNames()
    data.qpos[[model.joint(j).qposadr[0] for j in names.human_joints]] = script.q_offer
    place_board_in_hand(model, data, names)
    mujoco.mj_forward(model, data)
    return model, data


def test_tracker_without_noise_reports_the_sites() -> None:
    model, data = _world()
    tracker = SkeletonTracker(model, SkeletonNoise(jitter_m=0.0, latency_frames=0))
    skel = tracker.read(data, np.random.default_rng(0))
    np.testing.assert_allclose(skel.elbow, data.site("human/elbow").xpos)
    np.testing.assert_allclose(skel.hand, data.site("human/hand").xpos)


def test_tracker_latency_jitter_dropouts_and_head_outliers() -> None:
    model, data = _world()
    rng = np.random.default_rng(1)
    lag = SkeletonTracker(model, SkeletonNoise(jitter_m=0.0, latency_frames=2))
    first = data.site("human/hand").xpos.copy()
    lag.read(data, rng)
    data.qpos[:] += 0.0
    hand_site = model.site("human/hand").id
    data.site_xpos[hand_site] += 0.1  # the hand "moves"
    assert np.allclose(lag.read(data, rng).hand, first)
    noisy = SkeletonTracker(
        model,
        SkeletonNoise(jitter_m=0.02, latency_frames=0, dropout_rate_hz=3, outlier_rate_hz=3),
    )
    reports = [noisy.read(data, rng) for _ in range(300)]
    hands = np.array([r.hand for r in reports])
    assert np.isnan(hands).any(), "dropouts report NaN"
    head = data.site("human/head").xpos
    near_head = [
        r for r in reports if np.all(np.isfinite(r.elbow)) and np.linalg.norm(r.elbow - head) < 0.08
    ] + [r for r in reports if np.all(np.isfinite(r.hand)) and np.linalg.norm(r.hand - head) < 0.08]
    assert near_head, "outlier bursts put a joint in the head"
    ok = hands[np.all(np.isfinite(hands), axis=1)]
    assert 0.01 < np.median(np.abs(ok - np.median(ok, axis=0))) < 0.1
    assert noisy.outliers_injected > 0 and noisy.dropouts_injected > 0
