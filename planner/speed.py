"""Speed-and-separation monitoring (in the spirit of ISO/TS 15066): TCP speed cap vs distance."""

from __future__ import annotations

import math

from planner.config import ControllerConfig

__all__ = ["tcp_speed_cap"]


def tcp_speed_cap(separation_m: float, config: ControllerConfig) -> float:
    """TCP speed cap [m/s] at a perceived separation [m] from the human.

    ``max_tcp_speed_m_s`` at or beyond ``speed_far_separation_m``, ``near_human_tcp_speed_m_s``
    at or inside ``speed_near_separation_m``, linear in between; ``inf``/NaN separation (no
    human perceived) gives the far cap.
    """
    far, near = config.speed_far_separation_m, config.speed_near_separation_m
    v_far, v_near = config.max_tcp_speed_m_s, config.near_human_tcp_speed_m_s
    if math.isnan(separation_m) or separation_m >= far:
        return v_far
    if separation_m <= near:
        return v_near
    return v_near + (v_far - v_near) * (separation_m - near) / (far - near)
