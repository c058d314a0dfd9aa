import math

import mujoco
import numpy as np
from handoff_sim import make_controller

from planner import HandoffController

CAPSULE_RADIUS_M = 0.04


def _min_distance(c: HandoffController, q_arm: np.ndarray) -> float:
    model = c.ik.model
    data = mujoco.MjData(model)
    data.qpos[:] = c.ik.configuration.q
    data.qpos[:6] = q_arm
    data.mocap_pos[:] = c.ik.configuration.data.mocap_pos
    data.mocap_quat[:] = c.ik.configuration.data.mocap_quat
    mujoco.mj_kinematics(model, data)
    return min(
        mujoco.mj_geomDistance(model, data, int(g), c.obstacles.forearm_geom, 1.0, np.empty(6))
        for g in c.robot_geoms
    )


def _drive_through_capsule(with_limit: bool) -> float:
    """Drive the TCP 0.3 m along +x through a capsule lying across the path (along y)."""
    c = make_controller()
    ik = c.ik
    if not with_limit:
        ik.limits = [lim for lim in ik.limits if lim is not ik.obstacle_limit]
    q = c.ready_q.copy()
    ik.update(q)
    p0, r0 = ik.tcp_pose()
    r0 = r0.copy()
    mid = p0 + np.array([0.15, 0.0, 0.0])
    c.obstacles.set_forearm(
        ik.configuration.data,
        mid + np.array([0, -0.25, 0]),
        mid + np.array([0, 0.25, 0]),
        CAPSULE_RADIUS_M,
    )
    goal = p0 + np.array([0.30, 0.0, 0.0])
    closest = math.inf
    for _ in range(300):
        ik.update(q)
        q, ok = ik.step(q, goal, r0, 0.25, 1.5, 0.01)
        assert ok
        closest = min(closest, _min_distance(c, q))
    return closest


def test_collision_limit_keeps_clearance_from_capsule_across_path() -> None:
    min_dist = make_controller().config.collision_min_distance_m
    assert _drive_through_capsule(with_limit=False) < min_dist - 0.02  # the path hits it
    assert _drive_through_capsule(with_limit=True) >= min_dist - 1e-3


def test_broadphase_matches_unfiltered() -> None:
    c = make_controller()
    ik = c.ik
    ik.update(c.ready_q)
    p, _ = ik.tcp_pose()
    c.obstacles.set_forearm(
        ik.configuration.data, p + np.array([0.08, -0.2, 0]), p + np.array([0.08, 0.2, 0]), 0.05
    )
    c.obstacles.set_hand(ik.configuration.data, p + np.array([0.1, 0.0, 0.05]), 0.06)
    ik.update(c.ready_q + 0.1)  # a nearby configuration, with pairs in detection range
    for lim in (ik.obstacle_limit, ik.bench_limit):
        fast = lim.compute_qp_inequalities(ik.configuration, 0.01)
        lim.broadphase = False
        slow = lim.compute_qp_inequalities(ik.configuration, 0.01)
        lim.broadphase = True
        assert np.array_equal(fast.G, slow.G) and np.array_equal(fast.h, slow.h)
    assert np.isfinite(ik.obstacle_limit.compute_qp_inequalities(ik.configuration, 0.01).h).any()


def test_gripper_joints_are_frozen() -> None:
    import mink

    c = make_controller()
    ik = c.ik
    ik.set_gripper(0.4)
    ik.update(c.ready_q)
    p, r = ik.tcp_pose()
    ik.frame_task.set_target(
        mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(r.copy()), p + np.array([0.05, 0, 0])
        )
    )
    v = mink.solve_ik(
        ik.configuration, ik.tasks, 0.01, "daqp", limits=ik.limits, constraints=[ik.freeze]
    )
    frozen = np.setdiff1d(np.arange(ik.model.nv), ik.arm_dof)
    assert frozen.size == 8 and np.allclose(v[frozen], 0.0, atol=1e-9)
    assert np.linalg.norm(v[ik.arm_dof]) > 0.1
    # The gripper linkage follows the driver angle.
    drv = ik.model.jnt_qposadr[ik.model.joint("robot/gripper/right_driver_joint").id]
    assert math.isclose(ik.configuration.q[drv], 0.4, abs_tol=0.02)
