"""The Robotiq 2F-85 as the planner knows it: its linkage table and measured geometry.

The numbers are facts of the MuJoCo Menagerie ``robotiq_2f85`` model (not tuning): measured on
it, with where each comes from.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import mujoco
import numpy as np

__all__ = [
    "PAD_CLOSED_REACH_M",
    "SELF_LENGTH_M",
    "SELF_RADIUS_M",
    "SELF_TIP_M",
    "gripper_linkage_table",
]

# How far past the pinch site the pads' tips reach once closed on a board [m]: the 2F-85's
# linkage moves them along the approach as it closes, from 4.5 mm past the pinch site open to
# 17.8 mm closed on the 1.6 mm board (the Menagerie model; tests/planner/test_pads_clear.py
# measures it).
PAD_CLOSED_REACH_M = 0.018
# The gripper as the planner sees it when it drops its own points from the board: a capsule
# of SELF_RADIUS_M from SELF_TIP_M past the pinch site back SELF_LENGTH_M toward the wrist [m]
# (it encloses the Menagerie 2F-85, fingers open, and its coupling).
SELF_RADIUS_M = 0.05
SELF_TIP_M = 0.02
SELF_LENGTH_M = 0.18


def gripper_linkage_table(
    model: mujoco.MjModel,
    gripper_joints: Sequence[int],
    driver_joint: int,
    actuator: int,
    ctrl_range: tuple[float, float] = (0.0, 255.0),
    steps: int = 900,
) -> tuple[np.ndarray, np.ndarray]:
    """Driver angle → all gripper joint angles, from a slow quasi-static close of the model.

    Runs the robot's own (planning) model with gravity off, the arm pinned, and the gripper
    actuator ramped from open to closed; the linkage's equality constraints settle the
    passive joints. Returns (driver samples (n,) [rad], increasing; joint angles (n, k) [rad])
    with k = ``len(gripper_joints)``, clipped to the joint ranges.
    """
    m = copy.deepcopy(model)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    adr = np.array([m.jnt_qposadr[j] for j in gripper_joints])
    drv = int(m.jnt_qposadr[driver_joint])
    rows, drivers = [], []
    for k in range(steps + 200):
        frac = min(1.0, k / steps)
        d.ctrl[actuator] = ctrl_range[0] + frac * (ctrl_range[1] - ctrl_range[0])
        mujoco.mj_step(m, d)
        if k % 10 == 0:
            drivers.append(float(d.qpos[drv]))
            rows.append(d.qpos[adr].copy())
    driver_arr, rows_arr = np.array(drivers), np.array(rows)
    order = np.argsort(driver_arr, kind="stable")
    driver_arr, rows_arr = driver_arr[order], rows_arr[order]
    _, unique = np.unique(np.round(driver_arr, 5), return_index=True)
    driver_arr, rows_arr = driver_arr[unique], rows_arr[unique]
    lo = np.array([m.jnt_range[j, 0] for j in gripper_joints])
    hi = np.array([m.jnt_range[j, 1] for j in gripper_joints])
    return driver_arr, np.clip(rows_arr, lo, hi)
