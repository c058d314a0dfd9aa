"""Value types of the planner: the handoff :class:`Phase`, the :class:`Reason` a phase was
entered, and the per-cycle :class:`Command`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["Command", "Phase", "Reason"]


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


class Reason(enum.StrEnum):
    """Why the controller entered its current phase (``Command.reason``)."""

    RESET = "reset"  # controller reset: WAIT at the ready pose
    OFFER = "offer"  # a settled offer is available
    HAND_NOT_OFFERED = "hand_not_offered"  # "mine!": the elbow is closer to the robot
    PERCEPTION_LOST = "perception_lost"  # no valid grasp / skeleton for perception_timeout_s
    AT_PREGRASP = "at_pregrasp"  # the TCP reached the standoff on the grasp +z axis
    UNREACHABLE = "unreachable"  # no progress toward the goal for unreachable_timeout_s
    OTHER_GRASP = "other_grasp"  # stalled: another member of the grasp set is tried
    HAND_MOVING = "hand_moving"  # the hand moves too fast to be grasped (still reaching)
    WITHDRAWN = "withdrawn"  # the board (or the hand) moved away from where it was latched
    FINGERS_IN_THE_WAY = "fingers_in_the_way"  # the pads would close on the hidden fingers
    BOARD_TURNED = "board_turned"  # the seen board turned out of the latched grasp's plane
    AT_GRASP = "at_grasp"  # the TCP reached the grasp pose
    MISSED = "missed"  # the fingers closed on nothing (driver past gripper_empty_rad)
    BLOCKED = "blocked"  # the pads stopped wider than a board: something else is between
    GRIPPER_CLOSED = "gripper_closed"  # the driver stopped on the board
    CLOSE_TIMEOUT = "close_timeout"  # the driver still moved after close_timeout_s
    RELEASED = "released"  # the hand moved away from the board: the person let go
    HAND_UNTRACKED = "hand_untracked"  # the hand left tracking: taken as a release
    RELEASE_TIMEOUT = "release_timeout"  # the person would not let go
    AT_HOLD = "at_hold"  # the board is at the hold pose
    AT_READY = "at_ready"  # back at the ready pose


@dataclass(frozen=True, eq=False)
class Command:
    """What the controller asks of the robot this cycle.

    Attributes:
        arm_q_target: (6,) joint position targets [rad] for the arm's position servos.
        gripper: gripper actuator command, 0 (open) … 255 (closed).
        phase: the phase after this cycle's transitions.
        reason: why the current phase was entered (:class:`Reason`, a
            ``str`` enum: ``"offer"``, ``"unreachable"``, ...).
        ik_ms: wall time of this cycle's IK (obstacle update, solve, speed cap) [ms].
        tcp_target: (4, 4) world pose of the TCP (pinch site) the phase aims at.
        clearance_m: perceived separation of the robot from the human obstacles [m]
            (``inf`` when none is perceived).
        wait: in WAIT, why the robot does not set out ("" in other phases): perception's
            status when it has no grasp (``"target_too_small"``, ``"hand_not_offered"``,
            ...; ``"no_perception"`` when no result arrived), ``"grasp_set_<why>"`` when
            every member of the grasp set is out (the most common exclusion:
            ``in_hand``, ``unreachable``, ``near_person``, ``blocked``),
            ``"grasp_set_no_pinch"`` when no member is a valid pinch of the perceived board
            (its edge narrower than the pads, or the person's fingers between them), else the state
            machine's (:meth:`planner.handoff.HandoffMachine.wait_cause`: ``settling``,
            ``retry_pause``, ``given_up``, ...), or ``offer`` (one is available: the robot
            sets out next cycle, as when BACK_OFF has just ended in WAIT).
    """

    arm_q_target: np.ndarray
    gripper: float
    phase: Phase
    reason: Reason
    ik_ms: float
    tcp_target: np.ndarray
    clearance_m: float
    wait: str = ""
