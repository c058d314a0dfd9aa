"""ROS 2 bags in and out (issue 32): ``jarvis-mj perceive`` on the committed test bags (MCAP
``32FC1``, SQLite ``16UC1``), the round trip of an exported episode, a body tracker's marker
skeleton, ``eval --mcap-failures``, and bad bags (one clear line, what was read kept)."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from jarvis_mj.cli import main
from jarvis_mj.episode.loop import build_episode
from jarvis_mj.errors import ConfigError
from jarvis_mj.ros import names as rn
from jarvis_mj.ros.bag import AZURE_KINECT_JOINTS, BagOptions, read_frames
from jarvis_mj.ros.export import BagWriter, McapRecorder
from jarvis_mj.ros.messages import BagError, image_msg, stamp_from_ns, typestore
from jarvis_mj.ros.perceive import BagPerception

DATA = Path(__file__).resolve().parents[1] / "data" / "ros"
MCAP_32 = DATA / "nominal_seed0_32fc1.mcap"
SQLITE_16 = DATA / "nominal_seed0_16uc1"
GOLDEN = DATA / "nominal_seed0_perception.jsonl"

Rewrite = Callable[[str, Any, int], Iterable[tuple[str, Any, int]]]


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _rewrite(dst: Path, change: Rewrite, src: Path = MCAP_32) -> Path:
    """A copy of a bag with each message passed through ``change`` (topic, message, log
    time) -> the messages to write instead."""
    from rosbags.highlevel import AnyReader

    out = BagWriter(dst)
    with AnyReader([src], default_typestore=typestore()) as reader:
        for conn, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            for topic, m, t in change(conn.topic, msg, log_ns):
                out.write(topic, m, t)
    out.close()
    return dst


def _perceive(bag: Path, tmp_path: Path, *flags: str) -> tuple[int, list[dict[str, Any]]]:
    out = tmp_path / f"{bag.name}.jsonl"
    rc = main(["perceive", str(bag), "--json", str(out), *flags])
    return rc, _lines(out) if out.exists() else []


# -- the committed test bags ------------------------------------------------------------------
def test_the_committed_bags_are_small_and_hold_both_encodings() -> None:
    size = MCAP_32.stat().st_size + sum(p.stat().st_size for p in SQLITE_16.iterdir())
    assert size < 5_000_000
    for bag, encoding in ((MCAP_32, "32FC1"), (SQLITE_16, "16UC1")):
        from rosbags.highlevel import AnyReader

        with AnyReader([bag], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if c.topic == rn.DEPTH_TOPIC]
            encodings = {
                reader.deserialize(raw, c.msgtype).encoding for c, _, raw in reader.messages(conns)
            }
        assert encodings == {encoding}, bag


@pytest.mark.parametrize("bag", [MCAP_32, SQLITE_16], ids=["mcap-32FC1", "sqlite-16UC1"])
def test_perceive_on_the_committed_bags_finds_the_episodes_grasps(
    bag: Path, tmp_path: Path
) -> None:
    rrd = tmp_path / "p.rrd"
    rc, got = _perceive(bag, tmp_path, "--rrd", str(rrd))
    golden = _lines(GOLDEN)
    assert rc == 0 and len(got) == len(golden) == 30
    assert [g["stamp_s"] for g in got] == pytest.approx([g["stamp_s"] for g in golden], abs=1e-9)
    # The episode's own perception of these frames (its filters warm, its own RANSAC stream):
    # the bag's reader gives the same statuses and grasps within millimetres.
    assert sum(a["status"] == b["status"] for a, b in zip(got, golden, strict=True)) >= 27
    d = [
        np.linalg.norm(np.subtract(a["grasp"]["position"], b["grasp"]))
        for a, b in zip(got, golden, strict=True)
        if a["grasp"] and b["grasp"]
    ]
    assert len(d) >= 27 and float(np.median(d)) < 0.002 and max(d) < 0.01
    assert all(g["side"] == "right" for g in got)
    assert any(g["self_mask_px"] for g in got)  # the robot's own pixels found near the board
    assert rrd.stat().st_size > 100_000


# -- the round trip -------------------------------------------------------------------------------
def test_an_exported_episode_perceives_as_the_episode_did(tmp_path: Path) -> None:
    """Same frames, same statuses, the same grasp frames and self masks, frame by frame."""
    seed = 4
    episode = build_episode("nominal", seed)
    seen: list[tuple[float, Any, Any]] = []
    update = episode.perceiver.update

    def recorded(frame, skeleton, self_mask=None):  # type: ignore[no-untyped-def]
        result = update(frame, skeleton, self_mask=self_mask)
        seen.append((frame.stamp_s, result, None if self_mask is None else self_mask.copy()))
        return result

    episode.perceiver.update = recorded  # type: ignore[method-assign]
    bag = tmp_path / "episode.mcap"
    assert episode.run(McapRecorder(bag)).outcome == "success"
    # The episode's RANSAC stream (build_episode's fourth child of the seed's generator).
    rng = np.random.default_rng(seed).spawn(5)[3]
    run = BagPerception(bag, config=episode.perceiver.config, rng=rng)
    got = list(run.run())
    assert len(got) == len(seen) > 150
    statuses = {r.status.value for _, r, _ in seen}
    assert {"ok", "hand_not_offered"} <= statuses
    for (stamp, want, want_mask), (bf, result, mask) in zip(seen, got, strict=True):
        assert bf.frame.stamp_s == pytest.approx(stamp, abs=1e-9)
        assert result.status == want.status, stamp
        assert (mask is None) == (want_mask is None) and (
            mask is None or np.array_equal(mask, want_mask)
        )
        if want.grasp is not None:
            assert result.grasp is not None
            assert np.allclose(result.grasp.position, want.grasp.position, atol=1e-9)
            assert np.allclose(result.grasp.rotation, want.grasp.rotation, atol=1e-9)
        if want.forearm is not None:
            assert result.forearm is not None
            assert np.allclose(result.forearm.p0, want.forearm.p0, atol=1e-9)
            assert np.allclose(result.forearm.p1, want.forearm.p1, atol=1e-9)
    assert run.summary.self_filter and run.summary.frames == len(seen)


def test_an_exported_episode_has_the_topics_a_real_cell_publishes(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    with AnyReader([MCAP_32], default_typestore=typestore()) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        static = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages(
                [c for c in reader.connections if c.topic == "/tf_static"]
            )
        ]
        joints = next(
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages(
                [c for c in reader.connections if c.topic == "/joint_states"]
            )
        )
    assert topics == {
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/camera/depth/image_raw": "sensor_msgs/msg/Image",
        "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
        "/jarvis/perception/markers": "visualization_msgs/msg/MarkerArray",
        "/jarvis/grasp_pose": "geometry_msgs/msg/PoseStamped",
        "/jarvis/tcp_target": "geometry_msgs/msg/PoseStamped",
        "/jarvis/perception/status": "std_msgs/msg/String",
    }
    pairs = {(t.header.frame_id, t.child_frame_id) for m in static for t in m.transforms}
    assert pairs == {
        ("world", "base_link"),
        ("world", "camera_link"),
        ("camera_link", "camera_depth_optical_frame"),
    }
    assert list(joints.name) == list(rn.JOINT_NAMES)


# -- a body tracker's markers -----------------------------------------------------------------------
def _as_markers(topic: str, msg: Any, log_ns: int) -> Iterable[tuple[str, Any, int]]:
    """The TF skeleton as the Azure Kinect driver's MarkerArray (body 1; ids body*100 + joint)."""
    if topic != "/tf" or not any(t.child_frame_id.endswith("_1") for t in msg.transforms):
        yield topic, msg, log_ns
        return
    t = typestore().types
    from jarvis_mj.ros.export import _marker

    markers = []
    for ts in msg.transforms:
        side, joint, _ = ts.child_frame_id.split("_")
        pose = np.eye(4)
        tr = ts.transform.translation
        pose[:3, 3] = (tr.x, tr.y, tr.z)
        m = _marker(2, 100 + AZURE_KINECT_JOINTS[side, joint], 0, ns="body", pose=pose)
        m.header = t["std_msgs/msg/Header"](stamp=ts.header.stamp, frame_id=ts.header.frame_id)
        markers.append(m)
    yield "/body_tracking_data", t["visualization_msgs/msg/MarkerArray"](markers=markers), log_ns


def test_a_marker_skeleton_reads_as_the_tf_one(tmp_path: Path) -> None:
    bag = _rewrite(tmp_path / "markers.mcap", _as_markers)
    tf_frames = list(read_frames(MCAP_32))
    marker_frames = list(read_frames(bag, BagOptions(skeleton="markers")))
    assert len(marker_frames) == len(tf_frames) == 30
    for a, b in zip(tf_frames, marker_frames, strict=True):
        assert np.allclose(a.skeleton.hand, b.skeleton.hand, atol=1e-12)
        assert np.allclose(a.skeleton.elbow, b.skeleton.elbow, atol=1e-12)
        assert b.side == a.side == "right"
    rc, got = _perceive(bag, tmp_path, "--skeleton", "markers")
    assert rc == 0 and sum(g["status"] == "ok" for g in got) >= 27


def test_named_frames_and_a_missing_skeleton(tmp_path: Path) -> None:
    frames = list(
        read_frames(MCAP_32, BagOptions(elbow_frame="right_elbow_1", hand_frame="right_hand_1"))
    )
    assert all(f.skeleton.tracked for f in frames)
    with pytest.raises(
        BagError,
        match=r"the skeleton was never seen: no TF frames \['left_elbow_1', 'left_hand_1'\]",
    ):
        list(read_frames(MCAP_32, BagOptions(hand="left")))


# -- eval --mcap-failures ---------------------------------------------------------------------------
def test_eval_writes_a_bag_of_each_failed_episode(tmp_path: Path) -> None:
    short = tmp_path / "short.toml"
    short.write_text('name = "short"\ntime_limit_s = 1.0\n')  # no handover fits in 1 s
    out = tmp_path / "failures"
    rc = main(
        ["eval", "--scenario", str(short), "--episodes", "1", "--workers", "1",
         "--json", str(tmp_path / "r.jsonl"), "--mcap-failures", str(out), "--no-progress"]
    )  # fmt: skip
    (record,) = _lines(tmp_path / "r.jsonl")
    assert rc == 0 and record["outcome"] == "timeout"
    assert record["mcap"] == str(out / "short_seed0.mcap")
    frames = list(read_frames(record["mcap"]))
    assert len(frames) == 30  # 1 s at the camera's 30 Hz


# -- bad bags ---------------------------------------------------------------------------------------
def _drop(topic_to_drop: str) -> Rewrite:
    def change(topic: str, msg: Any, log_ns: int) -> Iterable[tuple[str, Any, int]]:
        if topic != topic_to_drop:
            yield topic, msg, log_ns

    return change


def _error(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], *flags: str
) -> tuple[str, list[dict[str, Any]]]:
    rc, got = _perceive(bag, tmp_path, *flags)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    return err[-1], got


def test_a_missing_topic_names_it_and_the_topics_there_are(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line, _ = _error(MCAP_32, tmp_path, capsys, "--depth-topic", "/camera/aligned_depth/image_raw")
    assert "--depth-topic /camera/aligned_depth/image_raw: no such topic in the bag" in line
    assert "['/camera/depth/image_raw']" in line
    line, _ = _error(MCAP_32, tmp_path, capsys, "--depth-topic", "/tf")
    assert (
        "--depth-topic /tf: the topic is tf2_msgs/msg/TFMessage, not sensor_msgs/msg/Image" in line
    )


def test_no_camera_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = _rewrite(tmp_path / "noinfo.mcap", _drop(rn.CAMERA_INFO_TOPIC))
    line, got = _error(bag, tmp_path, capsys)
    assert "no sensor_msgs/msg/CameraInfo topic" in line and not got
    line, _ = _error(bag, tmp_path, capsys, "--camera-info-topic", "/camera/depth/image_raw")
    assert "is sensor_msgs/msg/Image, not sensor_msgs/msg/CameraInfo" in line


def test_an_unknown_encoding(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def rgb(topic: str, msg: Any, log_ns: int) -> Iterable[tuple[str, Any, int]]:
        if topic == rn.DEPTH_TOPIC:
            msg.encoding = "rgb8"
        yield topic, msg, log_ns

    line, _ = _error(_rewrite(tmp_path / "rgb.mcap", rgb), tmp_path, capsys)
    assert (
        "/camera/depth/image_raw: image encoding 'rgb8' is not a depth encoding; accepted: 16UC1"
        in line
    )


def test_a_skeleton_never_seen(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line, got = _error(_rewrite(tmp_path / "noskel.mcap", _drop(rn.TF_TOPIC)), tmp_path, capsys)
    assert (
        "the skeleton was never seen: no TF frames ['left_elbow_1', 'left_hand_1', 'right_elbow_1', 'right_hand_1']"
        in line
    )
    assert len(got) == 30 and {g["status"] for g in got} == {"no_skeleton"}  # the frames are kept


def test_a_clock_that_jumps_back_keeps_the_frames_before(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    count = [0]

    def jump(topic: str, msg: Any, log_ns: int) -> Iterable[tuple[str, Any, int]]:
        if topic == rn.DEPTH_TOPIC:
            count[0] += 1
            if count[0] == 21:
                msg.header.stamp = stamp_from_ns(500_000_000)  # 0.5 s, after 2.6 s
        yield topic, msg, log_ns

    line, got = _error(_rewrite(tmp_path / "jump.mcap", jump), tmp_path, capsys)
    assert "/camera/depth/image_raw: image 20 is stamped 0.500 s" in line
    assert "stamps that never go back" in line
    assert len(got) == 20  # every frame before the jump was perceived and written


def test_a_truncated_bag_keeps_what_was_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "cut.mcap"
    data = MCAP_32.read_bytes()
    bag.write_bytes(data[: int(0.6 * len(data))])
    line, got = _error(bag, tmp_path, capsys)
    assert "the bag is damaged or truncated after" in line and "were read" in line
    assert 5 <= len(got) < 30
    golden = _lines(GOLDEN)
    assert [g["stamp_s"] for g in got] == pytest.approx([g["stamp_s"] for g in golden[: len(got)]])


def test_not_a_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    line, _ = _error(junk, tmp_path, capsys)
    assert "cannot open as a ROS 2 bag" in line and "accepted: a rosbag2 folder" in line
    line, _ = _error(tmp_path / "nowhere.db3", tmp_path, capsys)
    assert "no such bag" in line


def test_mismatched_camera_info_and_bad_flags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def small(topic: str, msg: Any, log_ns: int) -> Iterable[tuple[str, Any, int]]:
        if topic == rn.DEPTH_TOPIC:
            msg = image_msg(np.ones((240, 320), np.float32), 0, rn.OPTICAL_FRAME)
        yield topic, msg, log_ns

    line, _ = _error(_rewrite(tmp_path / "small.mcap", small), tmp_path, capsys)
    assert (
        "image 0 is 320 x 240, its camera info (/camera/depth/camera_info) 640 x 480; they must match"
        in line
    )
    line, _ = _error(MCAP_32, tmp_path, capsys, "--elbow-frame", "x")
    assert "--elbow-frame and --hand-frame go together" in line
    line, _ = _error(MCAP_32, tmp_path, capsys, "--world-frame", "map")
    assert "no camera pose in --world-frame 'map'" in line


def test_the_bag_writer_refuses_an_existing_path(tmp_path: Path) -> None:
    target = tmp_path / "x.mcap"
    target.write_bytes(b"")
    with pytest.raises(ConfigError, match="exists already"):
        BagWriter(target)


def test_rerun_s_mcap_loader_reads_an_exported_episode(tmp_path: Path) -> None:
    """Rerun's own MCAP loader (the ``rerun`` CLI of rerun-sdk) finds no issue in the bag and
    decodes its depth images, camera info and transforms."""
    import subprocess
    import sys

    rerun = Path(sys.executable).parent / "rerun"
    check = subprocess.run(
        [rerun, "mcap", "check", MCAP_32], capture_output=True, text=True, check=True
    )
    assert "/camera/depth/image_raw" in check.stdout and "Issues" in check.stdout
    rows = [
        line.split()
        for line in check.stdout.splitlines()
        if line.strip().startswith(("ok", "warn", "error"))
    ]
    assert rows and all(r[0] == "ok" for r in rows), check.stdout
    rrd = tmp_path / "converted.rrd"
    subprocess.run([rerun, "mcap", "convert", MCAP_32, "-o", rrd], capture_output=True, check=True)
    printed = subprocess.run(
        [rerun, "rrd", "print", rrd], capture_output=True, text=True, check=True
    ).stdout
    for archetype in ("DepthImage", "Pinhole", "Transform3D"):
        assert archetype in printed, archetype
