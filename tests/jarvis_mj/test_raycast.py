"""The window ray cast with its static cache and bounding-box culling gives the same distances,
bit for bit, as one ``mj_multiRay`` of every ray against every seen geom."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jarvis_mj.episode.loop import build_episode
from jarvis_mj.sim.raycast import WindowCaster, ray_directions
from jarvis_mj.sim.sensors import world_from_optical


def _plain(ep, **kw) -> WindowCaster:  # type: ignore[no-untyped-def]
    cam = ep.camera
    geomgroup = kw.pop("geomgroup", cam._geomgroup)
    return WindowCaster(
        ep.model, geomgroup, cam._rays_optical, cam.intrinsics, cam.far_m, cache=False, **kw
    )


@pytest.fixture(scope="module")
def episode():  # type: ignore[no-untyped-def]
    return build_episode("nominal", 3, sensing="window")


def test_cached_cast_equals_one_cast_of_everything_through_an_approach(episode) -> None:  # type: ignore[no-untyped-def]
    ep = episode
    cam, plain = ep.camera, _plain(ep)
    assert cam._caster.split
    compared = with_robot = 0
    step = 0
    while ep.data.time < 5.5 and not ep.scorer.done:  # the gripper reaches the board by ~5 s
        if step % ep.steps_per_cycle == 0:
            ep.cycle()
            if ep.last_window is not None:
                pose = world_from_optical(ep.data, cam._cam_id)
                a = plain.distances(ep.data, pose, ep.last_window)
                b = cam._caster.distances(ep.data, pose, ep.last_window)
                np.testing.assert_array_equal(a, b)
                compared += 1
                moving = cam._caster._moving_mask(ep.data, pose, ep.last_window)
                with_robot += bool(moving.mean() > 0.3)
        ep.world.step()
        ep.scorer.on_step()
        step += 1
    assert compared > 60 and with_robot > 10, (compared, with_robot)


def test_a_moved_camera_recasts_the_static_cell(episode) -> None:  # type: ignore[no-untyped-def]
    ep = episode
    cam, plain = ep.camera, _plain(ep)
    pose = world_from_optical(ep.data, cam._cam_id)
    window = (150, 330, 240, 420)
    groups = ep.model.geom_group.copy()
    np.testing.assert_array_equal(
        plain.distances(ep.data, pose, window), cam._caster.distances(ep.data, pose, window)
    )
    np.testing.assert_array_equal(ep.model.geom_group, groups)  # hidden only during the cast
    bumped = pose.copy()
    bumped[:3, :3] = Rotation.from_rotvec([0.0, 0.05, 0.02]).as_matrix() @ pose[:3, :3]
    bumped[:3, 3] += [0.02, -0.01, 0.0]
    a = plain.distances(ep.data, bumped, window)
    np.testing.assert_array_equal(a, cam._caster.distances(ep.data, bumped, window))
    assert not np.array_equal(a, plain.distances(ep.data, pose, window))


def test_without_an_unseen_group_every_ray_is_cast(episode) -> None:  # type: ignore[no-untyped-def]
    ep = episode
    cam = ep.camera
    every = np.ones(6, dtype=np.uint8)
    caster = WindowCaster(ep.model, every, cam._rays_optical, cam.intrinsics, cam.far_m)
    assert not caster.split
    pose = world_from_optical(ep.data, cam._cam_id)
    window = (100, 200, 250, 400)
    np.testing.assert_array_equal(
        caster.distances(ep.data, pose, window),
        _plain(ep, geomgroup=every).distances(ep.data, pose, window),
    )


def test_a_pixels_direction_does_not_depend_on_its_batch() -> None:
    rng = np.random.default_rng(7)
    cols, rows = np.meshgrid(np.arange(64), np.arange(48))
    rays = np.stack([(cols - 31.5) / 50.0, (rows - 23.5) / 50.0, np.ones((48, 64))], axis=-1)
    for _ in range(50):
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        whole = ray_directions(rays.reshape(-1, 3), pose).reshape(48, 64, 3)
        r, c = rng.integers(0, 48, 17), rng.integers(0, 64, 17)
        np.testing.assert_array_equal(ray_directions(rays[r, c], pose), whole[r, c])
        np.testing.assert_allclose(whole, rays @ pose[:3, :3].T, rtol=0, atol=1e-15)
