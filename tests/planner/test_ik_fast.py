"""ArmIK's shortcuts give mink's results bit for bit: the box-group prefilter of the collision
broadphase and the cached limits."""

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
