"""Members of the grasp set: ``(angle, offset, flip)``, the set a config describes, and the
UR5e's other wrist branch (a seed for scoring a member there).

A *member* is ``(angle, offset, flip)``:

* ``angle`` [rad]: the approach direction turned within the board plane, about the board
  normal, from the perceived grasp z (elbow → hand in the plane, from the person toward the
  robot); the member's grasp z is ``d = cos(angle) z + sin(angle) y``.
* ``offset`` in [-1, 1]: where along the edge facing ``d`` the pads go, as a fraction of the
  half-length of that edge left once the pads (``pad_half_width_m``) fit on it.
* ``flip`` (+1 / -1): the 2F-85's 180° symmetry about its approach axis (the fingers swap):
  the member's grasp x is ``flip`` times the board normal.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from planner.config import ControllerConfig

__all__ = ["GraspMember", "members_of", "nearest_turns", "wrist_flipped"]


@dataclass(frozen=True, order=True)
class GraspMember:
    """One member of the grasp set.

    Attributes:
        angle_rad: approach direction turned in the board plane from the perceived grasp z.
        offset: lateral position along the edge, -1 … 1 (0: the middle of the edge).
        flip: +1 or -1: the gripper turned 180° about its approach axis (fingers swapped).
    """

    angle_rad: float
    offset: float
    flip: int


def members_of(config: ControllerConfig) -> tuple[GraspMember, ...]:
    """Every member of the set ``config`` describes (``config.grasp_set``), nominal first."""
    gs = config.grasp_set
    n_a, n_o = gs.angles, gs.offsets
    amax = math.radians(gs.max_angle_deg)
    angles = np.linspace(-amax, amax, n_a) if n_a > 1 else np.zeros(1)
    offsets = np.linspace(-gs.edge_fraction, gs.edge_fraction, n_o) if n_o > 1 else np.zeros(1)
    flips = (1, -1) if gs.flip else (1,)
    out = [
        GraspMember(float(a), float(o), f) for a, o, f in itertools.product(angles, offsets, flips)
    ]
    out.sort(key=lambda m: (abs(m.angle_rad), abs(m.offset), m.flip < 0, m.angle_rad, m.offset))
    return tuple(out)


def wrist_flipped(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(6,) arm angles [rad] on the UR5e's other wrist branch from ``q`` (6,): wrist 1 and
    wrist 3 turned half a turn, wrist 2 mirrored (q4 + π, -q5, q6 + π, each half turn taken
    in whichever sense stays inside the joint range ``lo`` … ``hi`` (6,)). The TCP does not
    keep its pose (the UR's wrist offsets move it by up to ~0.2 m): this is a seed for the
    IK, on the other side of the wrist singularity (q5 = 0) that a differential IK cannot
    cross."""
    out = np.array(q, dtype=float)
    out[4] = -out[4]
    for j in (3, 5):
        up = out[j] + math.pi
        out[j] = up if up <= hi[j] else out[j] - math.pi
    return np.clip(out, lo, hi)


def nearest_turns(q: np.ndarray, ref: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``q`` (6,) [rad] with each joint moved by whole turns (2π, the same pose) to the angle
    nearest ``ref`` (6,) that stays inside ``lo`` … ``hi`` (6,): the UR5e's joints turn ±2π,
    and a move to the other wrist branch need not turn a wrist more than half a turn extra."""
    out = np.array(q, dtype=float)
    for j in range(out.shape[0]):
        best = out[j]
        for k in (-2, -1, 1, 2):
            c = out[j] + 2.0 * math.pi * k
            if lo[j] <= c <= hi[j] and abs(c - ref[j]) < abs(best - ref[j]):
                best = c
        out[j] = best
    return out
