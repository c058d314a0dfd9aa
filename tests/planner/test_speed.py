import itertools
import math

import numpy as np

from planner import ControllerConfig, tcp_speed_cap


def test_ramp_between_near_and_far() -> None:
    cfg = ControllerConfig()
    assert tcp_speed_cap(math.inf, cfg) == cfg.max_tcp_speed_m_s
    assert tcp_speed_cap(0.5, cfg) == cfg.max_tcp_speed_m_s
    assert tcp_speed_cap(0.05, cfg) == cfg.near_human_tcp_speed_m_s
    assert tcp_speed_cap(-0.01, cfg) == cfg.near_human_tcp_speed_m_s
    mid = 0.5 * (cfg.speed_near_separation_m + cfg.speed_far_separation_m)
    expected = 0.5 * (cfg.max_tcp_speed_m_s + cfg.near_human_tcp_speed_m_s)
    assert math.isclose(tcp_speed_cap(mid, cfg), expected)
    caps = [tcp_speed_cap(s, cfg) for s in np.linspace(0.0, 0.5, 51)]
    assert all(b >= a for a, b in itertools.pairwise(caps))
