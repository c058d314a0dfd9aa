"""The topic, frame and joint names of a ROS 2 cell like ours (what ``episode --mcap`` writes
and what ``jarvis-mj perceive`` reads by default).

Frames follow REP 105 and the camera drivers' layout: ``world`` (the cell's fixed frame, z up),
``base_link`` (the UR5e's base, as ``ur_description`` names it), ``camera_link`` (the depth
camera's body, x forward) and ``camera_depth_optical_frame`` (x right, y down, z forward), the
skeleton as openni_tracker's frames ``<side>_<joint>_<user>`` under the camera's frame
(``left_elbow_1``, ``left_hand_1``). Joints: the UR ROS 2 driver's names and the Robotiq 2F-85
description's knuckle (``robotiq_85_left_knuckle_joint``, 0 = open to 0.8 rad = closed: the
Menagerie model's ``right_driver_joint`` has the same range).
"""

from __future__ import annotations

__all__ = [
    "BASE_FRAME",
    "CAMERA_FRAME",
    "CAMERA_INFO_TOPIC",
    "DEPTH_TOPIC",
    "GRASP_TOPIC",
    "JOINT_NAMES",
    "JOINT_STATES_TOPIC",
    "MARKERS_TOPIC",
    "OPTICAL_FRAME",
    "STATUS_TOPIC",
    "TCP_TARGET_TOPIC",
    "TF_STATIC_TOPIC",
    "TF_TOPIC",
    "WORLD_FRAME",
    "openni_frame",
]

WORLD_FRAME = "world"
BASE_FRAME = "base_link"
CAMERA_FRAME = "camera_link"
OPTICAL_FRAME = "camera_depth_optical_frame"

DEPTH_TOPIC = "/camera/depth/image_raw"
CAMERA_INFO_TOPIC = "/camera/depth/camera_info"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
JOINT_STATES_TOPIC = "/joint_states"
GRASP_TOPIC = "/jarvis/grasp_pose"
TCP_TARGET_TOPIC = "/jarvis/tcp_target"
MARKERS_TOPIC = "/jarvis/perception/markers"
STATUS_TOPIC = "/jarvis/perception/status"

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
    "robotiq_85_left_knuckle_joint",
)
"""``/joint_states`` names of the measured joints, in ``Episode.measured_q``'s order."""


def openni_frame(side: str, joint: str, user: int = 1) -> str:
    """openni_tracker's TF frame of a joint: ``left_hand_1``."""
    return f"{side}_{joint}_{user}"
