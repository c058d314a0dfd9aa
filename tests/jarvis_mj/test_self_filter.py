"""The robot self-filter (issue 15): the robot's own pixels, from its model at the measured
joints and the believed calibration, never from the simulator's record of what a ray hit."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from jarvis_mj.episode.loop import build_episode
from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.self_filter import (
    RobotBody,
    SelfFilter,
    check_primitives,
    mask_from_primitives,
)
from jarvis_mj.sim.scene import build_planning_model
from jarvis_mj.sim.sensors import world_from_optical
from perception import Box, PerceptionError

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def scene():
    """An episode at its start (the arm at the ready pose), a clean full frame and, for
    scoring the mask only, which robot geom each pixel's ray hit."""
    ep = build_episode("nominal", 3, sensing="window")
    frame = ep.camera.capture(ep.data, np.random.default_rng(0), None)
    # Clean depth of a window around the gripper, and the true hit geoms there.
    pinch = ep.data.site_xpos[ep.model.site(ep.names.pinch_site).id]
    box = Box(center=pinch.copy(), half_size=np.full(3, 0.15))
    from perception import aoi_pixel_window

    window = aoi_pixel_window(box, frame.intrinsics, frame.world_from_camera)
    r0, r1, c0, c1 = window
    depth = np.zeros_like(frame.depth_m)
    depth[r0:r1, c0:c1] = ep.camera.cast_clean(ep.data, window)
    frame = dataclasses.replace(frame, depth_m=depth)
    pose = world_from_optical(ep.data, ep.camera_id)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    k = frame.intrinsics
    dirs = np.stack([(cols - k.cx) / k.fx, (rows - k.cy) / k.fy, np.ones(rows.shape)], -1)
    dirs = dirs.reshape(-1, 3) @ pose[:3, :3].T
    geomid = np.empty(len(dirs), dtype=np.int32)
    dist = np.empty(len(dirs))
    mujoco.mj_multiRay(
        ep.model, ep.data, pose[:3, 3].copy(), dirs.reshape(-1), ep.camera._geomgroup, 1, -1,
        geomid, dist, None, len(dirs), 50.0,
    )  # fmt: skip
    robot = np.zeros(frame.depth_m.shape, dtype=bool)
    robot[r0:r1, c0:c1] = ep.world.robot_geom[np.maximum(geomid, 0)].reshape(rows.shape) & (
        geomid.reshape(rows.shape) >= 0
    )
    yield ep, frame, window, box, robot
    ep.camera.close()


def test_the_mask_covers_the_robot_and_little_else(scene) -> None:
    ep, frame, window, box, robot = scene
    mask = ep.self_filter.mask(frame, ep.measured_q(), window, box)
    assert mask is not None and mask.shape == frame.depth_m.shape and mask.dtype == np.bool_
    r0, r1, c0, c1 = window
    inside = np.zeros_like(mask)
    inside[r0:r1, c0:c1] = True
    assert not mask[~inside].any()  # only the window's pixels are decided
    # Every robot pixel whose point lies in the box is masked ...
    k, wfc = frame.intrinsics, frame.world_from_camera
    rr, cc = np.nonzero(robot)
    z = frame.depth_m[rr, cc]
    pts = np.stack([(cc - k.cx) / k.fx * z, (rr - k.cy) / k.fy * z, z], 1) @ wfc[:3, :3].T
    pts += wfc[:3, 3]
    in_box = np.all(np.abs(pts - box.center) <= box.half_size, axis=1)
    assert in_box.sum() > 200
    assert mask[rr[in_box], cc[in_box]].mean() > 0.995
    # ... and few others (the margin inflates the robot by 15 mm).
    others = (~robot) & inside & (frame.depth_m > 0)
    assert mask[others].mean() < 0.05


def test_the_mask_uses_the_believed_calibration_not_the_truth(scene) -> None:
    ep, frame, window, box, _robot = scene
    good = ep.self_filter.mask(frame, ep.measured_q(), window, box)
    bumped = np.array(frame.world_from_camera)
    rot = np.zeros(9)
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.array([1.0, 0.0, 0.0]), np.radians(4.0))
    mujoco.mju_quat2Mat(rot, q)
    bumped[:3, :3] = bumped[:3, :3] @ rot.reshape(3, 3)
    off = ep.self_filter.mask(
        dataclasses.replace(frame, world_from_camera=bumped), ep.measured_q(), window, box
    )
    assert good is not None
    overlap = 0 if off is None else int((off & good).sum())
    assert overlap < 0.5 * good.sum()  # a wrong calibration puts the robot elsewhere


def test_the_mask_follows_the_measured_joints(scene) -> None:
    ep, frame, window, box, _robot = scene
    q = ep.measured_q()
    q[0] += 0.5  # the robot reports its shoulder turned away: its gripper is not here
    mask = ep.self_filter.mask(frame, q, window, box)
    good = ep.self_filter.mask(frame, ep.measured_q(), window, box)
    assert good is not None
    assert mask is None or (mask & good).sum() < 0.2 * good.sum()


def test_no_robot_near_the_aoi_gives_no_mask(scene) -> None:
    ep, frame, window, _, _ = scene
    far = Box(center=np.array([1.5, 1.5, 0.2]), half_size=np.full(3, 0.1))
    assert ep.self_filter.mask(frame, ep.measured_q(), window, far) is None
    assert ep.self_filter.last_primitives == 0


def test_the_perceiver_names_a_bad_self_mask(scene) -> None:
    ep, frame, _, _, _ = scene
    skel = ep.tracker.read(ep.data, np.random.default_rng(0))
    for bad in (np.zeros((10, 10), bool), np.zeros(frame.depth_m.shape, np.uint8), [[True]]):
        with pytest.raises(PerceptionError, match="self_mask"):
            ep.perceiver.update(frame, skel, self_mask=bad)


def test_bad_primitives_and_arguments_are_named() -> None:
    body = RobotBody(build_planning_model())
    body.pose(np.zeros(7))
    good = body.primitives()
    check_primitives(good)
    cases = {
        "kind": dict(kind=good.kind.astype(np.int64)),
        "center": dict(center=good.center[:, :2]),
        "rotation": dict(rotation=good.rotation.astype(np.float32)),
        "size": dict(size=np.full_like(good.size, np.nan)),
        "radius": dict(radius=good.radius[:-1]),
        "margin_m": dict(margin_m=-1.0),
    }
    for name, change in cases.items():
        with pytest.raises(ConfigError, match=f"primitives.{name}"):
            dataclasses.replace(good, **change)
    with pytest.raises(ConfigError, match="primitives must be a Primitives"):
        check_primitives({"kind": good.kind})
    with pytest.raises(ConfigError, match="q_measured"):
        body.pose(np.zeros(6))
    with pytest.raises(ConfigError, match="margin_m"):
        SelfFilter(body, margin_m=0.5)
    with pytest.raises(ConfigError, match="body must be a RobotBody"):
        SelfFilter("robot")  # type: ignore[arg-type]


def test_bad_window_and_frame_are_named(scene) -> None:
    ep, frame, _, box, _ = scene
    prims = ep.self_filter.body.primitives()
    with pytest.raises(ConfigError, match="window"):
        mask_from_primitives(frame, prims, (0, 0, 10, 5), box)
    with pytest.raises(ConfigError, match="window"):
        ep.self_filter.mask(frame, ep.measured_q(), ("a", 1, 2, 3), box)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="frame must be a DepthFrame"):
        ep.self_filter.mask(frame.depth_m, ep.measured_q(), (0, 10, 0, 10))  # type: ignore[arg-type]
