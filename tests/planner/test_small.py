"""planner.small: the same bits as the numpy functions it stands for."""

from __future__ import annotations

import numpy as np

from planner.small import cross3, norm, percentile


def test_norm_matches_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 3, 6, 9):
        for _ in range(200):
            x = rng.normal(size=n) * 10.0 ** rng.integers(-6, 3)
            assert norm(x) == float(np.linalg.norm(x))
            assert isinstance(norm(x), float)
    view = rng.normal(size=(4, 3))[:, 1]  # strided
    assert norm(view) == float(np.linalg.norm(view))
    f32 = rng.normal(size=3).astype(np.float32)
    assert norm(f32) == float(np.linalg.norm(f32))


def test_cross3_matches_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(2)
    for _ in range(300):
        m = rng.normal(size=(3, 3))
        a, b = m[:, 0], m[:, 2]  # strided columns, as tcp_rotation passes them
        assert cross3(a, b).tobytes() == np.cross(a, b).tobytes()


def test_percentile_matches_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 20, 21, 101, 400, 1000):
        for q in (0.0, 5.0, 50.0, 95.0, 100.0, 37.5):
            for _ in range(20):
                x = rng.normal(size=n) * 0.1
                if n > 3:
                    x[rng.integers(n)] = x[0]  # ties
                assert percentile(x, q) == float(np.percentile(x, q))
    x = np.array([0.3, np.nan, 0.1, 0.2])
    assert np.isnan(percentile(x, 5.0))
    x32 = rng.normal(size=50).astype(np.float32)
    assert percentile(x32, 5.0) == float(np.percentile(x32, 5.0))
