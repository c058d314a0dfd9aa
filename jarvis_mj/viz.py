"""Rerun recording of an episode: the only module of the project that imports rerun.

:class:`Recorder` implements :class:`jarvis_mj.episode.loop.EpisodeObserver`. It logs, on the
``sim_time`` timeline (seconds of simulated time):

* ``world/visual_geometries/<body>/<geom>`` — the cell's MJCF geometry (static, once, through
  ``rerun_loader_mjcf``), attached to the body frames ``world/bodies/<body>`` whose poses are
  logged for every camera cycle (sent in batches);
* ``world/camera`` — the depth camera: a static pinhole (OpenCV optical frame, RDF) and the
  extrinsics perception was given; ``world/camera/depth`` the depth image (uint16 mm);
* ``world/perception/*`` — what perception made of the frame (AoI box and points, board points,
  forearm capsule, hand sphere, grasp axes); ``world/skeleton/{raw,filtered}`` the tracker's
  points;
* ``world/truth/{forearm,hand}`` — the true forearm and hand geoms, to compare with the above;
* ``world/robot/tcp_path`` and ``world/planner/tcp_target`` — where the gripper went and where
  the controller aimed it;
* ``metrics/*`` — scalars (true and perceived clearance, perception and IK time, gripper);
* ``events`` — phase changes, why the robot waits (``Command.wait``), perception status
  changes, contacts and the outcome.

The episode calls the observer only when one is given, so a run without a recorder costs
nothing here. Every recorder writes to its own :class:`rerun.RecordingStream`, so several
episodes can be recorded in one process.
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun_loader_mjcf import MJCFLogger

from jarvis_mj.episode.scoring import CLEARANCE_RANGE_M

if TYPE_CHECKING:
    from jarvis_mj.episode.loop import Episode
    from jarvis_mj.episode.scoring import EpisodeResult
    from perception import CameraIntrinsics, DepthFrame, PerceptionResult
    from planner import Command

__all__ = ["METRIC_PANELS", "Recorder", "blueprint"]

TIMELINE = "sim_time"
PlayState = Literal["paused", "playing", "following"]
"""Initial state of the viewer's time panel."""
WORLD = "world"
AXIS_LENGTH_M = 0.08
_AXIS_COLORS = np.array([[230, 40, 40], [40, 200, 40], [40, 90, 230]], dtype=np.uint8)
_PERCEIVED = (255, 150, 0)  # orange: what perception believes
_TRUTH = (60, 220, 120)  # green: ground truth
_METRICS = {
    "clearance_m": "true clearance robot-human [m]",
    "min_clearance_m": "running minimum of the true clearance [m]",
    "perceived_clearance_m": "clearance the controller perceives [m]",
    "perception_ms": "perception time [ms]",
    "ik_ms": "IK time [ms]",
    "gripper_opening": "gripper opening command (1 open, 0 closed)",
}
METRIC_PANELS = {
    "clearance [m]": ("clearance_m", "min_clearance_m", "perceived_clearance_m"),
    "latency [ms]": ("perception_ms", "ik_ms"),
    "gripper [1 open, 0 closed]": ("gripper_opening",),
}
"""Time-series panel name (with its one unit) -> the ``metrics/`` series it plots."""
_PERCEPTION_ENTITIES = ("aoi", "aoi_points", "target_points", "forearm", "hand_sphere", "grasp")


def blueprint(play_state: PlayState | None = None) -> rrb.Blueprint:
    """The viewer layout for debugging a handoff.

    A large 3D view of ``world`` on the left; on the right, stacked, the depth image
    (``world/camera``), one time-series panel per unit of the ``metrics/`` series
    (:data:`METRIC_PANELS`: clearances [m], latencies [ms], the gripper opening; on one axis the
    clearances would be flat lines under the milliseconds) and the ``events`` log.
    ``play_state`` ("paused", "playing", "following") sets the time panel; None leaves the
    viewer's default.
    """
    panels = (
        []
        if play_state is None
        else [rrb.TimePanel(timeline=TIMELINE, play_state=play_state, state="collapsed")]
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin=WORLD,
                name="cell",
                # The depth image has its own view; in 3D it would bury the AoI, the board
                # segment and the grasp frame under a million points.
                contents=[f"+ {WORLD}/**", f"- {WORLD}/camera/depth"],
                # Start looking at the handover zone from beside the robot.
                eye_controls=rrb.EyeControls3D(
                    position=[-0.05, -1.0, 1.55], look_target=[0.5, 0.05, 1.0], eye_up=[0, 0, 1]
                ),
            ),
            rrb.Vertical(
                rrb.Spatial2DView(origin=f"{WORLD}/camera", name="depth camera"),
                *(
                    rrb.TimeSeriesView(
                        origin="metrics",
                        name=panel,
                        contents=[f"+ $origin/{name}" for name in series],
                    )
                    for panel, series in METRIC_PANELS.items()
                ),
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[4, 2, 2, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        *panels,
        collapse_panels=True,
    )


# -- conversions (the only place quaternion order changes) ----------------------------------
def xyzw_from_wxyz(quat: np.ndarray) -> np.ndarray:
    """MuJoCo's wxyz quaternion(s) (..., 4) as rerun's xyzw."""
    return np.asarray(quat)[..., [1, 2, 3, 0]]


def _xyzw_from_mat(rot: np.ndarray) -> np.ndarray:
    """(4,) xyzw quaternion of a (3, 3) rotation matrix (or its flat (9,) row-major form)."""
    wxyz = np.empty(4)
    mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    return xyzw_from_wxyz(wxyz)


def _xyzw_z_to(direction: np.ndarray) -> np.ndarray:
    """(4,) xyzw quaternion rotating +z onto ``direction`` (3,) (identity if it is ~0)."""
    norm = float(np.linalg.norm(direction))
    wxyz = np.array([1.0, 0.0, 0.0, 0.0])
    if norm > 1e-12:
        mujoco.mju_quatZ2Vec(wxyz, np.asarray(direction, dtype=np.float64) / norm)
    return xyzw_from_wxyz(wxyz)


def _capsule(p0: np.ndarray, p1: np.ndarray, radius_m: float, color: Any, fill: Any) -> Any:
    """A rerun capsule from endpoint p0 (3,) to p1 (3,) [m]."""
    axis = np.asarray(p1, dtype=np.float64) - np.asarray(p0, dtype=np.float64)
    return rr.Capsules3D(
        lengths=[float(np.linalg.norm(axis))],
        radii=[float(radius_m)],
        translations=[p0],
        quaternions=[_xyzw_z_to(axis)],
        colors=[color],
        fill_mode=fill,
    )


def _axes(position: np.ndarray, rotation: np.ndarray, length_m: float = AXIS_LENGTH_M) -> Any:
    """Arrows along the columns x, y, z of ``rotation`` (3, 3) from ``position`` (3,) [m]."""
    return rr.Arrows3D(
        origins=np.repeat(np.asarray(position, dtype=np.float64)[None], 3, axis=0),
        vectors=np.asarray(rotation, dtype=np.float64).T * length_m,
        colors=_AXIS_COLORS,
    )


class Recorder:
    """Records an episode to an ``.rrd`` file and/or a spawned viewer.

    Args:
        rrd_path: file to write (complete once :meth:`on_end` returns); None for no file.
        spawn: also spawn a Rerun viewer and stream to it.
        application_id: Rerun application id (recordings of one id share the blueprint).
        depth_every: log every ``depth_every``-th depth frame (0: none) [camera cycles].
        depth_stride: keep every ``depth_stride``-th pixel in rows and columns; a 640 x 480
            float image is 1.2 MB a frame, and stored as uint16 millimetres at stride 2 it is
            150 kB.
        pose_batch: body poses are sent in batches of this many cycles (the live viewer lags
            by up to that many frames).

    With neither a file nor a viewer the data stays in the stream's memory buffer
    (:attr:`recording`), which is what tests of this class use.
    """

    def __init__(
        self,
        rrd_path: Path | str | None = None,
        spawn: bool = False,
        application_id: str = "jarvis_mj",
        *,
        play_state: PlayState | None = None,
        depth_every: int = 3,
        depth_stride: int = 2,
        pose_batch: int = 15,
    ) -> None:
        if not (isinstance(depth_every, int) and depth_every >= 0):
            raise ValueError(f"depth_every must be an integer >= 0; got {depth_every!r}")
        if not (isinstance(depth_stride, int) and depth_stride >= 1):
            raise ValueError(f"depth_stride must be an integer >= 1; got {depth_stride!r}")
        self.rrd_path = Path(rrd_path) if rrd_path is not None else None
        if not (isinstance(pose_batch, int) and pose_batch >= 1):
            raise ValueError(f"pose_batch must be an integer >= 1; got {pose_batch!r}")
        self.depth_every, self.depth_stride = depth_every, depth_stride
        self.pose_batch = pose_batch
        self.recording = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        sinks: list[Any] = []
        if spawn:
            self.recording.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if self.rrd_path is not None:
            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.rrd_path)))
        self._has_sinks = bool(sinks)
        if sinks:
            self.recording.set_sinks(*sinks, default_blueprint=blueprint(play_state))
        else:
            self.recording.send_blueprint(blueprint(play_state))
        self._cycle = 0
        self._tcp_path: list[np.ndarray] = []
        self._pose_t: list[float] = []
        self._pose_pos: list[np.ndarray] = []
        self._pose_quat: list[np.ndarray] = []
        self._shown: set[str] = set()
        self._closed = False

    # -- small helpers ------------------------------------------------------------------
    def _log(self, path: str, *archetypes: Any, static: bool = False) -> None:
        self.recording.log(path, *archetypes, static=static)

    def _set_time(self, episode: Episode) -> None:
        self.recording.set_time(TIMELINE, duration=float(episode.data.time))

    def _show(self, name: str, archetype: Any | None) -> None:
        """Log ``world/perception/<name>``, or clear it once when there is nothing to show."""
        path = f"{WORLD}/perception/{name}"
        if archetype is not None:
            self._log(path, archetype)
            self._shown.add(name)
        elif name in self._shown:
            self._log(path, rr.Clear(recursive=False))
            self._shown.discard(name)

    # -- observer protocol --------------------------------------------------------------
    def on_start(self, episode: Episode) -> None:
        """Log the static scene (geometry, calibration, series styles) and the first poses."""
        m, names = episode.model, episode.names
        self.recording.send_recording_name(f"{episode.spec.scenario} seed {episode.seed}")
        self._set_time(episode)
        self._log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._mjcf = MJCFLogger(m, entity_path_prefix=WORLD)
        self._mjcf.log_model(recording=self.recording)  # also logs a default pose, replaced below
        self._body_paths = [
            self._mjcf.paths.body_path(m.body(i).name or f"body_{i}") for i in range(m.nbody)
        ]
        self._pinch = m.site(names.pinch_site).id
        self._forearm = m.geom(names.forearm_geom).id
        self._hand = [m.geom(g).id for g in names.hand_geoms]
        self.log_camera_calibration(episode)
        for name, label in _METRICS.items():
            self._log(f"metrics/{name}", rr.SeriesLines(names=[label]), static=True)
        self.log_bodies(episode)
        self.flush_bodies()  # the true first poses replace the loader's default pose
        self.log_truth(episode)
        self._log("events", rr.TextLog(f"start: {episode.spec.scenario} seed {episode.seed}"))

    def on_cycle(
        self,
        episode: Episode,
        frame: DepthFrame | None,
        result: PerceptionResult | None,
        command: Command,
    ) -> None:
        """Log one camera-rate cycle: poses, depth, perception, the command and the metrics."""
        self._set_time(episode)
        self.log_bodies(episode)
        self.log_truth(episode)
        if frame is not None:
            self.log_depth(frame)
        skeleton = episode.last_skeleton
        if skeleton is not None:
            self.log_skeleton("raw", skeleton)
        if result is not None:
            self.log_perception(result)
        self.log_command(command)
        self.log_metrics(episode, result, command)
        self.advance()

    def on_event(self, episode: Episode, text: str) -> None:
        """A text event (phase change, perception status change, contact) at the current time."""
        self._set_time(episode)
        level = rr.TextLogLevel.WARN if text.startswith("CONTACT") else rr.TextLogLevel.INFO
        self._log("events", rr.TextLog(text, level=level))

    def on_end(self, episode: Episode, result: EpisodeResult) -> None:
        """Log the outcome, then flush and close the stream (the .rrd is complete on return)."""
        self._set_time(episode)
        level = rr.TextLogLevel.INFO if result.success else rr.TextLogLevel.ERROR
        self._log("events", rr.TextLog(f"outcome: {result.outcome} ({result.reason})", level=level))
        self.flush_bodies()
        self.close()

    def close(self) -> None:
        """Flush everything and close the sinks; idempotent."""
        if self._closed:
            return
        self.recording.flush()
        if self._has_sinks:
            self.recording.disconnect()
        self._closed = True

    # -- what is logged -----------------------------------------------------------------
    def log_camera_calibration(self, episode: Episode) -> None:
        """Static pinhole of the depth camera at ``world/camera`` (scaled to the logged image)."""
        self.log_pinhole(episode.camera.intrinsics, static=True)

    def log_pinhole(self, intrinsics: CameraIntrinsics, static: bool = False) -> None:
        """The pinhole of a depth camera at ``world/camera`` (scaled to the logged image)."""
        k, s = intrinsics, self.depth_stride
        width, height = -(-k.width // s), -(-k.height // s)
        # Pixel centres sit at integer coordinates: (u + 0.5) scales with the image.
        cx, cy = (k.cx + 0.5) / s - 0.5, (k.cy + 0.5) / s - 0.5
        image_from_camera = np.array([[k.fx / s, 0.0, cx], [0.0, k.fy / s, cy], [0.0, 0.0, 1.0]])
        self._log(
            f"{WORLD}/camera",
            rr.Pinhole(
                image_from_camera=image_from_camera,
                resolution=[width, height],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.3,
            ),
            static=static,
        )

    def log_bodies(self, episode: Episode) -> None:
        """Every body's world pose at ``world/bodies/<body>`` and the growing TCP path.

        Poses are buffered and sent as columns every ``pose_batch`` cycles (and at the end):
        one call per body per batch instead of one per body per cycle.
        """
        d = episode.data
        self._pose_t.append(float(d.time))
        self._pose_pos.append(d.xpos.copy())
        self._pose_quat.append(xyzw_from_wxyz(d.xquat))
        if len(self._pose_t) >= self.pose_batch:
            self.flush_bodies()
        self._tcp_path.append(d.site_xpos[self._pinch].astype(np.float32))
        if len(self._tcp_path) >= 2:
            self._log(
                f"{WORLD}/robot/tcp_path",
                rr.LineStrips3D([np.asarray(self._tcp_path)], colors=[(90, 160, 255)], radii=0.002),
            )

    def flush_bodies(self) -> None:
        """Send the buffered body poses on ``sim_time``."""
        if not self._pose_t:
            return
        times = [rr.TimeColumn(TIMELINE, duration=np.asarray(self._pose_t))]
        pos, quat = np.stack(self._pose_pos), np.stack(self._pose_quat)
        for i, path in enumerate(self._body_paths):
            self.recording.send_columns(
                path,
                indexes=times,
                columns=rr.Transform3D.columns(translation=pos[:, i], quaternion=quat[:, i]),
            )
        self._pose_t.clear()
        self._pose_pos.clear()
        self._pose_quat.clear()

    def log_truth(self, episode: Episode) -> None:
        """The true forearm capsule and hand geoms, as wireframes, in world coordinates."""
        m, d = episode.model, episode.data
        g = self._forearm
        z = d.geom_xmat[g].reshape(3, 3)[:, 2]
        half = float(m.geom_size[g][1])
        wire = rr.components.FillMode.MajorWireframe
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            p0, p1 = d.geom_xpos[g] - half * z, d.geom_xpos[g] + half * z
            forearm = _capsule(p0, p1, float(m.geom_size[g][0]), _TRUTH, wire)
        else:
            forearm = _geom_archetype(m, d, g, wire)
        self._log(f"{WORLD}/truth/forearm", forearm)
        for h in self._hand:
            short = m.geom(h).name.rsplit("/", 1)[-1] or f"geom_{h}"
            self._log(f"{WORLD}/truth/hand/{short}", _geom_archetype(m, d, h, wire))

    def log_depth(self, frame: DepthFrame) -> None:
        """Camera extrinsics (every frame) and the depth image (every ``depth_every``-th)."""
        t = frame.world_from_camera
        self._log(f"{WORLD}/camera", rr.Transform3D(translation=t[:3, 3], mat3x3=t[:3, :3]))
        if self.depth_every == 0 or self._cycle % self.depth_every:
            return
        s = self.depth_stride
        depth = frame.depth_m[::s, ::s]
        mm = np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0
        mm = np.clip(np.rint(mm), 0, 65535).astype(np.uint16)
        self._log(f"{WORLD}/camera/depth", rr.DepthImage(mm, meter=1000.0, colormap="turbo"))

    def log_perception(self, result: PerceptionResult) -> None:
        """Perception's AoI, points, obstacles and grasp; absent parts are cleared."""
        solid = rr.components.FillMode.TransparentFillMajorWireframe
        aoi = result.aoi
        self._show(
            "aoi",
            None
            if aoi is None
            else rr.Boxes3D(
                centers=[aoi.center], half_sizes=[aoi.half_size], colors=[(255, 220, 0)]
            ),
        )
        pts = result.aoi_points
        self._show(
            "aoi_points",
            rr.Points3D(pts.astype(np.float32), radii=0.002, colors=[(170, 170, 170)])
            if len(pts)
            else None,
        )
        pts = result.target_points
        self._show(
            "target_points",
            rr.Points3D(pts.astype(np.float32), radii=0.003, colors=[(255, 60, 200)])
            if len(pts)
            else None,
        )
        cap = result.forearm
        self._show(
            "forearm",
            None if cap is None else _capsule(cap.p0, cap.p1, cap.radius_m, _PERCEIVED, solid),
        )
        sph = result.hand_sphere
        self._show(
            "hand_sphere",
            None
            if sph is None
            else rr.Ellipsoids3D(
                centers=[sph.center],
                half_sizes=[[sph.radius_m] * 3],
                colors=[_PERCEIVED],
                fill_mode=solid,
            ),
        )
        grasp = result.grasp
        self._show("grasp", None if grasp is None else _axes(grasp.position, grasp.rotation))
        if result.skeleton is not None:
            self.log_skeleton("filtered", result.skeleton)

    def advance(self) -> None:
        """One camera cycle logged (depth images are logged every ``depth_every``-th)."""
        self._cycle += 1

    def log_skeleton(self, which: str, skeleton: Any) -> None:
        """The tracker's (``raw``) or perception's (``filtered``) elbow and hand at
        ``world/skeleton/<which>``."""
        color = _PERCEIVED if which == "filtered" else (200, 200, 200)
        pts = np.array([skeleton.elbow, skeleton.hand], dtype=np.float32)
        if np.all(np.isfinite(pts)):
            self._log(
                f"{WORLD}/skeleton/{which}",
                rr.Points3D(pts, radii=0.012, colors=[color], labels=["elbow", "hand"]),
            )

    def log_command(self, command: Command) -> None:
        """The TCP pose the controller aims at, as axes at ``world/planner/tcp_target``."""
        t = np.asarray(command.tcp_target)
        self._log(f"{WORLD}/planner/tcp_target", _axes(t[:3, 3], t[:3, :3], 0.5 * AXIS_LENGTH_M))

    def log_metrics(
        self, episode: Episode, result: PerceptionResult | None, command: Command
    ) -> None:
        """Scalars under ``metrics/``; a value that is not finite is skipped."""
        values = {
            # The scorer's clearance of this cycle (ground truth), capped at its range.
            "clearance_m": (
                c if (c := episode.scorer.clearance_m) < CLEARANCE_RANGE_M else math.inf
            ),
            "min_clearance_m": float(episode.scorer.min_clearance),
            "perceived_clearance_m": float(command.clearance_m),
            "ik_ms": float(command.ik_ms),
            "gripper_opening": 1.0 - float(command.gripper) / 255.0,
        }
        if result is not None and "total" in result.timings_ms:
            values["perception_ms"] = float(result.timings_ms["total"])
        for name, value in values.items():
            if math.isfinite(value):
                self._log(f"metrics/{name}", rr.Scalars(value))


def _geom_archetype(model: mujoco.MjModel, data: mujoco.MjData, g: int, fill: Any) -> Any:
    """A box, capsule or sphere geom at its current world pose, as a rerun archetype."""
    size, pos = model.geom_size[g], data.geom_xpos[g]
    rot = data.geom_xmat[g].reshape(3, 3)
    kind = model.geom_type[g]
    if kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        half = float(size[1]) * rot[:, 2]
        return _capsule(pos - half, pos + half, float(size[0]), _TRUTH, fill)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(
            centers=[pos], half_sizes=[[size[0]] * 3], colors=[_TRUTH], fill_mode=fill
        )
    half_sizes = size if kind == mujoco.mjtGeom.mjGEOM_BOX else [float(model.geom_rbound[g])] * 3
    return rr.Boxes3D(
        centers=[pos],
        half_sizes=[half_sizes],
        quaternions=[_xyzw_from_mat(rot)],
        colors=[_TRUTH],
        fill_mode=fill,
    )
