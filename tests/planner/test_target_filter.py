import numpy as np

from planner import GraspTargetFilter
from planner.rotations import angle_between


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_converges_and_smooths() -> None:
    f = GraspTargetFilter(tau_s=0.1)
    f.update(np.zeros(3), np.eye(3), 0.01)
    target_p, target_r = np.array([0.1, 0.0, 0.0]), _rot_z(0.5)
    f.update(target_p, target_r, 0.01)
    assert f.position is not None and 0.0 < f.position[0] < 0.02  # one step: ~10 %
    for _ in range(200):
        f.update(target_p, target_r, 0.01)
    assert np.allclose(f.position, target_p, atol=1e-6)
    assert f.rotation is not None and angle_between(f.rotation, target_r) < 1e-6


def test_sign_flip_of_normal_is_the_same_grasp() -> None:
    f = GraspTargetFilter(tau_s=0.1)
    f.update(np.zeros(3), np.eye(3), 0.01)
    flipped = np.diag([-1.0, -1.0, 1.0])  # x and y reversed: 180° about z
    for _ in range(50):
        f.update(np.zeros(3), flipped, 0.01)
    assert f.rotation is not None and angle_between(f.rotation, np.eye(3)) < 1e-9


def test_latched_ignores_updates_and_reset() -> None:
    f = GraspTargetFilter(tau_s=0.0)
    f.update(np.zeros(3), np.eye(3), 0.01)
    f.latched = True
    f.update(np.ones(3), np.eye(3), 0.01)
    assert np.allclose(f.position, 0.0)
    f.reset()
    assert not f.valid and not f.latched
