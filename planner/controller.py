"""The handoff controller: perception in, arm joint targets and gripper command out.

It drives the UR5e + 2F-85 only from what perception publishes (the forearm capsule, the hand
sphere, the filtered skeleton hand and the grasp frame) and from the measured robot state; it
never reads the physics world. Its state machine is documented on :class:`~planner.types.Phase`;
every transition carries a named reason (``Command.reason``).
"""

from __future__ import annotations

import collections
import math
import time

import mujoco
import numpy as np

from perception import GraspFrame, PerceptionResult, Status
from planner.config import ControllerConfig
from planner.errors import PlannerError
from planner.grasp_pose import (
    grasp_tcp_pose,
    gripper_axes,
    pregrasp_position,
    tcp_rotation,
)
from planner.ik import LINEARISATION_MARGIN_M, ArmIK
from planner.names import RobotNames
from planner.obstacles import ObstacleSet, robot_collision_geoms
from planner.rotations import angle_between
from planner.speed import tcp_speed_cap
from planner.target_filter import GraspTargetFilter
from planner.types import Command, Phase

__all__ = ["HandoffController"]

_CONTACT = (Phase.GRASP, Phase.CLOSE, Phase.RELEASE_WAIT)
_GRIPPER_CLOSED = (Phase.CLOSE, Phase.RELEASE_WAIT, Phase.RETREAT, Phase.HOLD)
_ERR_M_PER_RAD = 0.1  # weight of orientation error in the progress metric [m/rad]


class HandoffController:
    """Human-to-robot handoff with mink differential IK on the planning model.

    Usage::

        controller = HandoffController(planning_model, ControllerConfig())
        controller.reset(controller.ready_q)
        command = controller.step(q_measured, perception_result, t)

    ``planning_model`` becomes the controller's own: it writes obstacle poses and sizes into
    it every cycle. Call :meth:`step` at ``config.control_rate_hz``.

    Attributes:
        config: the configuration.
        ready_q: (6,) ready arm pose [rad]: TCP at ``config.ready_position_m``, gripper
            pointing along world +x, fingers closing along world z (computed by IK).
        phase: the current phase; ``reason`` why it was entered.
    """

    def __init__(
        self,
        planning_model: mujoco.MjModel,
        config: ControllerConfig | None = None,
        names: RobotNames | None = None,
    ) -> None:
        if not isinstance(planning_model, mujoco.MjModel):
            raise PlannerError(
                f"planning_model must be a mujoco.MjModel; got {type(planning_model).__name__}"
            )
        self.config = cfg = config or ControllerConfig()
        if not isinstance(cfg, ControllerConfig):
            raise PlannerError(f"config must be a ControllerConfig; got {type(cfg).__name__}")
        self.names = n = names or RobotNames()
        model = planning_model
        for j in (*n.arm_joints, n.driver_joint):
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) < 0:
                known = [model.joint(i).name for i in range(model.njnt)]
                raise PlannerError(f"joint {j!r} not in the planning model; known: {known}")
        frozen = [
            model.joint(i).name
            for i in range(model.njnt)
            if model.joint(i).name not in n.arm_joints
        ]
        self.obstacles = ObstacleSet(
            model, n.forearm_body, n.forearm_geom, n.hand_body, n.hand_geom
        )
        self.robot_geoms = np.array(robot_collision_geoms(model, n.first_avoiding_body))
        obstacle_geoms = [self.obstacles.forearm_geom]
        if cfg.use_hand_sphere:
            obstacle_geoms.append(self.obstacles.hand_geom)
        self.ik = ArmIK(
            model,
            cfg,
            n.arm_joints,
            frozen,
            n.driver_joint,
            n.gripper_actuator,
            n.pinch_site,
            [int(g) for g in self.robot_geoms],
            obstacle_geoms,
            model.geom(n.bench_geom).id,
        )
        self.axes = gripper_axes(model, n.pinch_site, n.left_pad, n.right_pad, n.gripper_base)
        self._data = self.ik.configuration.data
        self.obstacles.park_forearm(self._data)
        self.obstacles.park_hand(self._data)
        self._filter = GraspTargetFilter(cfg.target_filter_tau_s)
        self.ready_q, self.ready_rotation = self._compute_ready(np.array(n.ik_seed_arm_q_rad))
        self.ik.set_posture(self.ready_q)
        self.reset(self.ready_q)

    # --- setup ------------------------------------------------------------------------------

    def _compute_ready(self, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cfg, ik = self.config, self.ik
        ik.set_posture(seed)
        # The seed only picks the IK branch: a weak pull toward it, whatever posture_cost is.
        ik.posture_task.set_cost(min(cfg.posture_cost, 1e-3))
        # A grasp frame whose TCP points along +x with fingers closing along z.
        grasp_rot = np.column_stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        ik.update(seed)
        rot = tcp_rotation(grasp_rot, self.axes, ik.tcp_pose()[1])
        goal = np.array(cfg.ready_position_m)
        q = seed.copy()
        for _ in range(600):
            ik.update(q)
            p, r = ik.tcp_pose()
            if np.linalg.norm(p - goal) < 1e-4 and angle_between(r, rot) < 1e-3:
                ik.posture_task.set_cost(cfg.posture_cost)
                return q, rot
            q, _ = ik.step(q, goal, rot, 2.0, 4.0, 0.02)
        raise PlannerError(f"ready_position_m {cfg.ready_position_m} is not reachable by IK")

    def reset(self, q_arm: np.ndarray) -> None:
        """Start over from arm angles ``q_arm`` (6,) [rad] in WAIT, gripper open."""
        q = np.asarray(q_arm, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise PlannerError(f"q_arm must be a finite (6,) array [rad]; got {np.shape(q_arm)}")
        self._q_cmd = q.copy()
        self.phase, self.reason = Phase.WAIT, "reset"
        self._phase_t: float | None = None
        self._last_t: float | None = None
        self._last_offer_t = self._last_skeleton_t = self._last_hand_t = -math.inf
        self._last_obstacle_t = -math.inf
        self._offer: GraspFrame | None = None
        self._withheld = False
        self._hand: np.ndarray | None = None
        self._filter.reset()
        self._latch_hand: np.ndarray | None = None
        self._latch_hand_dist: float | None = None
        self._rejected: np.ndarray | None = None
        self._rejected_t = -math.inf
        self._retries = 0
        self._missed_t = -math.inf  # when the gripper last closed on nothing
        self._offer_track: collections.deque[tuple[float, np.ndarray]] = collections.deque()
        self._prev_driver: float | None = None
        self._best_err, self._best_t = math.inf, 0.0
        self._goal_p = np.array(self.config.ready_position_m)
        self._goal_r = self.ready_rotation.copy()
        self._grasp_pose: np.ndarray | None = None
        self._waypoint: np.ndarray | None = None
        self._back_off_open_wait = False
        self.obstacles.park_forearm(self._data)
        self.obstacles.park_hand(self._data)

    # --- one cycle --------------------------------------------------------------------------

    def step(self, q_measured: np.ndarray, result: PerceptionResult | None, t: float) -> Command:
        """One control cycle at sim time ``t`` [s].

        Args:
            q_measured: (7,) measured state: six arm joint angles [rad] and the gripper driver
                joint angle [rad].
            result: this cycle's perception, or None when none arrived.
            t: time [s], non-decreasing.

        Returns:
            The :class:`~planner.types.Command` for this cycle.
        """
        start = time.perf_counter()
        qm = np.asarray(q_measured, dtype=float)
        if qm.shape != (7,) or not np.all(np.isfinite(qm)):
            raise PlannerError(
                f"q_measured must be a finite (7,) array (6 arm joints + gripper driver) [rad]; "
                f"got shape {np.shape(q_measured)}"
            )
        if result is not None and not isinstance(result, PerceptionResult):
            raise PlannerError(
                f"result must be a PerceptionResult or None; got {type(result).__name__}"
            )
        t = float(t)
        if not math.isfinite(t):
            raise PlannerError(f"t must be a finite time [s]; got {t}")
        cfg = self.config
        if self._phase_t is None:
            self._phase_t = self._best_t = t
        if np.max(np.abs(self._q_cmd - qm[:6])) > cfg.resync_threshold_rad:
            self._q_cmd = qm[:6].copy()
        driver = float(qm[6])
        self.ik.set_gripper(driver)
        self._perceive(result, t)
        self.ik.update(self._q_cmd)
        clearance = self.obstacles.clearance(
            self._data, self.robot_geoms, cfg.speed_far_separation_m + 0.2
        )
        tcp_p, tcp_r = self.ik.tcp_pose()
        self._transition(t, tcp_p, tcp_r.copy(), driver)
        self._prev_driver = driver
        self._last_t = t
        self.ik.obstacle_limit.minimum_distance_from_collisions = LINEARISATION_MARGIN_M + (
            cfg.contact_min_distance_m if self.phase in _CONTACT else cfg.collision_min_distance_m
        )
        q_new, _ = self.ik.step(
            self._q_cmd,
            self._goal_p,
            self._goal_r,
            # Speed-and-separation monitoring caps motion near the person; backing off only
            # adds separation, so it runs at the full speed.
            cfg.max_tcp_speed_m_s
            if self.phase is Phase.BACK_OFF
            else tcp_speed_cap(clearance, cfg),
            cfg.max_tcp_angular_speed_rad_s,
            cfg.dt_s,
        )
        self._q_cmd = q_new
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = self._goal_r, self._goal_p
        gripper = (
            cfg.gripper_closed_ctrl if self.phase in _GRIPPER_CLOSED else cfg.gripper_open_ctrl
        )
        return Command(
            arm_q_target=q_new.copy(),
            gripper=float(gripper),
            phase=self.phase,
            reason=self.reason,
            ik_ms=(time.perf_counter() - start) * 1e3,
            tcp_target=target,
            clearance_m=float(clearance),
        )

    # --- perception bookkeeping -------------------------------------------------------------

    def _perceive(self, result: PerceptionResult | None, t: float) -> None:
        cfg, data, obs = self.config, self._data, self.obstacles
        self._offer, self._withheld = None, False
        if result is not None:
            if result.forearm is not None:
                f = result.forearm
                obs.set_forearm(data, f.p0, f.p1, f.radius_m)
                self._last_obstacle_t = self._last_skeleton_t = t
                if cfg.use_hand_sphere and result.hand_sphere is not None:
                    obs.set_hand(data, result.hand_sphere.center, result.hand_sphere.radius_m)
                else:
                    obs.park_hand(data)
            hand = None
            skel = result.skeleton
            if skel is not None and np.all(np.isfinite(skel.hand)):
                hand = np.array(skel.hand)
            elif result.hand_sphere is not None:
                hand = np.array(result.hand_sphere.center)
            if hand is not None:
                self._hand, self._last_hand_t = hand, t
            self._withheld = result.status is Status.HAND_NOT_OFFERED
            if result.ok and result.grasp is not None:
                self._offer, self._last_offer_t = result.grasp, t
                self._filter.update(result.grasp.position, result.grasp.rotation, cfg.dt_s)
                track = self._offer_track
                track.append((t, np.array(result.grasp.position)))
                while track and track[0][0] < t - cfg.offer_settle_s:
                    track.popleft()
        if t - self._last_obstacle_t > cfg.obstacle_memory_s:
            obs.park_forearm(data)
            obs.park_hand(data)
        if t - self._last_offer_t > cfg.perception_timeout_s:
            self._rejected = None
            if not self._filter.latched:
                self._filter.reset()

    def _offer_settled(self) -> bool:
        """The offer has held still: the perceived grasp stayed within ``offer_settle_m``
        of its latest position for ``offer_settle_s`` (the person finished reaching out)."""
        track, cfg = self._offer_track, self.config
        if not track or track[-1][0] - track[0][0] < 0.8 * cfg.offer_settle_s:
            return cfg.offer_settle_s == 0.0
        latest = track[-1][1]
        return all(float(np.linalg.norm(p - latest)) <= cfg.offer_settle_m for _, p in track)

    def _offer_available(self, t: float) -> bool:
        if self._offer is None or self._withheld or not self._filter.valid:
            return False
        if not self._offer_settled():
            return False
        if t - self._missed_t <= self.config.retry_after_s:
            # The person has just pulled the board away: let them offer it again first.
            return False
        if self._rejected is not None and self._filter.position is not None:
            if np.linalg.norm(self._filter.position - self._rejected) > 0.05:
                self._rejected, self._retries = None, 0  # a new target
                return True
            cfg = self.config
            return self._retries < cfg.max_retries and t - self._rejected_t > cfg.retry_after_s
        return True

    # --- state machine ----------------------------------------------------------------------

    def _enter(self, phase: Phase, reason: str, t: float) -> None:
        self.phase, self.reason, self._phase_t = phase, reason, t
        self._best_err, self._best_t = math.inf, t

    def _back_off(self, reason: str, t: float, tcp_p: np.ndarray) -> None:
        came_from = self.phase
        if reason == "release_timeout" and self._filter.position is not None:
            # The person would not let go: leave this offer alone until it changes.
            self._rejected, self._rejected_t = self._filter.position.copy(), t
            self._retries = self.config.max_retries
        if reason == "missed":
            self._missed_t = t
        if reason in ("unreachable", "missed") and self._filter.position is not None:
            if self._rejected is not None:
                self._retries += 1
            self._rejected = self._filter.position.copy()
            self._rejected_t = t
        self._waypoint = None
        if came_from in _CONTACT and self._filter.rotation is not None:
            self._waypoint = tcp_p + self.config.standoff_m * self._filter.rotation[:, 2]
        self._back_off_open_wait = came_from in _GRIPPER_CLOSED
        self._filter.reset()
        self._grasp_pose = None
        self._enter(Phase.BACK_OFF, reason, t)

    def _errors(self, tcp_p: np.ndarray, tcp_r: np.ndarray) -> tuple[float, float]:
        return float(np.linalg.norm(tcp_p - self._goal_p)), angle_between(tcp_r, self._goal_r)

    def _reached(self, tcp_p: np.ndarray, tcp_r: np.ndarray, tight: bool = False) -> bool:
        cfg = self.config
        pos, ang = self._errors(tcp_p, tcp_r)
        if tight:
            return pos <= cfg.grasp_tolerance_m and ang <= math.radians(cfg.grasp_tolerance_deg)
        return pos <= cfg.pregrasp_tolerance_m and ang <= math.radians(cfg.pregrasp_tolerance_deg)

    def _stalled(self, t: float, tcp_p: np.ndarray, tcp_r: np.ndarray) -> bool:
        pos, ang = self._errors(tcp_p, tcp_r)
        err = pos + _ERR_M_PER_RAD * ang
        if err < self._best_err - self.config.progress_epsilon_m:
            self._best_err, self._best_t = err, t
        return t - self._best_t > self.config.unreachable_timeout_s

    def _latch(self, tcp_p: np.ndarray) -> None:
        if self._filter.latched or self._filter.position is None:
            return
        self._filter.latched = True
        self._latch_hand = None if self._hand is None else self._hand.copy()
        self._latch_hand_dist = (
            None
            if self._hand is None
            else float(np.linalg.norm(self._hand - self._filter.position))
        )

    def _update_grasp_goal(self, tcp_r: np.ndarray) -> None:
        assert self._filter.position is not None and self._filter.rotation is not None
        ref = tcp_r if self._grasp_pose is None else self._grasp_pose[:3, :3]
        self._grasp_pose = grasp_tcp_pose(
            self._filter.position,
            self._filter.rotation,
            self.config.insertion_depth_m,
            self.axes,
            ref,
        )

    def _transition(self, t: float, tcp_p: np.ndarray, tcp_r: np.ndarray, driver: float) -> None:
        cfg = self.config
        assert self._phase_t is not None
        in_phase = t - self._phase_t
        ph = self.phase
        if ph is Phase.WAIT:
            self._goal_p, self._goal_r = np.array(cfg.ready_position_m), self.ready_rotation
            if self._offer_available(t):
                self._grasp_pose = None
                self._enter(Phase.APPROACH, "offer", t)
                ph = Phase.APPROACH
        if ph is Phase.APPROACH:
            if self._withheld:
                return self._back_off("hand_not_offered", t, tcp_p)
            if t - self._last_offer_t > cfg.perception_timeout_s:
                return self._back_off("perception_lost", t, tcp_p)
            if self._filter.position is None or self._filter.rotation is None:
                return self._back_off("perception_lost", t, tcp_p)
            if np.linalg.norm(tcp_p - self._filter.position) < cfg.latch_distance_m:
                self._latch(tcp_p)
            self._update_grasp_goal(tcp_r)
            assert self._grasp_pose is not None
            self._goal_r = self._grasp_pose[:3, :3]
            self._goal_p = pregrasp_position(
                self._filter.position, self._filter.rotation, cfg.standoff_m
            )
            if self._reached(tcp_p, tcp_r):
                self._latch(tcp_p)
                self._enter(Phase.GRASP, "at_pregrasp", t)
                ph = Phase.GRASP
            elif self._stalled(t, tcp_p, tcp_r):
                return self._back_off("unreachable", t, tcp_p)
        if ph is Phase.GRASP:
            assert self._grasp_pose is not None and self._filter.position is not None
            self._goal_p, self._goal_r = self._grasp_pose[:3, 3], self._grasp_pose[:3, :3]
            if self._withheld:
                return self._back_off("hand_not_offered", t, tcp_p)
            if t - self._last_skeleton_t > cfg.perception_timeout_s:
                return self._back_off("perception_lost", t, tcp_p)
            moved = self._offer is not None and bool(
                np.linalg.norm(self._offer.position - self._filter.position)
                > cfg.withdraw_distance_m
            )
            if self._hand is not None and self._latch_hand is not None:
                # The tracked hand is far noisier than the board's edge: twice the distance.
                moved = moved or bool(
                    np.linalg.norm(self._hand - self._latch_hand) > 2 * cfg.withdraw_distance_m
                )
            if moved:
                return self._back_off("withdrawn", t, tcp_p)
            if self._reached(tcp_p, tcp_r, tight=True):
                self._enter(Phase.CLOSE, "at_grasp", t)
                return None
            if self._stalled(t, tcp_p, tcp_r):
                return self._back_off("unreachable", t, tcp_p)
        elif ph is Phase.CLOSE:
            if self._withheld:
                return self._back_off("hand_not_offered", t, tcp_p)
            speed = (
                math.inf
                if self._prev_driver is None
                else abs(driver - self._prev_driver) / cfg.dt_s
            )
            still = in_phase >= cfg.close_min_s and speed < cfg.gripper_still_rad_s
            if still or in_phase >= cfg.close_timeout_s:
                if driver > cfg.gripper_empty_rad:
                    # The fingers closed past where a board stops them: nothing is held
                    # (the gripper's own "no object detected"). Open, back off, try again.
                    return self._back_off("missed", t, tcp_p)
                self._enter(Phase.RELEASE_WAIT, "gripper_closed" if still else "close_timeout", t)
        elif ph is Phase.RELEASE_WAIT:
            assert self._filter.position is not None
            if self._hand is not None and self._latch_hand_dist is None:
                self._latch_hand_dist = float(np.linalg.norm(self._hand - self._filter.position))
            away = (
                self._hand is not None
                and self._latch_hand_dist is not None
                and np.linalg.norm(self._hand - self._filter.position) - self._latch_hand_dist
                > cfg.release_distance_m
            )
            if away:
                self._enter_retreat("released", t)
            elif t - self._last_hand_t > cfg.release_untracked_s:
                self._enter_retreat("hand_untracked", t)
            elif self._withheld:
                return self._back_off("hand_not_offered", t, tcp_p)
            elif in_phase > cfg.release_wait_timeout_s:
                return self._back_off("release_timeout", t, tcp_p)
        elif ph is Phase.RETREAT:
            if self._reached(tcp_p, tcp_r):
                self._enter(Phase.HOLD, "at_hold", t)
            elif self._stalled(t, tcp_p, tcp_r):
                self._goal_p = tcp_p.copy()
                self._enter(Phase.HOLD, "unreachable", t)
        elif ph is Phase.BACK_OFF:
            self._step_back_off(t, tcp_p, tcp_r, driver, in_phase)
        return None

    def _enter_retreat(self, reason: str, t: float) -> None:
        self._goal_p = np.array(self.config.hold_position_m)
        self._enter(Phase.RETREAT, reason, t)

    def _step_back_off(
        self, t: float, tcp_p: np.ndarray, tcp_r: np.ndarray, driver: float, in_phase: float
    ) -> None:
        cfg = self.config
        if self._back_off_open_wait:
            # Let go of the board before moving: hold still until the gripper has opened.
            if driver > cfg.gripper_open_rad and in_phase < cfg.close_timeout_s:
                return
            self._back_off_open_wait = False
        if self._waypoint is not None:
            self._goal_p = self._waypoint
            if self._reached(tcp_p, tcp_r) or self._stalled(t, tcp_p, tcp_r):
                self._waypoint = None
                self._best_err, self._best_t = math.inf, t
        else:
            self._goal_p, self._goal_r = np.array(cfg.ready_position_m), self.ready_rotation
        if (
            in_phase >= cfg.back_off_min_s
            and driver <= cfg.gripper_open_rad + 0.05
            and self._offer_available(t)
        ):
            self._grasp_pose = None
            self._enter(Phase.APPROACH, "offer", t)
        elif self._waypoint is None and self._reached(tcp_p, tcp_r):
            self._enter(Phase.WAIT, "at_ready", t)
        elif self._waypoint is None and self._stalled(t, tcp_p, tcp_r):
            self._enter(Phase.WAIT, "unreachable", t)
