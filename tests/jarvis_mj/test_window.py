"""The one pixel-window check (``jarvis_mj.window``), shared by the simulated camera and the
robot's self-filter."""

from __future__ import annotations

import numpy as np
import pytest

from jarvis_mj.errors import ConfigError
from jarvis_mj.window import checked_window


def test_a_window_in_the_image_comes_back_as_ints() -> None:
    got = checked_window(np.array([0, 480, 10.0, 640]), 480, 640)
    assert got == (0, 480, 10, 640) and all(type(v) is int for v in got)


@pytest.mark.parametrize("window", [(0, 0, 0, 5), (5, 4, 0, 5), (0, 481, 0, 5), (-1, 5, 0, 5)])
def test_an_empty_or_outside_window_names_the_image(window: tuple[int, ...]) -> None:
    with pytest.raises(ConfigError, match="window must lie in the 480 x 640 image"):
        checked_window(window, 480, 640)


@pytest.mark.parametrize("window", [None, (1, 2, 3), ("a", 1, 2, 3)])
def test_a_malformed_window_names_the_expected_form(window: object) -> None:
    with pytest.raises(ConfigError, match=r"window must be \(row0, row1, col0, col1\)"):
        checked_window(window, 480, 640)


def test_the_camera_and_the_self_filter_share_the_check() -> None:
    from jarvis_mj.robot import self_filter
    from jarvis_mj.sim import sensors

    assert sensors.checked_window is self_filter.checked_window is checked_window
