"""An episode as a ROS 2 bag (MCAP): the topics a real robot of this kind publishes.

:class:`McapRecorder` is an episode observer (:class:`jarvis_mj.episode.loop.EpisodeObserver`);
``jarvis-mj episode --mcap PATH`` and ``eval --mcap-failures DIR`` use it. The bag reads like a
real cell's (topic, frame and joint names: :mod:`jarvis_mj.ros.names`), so ``jarvis-mj perceive``
runs on it as on a recording of a real robot, and it opens in ``ros2 bag``, Foxglove and
Rerun's MCAP loader. What is published:

* ``/tf_static``: ``world → base_link`` (the robot's base), ``world → camera_link`` (the
  calibration the robot believes; published again when the camera check corrects it) and
  ``camera_link → camera_depth_optical_frame`` (:data:`~jarvis_mj.ros.messages.LINK_FROM_OPTICAL`);
* ``/tf``: the skeleton tracker's joints as openni_tracker publishes them, ``camera_link →
  <side>_elbow_1`` and ``<side>_hand_1`` (side: the person's offering arm), only while tracked;
* ``/camera/depth/image_raw`` (``sensor_msgs/Image``, ``32FC1`` by default: the episode's float32
  depth bit for bit; ``16UC1`` millimetres on request) and ``/camera/depth/camera_info``, once per
  new frame (a frame the camera repeats is not sent twice);
* ``/joint_states``: the UR5e's six joints and the 2F-85's knuckle, the encoders' angles;
* ``/jarvis/grasp_pose`` (``geometry_msgs/PoseStamped``, while perception finds a grasp),
  ``/jarvis/tcp_target`` (the controller's TCP target), ``/jarvis/perception/markers``
  (``visualization_msgs/MarkerArray``: the forearm capsule, the hand sphere, the board segment)
  and ``/jarvis/perception/status`` (``std_msgs/String``, JSON: the perception status and phase).

Stamps and log times are the simulation clock in nanoseconds (a ``use_sim_time`` recording).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from jarvis_mj.errors import ConfigError
from jarvis_mj.ros import names as rn
from jarvis_mj.ros.messages import (
    DEPTH_ENCODINGS,
    LINK_FROM_OPTICAL,
    camera_info_msg,
    image_msg,
    stamp_from_ns,
    transform_msg,
    typestore,
)

if TYPE_CHECKING:
    from jarvis_mj.episode.loop import Episode
    from jarvis_mj.episode.scoring import EpisodeResult
    from perception import DepthFrame, PerceptionResult
    from planner.types import Command

__all__ = ["BagWriter", "McapRecorder", "ns_from_s"]


def ns_from_s(t_s: float) -> int:
    """Integer nanoseconds of a time in seconds (rounded)."""
    return round(float(t_s) * 1e9)


class BagWriter:
    """A ROS 2 bag being written: ``path`` a ``.mcap`` file, or a rosbag2 directory otherwise.

    A ``.mcap`` path is written as a bag directory beside it and its one MCAP file moved into
    place on :meth:`close` (the MCAP holds rosbag2's metadata record itself). ``storage`` is
    ``mcap`` (chunks zstd-compressed) or ``sqlite3`` (a directory of one ``.db3``, each message
    zstd-compressed). The path must not exist.
    """

    STORAGES = ("mcap", "sqlite3")

    def __init__(self, path: Path | str, storage: str = "mcap") -> None:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

        if storage not in self.STORAGES:
            raise ConfigError(f"storage must be one of {list(self.STORAGES)}; got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise ConfigError(f"--mcap {self.path} exists already; give a new path")
        self._single = self.path.suffix == ".mcap"
        if self._single and storage != "mcap":
            raise ConfigError(
                f"{self.path}: a .mcap path is an MCAP bag; give a folder for {storage}"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._dir = (
            self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp")
            if self._single
            else self.path
        )
        if self._dir.exists():
            shutil.rmtree(self._dir)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self._dir, version=9, storage_plugin=plugin)
        mode = CompressionMode.STORAGE if storage == "mcap" else CompressionMode.MESSAGE
        self._writer.set_compression(mode, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self._store = typestore()
        self.closed = False

    def write(self, topic: str, message: Any, log_ns: int) -> None:
        """Serialize ``message`` (CDR) onto ``topic`` at log time ``log_ns``."""
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, message.__msgtype__, typestore=self._store)
            self._connections[topic] = conn
        data = self._store.serialize_cdr(message, message.__msgtype__)
        self._writer.write(conn, int(log_ns), data)

    def close(self) -> None:
        """Finish the bag (idempotent)."""
        if self.closed:
            return
        self._writer.close()
        self.closed = True
        if self._single:
            (mcap,) = self._dir.glob("*.mcap")
            mcap.replace(self.path)
            shutil.rmtree(self._dir)


def _pose_msg(world_from_x: np.ndarray, stamp_ns: int, frame_id: str) -> Any:
    t = typestore().types
    m = np.asarray(world_from_x, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    return t["geometry_msgs/msg/PoseStamped"](
        header=t["std_msgs/msg/Header"](stamp=stamp_from_ns(stamp_ns), frame_id=frame_id),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=m[0, 3], y=m[1, 3], z=m[2, 3]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
    )


def _marker(kind: int, marker_id: int, stamp_ns: int, **fields: Any) -> Any:
    t = typestore().types
    pose = fields.pop("pose", np.eye(4))
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    scale = fields.pop("scale", (1.0, 1.0, 1.0))
    r, g, b, a = fields.pop("color", (0.2, 0.6, 1.0, 0.5))
    points = [
        t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]) for p in fields.pop("points", [])
    ]
    return t["visualization_msgs/msg/Marker"](
        header=t["std_msgs/msg/Header"](stamp=stamp_from_ns(stamp_ns), frame_id=rn.WORLD_FRAME),
        ns=fields.pop("ns"),
        id=marker_id,
        type=kind,
        action=fields.pop("action", 0),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=pose[0, 3], y=pose[1, 3], z=pose[2, 3]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
        scale=t["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1], z=scale[2]),
        color=t["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
        lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False,
        points=points,
        colors=[],
        texture_resource="",
        texture=t["sensor_msgs/msg/CompressedImage"](
            header=t["std_msgs/msg/Header"](stamp=stamp_from_ns(0), frame_id=""),
            format="",
            data=np.zeros(0, dtype=np.uint8),
        ),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=t["visualization_msgs/msg/MeshFile"](
            filename="", data=np.zeros(0, dtype=np.uint8)
        ),
        mesh_use_embedded_materials=False,
    )


# visualization_msgs/Marker's type and action constants
_SPHERE, _CYLINDER, _POINTS, _DELETEALL = 2, 3, 8, 3


def perception_markers(result: PerceptionResult, stamp_ns: int) -> Any:
    """A ``visualization_msgs/MarkerArray`` of a perception result: the forearm capsule (a
    cylinder and two end spheres), the hand sphere and the board segment (points); parts a
    result lacks are deleted."""
    t = typestore().types
    markers = []
    cap = result.forearm
    if cap is not None:
        axis = cap.p1 - cap.p0
        length = float(np.linalg.norm(axis))
        pose = np.eye(4)
        pose[:3, 3] = 0.5 * (cap.p0 + cap.p1)
        if length > 1e-9:
            z = axis / length
            pose[:3, :3] = Rotation.align_vectors([z], [[0.0, 0.0, 1.0]])[0].as_matrix()
        d = 2.0 * cap.radius_m
        markers.append(
            _marker(_CYLINDER, 0, stamp_ns, ns="forearm", pose=pose, scale=(d, d, length))
        )
        for i, end in enumerate((cap.p0, cap.p1), start=1):
            p = np.eye(4)
            p[:3, 3] = end
            markers.append(_marker(_SPHERE, i, stamp_ns, ns="forearm", pose=p, scale=(d, d, d)))
    else:
        markers.append(_marker(_CYLINDER, 0, stamp_ns, ns="forearm", action=_DELETEALL))
    sph = result.hand_sphere
    if sph is not None:
        p = np.eye(4)
        p[:3, 3] = sph.center
        d = 2.0 * sph.radius_m
        markers.append(_marker(_SPHERE, 0, stamp_ns, ns="hand_sphere", pose=p, scale=(d, d, d)))
    pts = result.target_points
    if len(pts):
        markers.append(
            _marker(
                _POINTS,
                0,
                stamp_ns,
                ns="board",
                scale=(0.004, 0.004, 1.0),
                color=(1.0, 0.25, 0.8, 1.0),
                points=np.asarray(pts, dtype=np.float64).tolist(),
            )
        )
    return t["visualization_msgs/msg/MarkerArray"](markers=markers)


class McapRecorder:
    """Writes an episode to a ROS 2 MCAP bag (see the module docstring).

    Args:
        path: a ``.mcap`` file, or a rosbag2 directory; must not exist.
        depth_encoding: ``32FC1`` (float32 metres, exact) or ``16UC1`` (millimetres).
        markers: also publish the perception markers and poses (the ``/jarvis/...`` topics).
        start_s, stop_s: publish only the cycles in this span of simulated time [s] (the
            static transforms always); None: from the start, to the end.
        storage: ``mcap``, or ``sqlite3`` (``path`` a folder).
    """

    def __init__(
        self,
        path: Path | str,
        depth_encoding: str = "32FC1",
        markers: bool = True,
        start_s: float | None = None,
        stop_s: float | None = None,
        storage: str = "mcap",
    ) -> None:
        if depth_encoding not in DEPTH_ENCODINGS:
            raise ConfigError(
                f"depth_encoding must be one of {list(DEPTH_ENCODINGS)}; got {depth_encoding!r}"
            )
        self.path = Path(path)
        self.depth_encoding = depth_encoding
        self.markers = markers
        self.start_s, self.stop_s, self.storage = start_s, stop_s, storage
        self._bag: BagWriter | None = None
        self._calibration: np.ndarray | None = None
        self._last_frame: DepthFrame | None = None
        self.frames_written = 0

    def _now(self, episode: Episode) -> int:
        return ns_from_s(float(episode.data.time))

    def _statics(self, episode: Episode, world_from_optical: np.ndarray, log_ns: int) -> None:
        """``/tf_static``: the robot's base, the believed camera calibration, the optical frame."""
        assert self._bag is not None
        robot = episode.spec.scene.robot
        base = np.eye(4)
        base[:3, :3] = Rotation.from_euler("z", robot.base_yaw_rad).as_matrix()
        base[:3, 3] = robot.base_pos
        link_from_optical = np.eye(4)
        link_from_optical[:3, :3] = LINK_FROM_OPTICAL
        world_from_link = world_from_optical @ np.linalg.inv(link_from_optical)
        world_from_link[3] = (0.0, 0.0, 0.0, 1.0)
        tfm = typestore().types["tf2_msgs/msg/TFMessage"]
        self._bag.write(
            rn.TF_STATIC_TOPIC,
            tfm(
                transforms=[
                    transform_msg(rn.WORLD_FRAME, rn.BASE_FRAME, base, log_ns),
                    transform_msg(rn.WORLD_FRAME, rn.CAMERA_FRAME, world_from_link, log_ns),
                    transform_msg(rn.CAMERA_FRAME, rn.OPTICAL_FRAME, link_from_optical, log_ns),
                ]
            ),
            log_ns,
        )
        self._calibration = world_from_optical.copy()
        self._link_from_world = np.linalg.inv(world_from_link)

    # -- observer protocol --------------------------------------------------------------------
    def on_start(self, episode: Episode) -> None:
        self._bag = BagWriter(self.path, self.storage)
        self._side = offering_side(episode)
        self._statics(episode, episode.believed_calibration(), self._now(episode))

    def on_cycle(
        self,
        episode: Episode,
        frame: DepthFrame | None,
        result: PerceptionResult | None,
        command: Command,
    ) -> None:
        bag = self._bag
        assert bag is not None
        types = typestore().types
        now = self._now(episode)
        t = float(episode.data.time)
        if (self.start_s is not None and t < self.start_s) or (
            self.stop_s is not None and t > self.stop_s
        ):
            return
        new_frame = frame is not None and frame is not self._last_frame
        if (
            new_frame
            and frame is not None
            and (
                self._calibration is None
                or not np.array_equal(frame.world_from_camera, self._calibration)
            )
        ):
            self._statics(episode, frame.world_from_camera, now)
        # The robot's encoders, then the tracker, then the camera: what perception used.
        q = episode.measured_q()
        bag.write(
            rn.JOINT_STATES_TOPIC,
            types["sensor_msgs/msg/JointState"](
                header=types["std_msgs/msg/Header"](stamp=stamp_from_ns(now), frame_id=""),
                name=list(rn.JOINT_NAMES),
                position=q.astype(np.float64),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            ),
            now,
        )
        skel = episode.last_skeleton
        if skel is not None and skel.tracked:
            link_from_world = self._link_from_world
            stamp = ns_from_s(skel.stamp_s)
            transforms = []
            for joint, p in (("elbow", skel.elbow), ("hand", skel.hand)):
                m = np.eye(4)
                m[:3, 3] = link_from_world[:3, :3] @ p + link_from_world[:3, 3]
                transforms.append(
                    transform_msg(rn.CAMERA_FRAME, rn.openni_frame(self._side, joint), m, stamp)
                )
            bag.write(rn.TF_TOPIC, types["tf2_msgs/msg/TFMessage"](transforms=transforms), now)
        if new_frame and frame is not None:
            stamp = ns_from_s(frame.stamp_s)
            bag.write(
                rn.CAMERA_INFO_TOPIC,
                camera_info_msg(frame.intrinsics, stamp, rn.OPTICAL_FRAME),
                now,
            )
            bag.write(
                rn.DEPTH_TOPIC,
                image_msg(frame.depth_m, stamp, rn.OPTICAL_FRAME, self.depth_encoding),
                now,
            )
            self.frames_written += 1
            self._last_frame = frame
        if not self.markers:
            return
        if result is not None:
            bag.write(rn.MARKERS_TOPIC, perception_markers(result, now), now)
            if result.grasp is not None:
                bag.write(
                    rn.GRASP_TOPIC,
                    _pose_msg(result.grasp.world_from_grasp, now, rn.WORLD_FRAME),
                    now,
                )
        bag.write(
            rn.TCP_TARGET_TOPIC, _pose_msg(np.asarray(command.tcp_target), now, rn.WORLD_FRAME), now
        )
        status = {
            "perception": None if result is None else result.status.value,
            "phase": str(getattr(command.phase, "name", command.phase)),
        }
        bag.write(rn.STATUS_TOPIC, types["std_msgs/msg/String"](data=json.dumps(status)), now)

    def on_event(self, episode: Episode, text: str) -> None:
        pass

    def on_end(self, episode: Episode, result: EpisodeResult) -> None:
        if self._bag is not None:
            self._bag.close()

    def close(self) -> None:
        """Finish the bag (after an exception too)."""
        if self._bag is not None:
            self._bag.close()


def offering_side(episode: Episode) -> str:
    """``left`` or ``right``: which of the person's arms offers (the shoulder's side of the
    torso, in the torso's frame: +y is the person's left)."""
    m, d, names = episode.model, episode.data, episode.names
    torso = m.body(names.human_bodies[0]).id
    shoulder = d.site_xpos[m.site(names.shoulder_site).id]
    side = float(d.xmat[torso].reshape(3, 3)[:, 1] @ (shoulder - d.xpos[torso]))
    return "left" if side >= 0 else "right"


class Observers:
    """Several episode observers as one (each sees every call, in order)."""

    def __init__(self, *observers: Any) -> None:
        self.observers = [o for o in observers if o is not None]

    def on_start(self, episode: Episode) -> None:
        for o in self.observers:
            o.on_start(episode)

    def on_cycle(self, episode: Episode, frame: Any, result: Any, command: Any) -> None:
        for o in self.observers:
            o.on_cycle(episode, frame, result, command)

    def on_event(self, episode: Episode, text: str) -> None:
        for o in self.observers:
            o.on_event(episode, text)

    def on_end(self, episode: Episode, result: EpisodeResult) -> None:
        for o in self.observers:
            o.on_end(episode, result)
