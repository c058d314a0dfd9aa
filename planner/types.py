"""Value types of the planner: the handoff :class:`Phase` and the per-cycle :class:`Command`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["Command", "Phase"]


class Phase(enum.Enum):
    """Phases of the handoff state machine."""

    WAIT = "wait"  # nothing offered (or "mine!"): stay at the ready pose, gripper open
    APPROACH = "approach"  # go to the pre-grasp standoff on the grasp +z axis
    GRASP = "grasp"  # straight in along -z to the (latched) grasp pose
    CLOSE = "close"  # close the gripper, wait until the driver joint stops
    RELEASE_WAIT = "release_wait"  # hold still until the person lets go
    RETREAT = "retreat"  # carry the board to the hold pose
    HOLD = "hold"  # hold the board steady (the "helping hand")
    BACK_OFF = "back_off"  # gripper open, retreat toward the ready pose


@dataclass(frozen=True, eq=False)
class Command:
    """What the controller asks of the robot this cycle.

    Attributes:
        arm_q_target: (6,) joint position targets [rad] for the arm's position servos.
        gripper: gripper actuator command, 0 (open) … 255 (closed).
        phase: the phase after this cycle's transitions.
        reason: why the last transition happened (e.g. ``"offer"``, ``"unreachable"``).
        ik_ms: wall time of this cycle's IK (obstacle update, solve, speed cap) [ms].
        tcp_target: (4, 4) world pose of the TCP (pinch site) the phase aims at.
        clearance_m: perceived separation of the robot from the human obstacles [m]
            (``inf`` when none is perceived).
    """

    arm_q_target: np.ndarray
    gripper: float
    phase: Phase
    reason: str
    ik_ms: float
    tcp_target: np.ndarray
    clearance_m: float
