"""Reading a ROS 2 bag (MCAP or SQLite, with ``rosbags``: no ROS installation) into the frames
perception takes: each depth image with its calibration, the camera's pose, the skeleton at the
image's stamp and the robot's joint state.

:func:`read_frames` walks the bag once, in log order, and yields a :class:`BagFrame` per depth
image:

* the depth image (``16UC1``/``mono16`` millimetres or ``32FC1`` metres, either byte order,
  :func:`~jarvis_mj.ros.messages.depth_from_image`) with the newest ``CameraInfo`` received
  before it (``--camera-info-topic``; default the ``camera_info`` beside the image topic);
* ``world_from_camera``: a TF lookup from ``--world-frame`` to the image's ``header.frame_id``
  (an optical frame) at the image's stamp, through ``/tf_static`` and ``/tf``;
* the skeleton (``--skeleton tf``: the elbow and hand TF frames, openni_tracker's
  ``left_elbow_1``/``left_hand_1`` by default; ``--skeleton markers``: a body tracker's
  ``visualization_msgs/MarkerArray``, one marker a joint, id = body × 100 + joint, the joint
  numbers of the Azure Kinect Body Tracking SDK's ``k4abt_joint_id_t``: elbow 6 and hand 8 on the
  left, 13 and 15 on the right) looked up at the image's stamp the way tf2 does it: an exact
  sample, or the two samples either side of it interpolated (linear and slerp), waiting for the
  later one as a ``tf2_ros::MessageFilter`` would, up to ``max_gap_s`` apart; a joint with
  no sample that close is not tracked (NaN), and the Perceiver's skeleton filter holds the last
  one over as it does online;
* the joint state (``/joint_states``) nearest the image's stamp, for the self-filter.

A bag that cannot be read as asked raises :class:`~jarvis_mj.ros.messages.BagError` with one
line naming the topic or message and what is accepted. A truncated bag yields the frames before
the damage and then raises (:class:`BagTruncated`), so nothing read is lost.
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jarvis_mj.ros import names as rn
from jarvis_mj.ros.messages import (
    BagError,
    depth_from_image,
    intrinsics_from_camera_info,
    ns_from_stamp,
)
from jarvis_mj.ros.tf import TfBuffer, TfError
from perception import CameraIntrinsics, DepthFrame, Skeleton

__all__ = [
    "AZURE_KINECT_JOINTS",
    "BagFrame",
    "BagOptions",
    "BagTruncated",
    "read_frames",
]

AZURE_KINECT_JOINTS = {
    ("left", "elbow"): 6,
    ("left", "hand"): 8,
    ("right", "elbow"): 13,
    ("right", "hand"): 15,
}
"""Joint numbers of the Azure Kinect Body Tracking SDK (``k4abt_joint_id_t``): a marker's
``id % 100`` in the ``azure_kinect_ros_driver``'s ``/body_tracking_data``."""

SKELETON_SOURCES = ("tf", "markers")
HANDS = ("left", "right", "auto")
IMAGE_TYPE = "sensor_msgs/msg/Image"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"


class BagTruncated(BagError):
    """The bag ends inside a record; the frames before the damage were yielded."""


@dataclass(frozen=True)
class BagOptions:
    """How to read a bag (the ``jarvis-mj perceive`` flags).

    Attributes:
        depth_topic: the depth image topic (None: :data:`~jarvis_mj.ros.names.DEPTH_TOPIC` if the
            bag has it, else its only ``sensor_msgs/Image`` topic).
        camera_info_topic: the ``CameraInfo`` topic (None: ``camera_info`` beside the image).
        skeleton: ``tf`` or ``markers``.
        hand: the offering arm, ``left``, ``right`` or ``auto`` (the side whose joints are
            present; both present: the one whose hand is nearer the robot's base).
        elbow_frame, hand_frame: the TF frames of the joints (``tf``; None: openni_tracker's
            ``<side>_elbow_1``, ``<side>_hand_1``); with them ``hand`` is not consulted.
        markers_topic: the ``MarkerArray`` topic (``markers``; None: ``/body_tracking_data``, the
            Azure Kinect driver's, or the bag's only one).
        elbow_marker, hand_marker: the joints' ``id % 100`` (``markers``; None: Azure Kinect's).
        world_frame: the fixed frame perception works in (z up).
        base_frame: the robot base's frame (the robot reference, the self-filter's placement).
        max_gap_s: the widest gap between two skeleton samples interpolated across [s], and how
            far past the newest sample a frame may be [s] (half of it).
    """

    depth_topic: str | None = None
    camera_info_topic: str | None = None
    skeleton: str = "tf"
    hand: str = "auto"
    elbow_frame: str | None = None
    hand_frame: str | None = None
    markers_topic: str | None = None
    elbow_marker: int | None = None
    hand_marker: int | None = None
    world_frame: str = rn.WORLD_FRAME
    base_frame: str = rn.BASE_FRAME
    max_gap_s: float = 0.1

    def __post_init__(self) -> None:
        if self.skeleton not in SKELETON_SOURCES:
            raise BagError(
                f"--skeleton must be one of {list(SKELETON_SOURCES)}; got {self.skeleton!r}"
            )
        if self.hand not in HANDS:
            raise BagError(f"--hand must be one of {list(HANDS)}; got {self.hand!r}")
        if (self.elbow_frame is None) != (self.hand_frame is None):
            raise BagError("--elbow-frame and --hand-frame go together; got only one of them")
        if not (isinstance(self.max_gap_s, int | float) and 0.0 < self.max_gap_s <= 5.0):
            raise BagError(f"--max-gap must be in (0, 5] s; got {self.max_gap_s!r}")


@dataclass(frozen=True, eq=False)
class BagFrame:
    """One depth image of a bag, with what perception needs at its stamp.

    Attributes:
        index: the image's number on its topic (0-based).
        stamp_ns: the image's ``header.stamp`` [ns]; ``frame.stamp_s`` is it in seconds.
        frame: the depth frame (world frame: ``world_from_camera`` from TF).
        skeleton: the tracked elbow and hand in the world frame (NaN: not tracked).
        side: the arm the skeleton is of (``left``/``right``; ``-`` for named frames).
        joints: {joint name: position [rad]} nearest the stamp (None: no ``/joint_states``).
        base: (4, 4) ``world_from_base`` at the stamp (None: the base frame is not in TF).
        read_ms: the time reading and converting this frame took [ms].
    """

    index: int
    stamp_ns: int
    frame: DepthFrame
    skeleton: Skeleton
    side: str
    joints: dict[str, float] | None
    base: np.ndarray | None
    read_ms: float = 0.0


class _Source:
    """Where a bag's messages come from: ``rosbags``' reader, or, for an MCAP file whose end is
    lost, a forward scan (:mod:`jarvis_mj.ros.mcap_scan`)."""

    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader

        from jarvis_mj.ros.messages import typestore

        self.path = path
        self.scanned = False
        if not path.exists():
            raise BagError(f"{path}: no such bag; accepted: {_ACCEPTED}")
        try:
            self.reader: Any = AnyReader([path], default_typestore=typestore())
            self.reader.open()
        except Exception as exc:  # rosbags' own kinds, struct and OS errors
            if path.is_file() and _starts_as_mcap(path):
                self._start_scan()
                return
            raise BagError(
                f"{path}: cannot open as a ROS 2 bag ({type(exc).__name__}: {exc}); accepted: "
                f"{_ACCEPTED}"
            ) from None
        self.topics = {c.topic: c.msgtype for c in self.reader.connections}

    def _start_scan(self) -> None:
        from jarvis_mj.ros.mcap_scan import ScanTruncated, scan

        self.scanned, self.reader = True, None
        self.topics = {}
        try:
            for channel, _, _ in scan(self.path):
                self.topics.setdefault(channel.topic, channel.msgtype)
        except ScanTruncated:
            pass

    def messages(self, wanted: set[str]) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, message type, log time [ns], serialized message) of the wanted topics, in
        log order (file order for a scanned bag)."""
        if not self.scanned:
            conns = [c for c in self.reader.connections if c.topic in wanted]
            for conn, log_ns, raw in self.reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, log_ns, raw
            return
        from jarvis_mj.ros.mcap_scan import scan

        for channel, log_ns, raw in scan(self.path):
            if channel.topic in wanted:
                if channel.encoding != "cdr":
                    raise BagError(
                        f"{channel.topic}: message encoding {channel.encoding!r}; accepted: cdr (ROS 2)"
                    )
                yield channel.topic, channel.msgtype, log_ns, raw

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        if not self.scanned:
            return self.reader.deserialize(raw, msgtype)
        from jarvis_mj.ros.messages import typestore

        return typestore().deserialize_cdr(raw, msgtype)

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()


_ACCEPTED = "a rosbag2 folder (metadata.yaml), a .mcap or a .db3 file"


def _starts_as_mcap(path: Path) -> bool:
    from jarvis_mj.ros.mcap_scan import MAGIC

    with path.open("rb") as f:
        return f.read(len(MAGIC)) == MAGIC


def _pick_topic(
    have: dict[str, str], asked: str | None, msgtype: str, flag: str, default: str | None
) -> str:
    of_type = sorted(t for t, k in have.items() if k == msgtype)
    if asked is not None:
        if asked not in have:
            raise BagError(
                f"{flag} {asked}: no such topic in the bag; its {msgtype} topics: {of_type or 'none'}"
            )
        if have[asked] != msgtype:
            raise BagError(f"{flag} {asked}: the topic is {have[asked]}, not {msgtype}")
        return asked
    if default is not None and have.get(default) == msgtype:
        return default
    if len(of_type) == 1:
        return of_type[0]
    if not of_type:
        raise BagError(
            f"the bag has no {msgtype} topic (needed for {flag}); its topics: {sorted(have)}"
        )
    raise BagError(f"the bag has several {msgtype} topics {of_type}: choose one with {flag}")


@dataclass
class _Pending:
    index: int
    log_ns: int
    stamp_ns: int
    frame_id: str
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    read_s: float


@dataclass
class _Joints:
    stamps: list[int] = field(default_factory=list)
    values: list[dict[str, float]] = field(default_factory=list)

    def add(self, stamp_ns: int, value: dict[str, float]) -> None:
        i = bisect.bisect_right(self.stamps, stamp_ns)
        self.stamps.insert(i, stamp_ns)
        self.values.insert(i, value)
        if len(self.stamps) > 2000:
            del self.stamps[0], self.values[0]

    def nearest(self, stamp_ns: int) -> dict[str, float] | None:
        if not self.stamps:
            return None
        i = bisect.bisect_left(self.stamps, stamp_ns)
        best = min(
            (j for j in (i - 1, i) if 0 <= j < len(self.stamps)),
            key=lambda j: abs(self.stamps[j] - stamp_ns),
        )
        return self.values[best]


def _marker_frame(side: str, joint: str) -> str:
    return f"jarvis_marker_{side}_{joint}"


class _Reader:
    """The state of one pass over a bag (see :func:`read_frames`)."""

    def __init__(self, options: BagOptions) -> None:
        self.o = options
        self.tf = TfBuffer()
        self.joints = _Joints()
        self.camera_info: CameraIntrinsics | None = None
        self.pending: deque[_Pending] = deque()
        self.last_stamp: int | None = None
        self.skeleton_seen = False
        self.frames_without_info = 0
        self.max_gap_ns = round(options.max_gap_s * 1e9)

    # -- which frames hold the joints ------------------------------------------------------
    def joint_frames(self) -> list[tuple[str, str, str]]:
        """[(side, elbow frame, hand frame)] to try, in order."""
        o = self.o
        if o.skeleton == "tf" and o.elbow_frame is not None and o.hand_frame is not None:
            return [("-", o.elbow_frame, o.hand_frame)]
        sides = ["left", "right"] if o.hand == "auto" else [o.hand]
        if o.skeleton == "tf":
            return [(s, rn.openni_frame(s, "elbow"), rn.openni_frame(s, "hand")) for s in sides]
        return [(s, _marker_frame(s, "elbow"), _marker_frame(s, "hand")) for s in sides]

    def add_markers(self, msg: Any, topic: str) -> None:
        o = self.o
        ids: dict[tuple[str, str], int] = {}
        for side in ("left", "right"):
            for joint in ("elbow", "hand"):
                ids[side, joint] = AZURE_KINECT_JOINTS[side, joint]
        if o.elbow_marker is not None:
            ids = {k: v for k, v in ids.items() if k[1] != "elbow"} | {
                (s, "elbow"): o.elbow_marker for s in ("left", "right")
            }
        if o.hand_marker is not None:
            ids = {k: v for k, v in ids.items() if k[1] != "hand"} | {
                (s, "hand"): o.hand_marker for s in ("left", "right")
            }
        by_body: dict[int, dict[int, Any]] = {}
        for m in msg.markers:
            if int(m.action) != 0:  # DELETE / DELETEALL
                continue
            by_body.setdefault(int(m.id) // 100, {})[int(m.id) % 100] = m
        if not by_body:
            return
        body = by_body[min(by_body)]  # the first tracked person
        types = None
        for (side, joint), jid in ids.items():
            m = body.get(jid)
            if m is None:
                continue
            if types is None:
                from jarvis_mj.ros.messages import typestore

                types = typestore().types
            p = m.pose.position
            tr = types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](x=p.x, y=p.y, z=p.z),
                rotation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            )
            frame = str(m.header.frame_id).lstrip("/")
            if not frame:
                raise BagError(
                    f"{topic}: marker {int(m.id)} has no header.frame_id; accepted: the frame its pose is in"
                )
            self.tf.add_transform(
                frame, _marker_frame(side, joint), tr, ns_from_stamp(m.header.stamp), False
            )
            self.skeleton_seen = True

    # -- when a frame can be finished ---------------------------------------------------------
    def ready(self, p: _Pending, log_ns: int, final: bool) -> bool:
        """A frame is finished once every joint has a sample at or after its stamp, or no
        later sample could still bridge to it (the log is ``max_gap`` past it), or the bag
        ended."""
        if final or log_ns > p.log_ns + self.max_gap_ns:
            return True
        for _, elbow, hand in self.joint_frames():
            newest = [self.tf.newest_stamp(f) for f in (elbow, hand)]
            if all(n is not None and n >= p.stamp_ns for n in newest):
                return True
        return False

    def _skeleton(self, stamp_ns: int, world: str) -> tuple[Skeleton, str]:
        stamp_s = stamp_ns * 1e-9
        found: list[tuple[str, np.ndarray, np.ndarray]] = []
        half = self.max_gap_ns // 2
        for side, elbow_f, hand_f in self.joint_frames():
            try:
                pts = [self._joint(world, f, stamp_ns, half) for f in (elbow_f, hand_f)]
            except TfError:
                continue
            found.append((side, pts[0], pts[1]))
        if not found:
            nan = np.full(3, np.nan)
            return Skeleton(nan, nan, stamp_s), "-"
        if len(found) > 1:
            base = self._base(stamp_ns)
            ref = np.zeros(3) if base is None else base[:3, 3]
            found.sort(key=lambda f: float(np.linalg.norm(f[2] - ref)))
        side, elbow, hand = found[0]
        return Skeleton(elbow, hand, stamp_s), side

    def _joint(self, world: str, frame: str, stamp_ns: int, max_age_ns: int) -> np.ndarray:
        """The joint frame's origin in the world at the stamp, bridging at most ``max_gap``."""
        before, after = self.tf.bracket(frame, stamp_ns)
        if before is not None and after is not None and before != stamp_ns:
            if after - before > self.max_gap_ns:
                raise TfError(f"{frame}: no sample within the gap at {stamp_ns * 1e-9:.3f} s")
        return self.tf.lookup(world, frame, stamp_ns, max_age_ns)[:3, 3]

    def _base(self, stamp_ns: int) -> np.ndarray | None:
        try:
            return self.tf.lookup(self.o.world_frame, self.o.base_frame, stamp_ns, self.max_gap_ns)
        except TfError:
            return None

    def finish(self, p: _Pending) -> BagFrame:
        import time

        t0 = time.perf_counter()
        try:
            world_from_camera = self.tf.lookup(
                self.o.world_frame, p.frame_id, p.stamp_ns, self.max_gap_ns
            )
        except TfError as exc:
            raise BagError(
                f"image {p.index} (frame {p.frame_id!r}, {p.stamp_ns * 1e-9:.3f} s): no camera pose "
                f"in --world-frame {self.o.world_frame!r}: {exc}"
            ) from None
        skeleton, side = self._skeleton(p.stamp_ns, self.o.world_frame)
        frame = DepthFrame(p.depth, p.intrinsics, world_from_camera, p.stamp_ns * 1e-9)
        read_s = p.read_s + time.perf_counter() - t0
        return BagFrame(
            index=p.index,
            stamp_ns=p.stamp_ns,
            frame=frame,
            skeleton=skeleton,
            side=side,
            joints=self.joints.nearest(p.stamp_ns),
            base=self._base(p.stamp_ns),
            read_ms=read_s * 1e3,
        )


def read_frames(
    path: Path | str,
    options: BagOptions | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> Iterator[BagFrame]:
    """The bag's depth frames with their skeleton and joint state (see the module docstring);
    ``on_warning`` hears of what was read around (images before any camera info, a bag read
    by a forward scan because its index is lost).

    Raises:
        BagError: a topic missing or of the wrong type, an unknown encoding, no camera info, no
            skeleton ever, a camera pose TF cannot give, image stamps that go back in time.
        BagTruncated: the bag ends inside a record (after the frames read before it).
    """
    import time

    o = options or BagOptions()
    path = Path(path)
    source = _Source(path)
    if source.scanned and on_warning is not None:
        on_warning(f"{path}: the MCAP has no index or footer (cut short?): read from the start")
    try:
        have = source.topics
        depth_topic = _pick_topic(have, o.depth_topic, IMAGE_TYPE, "--depth-topic", rn.DEPTH_TOPIC)
        sibling = depth_topic.rsplit("/", 1)[0] + "/camera_info"
        info_topic = _pick_topic(
            have, o.camera_info_topic, CAMERA_INFO_TYPE, "--camera-info-topic", sibling
        )
        markers_topic = None
        if o.skeleton == "markers":
            markers_topic = _pick_topic(
                have, o.markers_topic, MARKERS_TYPE, "--markers-topic", "/body_tracking_data"
            )
        wanted = {depth_topic, info_topic, rn.TF_TOPIC, rn.TF_STATIC_TOPIC, rn.JOINT_STATES_TOPIC}
        if markers_topic is not None:
            wanted.add(markers_topic)
        state = _Reader(o)
        skeleton_frames = {f for _, elbow, hand in state.joint_frames() for f in (elbow, hand)}
        index = 0
        last_log = 0
        messages = source.messages(wanted)
        while True:
            try:
                item = next(messages)
            except StopIteration:
                break
            except BagError:
                raise
            except Exception as exc:  # rosbags' reader errors, a scan's end, struct, zstd, EOF
                while state.pending:
                    yield state.finish(state.pending.popleft())
                why = getattr(exc, "why", None) or f"{type(exc).__name__}: {exc}"
                raise BagTruncated(
                    f"{path}: the bag is damaged or truncated after {index} images (log time "
                    f"{last_log * 1e-9:.3f} s: {why}); the {index} images before it were read"
                ) from None
            topic, msgtype, log_ns, raw = item
            last_log = log_ns
            t0 = time.perf_counter()
            try:
                msg = source.deserialize(raw, msgtype)
            except Exception as exc:
                raise BagError(
                    f"{topic}: a {msgtype} message at log time {log_ns * 1e-9:.3f} s "
                    f"does not deserialize ({type(exc).__name__}: {exc})"
                ) from None
            if topic == depth_topic:
                stamp = ns_from_stamp(msg.header.stamp)
                if state.last_stamp is not None and stamp < state.last_stamp:
                    raise BagError(
                        f"{topic}: image {index} is stamped {stamp * 1e-9:.3f} s, "
                        f"{(state.last_stamp - stamp) * 1e-9:.3f} s before the image before it; "
                        "accepted: stamps that never go back (a bag of several recordings? split it)"
                    )
                state.last_stamp = stamp
                if state.camera_info is None:
                    state.frames_without_info += 1
                else:
                    depth = depth_from_image(msg, topic)
                    k = state.camera_info
                    if depth.shape != (k.height, k.width):
                        raise BagError(
                            f"{topic}: image {index} is {depth.shape[1]} x {depth.shape[0]}, its "
                            f"camera info ({info_topic}) {k.width} x {k.height}; they must match"
                        )
                    frame_id = str(msg.header.frame_id).lstrip("/")
                    if not frame_id:
                        raise BagError(
                            f"{topic}: image {index} has no header.frame_id; accepted: the camera's optical frame"
                        )
                    state.pending.append(
                        _Pending(index, log_ns, stamp, frame_id, depth, k, time.perf_counter() - t0)
                    )
                index += 1
            elif topic == info_topic:
                state.camera_info = intrinsics_from_camera_info(msg, topic)
            elif topic in (rn.TF_TOPIC, rn.TF_STATIC_TOPIC):
                state.tf.add(msg, static=topic == rn.TF_STATIC_TOPIC)
                if o.skeleton == "tf" and any(
                    str(ts.child_frame_id).lstrip("/") in skeleton_frames for ts in msg.transforms
                ):
                    state.skeleton_seen = True
            elif topic == markers_topic:
                state.add_markers(msg, topic)
            elif topic == rn.JOINT_STATES_TOPIC:
                state.joints.add(
                    ns_from_stamp(msg.header.stamp),
                    {str(n): float(v) for n, v in zip(msg.name, msg.position, strict=False)},
                )
            while state.pending and state.ready(state.pending[0], log_ns, final=False):
                yield state.finish(state.pending.popleft())
        while state.pending:
            yield state.finish(state.pending.popleft())
        if index == 0:
            raise BagError(f"{depth_topic}: no image in the bag")
        if state.camera_info is None:
            raise BagError(
                f"{info_topic}: no CameraInfo in the bag; perception needs the camera's intrinsics"
            )
        if state.frames_without_info and on_warning is not None:
            on_warning(
                f"{depth_topic}: the first {state.frames_without_info} images came before any "
                f"CameraInfo on {info_topic} and were skipped"
            )
        if not state.skeleton_seen:
            names = sorted(skeleton_frames)
            what = f"TF frames {names}" if o.skeleton == "tf" else f"markers on {markers_topic}"
            raise BagError(
                f"the skeleton was never seen: no {what}; accepted: --skeleton tf with "
                "--elbow-frame/--hand-frame, or --skeleton markers"
            )
    finally:
        source.close()
