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
from jarvis_mj.sim.body import model_posture
from jarvis_mj.sim.scene import SceneNames
from perception.checks import Range, check_ranges, check_vector
from planner.dls import dls_step

__all__ = [
    "CHEST_POSE",
    "MIN_FORWARD_FRAC",
    "HumanBehaviour",
    "HumanPhase",
    "HumanScript",
    "board_world_rotation",
    "offer_problem",
    "place_board_in_hand",
    "solve_arm_ik",
]


#: Arm joint angles [rad] of the board held at the chest (the start of every reach, and the
#: "mine!" pose): upper arm forward, elbow folded. Seated at the bench, the shoulder is low
#: enough that an elbow raised forward dips below the bench top over the bench on its way to
#: an offer; a seated person keeps the elbow at the side instead (0.3 rad of flexion keeps it
#: behind the bench's front edge from the torso's centre 15 cm behind that edge).
CHEST_POSE: dict[str, tuple[float, ...]] = {
    "standing": (0.9, 0.25, -0.3, 2.3, 0.0, -0.4, 0.0),
    "seated": (0.3, 0.25, -0.3, 2.3, 0.0, -0.4, 0.0),
}

#: A person-relative offer puts the hand at least this far [fraction of arm length] in front of
#: the shoulder (a hand at the side of the body is not an offer).
MIN_FORWARD_FRAC = 0.2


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

    Person-relative offers (used when ``offer_reach_frac`` is set; ``offer_hand_pos`` is then
    ignored), in fractions of the person's arm length ``L`` (shoulder to palm centre, arm
    straight) and the person's own axes (facing direction, up, toward the body midline):

    * ``offer_reach_frac``: shoulder-to-hand distance / ``L``. Givers hold objects out with the
      arm well extended, toward the receiver (Basili et al. 2009, "Investigating human-human
      approach and hand-over"; Cakmak et al. 2011 found receivers prefer extended-arm
      handovers); the people scenario draws 0.80-0.95.
    * ``offer_height_frac``: (hand height - shoulder height) / ``L``; negative is below the
      shoulder. Handovers happen below the shoulder, between waist and chest height of the
      giver (Hansen et al. 2017, "Human-human handover tasks and how distance and object mass
      matter", Percept. Mot. Skills 124(1)); the people scenario draws -0.65 to -0.40.
    * ``offer_lateral_frac``: sideways offset toward the body midline / ``L`` (the hand comes
      in front of the body, not straight ahead of the shoulder; Basili et al. 2009).

    The hand is then ``L * sqrt(r^2 - h^2 - l^2)`` in front of the shoulder, so every offer is
    within reach by construction; combinations leaving less than ``MIN_FORWARD_FRAC`` are
    rejected.

    Reach timing: ``reach_peak_speed_m_s`` (when set) is the peak hand speed of the reach; the
    reach duration follows from it and the reach's path (overriding ``reach_duration_s``).
    The reach is minimum-jerk, the bell-shaped speed profile of human point-to-point reaching
    (Flash & Hogan 1985) that handover reaches follow (Huber et al. 2008, "Human-robot
    interaction in hand-over tasks"); self-paced giver reaches last about 1 s with peak hand
    speeds of roughly 0.5-1.2 m/s (Basili et al. 2009; Koene et al. 2014 found receivers care
    more for timing than place). ``start_delay_s`` is the wait before offering.

    Postural sway (quiet standing): the hand moves with the body's sway, ``sway_amplitude_m``
    (anterior-posterior, medio-lateral) [m] at ``sway_period_s`` [s] with phases
    ``sway_phase_rad`` [rad]. Centre-of-pressure sway in quiet standing is a few millimetres
    RMS at mean frequencies of about 0.2-0.5 Hz, larger front to back than sideways (Prieto et
    al. 1996, IEEE Trans. Biomed. Eng. 43(9)). The torso itself stays put (the sway is
    applied at the hand through the arm).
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
    offer_reach_frac: float | None = None
    offer_height_frac: float = -0.5
    offer_lateral_frac: float = 0.2
    reach_peak_speed_m_s: float | None = None
    sway_amplitude_m: tuple[float, float] = (0.0, 0.0)
    sway_period_s: tuple[float, float] = (3.0, 4.0)
    sway_phase_rad: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("offer_hand_pos", "drift_amplitude_m"):
            value = check_vector(f"human.{name}", getattr(self, name), 3, ConfigError)
            object.__setattr__(self, name, value)
        for name in ("sway_amplitude_m", "sway_period_s", "sway_phase_rad"):
            value = check_vector(f"human.{name}", getattr(self, name), 2, ConfigError)
            object.__setattr__(self, name, value)
        if not all(0.0 <= a <= 0.03 for a in self.sway_amplitude_m):
            raise ConfigError(
                f"human.sway_amplitude_m must be in [0, 0.03] [m]; got {self.sway_amplitude_m}"
            )
        if not all(0.5 <= p <= 60.0 for p in self.sway_period_s):
            raise ConfigError(
                f"human.sway_period_s must be in [0.5, 60] [s]; got {self.sway_period_s}"
            )
        for name, lo, hi in (("offer_reach_frac", 0.3, 1.0), ("reach_peak_speed_m_s", 0.2, 3.0)):
            v = getattr(self, name)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi
            ):
                raise ConfigError(f"human.{name} must be a number in [{lo}, {hi}]; got {v!r}")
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
                "offer_height_frac": Range(-0.9, 0.5),
                "offer_lateral_frac": Range(-0.5, 0.6),
            },
            ConfigError,
            "human",
        )
        if self.offer_reach_frac is not None and self.offer_forward_frac < MIN_FORWARD_FRAC:
            raise ConfigError(
                f"human.offer_reach_frac {self.offer_reach_frac} with offer_height_frac "
                f"{self.offer_height_frac} and offer_lateral_frac {self.offer_lateral_frac} puts "
                f"the hand {self.offer_forward_frac:.2f} arm lengths in front of the shoulder; "
                f"at least {MIN_FORWARD_FRAC} is needed (reach^2 >= height^2 + lateral^2 + "
                f"{MIN_FORWARD_FRAC}^2)"
            )

    @property
    def offer_forward_frac(self) -> float:
        """How far in front of the shoulder a person-relative offer puts the hand [arm
        lengths]; negative when the fractions cannot be met (NaN without a relative offer)."""
        if self.offer_reach_frac is None:
            return math.nan
        f2 = self.offer_reach_frac**2 - self.offer_height_frac**2 - self.offer_lateral_frac**2
        return math.sqrt(f2) if f2 >= 0 else -math.sqrt(-f2)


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
        dq = dls_step(jac, e, 0.01)  # λ² = 1e-4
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
        self.arm_length_m = self._arm_length(scratch)
        self.forward, self.medial = self._person_axes(scratch, shoulder)
        if b.offer_reach_frac is None:
            offer = np.array(b.offer_hand_pos)
        else:
            offer = shoulder + self.arm_length_m * (
                b.offer_forward_frac * self.forward
                + b.offer_height_frac * np.array([0.0, 0.0, 1.0])
                + b.offer_lateral_frac * self.medial
            )
        self.offer_hand_pos = offer
        toward = offer - shoulder
        board_rot = board_world_rotation(toward, b.board_roll_rad, b.board_pitch_rad)
        hand_rot = _hand_rotation_for_board(self.model, self.names, board_rot)
        self.q_offer, self.offer_error_m = solve_arm_ik(
            self.model, scratch, self.names, offer, hand_rot
        )
        if self.offer_error_m > 0.01 and not b.withhold:  # a withheld board is never offered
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
        self.q_withhold = np.array(CHEST_POSE[model_posture(self.model, self.names.human_prefix)])
        # Drift: a joint-space offset mapping to drift_amplitude_m of hand motion at the offer.
        self.dq_drift = self._joint_offset(scratch, np.array(b.drift_amplitude_m))
        self.dq_tremor = self._joint_offset(scratch, np.array([0.0, 0.0, 1.0]))
        # Postural sway: joint offsets for 1 m of hand motion forward and sideways.
        self.dq_sway = (
            (self._joint_offset(scratch, self.forward), self._joint_offset(scratch, self.medial))
            if any(b.sway_amplitude_m)
            else None
        )
        self.reach_duration_s = b.reach_duration_s
        if b.reach_peak_speed_m_s is not None and not b.withhold:
            unit = self._unit_peak_speed(scratch, self.q_withhold, self.q_offer)
            self.reach_duration_s = unit / b.reach_peak_speed_m_s
            if not 0.2 <= self.reach_duration_s <= 5.0:
                raise ConfigError(
                    f"human.reach_peak_speed_m_s {b.reach_peak_speed_m_s} makes this reach last "
                    f"{self.reach_duration_s:.2f} s; accepted: 0.2-5 s"
                )
        self.phase = HumanPhase.REACHING
        self._segment_start_s = b.start_delay_s
        self._from = self.q_withhold
        self._to = self.q_withhold if b.withhold else self.q_offer
        self._duration = self.reach_duration_s
        self._withdrawn = False
        self._released = False
        self._retract_after_release = False
        # Faults (jarvis_mj.episode.faults): a sudden jerk of the hand, a forced withdrawal.
        self._yank_dq = np.zeros(7)
        self._yank_start_s = math.inf
        self._yank_duration_s = 0.1
        self._force_withdraw = False
        self._last_q = self.q_withhold.copy()

    def _site_pos(self, data: mujoco.MjData, site: str) -> np.ndarray:
        mujoco.mj_kinematics(self.model, data)
        return data.site(site).xpos.copy()

    def _arm_qadr(self) -> list[int]:
        return [self.model.joint(j).qposadr[0] for j in self.names.human_joints]

    def _arm_length(self, data: mujoco.MjData) -> float:
        """Shoulder to palm centre with the arm straight (all arm joints at 0) [m]."""
        data.qpos[self._arm_qadr()] = 0.0
        mujoco.mj_kinematics(self.model, data)
        n = self.names
        s, e, h = (data.site(x).xpos for x in (n.shoulder_site, n.elbow_site, n.hand_site))
        return float(np.linalg.norm(e - s) + np.linalg.norm(h - e))

    def _person_axes(
        self, data: mujoco.MjData, shoulder: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The person's facing direction and the horizontal direction from the offering
        shoulder toward the body midline, in world (3,) each."""
        torso = self.model.body(self.names.human_bodies[0]).id
        rot = data.xmat[torso].reshape(3, 3)
        forward = rot[:, 0].copy()
        side = float(rot[:, 1] @ (shoulder - data.xpos[torso]))
        medial = -math.copysign(1.0, side) * rot[:, 1]
        return forward, medial

    def _unit_peak_speed(self, data: mujoco.MjData, q0: np.ndarray, q1: np.ndarray) -> float:
        """Peak hand speed [m/s] of the minimum-jerk joint-space move q0 -> q1 lasting 1 s."""
        site = self.model.site(self.names.hand_site).id
        taus = np.linspace(0.0, 1.0, 201)
        pts = []
        for tau in taus:
            data.qpos[self._arm_qadr()] = q0 + _min_jerk(float(tau)) * (q1 - q0)
            mujoco.mj_kinematics(self.model, data)
            pts.append(data.site_xpos[site].copy())
        steps = np.linalg.norm(np.diff(np.array(pts), axis=0), axis=1)
        return float(np.max(steps) / (taus[1] - taus[0]))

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
        return dls_step(jacp[:, dadr], delta, 1e-3)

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
        self._yank_dq = dls_step(jacp[:, dadr], delta, 1e-3)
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
        if self.dq_sway is not None:
            b = self.behaviour
            for dq, amp, period, phase in zip(
                self.dq_sway, b.sway_amplitude_m, b.sway_period_s, b.sway_phase_rad, strict=True
            ):
                # Zero at t = 0, so the person starts where the episode placed it.
                q = q + dq * amp * (math.sin(2 * math.pi * t / period + phase) - math.sin(phase))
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
        if self.phase is HumanPhase.OFFERING and done:
            # The held offer drifts and trembles about its pose; a segment that starts from it
            # (letting go, pulling back) starts from where the hand is, drift included, so the
            # hand's targets never jump.
            q = self._offer_motion(q, t)
        if self._retract_after_release:
            # Let go: the hand moves back out of the robot's way.
            self._retract_after_release = False
            self.phase = HumanPhase.RELEASED
            self._start(t, self.q_retract, b.withdraw_duration_s * 2, q)
            return q
        if self.phase is HumanPhase.REACHING and done:
            self.phase = HumanPhase.WITHHOLDING if b.withhold else HumanPhase.OFFERING
            if self.phase is HumanPhase.OFFERING:
                q = self._offer_motion(q, t)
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
                self._start(t, self.q_offer, self.reach_duration_s, q)
        return q

    def _offer_motion(self, q: np.ndarray, t: float) -> np.ndarray:
        """The held offer's targets ``q`` (7,) [rad] with its drift and tremor at ``t`` [s]
        added (the drift is zero when the offer is first held)."""
        b = self.behaviour
        w = 2 * math.pi / b.drift_period_s
        q = q + self.dq_drift * math.sin(w * (t - self._segment_start_s - self._duration))
        if b.tremor_amplitude_m:
            q = q + self.dq_tremor * b.tremor_amplitude_m * math.sin(2 * math.pi * 8.0 * t)
        return q


def offer_problem(
    model: mujoco.MjModel, behaviour: HumanBehaviour, names: SceneNames | None = None
) -> str | None:
    """Why this person cannot do ``behaviour`` in ``model``, or None when they can.

    ``model`` holds the person, the board and the cell (``jarvis_mj.sim.scene.build_person_check``
    compiles one without the robot). Unrealisable: the offer is out of the arm's reach, or
    the reach cannot run at the drawn peak speed (:class:`HumanScript` refuses it), or the arm
    or the board would be inside something of the cell (the bench) at the chest pose or the
    offer pose.
    """
    names = names or SceneNames()
    try:
        script = HumanScript(model, behaviour, names)
    except ConfigError as exc:
        return str(exc)
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in names.human_joints]
    body_names = [model.body(i).name for i in range(model.nbody)]
    ours = np.array(
        [
            body_names[model.geom_bodyid[g]].startswith((names.human_prefix, "board/"))
            for g in range(model.ngeom)
        ]
    )
    if model_posture(model, names.human_prefix) == "seated":
        mujoco.mj_kinematics(model, data)
        problem = _seated_body_problem(model, data, ours)
        if problem is not None:
            return problem
    poses = [("at the chest", script.initial_q)]
    if not behaviour.withhold:
        poses.append(("offering", script.q_offer))
        if model_posture(model, names.human_prefix) == "seated":
            # Seated, the elbow passes close to the bench's edge: the reach's path (a line in
            # joint space, minimum-jerk in time) is checked too, at tenths of the way.
            q0, q1 = script.initial_q, script.q_offer
            poses += [("reaching", q0 + s * (q1 - q0)) for s in np.linspace(0.1, 0.9, 9)]
    for label, q in poses:
        data.qpos[qadr] = q
        place_board_in_hand(model, data, names)
        mujoco.mj_forward(model, data)
        for i in range(data.ncon):
            c = data.contact[i]
            if c.dist < 0 and ours[c.geom1] != ours[c.geom2]:
                a, b = model.geom(c.geom1).name, model.geom(c.geom2).name
                return f"{label}, {a} would be inside {b} ({-c.dist * 1e3:.0f} mm)"
    return None


def _seated_body_problem(
    model: mujoco.MjModel, data: mujoco.MjData, ours: np.ndarray
) -> str | None:
    """A seated person's fixed geoms (torso, thighs, shanks, stool) inside a collidable geom of
    the cell other than the floor (they stand on it), or None. ``data`` is after kinematics."""
    fixed = [
        g
        for g in range(model.ngeom)
        if ours[g] and model.body_weldid[model.geom_bodyid[g]] == 0 and model.geom_contype[g]
    ]
    cell = [
        g
        for g in range(model.ngeom)
        if not ours[g]
        and model.geom_bodyid[g] != 0
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    fromto = np.zeros(6)
    for a in fixed:
        for b in cell:
            dist = mujoco.mj_geomDistance(model, data, a, b, 0.01, fromto)
            if dist < 0:
                na, nb = model.geom(a).name, model.geom(b).name
                return f"seated, {na} would be inside {nb} ({-dist * 1e3:.0f} mm)"
    return None
