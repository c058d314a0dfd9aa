"""planner.small: the same bits as the numpy functions it stands for."""

from __future__ import annotations

import numpy as np

from planner.small import clip, norm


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


def test_clip_matches_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    lo, hi = np.full(6, -1.0), np.full(6, 1.0)
    for _ in range(200):
        x = rng.normal(size=6) * 2.0
        got, want = clip(x, lo, hi), np.clip(x, lo, hi)
        assert got.tobytes() == want.tobytes()
    x = np.array([-0.0, 0.0, np.nan, -np.inf, np.inf, 0.5])
    assert clip(x, lo, hi).tobytes() == np.clip(x, lo, hi).tobytes()
