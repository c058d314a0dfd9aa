import math

import numpy as np
from scipy.spatial.transform import Rotation

from planner.rotations import angle_between, mat_to_quat, quat_to_mat, slerp


def test_roundtrip_and_slerp_properties() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = Rotation.random(2, random_state=rng).as_matrix()
        assert np.allclose(quat_to_mat(mat_to_quat(a)), a, atol=1e-9)
        total = angle_between(a, b)
        half = slerp(a, b, 0.5)
        assert math.isclose(angle_between(a, half), total / 2, abs_tol=1e-6)
        assert math.isclose(angle_between(half, b), total / 2, abs_tol=1e-6)
        assert np.allclose(slerp(a, b, 0.0), a) and np.allclose(slerp(a, b, 1.0), b)
