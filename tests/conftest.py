"""Test-wide setup: headless rendering must be chosen before mujoco is first imported; the
regression batch (marked ``slow``) is collected first."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The ``slow`` tests (the regression batch, minutes on every core) first: under xdist
    (``-n``, pyproject.toml's addopts) one worker starts it at once and the others run the
    rest of the suite beside it, stealing that worker's queue (``--dist worksteal``), instead of
    the suite ending on it alone. The others keep their order (a stable sort)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
