"""Scripted human behaviour: reach out and offer the board, drift, withhold, withdraw, release.

The human is part of the simulated world, so its script may read the simulator (for example how
close the gripper is, to withdraw part-way through the approach). Poses are given in task space
(where the hand is, how the board is tilted) and turned into arm joint targets with a small
damped-least-squares IK on the physics model; motions between poses are minimum-jerk in joint
space, so they are smooth. All randomness comes from the episode's generator, upstream, in the
scenario sampling: the script itself is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import mujoco
import numpy as np

from jarvis_mj.errors import ConfigError
from jarvis_mj.scene import SceneNames
from perception.checks import Range, check_ranges, check_vector

__all__ = [
    "HumanBehaviour",
    "HumanPhase",
    "HumanScript",
    "board_world_rotation",
    "place_board_in_hand",
    "solve_arm_ik",
]


class HumanPhase(Enum):
    REACHING = "reaching"
    OFFERING = "offering"
    WITHHOLDING = "withholding"
    WITHDRAWING = "withdrawing"
    RELEASED = "released"


@dataclass(frozen=True, kw_only=True)
class HumanBehaviour:
    """What the person does, as plain data [m, rad, s].

    ``offer_hand_pos`` is the hand (palm centre) when offering, in world. The board is
    horizontal and points from the person toward the robot, then rolled about that direction
    by ``board_roll_rad`` and pitched (far edge up for positive values) by ``board_pitch_rad``.
    """

    offer_hand_pos: tuple[float, float, float] = (0.66, 0.08, 1.08)
    board_roll_rad: float = 0.0
    board_pitch_rad: float = 0.0
    start_delay_s: float = 0.2
    reach_duration_s: float = 1.6
    retract_distance_m: float = 0.22
    drift_amplitude_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drift_period_s: float = 6.0
    tremor_amplitude_m: float = 0.0
    withhold: bool = False
    withdraw: bool = False
    withdraw_trigger_m: float = 0.12
    withdraw_hold_s: float = 1.0
    withdraw_duration_s: float = 0.5
    releases: bool = True
    release_contact_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("offer_hand_pos", "drift_amplitude_m"):
            value = check_vector(f"human.{name}", getattr(self, name), 3, ConfigError)
            object.__setattr__(self, name, value)
        check_ranges(
            self,
            {
                "board_roll_rad": Range(-0.8, 0.8),
                "board_pitch_rad": Range(-0.8, 0.8),
                "start_delay_s": Range(0.0, 10.0),
                "reach_duration_s": Range(0.2, 5.0),
                "retract_distance_m": Range(0.05, 0.35),
                "drift_period_s": Range(0.5, 60.0),
                "tremor_amplitude_m": Range(0.0, 0.01),
                "withdraw_trigger_m": Range(0.02, 0.5),
                "withdraw_hold_s": Range(0.0, 10.0),
                "withdraw_duration_s": Range(0.1, 3.0),
                "release_contact_s": Range(0.0, 2.0),
            },
            ConfigError,
            "human",
        )


def board_world_rotation(toward_robot: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """World rotation (3, 3) of the board frame: +x toward the robot, +z up, then roll, pitch."""
    x = np.asarray(toward_robot, float).copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    base = np.column_stack([x, y, z])
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rot_roll = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    # Positive pitch lifts the far edge: rotation about -y.
    rot_pitch = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    return base @ rot_pitch @ rot_roll


def _weld_relpose(model: mujoco.MjModel, names: SceneNames) -> tuple[np.ndarray, np.ndarray]:
    eq = model.equality(names.board_weld).id
    data = model.eq_data[eq]
    return data[3:6].copy(), data[6:10].copy()


def _hand_rotation_for_board(
    model: mujoco.MjModel, names: SceneNames, board_rot: np.ndarray
) -> np.ndarray:
    _, q = _weld_relpose(model, names)
    board_in_hand = np.zeros(9)
    mujoco.mju_quat2Mat(board_in_hand, q)
    return board_rot @ board_in_hand.reshape(3, 3).T


def solve_arm_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: SceneNames,
    hand_pos: np.ndarray,
    hand_rot: np.ndarray | None,
    q_init: np.ndarray | None = None,
    iterations: int = 200,
) -> tuple[np.ndarray, float]:
    """Arm joint angles (7,) putting the hand site at ``hand_pos`` (and ``hand_rot``).

    Damped least squares on ``data`` (a scratch MjData; its qpos is overwritten). Returns the
    joint angles and the final position error [m].
    """
    qadr = np.array([model.joint(j).qposadr[0] for j in names.human_joints])
    dadr = np.array([model.joint(j).dofadr[0] for j in names.human_joints])
    lo = model.jnt_range[[model.joint(j).id for j in names.human_joints], 0]
    hi = model.jnt_range[[model.joint(j).id for j in names.human_joints], 1]
    site = model.site(names.hand_site).id
    q = np.array([0.6, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0]) if q_init is None else q_init.copy()
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    err_pos = math.inf
    for _ in range(iterations):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err = hand_pos - data.site_xpos[site]
        err_pos = float(np.linalg.norm(err))
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        if hand_rot is not None:
            cur = data.site_xmat[site].reshape(3, 3)
            rerr = 0.5 * (
                np.cross(cur[:, 0], hand_rot[:, 0])
                + np.cross(cur[:, 1], hand_rot[:, 1])
                + np.cross(cur[:, 2], hand_rot[:, 2])
            )
            e = np.concatenate([err, 0.3 * rerr])
            jac = np.vstack([jacp[:, dadr], 0.3 * jacr[:, dadr]])
        else:
            e, jac = err, jacp[:, dadr]
        if np.linalg.norm(e) < 1e-5:
            break
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(len(e)), e)
        q = np.clip(q + dq, lo, hi)
    return q, err_pos


def place_board_in_hand(model: mujoco.MjModel, data: mujoco.MjData, names: SceneNames) -> None:
    """Put the board's free joint where the weld wants it, given the hand's current pose."""
    mujoco.mj_kinematics(model, data)
    hand = model.body(names.hand_body).id
    rel_pos, rel_quat = _weld_relpose(model, names)
    pos = data.xpos[hand] + data.xmat[hand].reshape(3, 3) @ rel_pos
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, data.xquat[hand], rel_quat)
    adr = model.joint(names.board_joint).qposadr[0]
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = quat
    vadr = model.joint(names.board_joint).dofadr[0]
    data.qvel[vadr : vadr + 6] = 0.0


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


@dataclass
class HumanScript:
    """Turns a :class:`HumanBehaviour` into arm joint targets over time.

    Call :meth:`targets` every physics step (it is cheap) with the sim time and the distance
    from the gripper to the board [m]; it returns the 7 arm joint targets.
    """

    model: mujoco.MjModel
    behaviour: HumanBehaviour
    names: SceneNames = field(default_factory=SceneNames)

    def __post_init__(self) -> None:
        scratch = mujoco.MjData(self.model)
        b = self.behaviour
        shoulder = self._site_pos(scratch, self.names.shoulder_site)
        offer = np.array(b.offer_hand_pos)
        toward = offer - shoulder
        board_rot = board_world_rotation(toward, b.board_roll_rad, b.board_pitch_rad)
        hand_rot = _hand_rotation_for_board(self.model, self.names, board_rot)
        self.q_offer, self.offer_error_m = solve_arm_ik(
            self.model, scratch, self.names, offer, hand_rot
        )
        if self.offer_error_m > 0.01:
            raise ConfigError(
                f"human.offer_hand_pos {offer.tolist()} is out of the arm's reach "
                f"(IK error {self.offer_error_m:.3f} m); shoulder is at {shoulder.round(3).tolist()}"
            )
        horiz = toward.copy()
        horiz[2] = 0.0
        horiz /= np.linalg.norm(horiz)
        retract = offer - b.retract_distance_m * horiz + np.array([0.0, 0.0, 0.03])
        retract_rot = _hand_rotation_for_board(
            self.model, self.names, board_world_rotation(toward, 0.0, 0.0)
        )
        self.q_retract, _ = solve_arm_ik(
            self.model, scratch, self.names, retract, retract_rot, q_init=self.q_offer
        )
        # "Mine!": upper arm forward, elbow folded, the hand (and board) pulled back to the chest.
        self.q_withhold = np.array([0.9, 0.25, -0.3, 2.3, 0.0, -0.4, 0.0])
        # Drift: a joint-space offset mapping to drift_amplitude_m of hand motion at the offer.
        self.dq_drift = self._joint_offset(scratch, np.array(b.drift_amplitude_m))
        self.dq_tremor = self._joint_offset(scratch, np.array([0.0, 0.0, 1.0]))
        self.phase = HumanPhase.REACHING
        self._segment_start_s = b.start_delay_s
        self._from = self.q_withhold
        self._to = self.q_withhold if b.withhold else self.q_offer
        self._duration = b.reach_duration_s
        self._withdrawn = False
        self._released = False
        self._retract_after_release = False
        # Faults (jarvis_mj.faults): a sudden jerk of the hand, a forced withdrawal.
        self._yank_dq = np.zeros(7)
        self._yank_start_s = math.inf
        self._yank_duration_s = 0.1
        self._force_withdraw = False
        self._last_q = self.q_withhold.copy()

    def _site_pos(self, data: mujoco.MjData, site: str) -> np.ndarray:
        mujoco.mj_kinematics(self.model, data)
        return data.site(site).xpos.copy()

    def _joint_offset(self, data: mujoco.MjData, delta: np.ndarray) -> np.ndarray:
        if not np.any(delta):
            return np.zeros(7)
        dadr = [self.model.joint(j).dofadr[0] for j in self.names.human_joints]
        qadr = [self.model.joint(j).qposadr[0] for j in self.names.human_joints]
        data.qpos[qadr] = self.q_offer
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, data, jacp, None, self.model.site(self.names.hand_site).id)
        jac = jacp[:, dadr]
        return jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(3), delta)

    @property
    def initial_q(self) -> np.ndarray:
        """Arm joint angles at t = 0: the board held at the chest, elbow forward (not offered)."""
        return self.q_withhold

    def release(self) -> None:
        """The release rule fired: the person lets go (the caller switches off the weld)."""
        self._released = True
        self._retract_after_release = True

    @property
    def released(self) -> bool:
        return self._released

    def _start(self, t: float, to: np.ndarray, duration: float, current: np.ndarray) -> None:
        self._from, self._to = current, to
        self._segment_start_s, self._duration = t, duration

    def yank(self, t: float, delta_m: np.ndarray, duration_s: float = 0.1) -> None:
        """Fault: jerk the hand (and the welded board) by ``delta_m`` (3,) [m] in world.

        The jerk is a minimum-jerk ramp over ``duration_s`` [s] starting at ``t``, added to the
        arm targets as a joint offset through the hand Jacobian at the current targets (as the
        drift is); it stays on afterwards. A second call replaces the first.
        """
        delta = np.asarray(delta_m, dtype=float)
        if delta.shape != (3,) or not np.all(np.isfinite(delta)):
            raise ConfigError(f"yank delta_m must be 3 finite numbers [m]; got {delta_m!r}")
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ConfigError(f"yank duration_s must be > 0 [s]; got {duration_s!r}")
        scratch = mujoco.MjData(self.model)
        dadr = [self.model.joint(j).dofadr[0] for j in self.names.human_joints]
        qadr = [self.model.joint(j).qposadr[0] for j in self.names.human_joints]
        scratch.qpos[qadr] = self._last_q
        mujoco.mj_kinematics(self.model, scratch)
        mujoco.mj_comPos(self.model, scratch)
        jacp = np.zeros((3, self.model.nv))
        site = self.model.site(self.names.hand_site).id
        mujoco.mj_jacSite(self.model, scratch, jacp, None, site)
        jac = jacp[:, dadr]
        self._yank_dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(3), delta)
        self._yank_start_s, self._yank_duration_s = float(t), float(duration_s)

    def force_withdraw(self) -> bool:
        """Fault: the person pulls the board back now (from the next :meth:`targets` call).

        Only while offering the board and not yet released; the withdrawal then runs as the
        ``withdraw`` behaviour does (retract, wait ``withdraw_hold_s``, offer again). Returns
        whether it took effect.
        """
        if self._released or self.phase is not HumanPhase.OFFERING:
            return False
        self._force_withdraw = True
        return True

    def targets(self, t: float, gripper_to_board_m: float = math.inf) -> np.ndarray:
        """Arm joint targets (7,) [rad] at sim time ``t`` [s]."""
        q = self._script_targets(t, gripper_to_board_m)
        self._last_q = q
        if t >= self._yank_start_s:
            s = _min_jerk((t - self._yank_start_s) / self._yank_duration_s)
            q = q + s * self._yank_dq
        return q

    def _script_targets(self, t: float, gripper_to_board_m: float) -> np.ndarray:
        b = self.behaviour
        s = _min_jerk((t - self._segment_start_s) / self._duration)
        q = self._from + s * (self._to - self._from)
        done = s >= 1.0
        if self._retract_after_release:
            # Let go: the hand moves back out of the robot's way.
            self._retract_after_release = False
            self.phase = HumanPhase.RELEASED
            self._start(t, self.q_retract, b.withdraw_duration_s * 2, q)
            return q
        if self.phase is HumanPhase.REACHING and done:
            self.phase = HumanPhase.WITHHOLDING if b.withhold else HumanPhase.OFFERING
        elif self._force_withdraw and self.phase is HumanPhase.OFFERING:
            self._force_withdraw = False
            self._withdrawn = True
            self.phase = HumanPhase.WITHDRAWING
            self._start(t, self.q_retract, b.withdraw_duration_s, q)
        elif (
            self.phase is HumanPhase.OFFERING
            and b.withdraw
            and not self._withdrawn
            and gripper_to_board_m < b.withdraw_trigger_m
        ):
            self._withdrawn = True
            self.phase = HumanPhase.WITHDRAWING
            self._start(t, self.q_retract, b.withdraw_duration_s, q)
        elif self.phase is HumanPhase.WITHDRAWING and done:
            if t - self._segment_start_s >= self._duration + b.withdraw_hold_s:
                self.phase = HumanPhase.REACHING
                self._start(t, self.q_offer, b.reach_duration_s, q)
        if self.phase is HumanPhase.OFFERING and done:
            w = 2 * math.pi / b.drift_period_s
            q = q + self.dq_drift * math.sin(w * (t - self._segment_start_s - self._duration))
            if b.tremor_amplitude_m:
                q = q + self.dq_tremor * b.tremor_amplitude_m * math.sin(2 * math.pi * 8.0 * t)
        return q
