"""The closed loop: sim -> sensors -> perception -> planner -> sim actuators, and its scoring.

Physics runs at the model's timestep (500 Hz); the depth camera, skeleton tracker, perception
and the controller run at the camera rate (30 Hz); actuator targets hold in between. Perception
and the controller see only the depth frame, the camera calibration, the tracker's points and the
robot's own joint state; scoring (``jarvis_mj.episode.scoring``) reads the ground truth.

An observer (``jarvis_mj.viz.Recorder``) may watch the loop; it never changes it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from jarvis_mj.config.scenario import (
    EpisodeSpec,
    Scenario,
    controller_config,
    load_scenario,
    perception_config,
)
from jarvis_mj.config.variants import DEFAULT_VARIANT, Variant, apply_variant
from jarvis_mj.episode.faults import FaultInjector
from jarvis_mj.episode.scoring import EpisodeResult, Scorer
from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.camera_check import CameraCheck, CameraCheckConfig, CameraMonitor
from jarvis_mj.robot.self_filter import RobotBody, SelfFilter
from jarvis_mj.sim.human import HumanScript, place_board_in_hand
from jarvis_mj.sim.scene import SceneNames, build_physics, build_planning_model
from jarvis_mj.sim.sensors import DEFAULT_SENSING, DepthCamera, SkeletonTracker, world_from_optical
from jarvis_mj.sim.world import World
from perception import (
    Box,
    DepthFrame,
    Perceiver,
    PerceptionResult,
    Skeleton,
    aoi_pixel_window,
)
from planner import Command, HandoffController

__all__ = [
    "DEFAULT_SENSING",
    "Episode",
    "EpisodeObserver",
    "build_episode",
    "controller_config",
    "perception_config",
    "run_episode",
]


# The window sensor measures this many pixels beyond the AoI's window on each side: the depth
# noise's edge test needs the neighbours of the window's outer pixels.
WINDOW_MARGIN_PX = 4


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


@dataclass
class Episode:
    """Everything one episode owns; built by :func:`build_episode`, run by :meth:`run`.

    Each camera cycle reads sense → perceive → plan → act (:meth:`cycle`); the physics steps
    in between (:meth:`World.step <jarvis_mj.sim.world.World.step>`) and the scorer judges every
    step. Faults enter only through :attr:`faults`, at its named points.
    """

    spec: EpisodeSpec
    seed: int
    world: World
    camera: DepthCamera
    tracker: SkeletonTracker
    perceiver: Perceiver
    controller: HandoffController
    faults: FaultInjector
    scorer: Scorer
    rngs: dict[str, np.random.Generator]
    names: SceneNames = dataclasses.field(default_factory=SceneNames)
    self_filter: SelfFilter | None = None
    camera_monitor: CameraMonitor | None = None

    def __post_init__(self) -> None:
        m, n = self.model, self.names
        self.arm_qadr = np.array([m.joint(j).qposadr[0] for j in n.arm_joints])
        self.arm_act = np.array([m.actuator(a).id for a in n.arm_actuators])
        self.grip_act = m.actuator(n.gripper_actuator).id
        self.driver_qadr = m.joint(n.driver_joint).qposadr[0]
        self.camera_id = m.camera(n.camera).id
        self.steps_per_cycle = max(1, round(1.0 / (self.spec.camera_rate_hz * m.opt.timestep)))
        self.perception_ms: list[float] = []
        self.ik_ms: list[float] = []
        self.last_result: PerceptionResult | None = None
        self.last_command: Command | None = None
        self.last_frame: DepthFrame | None = None
        self.last_skeleton: Skeleton | None = None
        self.last_window: tuple[int, int, int, int] | None = None  # what window sensing measured
        self._pending_events: list[str | None] = []
        self._expected_aoi: tuple[Skeleton | None, Box | None] = (None, None)
        self.self_filter_ms: list[float] = []  # the self mask's cost, each perceived frame
        self.last_self_mask: np.ndarray | None = None

    @property
    def model(self) -> mujoco.MjModel:
        return self.world.model

    @property
    def data(self) -> mujoco.MjData:
        return self.world.data

    @property
    def human(self) -> HumanScript:
        return self.world.human

    # -- the robot's own senses ------------------------------------------------------------
    def measured_q(self) -> np.ndarray:
        """(7,) arm joint angles + gripper driver angle [rad]: the robot's joint encoders."""
        q = np.empty(7)
        q[:6] = self.data.qpos[self.arm_qadr]
        q[6] = self.data.qpos[self.driver_qadr]
        return q

    # -- one camera-rate cycle --------------------------------------------------------------
    def cycle(self, observer: EpisodeObserver | None = None) -> None:
        """One camera-rate cycle: sense → perceive → plan → act."""
        self._event(observer, self.faults.before_sense(float(self.data.time), self.human))
        self.world.observe()
        frame, skeleton = self.sense()
        for text in self._pending_events:
            self._event(observer, text)
        self._pending_events.clear()
        result = self.perceive(frame, skeleton)
        command = self.plan(result, observer)
        self.act(command)
        self.scorer.on_cycle(command)
        if observer is not None:
            observer.on_cycle(self, frame, result, command)

    @property
    def sensing(self) -> str:
        """How the depth camera measures (``jarvis_mj.sim.sensors.SENSING_MODES``)."""
        return self.camera.sensing

    def sense(self) -> tuple[DepthFrame | None, Skeleton]:
        """The skeleton tracker's points and the depth frame the camera delivers."""
        skeleton = self.tracker.read(self.data, self.rngs["skeleton"])
        self.last_skeleton = skeleton
        window = self.sensing_window(skeleton) if self.sensing == "window" else None
        self.last_window = window
        captured = self.camera.capture(self.data, self.rngs["depth"], window)
        frame = self.faults.on_frame(captured, self.last_frame)
        if frame is not None and frame is not self.last_frame:
            self._check_camera(frame)
            if self.camera_monitor is not None:
                frame = dataclasses.replace(
                    frame, world_from_camera=self.camera_monitor.corrected(frame.world_from_camera)
                )
        return frame, skeleton

    def believed_calibration(self) -> np.ndarray:
        """(4, 4) the camera pose the robot uses: its calibration (off by a bump, as a fault)
        corrected by the camera check."""
        believed = self.faults.calibration(world_from_optical(self.data, self.camera_id))
        return believed if self.camera_monitor is None else self.camera_monitor.corrected(believed)

    def _check_camera(self, frame: DepthFrame) -> None:
        """The camera check, when due: the robot's own pixels against its model (a full frame
        has them; a window sensor casts those rays too)."""
        mon = self.camera_monitor
        if mon is None or not mon.due(float(self.data.time)):
            return
        depth = frame.depth_m
        if self.sensing == "full":

            def read(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
                return depth[rows, cols]
        else:

            def read(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
                return self.camera.measure_pixels(self.data, rows, cols, self.rngs["check"])

        # The AoI (the person's hand, the board, the fingers at it) is left out.
        seen, exclude = self._expected_aoi
        if seen is not self.last_skeleton and self.last_skeleton is not None:
            exclude = self.perceiver.expected_aoi(self.last_skeleton)
        text = mon.update(
            float(self.data.time), self.measured_q(), frame.world_from_camera, read, exclude
        )
        self._pending_events.append(text)

    def sensing_window(self, skeleton: Skeleton) -> tuple[int, int, int, int] | None:
        """The pixel window a window sensor measures: the one perception will crop for this
        skeleton (its AoI, projected with the calibration the robot believes), grown by
        ``WINDOW_MARGIN_PX``; None when perception will crop nothing."""
        box = self.perceiver.expected_aoi(skeleton)
        self._expected_aoi = (skeleton, box)
        if box is None:
            return None
        return aoi_pixel_window(
            box, self.camera.intrinsics, self.believed_calibration(), WINDOW_MARGIN_PX
        )

    def self_mask(self, frame: DepthFrame, skeleton: Skeleton) -> np.ndarray | None:
        """The robot's own pixels in the window perception will crop (its model at the
        measured joints, seen with the believed calibration); None when none are there."""
        if self.self_filter is None:
            return None
        seen, box = self._expected_aoi
        if seen is not skeleton:  # not asked by the window sensor this cycle
            box = self.perceiver.expected_aoi(skeleton)
        if box is None:
            return None
        window = aoi_pixel_window(box, frame.intrinsics, frame.world_from_camera)
        return self.self_filter.mask(frame, self.measured_q(), window, box)

    def perceive(self, frame: DepthFrame | None, skeleton: Skeleton) -> PerceptionResult | None:
        """Perception of a new frame (a repeated one is not processed again), as it reaches
        the controller."""
        result: PerceptionResult | None = None
        if frame is not None:
            if frame is not self.last_frame:
                t0 = time.perf_counter()
                mask = self.self_mask(frame, skeleton)
                t1 = time.perf_counter()
                result = self.perceiver.update(frame, skeleton, self_mask=mask)
                self.perception_ms.append((time.perf_counter() - t1) * 1e3)
                self.self_filter_ms.append((t1 - t0) * 1e3)
                self.last_self_mask = mask
            self.last_frame = frame
        result = self.faults.on_result(result)
        mon = self.camera_monitor
        if mon is not None and not mon.trusted:
            # Hold still rather than act on a camera the robot's own arm contradicts (or
            # has not confirmed yet, though it could see the arm).
            return None
        return result

    def plan(
        self, result: PerceptionResult | None, observer: EpisodeObserver | None = None
    ) -> Command:
        """The controller's command for this cycle (from the robot's own joint state)."""
        if result is not None:
            last = self.last_result
            if last is not None and result.status != last.status:
                self._event(observer, f"perception: {result.status.name}")
            self.last_result = result
        command = self.controller.step(self.measured_q(), result, float(self.data.time))
        self.ik_ms.append(command.ik_ms)
        self._event(observer, self.faults.on_command(command, self.human))
        last_cmd = self.last_command
        if last_cmd is not None and command.phase != last_cmd.phase:
            why = f" ({command.reason})" if command.reason else ""
            self._event(observer, f"phase: {command.phase.name}{why}")
        if command.wait and (last_cmd is None or command.wait != last_cmd.wait):
            self._event(observer, f"waiting: {command.wait}")  # why WAIT does not set out
        self.last_command = command
        return command

    def act(self, command: Command) -> None:
        """The command to the arm's position servos and the gripper."""
        self.data.ctrl[self.arm_act] = command.arm_q_target
        self.data.ctrl[self.grip_act] = command.gripper

    def _event(self, observer: EpisodeObserver | None, text: str | None) -> None:
        if observer is not None and text:
            observer.on_event(self, text)

    def run(self, observer: EpisodeObserver | None = None) -> EpisodeResult:
        """Run to an outcome or the time limit; the result is scored from ground truth."""
        wall0 = time.perf_counter()
        self.scorer.spec = self.spec  # the spec may have been replaced after building
        if observer is not None:
            observer.on_start(self)
        step = 0
        while self.data.time < self.spec.time_limit_s and not self.scorer.done:
            if step % self.steps_per_cycle == 0:
                self.cycle(observer)
            self._event(observer, self.world.step())
            step += 1
            self._event(observer, self.scorer.on_step())
        result = self.scorer.finish(
            perception_ms=self.perception_ms,
            ik_ms=self.ik_ms,
            wall_s=time.perf_counter() - wall0,
            faults_injected={**self.faults.counts, **self.tracker.faults_injected},
            sensing=self.sensing,
            camera_estimate=None if self.camera_monitor is None else self.believed_calibration(),
        )
        if observer is not None:
            observer.on_end(self, result)
        self.camera.close()
        return result


def build_episode(
    scenario: Scenario | str,
    seed: int,
    sensing: str = DEFAULT_SENSING,
    variant: Variant | str = DEFAULT_VARIANT,
) -> Episode:
    """Sample the scenario with ``seed`` and build the world, sensors, perception and control.

    ``sensing`` is how the depth camera measures (``window`` or ``full``, see
    :class:`jarvis_mj.sim.sensors.DepthCamera`); ``variant`` is the named configuration of the
    robot (:mod:`jarvis_mj.config.variants`: its ``[perception]`` and ``[controller]`` overlays). Both
    are part of the episode and of its record; neither changes the world.

    All randomness flows from one generator, ``np.random.default_rng(seed)``, split into
    independent streams (scenario draw, depth noise, tracker noise, RANSAC, faults).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer; got {seed!r}")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    root = np.random.default_rng(int(seed))
    r_scenario, r_depth, r_skeleton, r_perception, r_faults = root.spawn(5)
    # The camera check's own rays (window sensing): a sixth stream, the others unchanged.
    (r_check,) = root.spawn(1)
    spec = apply_variant(scenario.sample(r_scenario), variant)
    model = build_physics(spec.scene).compile()
    data = mujoco.MjData(model)
    names = SceneNames()
    controller = HandoffController(build_planning_model(spec.scene), controller_config(spec))
    # The robot's knowledge of itself: its own model (a second copy of the planning model).
    body = RobotBody(build_planning_model(spec.scene), copy=False)
    human = HumanScript(model, spec.human, names)
    arm_qadr = [model.joint(j).qposadr[0] for j in names.arm_joints]
    data.qpos[arm_qadr] = controller.ready_q
    data.ctrl[[model.actuator(a).id for a in names.arm_actuators]] = controller.ready_q
    data.qpos[[model.joint(j).qposadr[0] for j in names.human_joints]] = human.initial_q
    data.ctrl[[model.actuator(a).id for a in names.human_actuators]] = human.initial_q
    place_board_in_hand(model, data, names)
    mujoco.mj_forward(model, data)
    controller.reset(np.asarray(controller.ready_q, dtype=float))
    camera = DepthCamera(
        model, noise=spec.depth_noise if spec.depth_noise.enabled else None, sensing=sensing
    )
    tracker = SkeletonTracker(model, spec.skeleton_noise, rate_hz=spec.camera_rate_hz)
    p_config = perception_config(spec)
    perceiver = Perceiver(p_config, rng=r_perception)
    world = World(model, data, human, names)
    faults = FaultInjector(spec.faults, r_faults, dt_s=1.0 / spec.camera_rate_hz)
    scorer = Scorer(
        world,
        spec,
        seed=int(seed),
        perception=p_config,
        insertion_depth_m=controller.config.insertion_depth_m,
    )
    return Episode(
        spec=spec,
        seed=int(seed),
        world=world,
        camera=camera,
        tracker=tracker,
        perceiver=perceiver,
        controller=controller,
        faults=faults,
        scorer=scorer,
        rngs={"depth": r_depth, "skeleton": r_skeleton, "check": r_check},
        names=names,
        self_filter=SelfFilter(body),
        camera_monitor=CameraMonitor(
            CameraCheck(body, camera.intrinsics, _camera_check_config(spec, camera))
        ),
    )


def _camera_check_config(spec: EpisodeSpec, camera: DepthCamera) -> CameraCheckConfig:
    """The camera check for this episode's camera: its pixel tunables as angles at the camera's
    focal length, its distances grown with the noise the robot knows its camera has at the
    robot's base (``spec.perception.sensor``)."""
    k = camera.intrinsics
    reach = float(np.linalg.norm(np.subtract(spec.scene.camera.pos, spec.scene.robot.base_pos)))
    sigma = spec.perception.sensor.sigma_m(reach) if spec.perception.sensor.calibrated else 0.0
    return CameraCheckConfig().for_camera(math.sqrt(k.fx * k.fy), sigma)


def run_episode(
    scenario: Scenario | str,
    seed: int,
    observer: EpisodeObserver | None = None,
    sensing: str = DEFAULT_SENSING,
    variant: Variant | str = DEFAULT_VARIANT,
) -> EpisodeResult:
    """Build and run one seeded episode: same scenario + seed + sensing + variant => same
    outcome and metrics."""
    return build_episode(scenario, seed, sensing, variant).run(observer)
