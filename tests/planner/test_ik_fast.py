"""ArmIK's shortcuts give mink's results bit for bit: the box-group prefilter of the collision
broadphase, the cached limits and the direct DAQP solve."""

from __future__ import annotations

import numpy as np
from handoff_sim import make_controller


def test_box_prefilter_keeps_the_same_survivors_and_rows() -> None:
    c = make_controller()
    ik, data = c.ik, c.ik.configuration.data
    rng = np.random.default_rng(5)
    ik.update(c.ready_q)
    p, _ = ik.tcp_pose()
    checked = 0
    for _ in range(150):
        centre = p + rng.normal(scale=0.15, size=3)
        half = rng.normal(scale=0.15, size=3)
        c.obstacles.set_forearm(data, centre - half, centre + half, rng.uniform(0.02, 0.06))
        c.obstacles.set_hand(data, centre + rng.normal(scale=0.05, size=3), 0.05)
        ik.update(c.ready_q + rng.normal(scale=0.2, size=6))
        for lim in (ik.obstacle_limit, ik.bench_limit):
            fast = lim._broadphase_survivors(data)
            on = lim._bx_prefilter
            lim._bx_prefilter = False
            plain = lim._broadphase_survivors(data)
            lim._bx_prefilter = on
            assert fast.tolist() == plain.tolist()
            rows = lim.compute_qp_inequalities(ik.configuration, 0.01)
            lim.broadphase = False  # mink's own loop over every pair
            mink_rows = lim.compute_qp_inequalities(ik.configuration, 0.01)
            lim.broadphase = True
            assert rows.G.tobytes() == mink_rows.G.tobytes()
            assert rows.h.tobytes() == mink_rows.h.tobytes()
            checked += len(fast)
    assert ik.obstacle_limit._bx_prefilter and checked > 0


def test_direct_daqp_solve_matches_mink_solve_ik() -> None:
    c = make_controller()
    ik = c.ik
    rng = np.random.default_rng(6)
    ik.update(c.ready_q)
    p, r = ik.tcp_pose()
    c.obstacles.set_forearm(
        ik.configuration.data, p + np.array([0.08, -0.2, 0]), p + np.array([0.08, 0.2, 0]), 0.05
    )
    for _ in range(40):
        q = c.ready_q + rng.normal(scale=0.1, size=6)
        ik.update(q)
        goal = p + rng.normal(scale=0.1, size=3)
        for dt in (0.01, 1 / 30):
            ik.step(q, goal, r.copy(), 0.25, 1.5, dt)  # sets the frame task's target
            fast = ik._solve_daqp(ik.tasks, dt)
            slow = ik._solve_mink(ik.tasks, dt)
            assert fast is not None and slow is not None
            assert fast.tobytes() == slow.tobytes()
