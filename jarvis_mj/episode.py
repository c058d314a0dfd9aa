"""The closed loop: sim -> sensors -> perception -> planner -> sim actuators, and its scoring.

Physics runs at the model's timestep (500 Hz); the depth camera, skeleton tracker, perception
and the controller run at the camera rate (30 Hz); actuator targets hold in between. Perception
and the controller see only the depth frame, the camera calibration, the tracker's points and the
robot's own joint state; scoring (``jarvis_mj.scoring``) reads the ground truth.

An observer (``jarvis_mj.viz.Recorder``) may watch the loop; it never changes it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from jarvis_mj.errors import ConfigError
from jarvis_mj.human import HumanScript, place_board_in_hand
from jarvis_mj.scenario import EpisodeSpec, Scenario, load_scenario
from jarvis_mj.scene import SceneNames, build_physics, build_planning_model
from jarvis_mj.scoring import EpisodeResult, Scorer
from jarvis_mj.sensors import DepthCamera, SkeletonTracker
from perception import DepthFrame, Perceiver, PerceptionConfig, PerceptionResult, Skeleton
from planner import Command, ControllerConfig, HandoffController, Phase

__all__ = ["Episode", "EpisodeObserver", "build_episode", "run_episode"]


class EpisodeObserver(Protocol):
    """What a recorder sees of the loop (``jarvis_mj.viz.Recorder`` implements it)."""

    def on_start(self, episode: Episode) -> None: ...

    def on_cycle(
        self,
        episode: Episode,
        frame: DepthFrame | None,
        result: PerceptionResult | None,
        command: Command,
    ) -> None: ...

    def on_event(self, episode: Episode, text: str) -> None: ...

    def on_end(self, episode: Episode, result: EpisodeResult) -> None: ...


def _config(cls: type, overrides: dict[str, Any], where: str, **fixed: Any) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ConfigError(
            f"unknown field {where}.{unknown[0]}; accepted fields: {', '.join(sorted(names))}"
        )
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
    kwargs.update(fixed)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def perception_config(spec: EpisodeSpec) -> PerceptionConfig:
    """The perception config of an episode: the scenario's overrides, the robot as reference."""
    return _config(
        PerceptionConfig,
        spec.perception,
        "perception",
        robot_reference=tuple(spec.scene.robot.base_pos),
    )


def controller_config(spec: EpisodeSpec) -> ControllerConfig:
    """The controller config: the scenario's overrides; it runs at the camera rate."""
    # The gripper hides the board's far edge from the camera once it is inside the AoI, so the
    # grasp target latches at the pre-grasp standoff (measured: latching later, on a partly
    # occluded board, moved the grasp point toward the person's hand and stalled the grasp).
    defaults = {"control_rate_hz": spec.camera_rate_hz, "latch_distance_m": 0.13}
    overrides = {**defaults, **spec.controller}
    return _config(ControllerConfig, overrides, "controller")


@dataclass
class Episode:
    """Everything one episode owns; built by :func:`build_episode`, run by :meth:`run`."""

    spec: EpisodeSpec
    seed: int
    model: mujoco.MjModel
    data: mujoco.MjData
    camera: DepthCamera
    tracker: SkeletonTracker
    perceiver: Perceiver
    controller: HandoffController
    human: HumanScript
    scorer: Scorer
    rngs: dict[str, np.random.Generator]
    names: SceneNames = dataclasses.field(default_factory=SceneNames)

    def __post_init__(self) -> None:
        m, n = self.model, self.names
        self.arm_qadr = np.array([m.joint(j).qposadr[0] for j in n.arm_joints])
        self.arm_act = np.array([m.actuator(a).id for a in n.arm_actuators])
        self.grip_act = m.actuator(n.gripper_actuator).id
        self.driver_qadr = m.joint("robot/gripper/right_driver_joint").qposadr[0]
        self.human_act = np.array([m.actuator(a).id for a in n.human_actuators])
        self.weld_id = m.equality(n.board_weld).id
        self.steps_per_cycle = max(1, round(1.0 / (self.spec.camera_rate_hz * m.opt.timestep)))
        self.perception_ms: list[float] = []
        self.ik_ms: list[float] = []
        self.last_result: PerceptionResult | None = None
        self.last_command: Command | None = None
        self.last_frame: DepthFrame | None = None
        self.last_skeleton: Skeleton | None = None
        self._late: list[tuple[int, PerceptionResult]] = []
        self._cycle = 0
        self._yank_done = False
        self._withdraw_done = False

    # -- the robot's own senses ------------------------------------------------------------
    def measured_q(self) -> np.ndarray:
        """(7,) arm joint angles + gripper driver angle [rad]: the robot's joint encoders."""
        q = np.empty(7)
        q[:6] = self.data.qpos[self.arm_qadr]
        q[6] = self.data.qpos[self.driver_qadr]
        return q

    # -- one camera-rate cycle --------------------------------------------------------------
    def _sense_and_plan(self, observer: EpisodeObserver | None) -> None:
        faults = self.spec.faults
        r = self.rngs["faults"]
        dt = 1.0 / self.spec.camera_rate_hz
        if faults.camera_bump_deg and self._cycle == 0:
            self.scorer.fault("camera_bump")  # one bump, in effect for the whole episode
        if 0.0 <= faults.yank_at_s <= self.data.time and not self._yank_done:
            # The person jerks the board (it follows the hand through the weld); only while
            # they still hold it.
            self._yank_done = True
            if not self.human.released:
                self.human.yank(float(self.data.time), np.array(faults.yank_m))
                self.scorer.fault("yank")
                if observer is not None:
                    observer.on_event(self, f"fault: yank {np.round(faults.yank_m, 3).tolist()} m")
        skeleton = self.tracker.read(self.data, self.rngs["skeleton"])
        self.last_skeleton = skeleton
        frame: DepthFrame | None = self.camera.capture(self.data, self.rngs["depth"])
        if faults.camera_bump_deg and frame is not None:
            frame = dataclasses.replace(
                frame, world_from_camera=self.scorer.bumped_extrinsics(frame.world_from_camera)
            )
        if faults.depth_drop_rate_hz and r.random() < 1 - math.exp(-faults.depth_drop_rate_hz * dt):
            frame = None
            self.scorer.fault("depth_drop")
        elif (
            faults.stale_frame_rate_hz
            and self.last_frame is not None
            and r.random() < 1 - math.exp(-faults.stale_frame_rate_hz * dt)
        ):
            frame = self.last_frame
            self.scorer.fault("stale_frame")
        result: PerceptionResult | None = None
        if frame is not None:
            if frame is not self.last_frame:
                t0 = time.perf_counter()
                result = self.perceiver.update(frame, skeleton)
                self.perception_ms.append((time.perf_counter() - t0) * 1e3)
            self.last_frame = frame
        if (
            result is not None
            and faults.slow_perception_rate_hz
            and r.random() < 1 - math.exp(-faults.slow_perception_rate_hz * dt)
        ):
            # Deadline missed: this result reaches the controller some frames late.
            self._late.append((self._cycle + faults.slow_perception_frames, result))
            result = None
            self.scorer.fault("slow_perception")
        due = [res for (c, res) in self._late if c <= self._cycle]
        self._late = [(c, res) for (c, res) in self._late if c > self._cycle]
        if result is None and due:
            result = due[-1]
        if result is not None and self.last_result is not None:
            if result.status != self.last_result.status and observer is not None:
                observer.on_event(self, f"perception: {result.status.name}")
        if result is not None:
            self.last_result = result
        command = self.controller.step(self.measured_q(), result, float(self.data.time))
        self.ik_ms.append(command.ik_ms)
        if faults.withdraw_on_close and not self._withdraw_done and command.phase is Phase.CLOSE:
            # The person pulls the board back right as the gripper starts to close.
            self._withdraw_done = True
            if self.human.force_withdraw():
                self.scorer.fault("withdraw_on_close")
                if observer is not None:
                    observer.on_event(self, "fault: withdraw on close")
        if (
            observer is not None
            and self.last_command is not None
            and command.phase != self.last_command.phase
        ):
            why = f" ({command.reason})" if command.reason else ""
            observer.on_event(self, f"phase: {command.phase.name}{why}")
        self.last_command = command
        self.data.ctrl[self.arm_act] = command.arm_q_target
        self.data.ctrl[self.grip_act] = command.gripper
        self.scorer.on_cycle(command, result)
        if observer is not None:
            observer.on_cycle(self, frame, result, command)
        self._cycle += 1

    def run(self, observer: EpisodeObserver | None = None) -> EpisodeResult:
        """Run to an outcome or the time limit; the result is scored from ground truth."""
        wall0 = time.perf_counter()
        m, d = self.model, self.data
        self.scorer.spec = self.spec  # the spec may have been replaced after building
        if observer is not None:
            observer.on_start(self)
        step = 0
        while d.time < self.spec.time_limit_s and not self.scorer.done:
            if step % self.steps_per_cycle == 0:
                self._sense_and_plan(observer)
            d.ctrl[self.human_act] = self.human.targets(d.time, self.scorer.gripper_to_board_m())
            mujoco.mj_step(m, d)
            step += 1
            event = self.scorer.on_step(self.human)
            if event and observer is not None:
                observer.on_event(self, event)
        result = self.scorer.finish(
            perception_ms=self.perception_ms,
            ik_ms=self.ik_ms,
            wall_s=time.perf_counter() - wall0,
        )
        if observer is not None:
            observer.on_end(self, result)
        self.camera.close()
        return result


def build_episode(scenario: Scenario | str, seed: int) -> Episode:
    """Sample the scenario with ``seed`` and build the world, sensors, perception and control.

    All randomness flows from one generator, ``np.random.default_rng(seed)``, split into
    independent streams (scenario draw, depth noise, tracker noise, RANSAC, faults).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer; got {seed!r}")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    root = np.random.default_rng(int(seed))
    r_scenario, r_depth, r_skeleton, r_perception, r_faults = root.spawn(5)
    spec = scenario.sample(r_scenario)
    model = build_physics(spec.scene).compile()
    data = mujoco.MjData(model)
    names = SceneNames()
    controller = HandoffController(build_planning_model(spec.scene), controller_config(spec))
    human = HumanScript(model, spec.human, names)
    arm_qadr = [model.joint(j).qposadr[0] for j in names.arm_joints]
    data.qpos[arm_qadr] = controller.ready_q
    data.ctrl[[model.actuator(a).id for a in names.arm_actuators]] = controller.ready_q
    data.qpos[[model.joint(j).qposadr[0] for j in names.human_joints]] = human.initial_q
    data.ctrl[[model.actuator(a).id for a in names.human_actuators]] = human.initial_q
    place_board_in_hand(model, data, names)
    mujoco.mj_forward(model, data)
    controller.reset(np.asarray(controller.ready_q, dtype=float))
    camera = DepthCamera(model, noise=spec.depth_noise if spec.depth_noise.enabled else None)
    tracker = SkeletonTracker(model, spec.skeleton_noise, rate_hz=spec.camera_rate_hz)
    perceiver = Perceiver(perception_config(spec), rng=r_perception)
    scorer = Scorer(model, data, spec, seed=int(seed), controller=controller, tracker=tracker)
    return Episode(
        spec=spec,
        seed=int(seed),
        model=model,
        data=data,
        camera=camera,
        tracker=tracker,
        perceiver=perceiver,
        controller=controller,
        human=human,
        scorer=scorer,
        rngs={"depth": r_depth, "skeleton": r_skeleton, "faults": r_faults},
    )


def run_episode(
    scenario: Scenario | str, seed: int, observer: EpisodeObserver | None = None
) -> EpisodeResult:
    """Build and run one seeded episode: same scenario + seed => same outcome and metrics."""
    return build_episode(scenario, seed).run(observer)
