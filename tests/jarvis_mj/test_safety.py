"""Ground-truth safety figures (issue 19): speeds of robot points near the person, ISO limits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from jarvis_mj.batch.benchmark import cell_robot_mass_kg, lowest_transient_speed_limit_m_s
from jarvis_mj.episode.loop import build_episode
from jarvis_mj.episode.safety import (
    ISO_TS_15066_REGIONS,
    SafetyMonitor,
    robot_effective_mass_kg,
    transient_speed_limit_m_s,
)


def test_point_speed_is_the_finite_difference_of_the_point() -> None:
    ep = build_episode("nominal", 2)
    m, d = ep.model, ep.data
    mon = SafetyMonitor(ep.world)
    rng = np.random.default_rng(0)
    d.qvel[ep.arm_qadr] = rng.uniform(-1.0, 1.0, 6)  # arm joints: hinge dofs at their qposadr
    mujoco.mj_forward(m, d)
    for gid in mon.robot_ids[:: max(1, len(mon.robot_ids) // 6)]:
        rot = d.geom_xmat[gid].reshape(3, 3).copy()
        local = np.array([0.01, -0.02, 0.015])
        point = d.geom_xpos[gid] + rot @ local
        h = 1e-6
        q0 = d.qpos.copy()
        mujoco.mj_integratePos(m, d.qpos, d.qvel, h)
        mujoco.mj_kinematics(m, d)
        moved = d.geom_xpos[gid] + d.geom_xmat[gid].reshape(3, 3) @ local
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        expected = float(np.linalg.norm(moved - point) / h)
        assert mon.point_speed(int(gid), point) == pytest.approx(expected, rel=1e-3, abs=1e-6)


def test_far_from_the_person_nothing_is_measured_and_close_something_is() -> None:
    ep = build_episode("nominal", 2)
    mon = ep.scorer.safety
    mon.on_cycle(clearance_m=0.5)
    assert mon.figures() == {
        "peak_speed_within_10cm_m_s": None,
        "peak_speed_within_30cm_m_s": None,
        "peak_contact_force_n": None,
    }
    result = ep.run()
    figs = mon.figures()
    assert result.min_clearance_m < 0.1  # a handover brings the gripper next to the hand
    assert figs["peak_speed_within_10cm_m_s"] is not None
    assert figs["peak_speed_within_30cm_m_s"] >= figs["peak_speed_within_10cm_m_s"] > 0
    assert result.peak_speed_within_30cm_m_s == figs["peak_speed_within_30cm_m_s"]
    assert result.peak_contact_force_n is None and result.outcome != "hand_contact"


def test_iso_limits() -> None:
    hand = ISO_TS_15066_REGIONS[0]
    assert hand.name == "hands and fingers" and hand.transient_force_n == 280.0
    # A heavier robot allows less speed; against an immovable one mu is the hand's mass.
    limits = [transient_speed_limit_m_s(hand, m) for m in (2.0, 10.0, 1e9)]
    assert limits[0] > limits[1] > limits[2]
    assert limits[2] == pytest.approx(280.0 / math.sqrt(0.6 * 75e3), rel=1e-6)
    ep = build_episode("nominal", 0)
    arm = sum(float(ep.model.body(f"robot/{b}").mass[0]) for b in (
        "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
        "wrist_3_link"))  # fmt: skip
    mass = robot_effective_mass_kg(ep.model, "robot/", "robot/gripper/", ("board/board",))
    assert arm / 2 < mass < arm / 2 + 2.0  # the 2F-85 is about 1 kg, the board 30 g


def test_the_lowest_transient_limit_is_the_upper_arms() -> None:
    # The regression test holds every episode's speed near the person under it: the upper arms'
    # limit (the softest region against this robot's mass), about 1.15 m/s in docs/benchmark.md.
    mass = cell_robot_mass_kg()
    upper = transient_speed_limit_m_s(ISO_TS_15066_REGIONS[2], mass)
    assert ISO_TS_15066_REGIONS[2].name == "upper arms and elbow joints"
    assert lowest_transient_speed_limit_m_s() == pytest.approx(upper, rel=1e-12)
    assert 1.0 < upper < 1.3


def test_every_speed_is_taken_at_a_point_on_the_robot_geom() -> None:
    # noisy_depth seed 1001 approaches again with its wrist beside the person at 17-30 cm, where
    # some geom pairs lie within 30 cm by their bounding spheres but not in fact: the monitor
    # once took those pairs' stale witness (a metre off the geom) and read 1.5 m/s.
    ep = build_episode("noisy_depth", 1001)
    mon = ep.scorer.safety
    m, d = ep.model, ep.data
    orig = mon.point_speed
    worst = [0.0]

    def checked(gid: int, point: np.ndarray) -> float:
        worst[0] = max(
            worst[0], float(np.linalg.norm(point - d.geom_xpos[gid])) - m.geom_rbound[gid]
        )
        return orig(gid, point)

    mon.point_speed = checked  # type: ignore[method-assign]
    result = ep.run()
    assert worst[0] <= 1e-6
    assert result.peak_speed_within_30cm_m_s is not None
    assert result.peak_speed_within_30cm_m_s < 0.6
