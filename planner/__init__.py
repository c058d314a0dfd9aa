"""mink-based handoff controller: IK tasks and limits, the perceived forearm as a dynamic
obstacle, and the handoff state machine (WAIT → APPROACH → GRASP → CLOSE → RELEASE_WAIT →
RETREAT → HOLD, with BACK_OFF) as a table of transitions (``planner.transitions``)."""

from planner.config import ControllerConfig
from planner.controller import HandoffController
from planner.dls import dls_step
from planner.errors import PlannerError
from planner.grasp_pose import (
    GripperAxes,
    grasp_tcp_pose,
    gripper_axes,
    pregrasp_position,
    tcp_rotation,
)
from planner.grasp_set import GraspSetConfig
from planner.gripper import gripper_linkage_table
from planner.handoff import Cycle, HandoffMachine
from planner.ik import ArmIK, DynamicCollisionLimit
from planner.names import RobotNames
from planner.obstacles import ObstacleSet, robot_collision_geoms
from planner.speed import tcp_speed_cap
from planner.target_filter import GraspTargetFilter
from planner.transitions import TRANSITIONS, Transition, mermaid
from planner.types import Command, Phase, Reason

__all__ = [
    "TRANSITIONS",
    "ArmIK",
    "Command",
    "ControllerConfig",
    "Cycle",
    "DynamicCollisionLimit",
    "GraspSetConfig",
    "GraspTargetFilter",
    "GripperAxes",
    "HandoffController",
    "HandoffMachine",
    "ObstacleSet",
    "Phase",
    "PlannerError",
    "Reason",
    "RobotNames",
    "Transition",
    "dls_step",
    "grasp_tcp_pose",
    "gripper_axes",
    "gripper_linkage_table",
    "mermaid",
    "pregrasp_position",
    "robot_collision_geoms",
    "tcp_rotation",
    "tcp_speed_cap",
]
