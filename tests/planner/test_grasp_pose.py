import numpy as np
import pytest
from handoff_sim import grasp_rotation
from scipy.spatial.transform import Rotation

from jarvis_mj.sim.scene import SceneConfig, build_planning_model
from planner import GripperAxes, grasp_tcp_pose, gripper_axes, pregrasp_position, tcp_rotation
from planner.rotations import angle_between

AXES = GripperAxes(closing=1, approach=2, approach_sign=1.0)


def test_axes_read_from_the_model() -> None:
    model = build_planning_model(SceneConfig())
    axes = gripper_axes(
        model,
        "robot/gripper/pinch",
        "robot/gripper/left_pad",
        "robot/gripper/right_pad",
        "robot/gripper/base",
    )
    assert axes == AXES  # 2F-85: pads across site y, fingers point along site +z


@pytest.mark.parametrize("tilt", [-30.0, 0.0, 30.0])
def test_tcp_rotation_axes(tilt: float) -> None:
    g = grasp_rotation(np.array([-1.0, -0.3, 0.1]), tilt)
    rot = tcp_rotation(g, AXES)
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[:, 2], -g[:, 2])  # approach toward the human
    assert np.isclose(abs(rot[:, 1] @ g[:, 0]), 1.0)  # fingers close along the normal


def test_picks_the_symmetric_twin_closer_to_reference() -> None:
    g = grasp_rotation(np.array([-1.0, 0.0, 0.0]))
    a = tcp_rotation(g, AXES)
    twin = a @ np.diag([-1.0, -1.0, 1.0])
    rng = np.random.default_rng(1)
    for _ in range(20):
        ref = Rotation.random(random_state=rng).as_matrix()
        chosen = tcp_rotation(g, AXES, ref)
        assert angle_between(chosen, ref) <= min(angle_between(a, ref), angle_between(twin, ref))


def test_grasp_and_pregrasp_positions() -> None:
    g = grasp_rotation(np.array([-1.0, 0.0, 0.0]))
    p = np.array([0.6, 0.0, 1.1])
    pose = grasp_tcp_pose(p, g, 0.02, AXES)
    assert np.allclose(pose[:3, 3], [0.62, 0.0, 1.1])  # 2 cm past the edge, into the board
    assert np.allclose(pregrasp_position(p, g, 0.1), [0.5, 0.0, 1.1])
