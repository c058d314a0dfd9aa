"""Names the controller looks up in the planning model (defaults: jarvis_mj's scene)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RobotNames"]

_ARM = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


@dataclass(frozen=True, kw_only=True)
class RobotNames:
    """Planning-model names; every joint not in ``arm_joints`` is frozen out of the IK."""

    robot_prefix: str = "robot/"  # the prefix the robot is attached with
    arm_joints: tuple[str, ...] = tuple("robot/" + j for j in _ARM)
    driver_joint: str = "robot/gripper/right_driver_joint"
    gripper_actuator: str = "robot/gripper/fingers_actuator"
    pinch_site: str = "robot/gripper/pinch"
    gripper_base: str = "robot/gripper/base"
    left_pad: str = "robot/gripper/left_pad"
    right_pad: str = "robot/gripper/right_pad"
    first_avoiding_body: str = "robot/forearm_link"
    forearm_body: str = "obstacle/forearm"
    forearm_geom: str = "obstacle/forearm_geom"
    hand_body: str = "obstacle/hand"
    hand_geom: str = "obstacle/hand_geom"
    bench_geom: str = "bench_top"
    # A seed on the IK branch whose wrist stays far from the wrist singularity (wrist_2 ~ 1.8
    # rad at the ready and grasp poses; the home-pose branch puts wrist_2 near 0.5 rad).
    ik_seed_arm_q_rad: tuple[float, ...] = (-0.123, -1.384, -1.785, 3.169, -1.694, -1.571)
