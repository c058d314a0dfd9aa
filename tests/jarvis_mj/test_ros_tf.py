"""The TF buffer (jarvis_mj.ros.tf): chains through static and timed edges, interpolation,
the limits of extrapolation, and the errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jarvis_mj.ros.messages import matrix_from_transform, transform_msg, typestore
from jarvis_mj.ros.tf import TfBuffer, TfError

S = 1_000_000_000  # ns a second


def _pose(rng: np.random.Generator) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.normal(size=3)
    return m


def _add(buf: TfBuffer, parent: str, child: str, m: np.ndarray, ns: int, static: bool) -> None:
    msg = typestore().types["tf2_msgs/msg/TFMessage"](
        transforms=[transform_msg(parent, child, m, ns)]
    )
    buf.add(msg, static=static)


def test_a_chain_through_static_and_timed_edges_composes_in_order() -> None:
    rng = np.random.default_rng(0)
    world_base, base_cam, cam_hand, world_other = (_pose(rng) for _ in range(4))
    buf = TfBuffer()
    _add(buf, "world", "base", world_base, 0, static=True)
    _add(buf, "/base", "cam", base_cam, 0, static=True)  # a leading slash is the same frame
    _add(buf, "cam", "hand", cam_hand, 5 * S, static=False)
    _add(buf, "world", "other", world_other, 0, static=True)
    got = buf.lookup("world", "hand", 5 * S)
    assert np.allclose(got, world_base @ base_cam @ cam_hand, atol=1e-12)
    # Between two branches: other_from_hand = inv(world_from_other) @ world_from_hand.
    got = buf.lookup("other", "hand", 5 * S)
    assert np.allclose(
        got, np.linalg.inv(world_other) @ world_base @ base_cam @ cam_hand, atol=1e-12
    )
    assert np.allclose(
        buf.lookup("hand", "world", 5 * S) @ buf.lookup("world", "hand", 5 * S),
        np.eye(4),
        atol=1e-12,
    )
    assert buf.frames == {"world", "base", "cam", "hand", "other"}


def test_between_two_samples_translation_is_linear_and_rotation_slerped() -> None:
    buf = TfBuffer()
    a, b = np.eye(4), np.eye(4)
    b[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    b[:3, 3] = (1.0, 2.0, 0.0)
    _add(buf, "world", "hand", a, 1 * S, static=False)
    _add(buf, "world", "hand", b, 2 * S, static=False)
    mid = buf.lookup("world", "hand", 1 * S + S // 4)
    assert np.allclose(mid[:3, 3], (0.25, 0.5, 0.0))
    angle = Rotation.from_matrix(mid[:3, :3]).as_euler("xyz", degrees=True)
    assert np.allclose(angle, (0.0, 0.0, 22.5))
    assert np.allclose(buf.lookup("world", "hand", 2 * S), b)  # an exact stamp is that sample
    assert buf.bracket("hand", 1 * S + 1) == (1 * S, 2 * S)
    assert buf.bracket("hand", 2 * S) == (2 * S, None)


def test_past_the_newest_sample_only_within_max_age_and_never_before_the_first() -> None:
    buf = TfBuffer()
    m = np.eye(4)
    _add(buf, "world", "hand", m, 1 * S, static=False)
    assert np.allclose(buf.lookup("world", "hand", 1 * S + S // 20, max_age_ns=S // 10), m)
    with pytest.raises(TfError, match=r"world -> hand: the newest transform is 0\.200 s older"):
        buf.lookup("world", "hand", 1 * S + S // 5, max_age_ns=S // 10)
    with pytest.raises(TfError, match="no transform at or before"):
        buf.lookup("world", "hand", S // 2)


def test_a_newer_static_transform_replaces_the_old_one() -> None:
    buf = TfBuffer()
    a, b = np.eye(4), np.eye(4)
    b[:3, 3] = (0.0, 0.0, 0.01)  # a corrected calibration
    _add(buf, "world", "cam", a, 0, static=True)
    _add(buf, "world", "cam", b, 3 * S, static=True)
    assert np.allclose(buf.lookup("world", "cam", 1 * S), b)


def test_errors_name_the_frames() -> None:
    buf = TfBuffer()
    _add(buf, "world", "cam", np.eye(4), 0, static=True)
    _add(buf, "odom", "hand", np.eye(4), 0, static=True)
    with pytest.raises(
        TfError, match=r"no TF path from 'hand' to 'world' \(frames seen: cam, hand, odom, world\)"
    ):
        buf.lookup("world", "hand", 0)
    with pytest.raises(TfError, match="would close a loop"):
        _add(buf, "cam", "world", np.eye(4), 0, static=True)
    with pytest.raises(TfError, match="two different frame names"):
        _add(buf, "a", "a", np.eye(4), 0, static=True)


def test_a_zero_quaternion_is_refused() -> None:
    t = typestore().types
    tr = t["geometry_msgs/msg/Transform"](
        translation=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        rotation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=0.0),
    )
    with pytest.raises(ValueError, match="quaternion must be non-zero"):
        matrix_from_transform(tr)
