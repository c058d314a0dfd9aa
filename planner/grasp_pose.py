"""Where the TCP must be for a grasp frame: axes of the 2F-85 pinch site, grasp and pre-grasp.

The grasp frame (from perception) has x = board normal = desired finger closing direction,
z = elbow→hand direction in the board plane (it points from the human toward the robot),
y = z × x. The TCP (pinch site) goes ``insertion_depth_m`` past the edge into the board
(position = grasp − insertion · z), its fingers close along ±x, its approach axis (outward,
from the wrist through the fingertips) points along −z, from the robot toward the human.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from planner.errors import PlannerError
from planner.rotations import angle_between
from planner.small import cross3

__all__ = ["GripperAxes", "grasp_tcp_pose", "gripper_axes", "pregrasp_position", "tcp_rotation"]


@dataclass(frozen=True)
class GripperAxes:
    """Which pinch-site axes the fingers close along and the gripper points along.

    Attributes:
        closing: index (0, 1, 2) of the site axis joining the two pads.
        approach: index of the site axis pointing out of the gripper (wrist → fingertips).
        approach_sign: +1 or -1: the outward direction is ``approach_sign`` times that axis.
    """

    closing: int
    approach: int
    approach_sign: float


def gripper_axes(
    model: mujoco.MjModel, site: str, left_pad: str, right_pad: str, base_body: str
) -> GripperAxes:
    """Read the gripper's axes from the model at its reference configuration.

    The closing axis is the site axis most aligned with right pad − left pad; the approach
    axis the one most aligned with pinch site − ``base_body`` (the gripper base).
    """
    try:
        sid, lid, rid, bid = (
            model.site(site).id,
            model.body(left_pad).id,
            model.body(right_pad).id,
            model.body(base_body).id,
        )
    except KeyError as exc:
        raise PlannerError(f"gripper frame names not in the planning model: {exc}") from exc
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    rot = data.site_xmat[sid].reshape(3, 3)
    across = rot.T @ (data.xpos[rid] - data.xpos[lid])
    out = rot.T @ (data.site_xpos[sid] - data.xpos[bid])
    closing = int(np.argmax(np.abs(across)))
    approach = int(np.argmax(np.abs(out)))
    if closing == approach:
        raise PlannerError(f"pads of {site!r} are not across its approach axis")
    return GripperAxes(closing, approach, float(np.sign(out[approach])))


def tcp_rotation(
    grasp_rotation: np.ndarray, axes: GripperAxes, reference: np.ndarray | None = None
) -> np.ndarray:
    """TCP rotation (3, 3) for a grasp rotation (3, 3): approach = −z, closing = ±x.

    The gripper is symmetric about its approach axis, so both normal signs grasp the board;
    the one closer to ``reference`` (3, 3) (e.g. the current TCP rotation) is returned, so
    the wrist does not spin 180°.
    """
    gx, gz = grasp_rotation[:, 0], grasp_rotation[:, 2]
    third = 3 - axes.closing - axes.approach
    best, best_angle = np.eye(3), np.inf
    for sign in (1.0, -1.0):
        rot = np.empty((3, 3))
        rot[:, axes.approach] = -axes.approach_sign * gz
        rot[:, axes.closing] = sign * gx
        rot[:, third] = cross3(rot[:, (third + 1) % 3], rot[:, (third + 2) % 3])
        if reference is None:
            return rot
        angle = angle_between(rot, reference)
        if angle < best_angle:
            best, best_angle = rot, angle
    return best


def grasp_tcp_pose(
    grasp_position: np.ndarray,
    grasp_rotation: np.ndarray,
    insertion_depth_m: float,
    axes: GripperAxes,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """World pose (4, 4) of the TCP at the grasp: ``insertion_depth_m`` [m] past the edge."""
    pose = np.eye(4)
    pose[:3, :3] = tcp_rotation(grasp_rotation, axes, reference)
    pose[:3, 3] = np.asarray(grasp_position) - insertion_depth_m * grasp_rotation[:, 2]
    return pose


def pregrasp_position(
    grasp_position: np.ndarray, grasp_rotation: np.ndarray, standoff_m: float
) -> np.ndarray:
    """Pre-grasp TCP position (3,) [m]: ``standoff_m`` along grasp +z from the grasp point."""
    return np.asarray(grasp_position) + standoff_m * grasp_rotation[:, 2]
