"""Scoring the grasp set's members: a short damped-least-squares IK on the planning model.

:class:`GraspSetSearch` scores a member from the current arm angles (IK residual, joint-limit
margin, manipulability, clearance of the robot to the perceived forearm capsule and hand sphere
at the pre-grasp and the grasp, joint motion, and the prior preference for perception's grasp)
and drops those whose grasp point lies inside perception's hand sphere, those the IK cannot
reach and those whose pre-grasp comes nearer the person than a margin; members blocked at the
grasp are ranked after every other. Its tuning is ``ControllerConfig.grasp_set``
(:class:`~planner.grasp_set.GraspSetConfig`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from perception import GraspFrame, Sphere
from planner.dls import dls_step
from planner.grasp_pose import GripperAxes, grasp_tcp_pose, pregrasp_position
from planner.grasp_set.members import GraspMember, nearest_turns, wrist_flipped
from planner.obstacles import ObstacleSet
from planner.small import norm

if TYPE_CHECKING:
    from planner.config import ControllerConfig

__all__ = ["ELBOW", "GraspSetSearch", "MemberScore"]

# The UR5e's elbow joint is arm joint 2; it is straight at 0 (the scoring IK keeps it on the
# side it starts on: GraspSetConfig.elbow_straight_margin_rad).
ELBOW = 2


@dataclass(frozen=True)
class MemberScore:
    """How well the arm can take one member.

    Attributes:
        member: the member.
        frame: its grasp frame.
        cost: lower is better; ``inf`` when excluded.
        residual_m: the IK's remaining error at the grasp (position + 0.1 m/rad · angle) [m].
        joint_margin_rad: the smallest distance of a joint to its limit at the grasp [rad].
        manipulability: sqrt(det(J Jᵀ)) at the grasp.
        clearance_m: robot to the perceived forearm/hand at the pre-grasp [m] (inf when none
            is perceived or farther than 0.15 m).
        grasp_clearance_m: the same at the grasp, where the fingers straddle the board next to
            the hand (negative: inside the perceived hand sphere) [m].
        q: (6,) the IK's arm angles at the grasp [rad].
        excluded: why it is out ("" when it is in): ``in_hand`` (the grasp point inside
            perception's hand sphere; the IK figures are then nan), ``unreachable``,
            ``near_person`` or ``blocked``.
        insertion_depth_m: how far past the edge the TCP goes for this member [m]: the
            config's ``insertion_depth_m``, or ``grasp_set.min_insertion_depth_m`` where the
            full depth is blocked by the hand and the shallower one is not, or where the
            member's depth cap (:meth:`BoardEdges.depth_cap`) says so.
        q_pre: (6,) the IK's arm angles at the pre-grasp [rad] (None when not scored).
        branch: the pre-grasp is out of reach from the current arm angles but in reach on
            the UR5e's other wrist branch (:func:`wrist_flipped`): the controller first moves
            the arm there in joint space (to ``q_pre``), then approaches as usual. Such a
            member's cost starts at ``grasp_set.branch_cost``: it is taken only when no member is in
            from where the arm is.
    """

    member: GraspMember
    frame: GraspFrame
    cost: float
    residual_m: float
    joint_margin_rad: float
    manipulability: float
    clearance_m: float
    grasp_clearance_m: float
    q: np.ndarray
    excluded: str = ""
    insertion_depth_m: float = math.nan
    q_pre: np.ndarray | None = None
    branch: bool = False


class GraspSetSearch:
    """Scores members with a short DLS IK on a scratch copy of the planning model's state."""

    def __init__(
        self,
        model: mujoco.MjModel,
        config: ControllerConfig,
        axes: GripperAxes,
        site_id: int,
        arm_qpos: np.ndarray,
        arm_dof: np.ndarray,
        arm_range: np.ndarray,
        robot_geoms: np.ndarray,
        obstacles: ObstacleSet,
        closed_gripper: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.model, self.config, self.axes = model, config, axes
        self.closed_gripper = closed_gripper
        self.site_id = site_id
        # Perception's hand sphere of the offer being scored (set by GraspChooser.offer):
        # no member pinches inside it (the "board" there may be the person's fingers).
        self.hand: Sphere | None = None
        self.arm_qpos, self.arm_dof = np.asarray(arm_qpos), np.asarray(arm_dof)
        self.lo, self.hi = np.asarray(arm_range)[:, 0], np.asarray(arm_range)[:, 1]
        self.robot_geoms, self.obstacles = robot_geoms, obstacles
        self.data = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._jac = np.empty((6, len(self.arm_dof)))
        self._err = np.empty(6)

    def _ik(
        self, q: np.ndarray, p: np.ndarray, r: np.ndarray, iterations: int
    ) -> tuple[np.ndarray, float]:
        """DLS IK of the TCP to (p, r) from ``q``; (arm angles, residual [m]). The elbow stays
        on the side of straight (q3 = 0) it starts on: a differential IK cannot follow a
        solution through the elbow singularity (noisy_skeleton seed 1008's scored grasp had
        the elbow flipped)."""
        m, d = self.model, self.data
        gs = self.config.grasp_set
        q = q.copy()
        lo, hi = self.lo, self.hi
        if q[ELBOW] != 0.0:
            lo, hi = lo.copy(), hi.copy()
            if q[ELBOW] < 0.0:
                hi[ELBOW] = min(hi[ELBOW], -gs.elbow_straight_margin_rad)
            else:
                lo[ELBOW] = max(lo[ELBOW], gs.elbow_straight_margin_rad)
        err = math.inf
        for it in range(iterations + 1):
            d.qpos[self.arm_qpos] = q
            mujoco.mj_kinematics(m, d)
            sp = d.site_xpos[self.site_id]
            sr = d.site_xmat[self.site_id].reshape(3, 3)
            e_p = p - sp
            # 0.5 Σ_i sr_i × r_i (columns): the vee of the skew part of r srᵀ.
            skew = r @ sr.T
            e_r = 0.5 * np.array(
                [skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]]
            )
            err = norm(e_p) + gs.ik_m_per_rad * norm(e_r)
            if err < 1e-4 or it == iterations:
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site_id)
            # The stacked (6, 6) Jacobian and (6,) error, as np.vstack / np.concatenate lay
            # them out (C order), in buffers of their own.
            jac, e = self._jac, self._err
            jac[:3], jac[3:] = self._jacp[:, self.arm_dof], self._jacr[:, self.arm_dof]
            e[:3], e[3:] = e_p, e_r
            dq = dls_step(jac, e, gs.ik_damping)
            big = float(np.abs(dq).max())
            if big > gs.ik_max_step_rad:
                dq *= gs.ik_max_step_rad / big
            q = np.clip(q + dq, lo, hi)
        return q, err

    def _clearance(self, q: np.ndarray) -> float:
        d = self.data
        d.qpos[self.arm_qpos] = q
        mujoco.mj_kinematics(self.model, d)
        return self.obstacles.clearance(
            d, self.robot_geoms, self.config.grasp_set.clearance_ref_m + 0.05
        )

    def _closed_clearance(self, q: np.ndarray) -> float:
        """Robot to the perceived forearm/hand at arm angles ``q`` with the gripper closed [m]
        (inf without ``closed_gripper``); the scratch state is left at ``q``, gripper as it
        was."""
        if self.closed_gripper is None:
            return math.inf
        adr, closed = self.closed_gripper
        d = self.data
        was = d.qpos[adr].copy()
        d.qpos[adr] = closed
        clear = self._clearance(q)
        d.qpos[adr] = was
        mujoco.mj_kinematics(self.model, d)
        return clear

    def score(
        self,
        member: GraspMember,
        frame: GraspFrame,
        q_now: np.ndarray,
        source: mujoco.MjData,
        depth_cap: float | None = None,
    ) -> MemberScore:
        """Score ``member`` (grasp ``frame``) from arm angles ``q_now`` (6,) [rad]; the
        obstacles' poses and the gripper joints are read from ``source`` (the controller's
        planning data). ``depth_cap`` [m]: the TCP goes at most this far past the edge
        (:meth:`BoardEdges.depth_cap`)."""
        cfg, d = self.config, self.data
        gs = cfg.grasp_set
        hand = self.hand
        if hand is not None and _dist(frame.position, hand.center) < hand.radius_m:
            # The pinch would be inside the person's hand (no IK needed to say so).
            nan = math.nan
            q = np.array(q_now, dtype=float)
            return MemberScore(member, frame, math.inf, nan, nan, nan, nan, nan, q, "in_hand", nan)
        d.qpos[:] = source.qpos
        d.mocap_pos[:] = source.mocap_pos
        d.mocap_quat[:] = source.mocap_quat
        depth = (
            cfg.insertion_depth_m if depth_cap is None else min(cfg.insertion_depth_m, depth_cap)
        )
        pose = grasp_tcp_pose(frame.position, frame.rotation, depth, self.axes)
        pre = pregrasp_position(frame.position, frame.rotation, cfg.standoff_m)
        q_start = np.asarray(q_now, dtype=float)
        q_pre, res_pre = self._ik(q_start, pre, pose[:3, :3], gs.ik_pre_iterations)
        branch = False
        if res_pre > gs.reach_tolerance_m and gs.wrist_branch:
            # Out of reach on this branch of the arm (a high edge approached from above leaves
            # the elbow straight)? The short IK also stops short of a pre-grasp that is merely
            # far from the current pose (a board still on its way in, or held low): only if
            # a longer run from here fails too, the same short IK from the other wrist branch.
            q_l, res_l = self._ik(q_pre, pre, pose[:3, :3], gs.ik_branch_check_iterations)
            if res_l <= gs.reach_tolerance_m:
                q_pre, res_pre = q_l, res_l
            else:
                q_b, res_b = self._ik(
                    wrist_flipped(q_start, self.lo, self.hi),
                    pre,
                    pose[:3, :3],
                    gs.ik_pre_iterations,
                )
                if res_b <= gs.reach_tolerance_m:
                    q_pre, res_pre = nearest_turns(q_b, q_start, self.lo, self.hi), res_b
                    branch = True
        clear_pre = self._clearance(q_pre)
        q, res = self._ik(q_pre, pose[:3, 3], pose[:3, :3], gs.ik_grasp_iterations)
        clear = self._clearance(q)
        limit = cfg.contact_min_distance_m + gs.blocked_margin_m
        shallow = gs.min_insertion_depth_m
        if clear < limit and shallow < depth:
            # The open fingers would straddle the board too near the hand: a shallower
            # pinch of the same edge is in if it clears the hand with the pads open, and
            # closed (beside the hand the person's fingers under the board, unseen, lie
            # where the closing pads go: withdraw seed 1014; see the config). Halfway
            # first, then the shallowest: the deeper of the two that clears.
            for depth_s in _shallower(depth, shallow):
                pose_s = grasp_tcp_pose(frame.position, frame.rotation, depth_s, self.axes)
                q_s, res_s = self._ik(q_pre, pose_s[:3, 3], pose_s[:3, :3], gs.ik_grasp_iterations)
                clear_s = self._clearance(q_s)
                if clear_s >= limit and self._closed_clearance(q_s) >= cfg.contact_min_distance_m:
                    q, res, clear, depth = q_s, res_s, clear_s, depth_s
                    break
            else:  # the scratch state back at the full-depth grasp
                d.qpos[self.arm_qpos] = q
                mujoco.mj_kinematics(self.model, d)
        margin = float(np.min(np.minimum(q - self.lo, self.hi - q)))
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_jacSite(self.model, d, self._jacp, self._jacr, self.site_id)
        jac = np.vstack([self._jacp[:, self.arm_dof], self._jacr[:, self.arm_dof]])
        manip = math.sqrt(max(float(np.linalg.det(jac @ jac.T)), 0.0))
        residual = max(res, res_pre)
        excluded = ""
        if residual > gs.reach_tolerance_m:
            excluded = "unreachable"
        elif clear_pre < gs.person_margin_m:
            excluded = "near_person"
        elif clear < limit:
            excluded = "blocked"
        cost = math.inf
        if excluded == "blocked":
            # The collision limit will stop the straight-in short of this grasp. Ranked after
            # every member that is in (least blocked first), kept only when none is.
            cost = gs.blocked_cost + (limit - clear) / 0.01
        elif not excluded:
            cost = (
                gs.w_residual * residual
                + gs.w_margin * max(0.0, gs.joint_margin_rad - margin) / gs.joint_margin_rad
                + gs.w_manipulability
                * max(0.0, gs.manipulability_ref - manip)
                / gs.manipulability_ref
                + gs.w_clearance * max(0.0, gs.clearance_ref_m - clear_pre) / gs.clearance_ref_m
                + gs.w_clearance * max(0.0, cfg.contact_min_distance_m - clear) / gs.clearance_ref_m
                + gs.w_motion * norm(q_pre - q_start)
                + gs.w_angle * abs(member.angle_rad)
                + gs.w_offset * abs(member.offset)
                + gs.w_shallow * (cfg.insertion_depth_m - depth) / cfg.insertion_depth_m
                + (gs.branch_cost if branch else 0.0)
            )
        return MemberScore(
            member,
            frame,
            cost,
            residual,
            margin,
            manip,
            clear_pre,
            clear,
            q,
            excluded,
            depth,
            q_pre,
            branch,
        )


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    """|a - b| for (3,) arrays [m]."""
    return math.sqrt(float((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2))


def _shallower(depth: float, shallow: float) -> tuple[float, ...]:
    """The shallower insertions [m] a member blocked at ``depth`` is scored at, deepest first:
    halfway to ``shallow`` (when that is a millimetre or more from both), then ``shallow``."""
    mid = 0.5 * (depth + shallow)
    return (mid, shallow) if mid - shallow >= 1e-3 else (shallow,)
