"""The handoff controller: perception in, arm joint targets and gripper command out.

It drives the UR5e + 2F-85 only from what perception publishes (the forearm capsule, the hand
sphere, the filtered skeleton hand and the grasp frame) and from the measured robot state; it
never reads the physics world. The phase and the TCP goal come from the state machine
(:class:`planner.handoff.HandoffMachine`, whose table is :data:`planner.transitions.TRANSITIONS`);
this module turns the goal into joint targets with mink IK around the perceived person.
"""

from __future__ import annotations

import dataclasses
import math
import time

import mujoco
import numpy as np

from perception import GraspFrame, PerceptionResult
from planner.config import ControllerConfig
from planner.errors import PlannerError
from planner.grasp_pose import gripper_axes, tcp_rotation
from planner.grasp_set import GraspChooser, GraspMember, GraspSetSearch
from planner.gripper import GripperRamp, pad_gap_table
from planner.handoff import CONTACT_PHASES, GRIPPER_CLOSED_PHASES, Cycle, HandoffMachine
from planner.ik import LINEARISATION_MARGIN_M, ArmIK
from planner.names import RobotNames
from planner.obstacles import ObstacleSet, robot_collision_geoms
from planner.rotations import angle_between
from planner.speed import tcp_speed_cap
from planner.types import Command, Phase, Reason
from planner.view import away_from_view, robot_in_view

__all__ = ["HandoffController"]

# The separation the speed cap needs is measured out to this much beyond the distance at which
# the cap stops slowing the arm [m]; pairs farther apart cannot change the cap.
CLEARANCE_QUERY_MARGIN_M = 0.2
# With ``open_loop``, the phases that act on the one perception result of the approach's start.
OPEN_LOOP_PHASES = frozenset({Phase.APPROACH, Phase.GRASP, Phase.CLOSE})
# Solving for the ready pose (once, at construction): at most READY_IK_STEPS IK steps of
# READY_IK_DT_S with generous speed caps, to within the tolerances below.
READY_IK_STEPS = 600
READY_IK_DT_S = 0.02
READY_IK_SPEED_M_S = 2.0
READY_IK_ANGULAR_SPEED_RAD_S = 4.0
READY_IK_TOLERANCE_M = 1e-4
READY_IK_TOLERANCE_RAD = 1e-3
# A joint-space move onto the other wrist branch ends within this of its goal (every joint),
# and counts as progressing while its largest joint error shrinks by this much [rad].
BRANCH_REACHED_RAD = 0.05
BRANCH_PROGRESS_RAD = 0.02
# A member in reach only on the other wrist branch is taken up once the offer has had no better
# one for this long [s] (a board still on its way in comes into reach from here).
BRANCH_DWELL_S = 0.5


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
        machine: the state machine (its ``phase``, ``reason`` and TCP goal).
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
        drivers, grip_qpos, rows = self.ik.linkage_table()
        gaps, ctrls = pad_gap_table(
            model,
            grip_qpos,
            rows,
            model.body(n.left_pad).id,
            model.body(n.right_pad).id,
            model.actuator(n.gripper_actuator).id,
        )
        self.gripper = GripperRamp(
            drivers, gaps, ctrls, cfg.gripper_speed_m_s, cfg.gripper_closed_ctrl
        )
        if cfg.gripper_open_m > self.gripper.stroke_m:
            raise PlannerError(
                f"gripper_open_m must be at most the gripper's stroke "
                f"({self.gripper.stroke_m:.4f} m); got {cfg.gripper_open_m!r}"
            )
        if self.gripper.driver_at(cfg.gripper_open_m) >= cfg.gripper_open_rad:
            raise PlannerError(
                f"gripper_open_m={cfg.gripper_open_m!r} holds the driver at "
                f"{self.gripper.driver_at(cfg.gripper_open_m):.3f} rad, not below "
                f"gripper_open_rad={cfg.gripper_open_rad!r}: widen the opening or raise the angle"
            )
        self._data = self.ik.configuration.data
        self.obstacles.park_forearm(self._data)
        self.obstacles.park_hand(self._data)
        self.ready_q, self.ready_rotation = self._compute_ready(np.array(n.ik_seed_arm_q_rad))
        self.ik.set_posture(self.ready_q)
        self.machine = HandoffMachine(cfg, self.axes, self.ready_rotation)
        self.grasp_set: GraspChooser | None = None
        if cfg.grasp_set.enabled:
            ik = self.ik
            search = GraspSetSearch(
                model,
                cfg,
                self.axes,
                ik.site_id,
                ik.arm_qpos,
                ik.arm_dof,
                ik.arm_range,
                self.robot_geoms,
                self.obstacles,
                ik.closed_gripper_qpos(),
            )
            self.grasp_set = GraspChooser(cfg, search)
            self.machine.alternatives = _Alternatives(self)
        self.reset(self.ready_q)

    @property
    def phase(self) -> Phase:
        return self.machine.phase

    @property
    def reason(self) -> Reason:
        return self.machine.reason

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
        for _ in range(READY_IK_STEPS):
            ik.update(q)
            p, r = ik.tcp_pose()
            if (
                np.linalg.norm(p - goal) < READY_IK_TOLERANCE_M
                and angle_between(r, rot) < READY_IK_TOLERANCE_RAD
            ):
                ik.posture_task.set_cost(cfg.posture_cost)
                return q, rot
            q, _ = ik.step(
                q, goal, rot, READY_IK_SPEED_M_S, READY_IK_ANGULAR_SPEED_RAD_S, READY_IK_DT_S
            )
        raise PlannerError(f"ready_position_m {cfg.ready_position_m} is not reachable by IK")

    def reset(self, q_arm: np.ndarray) -> None:
        """Start over from arm angles ``q_arm`` (6,) [rad] in WAIT, gripper open."""
        q = np.asarray(q_arm, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise PlannerError(f"q_arm must be a finite (6,) array [rad]; got {np.shape(q_arm)}")
        self._q_cmd = q.copy()
        self._prev_driver: float | None = None
        self.gripper.opening_m = None  # the next command starts from the measured driver
        self._last_obstacle_t = -math.inf
        self._perceived_once: PerceptionResult | None = None  # open loop: the one result used
        self.machine.reset()
        self._offer_shift: np.ndarray | None = None
        self._member_in_use = False  # this cycle's offer is a member of the grasp set
        self._branch: _BranchMove | None = None  # the joint-space move onto the other branch
        self._branch_tried: set[GraspMember] = set()  # members moved for in this approach
        self._branch_since = math.inf  # since when the best member is a branch member [s]
        if self.grasp_set is not None:
            self.grasp_set.reset()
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
        cfg, machine = self.config, self.machine
        if np.max(np.abs(self._q_cmd - qm[:6])) > cfg.resync_threshold_rad:
            self._q_cmd = qm[:6].copy()
        driver = float(qm[6])
        self.ik.set_gripper(driver)
        if cfg.open_loop and result is not None and self._perceived_once is not None:
            result = self._perceived_once  # the paper's open loop: no second look
        self._update_obstacles(result, t)
        self.ik.update(self._q_cmd)
        machine.perceive(self._member_offer(result, t), t)
        clearance = self.obstacles.clearance(
            self._data, self.robot_geoms, cfg.speed_far_separation_m + CLEARANCE_QUERY_MARGIN_M
        )
        tcp_p, tcp_r = self.ik.tcp_pose()
        speed = (
            math.inf if self._prev_driver is None else abs(driver - self._prev_driver) / cfg.dt_s
        )
        # Where the arm is (its encoders), for the close: from the approach on, which may
        # enter GRASP this very cycle.
        near = machine.phase in (Phase.APPROACH, Phase.GRASP)
        arm_tcp = self.ik.arm_tcp_position(qm[:6]) if near else None
        gap = self.gripper.gap_at(driver)
        self._clear_view(result, tcp_p)
        machine.step(Cycle(t, tcp_p, tcp_r.copy(), driver, speed, arm_tcp, gap))
        self._prev_driver = driver
        phase = machine.phase
        if cfg.open_loop:
            if phase not in OPEN_LOOP_PHASES:
                self._perceived_once = None
            elif self._perceived_once is None and result is not None and result.grasp is not None:
                self._perceived_once = result  # the grasp the approach started from
        self.ik.obstacle_limit.minimum_distance_from_collisions = LINEARISATION_MARGIN_M + (
            cfg.contact_min_distance_m if phase in CONTACT_PHASES else cfg.collision_min_distance_m
        )
        # Speed-and-separation monitoring caps motion near the person; backing off only adds
        # separation, so it runs at the full speed.
        speed = cfg.max_tcp_speed_m_s if phase is Phase.BACK_OFF else tcp_speed_cap(clearance, cfg)
        points = self._point_speed_caps(phase)
        q_branch = self._branch_goal(phase, t)
        if q_branch is not None:
            q_new, _ = self.ik.joint_step(
                self._q_cmd, q_branch, speed, cfg.max_tcp_angular_speed_rad_s, cfg.dt_s, points
            )
        else:
            q_new, _ = self.ik.step(
                self._q_cmd,
                machine.goal_p,
                machine.goal_r,
                speed,
                cfg.max_tcp_angular_speed_rad_s,
                cfg.dt_s,
                points,
            )
        self._q_cmd = q_new
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = machine.goal_r, machine.goal_p
        gripper = self.gripper.command(
            0.0 if phase in GRIPPER_CLOSED_PHASES else cfg.gripper_open_m, driver, cfg.dt_s
        )
        return Command(
            arm_q_target=q_new.copy(),
            gripper=float(gripper),
            phase=phase,
            reason=machine.reason,
            ik_ms=(time.perf_counter() - start) * 1e3,
            tcp_target=target,
            clearance_m=float(clearance),
            wait=self._wait_cause(result, t) if phase is Phase.WAIT else "",
        )

    def _clear_view(self, result: PerceptionResult | None, tcp_p: np.ndarray) -> None:
        """While waiting: when the AoI is hidden (``result.occlusion``) and the robot is in
        the camera's view of it (:func:`planner.view.robot_in_view`, the arm at its commanded
        angles), the ready pose moves away from the line of sight, from where the TCP is
        (``view_*`` of the config). The offset is kept: the camera does not move."""
        cfg, machine = self.config, self.machine
        if (
            machine.phase is not Phase.WAIT
            or cfg.view_shift_speed_m_s <= 0.0
            or result is None
            or result.aoi is None
            or result.camera_position is None
            or result.occlusion < cfg.view_occlusion_share
        ):
            return
        camera = np.asarray(result.camera_position, dtype=float)
        target = np.asarray(result.aoi.center, dtype=float)
        reach = float(np.linalg.norm(result.aoi.half_size))
        model = self.ik.configuration.model
        if not robot_in_view(
            model, self._data, self.robot_geoms, camera, target, reach, cfg.view_margin_m
        ):
            return
        step = cfg.view_shift_speed_m_s * cfg.dt_s * away_from_view(camera, target, tcp_p)
        offset = machine.ready_offset + step
        size = float(np.linalg.norm(offset))
        if size > cfg.view_shift_max_m:
            offset *= cfg.view_shift_max_m / size
        machine.ready_offset = offset

    def _point_speed_caps(self, phase: Phase) -> np.ndarray:
        """The speed cap [m/s] (k,) of every point of each robot geom this cycle (the arm at
        its commanded angles): the TCP's speed-and-separation cap at that geom's own perceived
        separation (a lower bound, :meth:`planner.obstacles.ObstacleSet.separations`) where it
        is within ``speed_far_separation_m`` of the person, else free (``inf``). Backing off,
        the points near the person are held to the far cap, which the TCP runs at then. Not
        only the TCP: a turning wrist swings the gripper's body, and a joint-space move its
        forearm, faster than the TCP moves."""
        cfg = self.config
        sep = self.obstacles.separations(self._data, self.robot_geoms)
        near = sep < cfg.speed_far_separation_m
        caps = np.full(len(sep), math.inf)
        if phase is Phase.BACK_OFF:
            caps[near] = cfg.max_tcp_speed_m_s
        else:
            caps[near] = [tcp_speed_cap(float(d), cfg) for d in sep[near]]
        return caps

    def _branch_goal(self, phase: Phase, t: float) -> np.ndarray | None:
        """Arm angles (6,) [rad] to move to in joint space this cycle, or None.

        When the approach's member is in reach only from the other wrist branch
        (:attr:`planner.grasp_set.MemberScore.branch`), the arm first moves to the angles
        the scoring IK found at its pre-grasp: a differential IK cannot cross the wrist
        singularity on its own. Once per member and approach; the move ends within
        ``BRANCH_REACHED_RAD`` of those angles, or when it stops making progress for
        ``unreachable_timeout_s`` (then the approach's own stall check takes over).
        """
        chooser = self.grasp_set
        if chooser is None or phase is not Phase.APPROACH or not self._member_in_use:
            self._branch, self._branch_tried = None, set()
            return None
        mv = self._branch
        if mv is None or mv.member != chooser.member:
            self._branch = None
            score = chooser.chosen_score
            if (
                score is None
                or not score.branch
                or score.q_pre is None
                or score.member in self._branch_tried
            ):
                return None
            self._branch_tried.add(score.member)
            mv = self._branch = _BranchMove(score.member, score.q_pre.copy(), math.inf, t)
        err = float(np.max(np.abs(self._q_cmd - mv.q_goal)))
        if err < BRANCH_REACHED_RAD:
            self._branch = None
            return None
        if err < mv.best_err - BRANCH_PROGRESS_RAD:
            mv.best_err, mv.best_t = err, t
        elif t - mv.best_t > self.config.unreachable_timeout_s:
            self._branch = None  # stuck (the person in the way): the approach decides
            return None
        return mv.q_goal

    def _wait_cause(self, result: PerceptionResult | None, t: float) -> str:
        """Why the robot stays in WAIT this cycle (:attr:`planner.types.Command.wait`)."""
        if result is None:
            return "no_perception"
        if not result.ok:
            return str(result.status.value)
        chooser = self.grasp_set
        if chooser is not None and chooser.no_pinch:
            return "grasp_set_no_pinch"
        if chooser is not None and chooser.all_out:
            counts: dict[str, int] = {}
            for score in chooser.scores:
                if score.excluded:
                    counts[score.excluded] = counts.get(score.excluded, 0) + 1
            if counts:
                return "grasp_set_" + max(sorted(counts), key=lambda why: counts[why])
        return self.machine.wait_cause(t) or "offer"

    def _member_offer(self, result: PerceptionResult | None, t: float) -> PerceptionResult | None:
        """This cycle's perception with its grasp replaced by the chosen member of the grasp
        set on the perceived board (unchanged without a grasp set or a valid pinch).

        The set is scored again (every ``grasp_set.recheck_s``) only before the approach;
        during it the member changes only when the arm stalls on it. Once the target is
        latched, no grasp is offered (the gripper hides the member's edge).
        """
        chooser = self.grasp_set
        if chooser is None or result is None or not result.ok or result.grasp is None:
            return result
        machine = self.machine
        if machine.phase not in (Phase.WAIT, Phase.APPROACH, Phase.BACK_OFF, Phase.GRASP):
            return result
        raw = result.grasp
        frame: GraspFrame | None = None
        tcp_p, tcp_r = self.ik.tcp_pose()
        if machine.target.latched:
            if chooser.member is None:
                return result
            # From the latch on the gripper hides the member's edge (and, without a robot
            # self-filter, passes for board next to it): an edge found there moves inward as
            # the fingers close in, which is no withdrawal. No grasp is offered; the tracked
            # hand (and the board's points, which are kept) still tell a withdrawal.
            self._member_in_use = True
            target = machine.target
            self._check_fingers(result, tcp_p, tcp_r, t)
            if machine.phase is Phase.APPROACH and target.position is not None:
                assert target.rotation is not None
                # Latched on the way to the pre-grasp: perception still sees the board (the
                # offer is fresh); the latched member stands for it.
                return dataclasses.replace(
                    result, grasp=GraspFrame(target.position, target.rotation)
                )
            return dataclasses.replace(result, grasp=None)
        else:
            before = chooser.member
            frame = chooser.offer(
                result,
                self._q_cmd,
                tcp_p,
                tcp_r,
                self._data,
                t,
                rescore=machine.phase is not Phase.APPROACH,
            )
            if chooser.member != before:
                machine.target.reset()  # a new member: the filter starts on it
                self._offer_shift = None

            score = chooser.chosen_score
            if score is None or not score.branch:
                self._branch_since = math.inf
            else:
                self._branch_since = min(self._branch_since, t)
            if (
                machine.phase is not Phase.APPROACH
                and math.isfinite(self._branch_since)
                and t - self._branch_since < BRANCH_DWELL_S
            ):
                # The best member is in reach only on the other wrist branch: taken up only
                # once it has stayed so for BRANCH_DWELL_S (a board on its way in is in
                # reach from here a moment later; drift seed 1007 was approached early).
                self._member_in_use = False
                return dataclasses.replace(result, grasp=None)
            if machine.phase is not Phase.APPROACH and chooser.all_out:
                # Every pinch of this offer is out (none reachable clear of the person):
                # none is taken up; the set is scored again as the offer changes.
                self._member_in_use = False
                return dataclasses.replace(result, grasp=None)
            if chooser.no_pinch:
                # A board with no valid pinch at all (the person's fingers between the pads
                # of every member): perception's own grasp would pinch them too. No offer.
                self._member_in_use = False
                return dataclasses.replace(result, grasp=None)
            if frame is not None:
                self._offer_shift = frame.position - raw.position
            elif self._offer_shift is not None and machine.target.rotation is not None:
                # The member is no valid pinch on this one frame (noise): hold it.
                frame = GraspFrame(raw.position + self._offer_shift, machine.target.rotation)
        self._member_in_use = frame is not None
        if frame is None:
            return result
        return dataclasses.replace(result, grasp=frame)

    def _check_fingers(
        self, result: PerceptionResult, tcp_p: np.ndarray, tcp_r: np.ndarray, t: float
    ) -> None:
        """Whether the latched grasp's closed pads reach the person's hidden fingers on this
        frame (the grasp set's hand model): the machine's ``fingers_blocked_since``."""
        chooser, machine = self.grasp_set, self.machine
        target = machine.target
        if chooser is None or target.position is None or target.rotation is None:
            return
        if chooser.no_pinch:
            # The set's last look at the board before the latch found the person's fingers
            # where every member's pads would close (the verdict stands while latched: the
            # set is not scored then). pinch seed 3214 closed a pad on them so, at 11 N.
            blocked: bool | None = True
        else:
            blocked = chooser.zone_blocks(
                result, tcp_p, tcp_r, GraspFrame(target.position, target.rotation), t
            )
        if blocked is None:
            return  # not known this frame: as it was
        if not blocked:
            machine.fingers_blocked_since = None
        elif machine.fingers_blocked_since is None:
            machine.fingers_blocked_since = t

    def _update_obstacles(self, result: PerceptionResult | None, t: float) -> None:
        """The perceived forearm capsule and hand sphere into the planning model; parked after
        ``obstacle_memory_s`` without news."""
        cfg, data, obs = self.config, self._data, self.obstacles
        if result is not None and result.forearm is not None:
            f = result.forearm
            obs.set_forearm(data, f.p0, f.p1, f.radius_m)
            self._last_obstacle_t = t
            if cfg.use_hand_sphere and result.hand_sphere is not None:
                obs.set_hand(data, result.hand_sphere.center, result.hand_sphere.radius_m)
            else:
                obs.park_hand(data)
        if t - self._last_obstacle_t > cfg.obstacle_memory_s:
            obs.park_forearm(data)
            obs.park_hand(data)


@dataclasses.dataclass
class _BranchMove:
    """A joint-space move onto the other wrist branch (:meth:`HandoffController._branch_goal`)."""

    member: GraspMember
    q_goal: np.ndarray  # (6,) [rad]
    best_err: float  # the smallest max |q - q_goal| so far [rad]
    best_t: float  # when it was reached [s]


class _Alternatives:
    """The controller's grasp set as the state machine's :class:`GraspAlternatives`."""

    def __init__(self, controller: HandoffController) -> None:
        self.controller = controller

    def has_alternative(self) -> bool:
        chooser = self.controller.grasp_set
        return chooser is not None and chooser.has_alternative()

    def keeps_flip(self) -> bool:
        return self.controller._member_in_use

    def insertion_depth_m(self) -> float:
        chooser = self.controller.grasp_set
        if chooser is None:
            return self.controller.config.insertion_depth_m
        return chooser.insertion_depth_m

    def repositioning(self) -> bool:
        return self.controller._branch is not None

    def switch(self, k: Cycle) -> GraspFrame | None:
        c = self.controller
        if c.grasp_set is None:
            return None
        frame = c.grasp_set.switch(c._q_cmd, c._data, k.t)
        if frame is not None:
            c._offer_shift = None
        return frame
