"""``jarvis-mj perceive BAG``: the Perceiver on every depth frame of a ROS 2 bag.

Each frame of :func:`jarvis_mj.ros.bag.read_frames` goes through one :class:`perception.Perceiver`
(its skeleton and plane filters carry across frames, as online), with the robot's self mask when
the bag has the robot's joint states and base (the UR5e + 2F-85 model of this project placed at
the base's TF pose, :class:`jarvis_mj.robot.self_filter.SelfFilter`, as an episode computes it).
Every result is a JSON line (:func:`result_record`) written as it is made, and optionally a
Rerun recording with the episode's entity layout (``world/camera``, ``world/camera/depth``,
``world/perception/...``, ``world/skeleton/...``).
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from jarvis_mj.errors import ConfigError
from jarvis_mj.ros import names as rn
from jarvis_mj.ros.bag import BagFrame, BagOptions, read_frames
from jarvis_mj.ros.messages import BagError
from perception import (
    CameraIntrinsics,
    Perceiver,
    PerceptionConfig,
    PerceptionResult,
    aoi_pixel_window,
)

__all__ = [
    "SELF_FILTER_MODES",
    "BagPerception",
    "PerceiveSummary",
    "load_perception_config",
    "perceive_bag",
    "result_record",
]

SELF_FILTER_MODES = ("auto", "on", "off")


def _vec(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=np.float64).ravel()]


def result_record(
    frame: BagFrame, result: PerceptionResult, self_mask_px: int | None
) -> dict[str, Any]:
    """One frame's perception as a JSON-ready dict: status, the forearm capsule, the hand sphere,
    the AoI, the plane, the grasp frame (position [m]; rotation rows, columns x, y, z), point
    counts and timings [ms]."""
    cap, sph, aoi, plane, grasp = (
        result.forearm,
        result.hand_sphere,
        result.aoi,
        result.plane,
        result.grasp,
    )
    return {
        "index": frame.index,
        "stamp_s": frame.stamp_ns * 1e-9,
        "status": result.status.value,
        "side": frame.side,
        "skeleton_tracked": frame.skeleton.tracked,
        "skeleton_rejected": result.skeleton_rejected,
        "forearm": None
        if cap is None
        else {"p0": _vec(cap.p0), "p1": _vec(cap.p1), "radius_m": cap.radius_m},
        "hand_sphere": None
        if sph is None
        else {"center": _vec(sph.center), "radius_m": sph.radius_m},
        "aoi": None
        if aoi is None
        else {"center": _vec(aoi.center), "half_size": _vec(aoi.half_size)},
        "plane": None
        if plane is None
        else {"normal": _vec(plane.normal), "offset": float(plane.offset)},
        "grasp": None
        if grasp is None
        else {"position": _vec(grasp.position), "rotation": [_vec(r) for r in grasp.rotation]},
        "aoi_points": len(result.aoi_points),
        "target_points": len(result.target_points),
        "self_mask_px": self_mask_px,
        "timings_ms": {
            **{k: float(v) for k, v in result.timings_ms.items()},
            "read": frame.read_ms,
        },
    }


def load_perception_config(
    path: Path | None, robot_reference: tuple[float, float, float] | None
) -> PerceptionConfig:
    """The perception config of ``--config`` (a TOML file whose ``[perception]`` table is a
    scenario's, sections nested: ``[perception.ransac]``), on the defaults; ``robot_reference``
    (the robot base's position in the world frame) unless the file sets it."""
    import tomllib

    from jarvis_mj.config.tables import config_from_overrides

    table: dict[str, Any] = {}
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text())
        except OSError as exc:
            raise ConfigError(f"--config {path}: cannot read it ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"--config {path}: not valid TOML ({exc})") from None
        unknown = sorted(set(data) - {"perception"})
        if unknown:
            raise ConfigError(
                f"--config {path}: unknown tables {unknown}; accepted: [perception] (and its sections)"
            )
        table = dict(data.get("perception", {}))
    fixed: dict[str, Any] = {}
    if "robot_reference" not in table:
        if robot_reference is None:
            raise ConfigError(
                "perception needs the robot's position (robot_reference): the bag has no TF for "
                "--base-frame; give the right --base-frame or set [perception] robot_reference "
                "in --config"
            )
        fixed["robot_reference"] = tuple(float(x) for x in robot_reference)
    where = f"--config {path}: perception" if path is not None else "perception"
    return config_from_overrides(PerceptionConfig, table, where, **fixed)  # type: ignore[no-any-return]


class _SelfMask:
    """The robot's own pixels, from its joint states and base pose (as an episode's)."""

    def __init__(self, base: np.ndarray) -> None:
        from jarvis_mj.robot.self_filter import RobotBody, SelfFilter
        from jarvis_mj.sim.scene import RobotConfig, SceneConfig, build_planning_model

        rot = base[:3, :3]
        if rot[2, 2] < 0.999:
            raise BagError(
                "the self-filter places this project's UR5e upright on the base frame; the bag's "
                f"base is tilted {math.degrees(math.acos(min(1.0, rot[2, 2]))):.1f} deg (use --self-filter off)"
            )
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        x, y, z = (float(v) for v in base[:3, 3])
        cfg = SceneConfig(robot=RobotConfig(base_pos=(x, y, z), base_yaw_rad=yaw))
        self.filter = SelfFilter(RobotBody(build_planning_model(cfg), copy=False))

    def mask(self, bf: BagFrame, perceiver: Perceiver) -> np.ndarray | None:
        assert bf.joints is not None
        q = np.array([bf.joints[n] for n in rn.JOINT_NAMES])
        box = perceiver.expected_aoi(bf.skeleton)
        if box is None:
            return None
        frame = bf.frame
        window = aoi_pixel_window(box, frame.intrinsics, frame.world_from_camera)
        return self.filter.mask(frame, q, window, box)


def _has_joints(bf: BagFrame) -> bool:
    return bf.joints is not None and all(n in bf.joints for n in rn.JOINT_NAMES)


@dataclass
class PerceiveSummary:
    """What one pass over a bag found."""

    frames: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    self_filter: bool = False
    wall_s: float = 0.0  # reading and perception, the setup left out
    setup_s: float = 0.0  # the Perceiver and the robot's model for the self-filter, once
    read_ms: list[float] = field(default_factory=list)
    perceive_ms: list[float] = field(default_factory=list)

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else float("nan")

    def line(self) -> str:
        st = ", ".join(f"{k} {v}" for k, v in self.statuses.most_common())

        def med(xs: list[float]) -> float:
            return float(np.median(xs)) if xs else float("nan")

        return (
            f"{self.frames} frames ({st}); self-filter {'on' if self.self_filter else 'off'}; "
            f"{self.frames_per_s:.0f} frames/s reading and perception (read "
            f"{med(self.read_ms):.2f} ms, self-filter and perception {med(self.perceive_ms):.2f} ms "
            f"a frame, median; setup {self.setup_s:.1f} s)"
        )


class BagPerception:
    """A pass of the Perceiver over a bag's frames (:meth:`run`), one result per frame.

    Args:
        path: the bag.
        options: how to read it.
        config: the perception config (None: the defaults, the robot reference from the bag's
            base frame, :func:`load_perception_config`); ``config_path`` a TOML file for it.
        self_filter: ``auto`` (on when the bag has the robot's joint states and base), ``on``
            (an error when it cannot be), ``off``.
        rng: RANSAC's generator (default: ``config.seed``'s).
    """

    def __init__(
        self,
        path: Path | str,
        options: BagOptions | None = None,
        config: PerceptionConfig | None = None,
        config_path: Path | None = None,
        self_filter: str = "auto",
        rng: np.random.Generator | None = None,
        on_warning: Callable[[str], None] | None = None,
    ) -> None:
        if self_filter not in SELF_FILTER_MODES:
            raise ConfigError(
                f"--self-filter must be one of {list(SELF_FILTER_MODES)}; got {self_filter!r}"
            )
        self.path, self.options = Path(path), options or BagOptions()
        self.config, self.config_path = config, config_path
        self.self_filter_mode, self.rng = self_filter, rng
        self.on_warning = on_warning
        self.perceiver: Perceiver | None = None
        self._mask: _SelfMask | None = None
        self.summary = PerceiveSummary()

    def _start(self, bf: BagFrame) -> Perceiver:
        config = self.config
        if config is None:
            ref = None if bf.base is None else tuple(float(x) for x in bf.base[:3, 3])
            config = load_perception_config(self.config_path, ref)  # type: ignore[arg-type]
        mode = self.self_filter_mode
        if mode != "off":
            if bf.base is not None and _has_joints(bf):
                self._mask = _SelfMask(bf.base)
            elif mode == "on":
                missing = (
                    "the base frame's TF"
                    if bf.base is None
                    else f"{rn.JOINT_STATES_TOPIC} with {list(rn.JOINT_NAMES)}"
                )
                raise BagError(f"--self-filter on needs {missing}")
        self.summary.self_filter = self._mask is not None
        return Perceiver(config, rng=self.rng)

    def run(self) -> Iterator[tuple[BagFrame, PerceptionResult, np.ndarray | None]]:
        """(frame, result, self mask) for every frame, as each is made. ``summary.wall_s`` counts
        reading the bag (every message) and perception, not what the caller does in between."""
        s = self.summary
        frames = read_frames(self.path, self.options, self.on_warning)
        while True:
            t0 = time.perf_counter()
            bf = next(frames, None)
            if bf is None:
                s.wall_s += time.perf_counter() - t0
                return
            if self.perceiver is None:
                t_setup = time.perf_counter()
                self.perceiver = self._start(bf)
                s.setup_s = time.perf_counter() - t_setup
                t0 += s.setup_s  # the per-frame times leave the one-time setup out
            t1 = time.perf_counter()
            mask = None
            if self._mask is not None and _has_joints(bf):
                mask = self._mask.mask(bf, self.perceiver)
            result = self.perceiver.update(bf.frame, bf.skeleton, self_mask=mask)
            t2 = time.perf_counter()
            s.perceive_ms.append((t2 - t1) * 1e3)
            s.read_ms.append((t1 - t0) * 1e3)
            s.frames += 1
            s.statuses[result.status.value] += 1
            s.wall_s += t2 - t0
            yield bf, result, mask


def perceive_bag(
    path: Path | str,
    options: BagOptions | None = None,
    config: PerceptionConfig | None = None,
    *,
    config_path: Path | None = None,
    self_filter: str = "auto",
    json_out: IO[str] | None = None,
    rrd: Path | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> PerceiveSummary:
    """Perceive every frame of a bag: JSON lines to ``json_out`` (flushed a line at a time), an
    ``.rrd`` to ``rrd``; the summary. A :class:`BagError` from the bag comes after the lines of
    every frame read before it."""
    run = BagPerception(path, options, config, config_path, self_filter, on_warning=on_warning)
    recorder = None if rrd is None else _BagRecorder(rrd, Path(path).name)
    try:
        for bf, result, mask in run.run():
            record = result_record(bf, result, None if mask is None else int(mask.sum()))
            if json_out is not None:
                json_out.write(json.dumps(record) + "\n")
                json_out.flush()
            if on_result is not None:
                on_result(record)
            if recorder is not None:
                recorder.log(bf, result)
    finally:
        if recorder is not None:
            recorder.close()
    return run.summary


class _BagRecorder:
    """A Rerun recording of a bag's perception, laid out as an episode's."""

    def __init__(self, path: Path, name: str) -> None:
        import rerun as rr

        from jarvis_mj.viz import WORLD, Recorder

        self.rec = Recorder(rrd_path=path, depth_every=1)
        self.rec.recording.send_recording_name(f"perceive {name}")
        self.rec.recording.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._pinhole: CameraIntrinsics | None = None

    def log(self, bf: BagFrame, result: PerceptionResult) -> None:
        from jarvis_mj.viz import TIMELINE

        rec = self.rec
        rec.recording.set_time(TIMELINE, duration=bf.stamp_ns * 1e-9)
        if self._pinhole != bf.frame.intrinsics:
            rec.log_pinhole(bf.frame.intrinsics)
            self._pinhole = bf.frame.intrinsics
        rec.log_depth(bf.frame)
        rec.log_skeleton("raw", bf.skeleton)
        rec.log_perception(result)
        rec.advance()

    def close(self) -> None:
        self.rec.close()
