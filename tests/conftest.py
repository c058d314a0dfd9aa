"""Test-wide setup: headless rendering must be chosen before mujoco is first imported; the
regression batch (marked ``slow``) is collected first."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The ``slow`` tests (the regression batch, minutes on every core) first: under xdist
    (``-n``, pyproject.toml's addopts, ``--dist loadgroup``) its worker starts it at once and
    runs the rest of its group (test_signals) after it, while the other workers take the other
    tests one at a time, instead of the suite ending on the batch alone. The others keep
    their order (a stable sort)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
