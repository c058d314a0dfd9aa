import math

import mujoco
import numpy as np

from jarvis_mj.sim.scene import SceneConfig, build_planning_model
from planner import ObstacleSet, robot_collision_geoms


def _setup() -> tuple[mujoco.MjModel, mujoco.MjData, ObstacleSet]:
    model = build_planning_model(SceneConfig())
    data = mujoco.MjData(model)
    obs = ObstacleSet(
        model, "obstacle/forearm", "obstacle/forearm_geom", "obstacle/hand", "obstacle/hand_geom"
    )
    return model, data, obs


def test_robot_geoms_from_forearm_to_pads() -> None:
    model = build_planning_model(SceneConfig())
    names = {
        model.body(model.geom_bodyid[g]).name
        for g in robot_collision_geoms(model, "robot/forearm_link")
    }
    assert {"robot/forearm_link", "robot/wrist_3_link", "robot/gripper/left_pad"} <= names
    assert "robot/upper_arm_link" not in names and "world" not in names


def test_capsule_pose_and_size_written() -> None:
    model, data, obs = _setup()
    p0, p1 = np.array([0.9, 0.2, 1.1]), np.array([0.7, 0.1, 1.1])
    obs.set_forearm(data, p0, p1, 0.05)
    mujoco.mj_kinematics(model, data)
    g = obs.forearm_geom
    half = 0.5 * np.linalg.norm(p1 - p0)
    assert np.allclose(model.geom_size[g, :2], [0.05, half])
    assert math.isclose(model.geom_rbound[g], half + 0.05)
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
    assert np.isclose(abs(axis @ (p1 - p0)) / np.linalg.norm(p1 - p0), 1.0)
    # The hand sphere, placed just beyond p1 along the axis, is 0.01 m from the capsule.
    obs.set_hand(data, p1 + (p1 - p0) / np.linalg.norm(p1 - p0) * 0.12, 0.06)
    mujoco.mj_kinematics(model, data)
    d = mujoco.mj_geomDistance(model, data, g, obs.hand_geom, 1.0, np.empty(6))
    assert math.isclose(d, 0.01, abs_tol=1e-6)


def test_clearance_inf_when_parked_and_finite_when_near() -> None:
    model, data, obs = _setup()
    geoms = np.array(robot_collision_geoms(model, "robot/forearm_link"))
    data.qpos[:6] = [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0]
    obs.park_forearm(data)
    obs.park_hand(data)
    mujoco.mj_kinematics(model, data)
    assert obs.clearance(data, geoms, 0.5) == math.inf
    site = data.site_xpos[model.site("robot/gripper/pinch").id].copy()
    obs.set_forearm(data, site + np.array([0.2, -0.1, 0.0]), site + np.array([0.2, 0.1, 0.0]), 0.05)
    mujoco.mj_kinematics(model, data)
    c = obs.clearance(data, geoms, 0.5)
    brute = min(
        mujoco.mj_geomDistance(model, data, int(g), obs.forearm_geom, 1.0, np.empty(6))
        for g in geoms
    )
    assert math.isclose(c, brute, abs_tol=1e-9) and 0.0 < c < 0.2
