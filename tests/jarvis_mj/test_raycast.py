"""The window ray cast with its static cache and bounding-box culling gives the same distances,
bit for bit, as one ``mj_multiRay`` of every ray against every seen geom."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jarvis_mj.episode.loop import build_episode
from jarvis_mj.sim.raycast import WindowCaster, ray_directions
from jarvis_mj.sim.sensors import pixel_rays, world_from_optical
from perception import CameraIntrinsics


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


# -- the compiled pass (jarvis_mj.sim._raycast_kernels) ----------------------------------------

_EVERY_TYPE = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.08 0 0  0 0.08 0  0 0 0.08"/>
    <mesh name="prism" vertex="-.03 -.03 -.02 .03 -.03 -.02 0 .04 -.02 -.03 -.03 .02 .03 -.03 .02 0 .04 .02"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 .1" group="0"/>
    <camera name="cam" pos="0 0 1.2" xyaxes="1 0 0 0 1 0" fovy="60"/>
    <body name="a" pos="0 0 .3"><freejoint/>
      <geom type="sphere" size=".05" pos="-.15 0 0" group="1"/>
      <geom type="capsule" size=".03 .06" pos="0 .15 0" euler="30 20 0" group="1"/>
      <geom type="ellipsoid" size=".06 .03 .04" pos=".15 0 0" euler="0 40 10" group="1"/>
      <geom type="cylinder" size=".04 .05" pos="0 -.15 0" euler="70 0 30" group="1"/>
      <geom type="box" size=".04 .02 .05" pos=".15 .15 .02" euler="10 50 5" group="1"/>
      <geom type="mesh" mesh="tet" pos="-.15 -.15 0" euler="20 30 40" group="1"/>
      <geom type="mesh" mesh="prism" pos="-.15 .15 .05" euler="-20 10 60" group="1"/>
      <geom type="box" size=".03 .03 .03" pos="0 0 .1" group="1" rgba="1 0 0 0"/>
      <geom type="box" size=".2 .2 .01" pos="0 0 -.1" group="4"/>
    </body>
  </worldbody>
</mujoco>
"""


def _small_scene():  # type: ignore[no-untyped-def]
    import mujoco

    from jarvis_mj.sim.sensors import camera_intrinsics

    model = mujoco.MjModel.from_xml_string(_EVERY_TYPE)
    data = mujoco.MjData(model)
    k = camera_intrinsics(model, "cam", 160, 120)
    cols, rows = np.meshgrid(np.arange(160), np.arange(120))
    rays = np.stack([(cols - k.cx) / k.fx, (rows - k.cy) / k.fy, np.ones((120, 160))], axis=-1)
    groups = np.array([1, 1, 0, 1, 0, 0], dtype=np.uint8)
    return model, data, k, rays, groups


def test_every_geom_type_is_cast_as_mj_multiray_casts_it() -> None:
    import mujoco

    model, data, k, rays, groups = _small_scene()
    fast = WindowCaster(model, groups, rays, k, 50.0)
    plain = WindowCaster(model, groups, rays, k, 50.0, cache=False)
    assert fast.compiled
    rng = np.random.default_rng(3)
    cam = model.camera("cam").id
    hits = np.zeros(model.ngeom, dtype=bool)
    for _ in range(40):
        data.qpos[:3] = rng.uniform([-0.15, -0.15, 0.1], [0.15, 0.15, 0.6])
        data.qpos[3:7] = Rotation.from_rotvec(rng.normal(size=3)).as_quat(scalar_first=True)
        mujoco.mj_forward(model, data)
        pose = world_from_optical(data, cam)
        window = (0, 120, 0, 160)
        a, b = plain.distances(data, pose, window), fast.distances(data, pose, window)
        np.testing.assert_array_equal(a >= 0, b >= 0)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
        # which geoms the rays hit (to know that every type was reached)
        rr, cc = np.mgrid[0:120, 0:160]
        dirs = ray_directions(rays[rr.ravel(), cc.ravel()], pose)
        gid = np.empty(dirs.shape[0], dtype=np.int32)
        dist = np.empty(dirs.shape[0])
        mujoco.mj_multiRay(model, data, pose[:3, 3].copy(), dirs.ravel(), groups, 1, -1, gid, dist, None, dirs.shape[0], 50.0)  # fmt: skip
        hits[gid[gid >= 0]] = True
    types = {int(model.geom_type[g]) for g in np.flatnonzero(hits)}
    assert {2, 3, 4, 5, 6, 7} <= types, types  # sphere, capsule, ellipsoid, cylinder, box, mesh
    assert not hits[8] and not hits[9]  # the transparent box and the unseen group's


def test_a_mesh_at_the_camera_plane_is_cast_by_mj_multiray(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import mujoco

    from jarvis_mj.sim import raycast

    model, data, k, rays, groups = _small_scene()
    data.qpos[:3] = [0.0, 0.0, 0.4]
    mujoco.mj_forward(model, data)
    pose = world_from_optical(data, model.camera("cam").id)
    plain = WindowCaster(model, groups, rays, k, 50.0, cache=False)
    expected = plain.distances(data, pose, (10, 110, 20, 150))
    calls = []
    real = WindowCaster._cast_one

    def spy(self, *args):  # type: ignore[no-untyped-def]
        calls.append(args[3])
        return real(self, *args)

    monkeypatch.setattr(WindowCaster, "_cast_one", spy)
    monkeypatch.setattr(raycast, "_NEAR_M", 5.0)  # every vertex "too near": the fallback
    fast = WindowCaster(model, groups, rays, k, 50.0)
    got = fast.distances(data, pose, (10, 110, 20, 150))
    assert sorted(calls) == sorted(int(g) for g in fast._meshes)
    np.testing.assert_array_equal(expected, got)
    np.testing.assert_array_equal(
        model.geom_group, mujoco.MjModel.from_xml_string(_EVERY_TYPE).geom_group
    )


def test_the_compiled_pass_equals_the_multiray_pass_through_an_approach(episode) -> None:  # type: ignore[no-untyped-def]
    ep = episode
    cam = ep.camera
    multi = WindowCaster(
        ep.model, cam._geomgroup, cam._rays_optical, cam.intrinsics, cam.far_m, compiled=False
    )
    assert cam._caster.compiled and not multi.compiled
    pose = world_from_optical(ep.data, cam._cam_id)
    for window in [(150, 330, 240, 420), (0, 480, 0, 640), (200, 210, 300, 301)]:
        np.testing.assert_array_equal(
            multi.distances(ep.data, pose, window), cam._caster.distances(ep.data, pose, window)
        )


def test_the_kernels_geom_types_are_mujocos(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import mujoco

    from jarvis_mj.sim import _raycast_kernels as kernels

    g = mujoco.mjtGeom
    names = ("SPHERE", "CAPSULE", "ELLIPSOID", "CYLINDER", "BOX", "MESH")
    assert [getattr(kernels, n) for n in names] == [int(getattr(g, f"mjGEOM_{n}")) for n in names]
    # A moving geom of a type the kernels do not know leaves the moving geoms to mj_multiRay.
    model, _data, k, rays, groups = _small_scene()
    monkeypatch.setattr(kernels, "TYPES", (kernels.SPHERE, kernels.BOX))
    caster = WindowCaster(model, groups, rays, k, 50.0)
    assert caster.split and not caster.compiled


_EDGE_CASES = """
<mujoco>
  <worldbody>
    <camera name="cam" pos="0 0 0" xyaxes="1 0 0 0 1 0" fovy="90"/>
    <geom type="plane" size="9 9 .1" pos="0 0 -8" group="0"/>
    <body name="far" pos="2.2 2.2 -2.2"><freejoint/>
      <geom name="far_sphere" type="sphere" size=".3" group="1"/>
    </body>
    <body name="near" pos="0 0 -1"><freejoint/>
      <geom name="near_box" type="box" size=".1 .1 .1" group="1"/>
      <geom name="near_ball" type="sphere" size=".1" pos=".3 0 0" group="1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _edge_scene(xml: str = _EDGE_CASES):  # type: ignore[no-untyped-def]
    import mujoco

    from jarvis_mj.sim.sensors import camera_intrinsics

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    k = camera_intrinsics(model, "cam", 80, 80)
    cols, rows = np.meshgrid(np.arange(80), np.arange(80))
    rays = np.stack([(cols - k.cx) / k.fx, (rows - k.cy) / k.fy, np.ones((80, 80))], axis=-1)
    groups = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)
    pose = world_from_optical(data, model.camera("cam").id)
    return model, data, k, rays, groups, pose


def test_geoms_beyond_the_cutoff_and_in_unseen_groups_are_not_cast() -> None:
    model, data, k, rays, groups, pose = _edge_scene()
    window = (0, 80, 0, 80)
    # the far sphere lies beyond a 3.5 m cutoff by its bounding sphere, but off-axis its
    # hits have z-depths under 3.5 m: mj_multiRay drops it, so must the compiled pass
    plain = WindowCaster(model, groups, rays, k, 3.5, cache=False)
    fast = WindowCaster(model, groups, rays, k, 3.5)
    assert fast.compiled
    np.testing.assert_array_equal(
        plain.distances(data, pose, window), fast.distances(data, pose, window)
    )
    # a moving geom put in a group the camera does not see, after the casters were made
    plain = WindowCaster(model, groups, rays, k, 50.0, cache=False)
    fast = WindowCaster(model, groups, rays, k, 50.0)
    before = fast.distances(data, pose, window)
    model.geom_group[model.geom("near_box").id] = 4
    try:
        a, b = plain.distances(data, pose, window), fast.distances(data, pose, window)
    finally:
        model.geom_group[model.geom("near_box").id] = 1
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, before)


def test_non_colliding_seen_geoms_and_other_rays_leave_the_cast_to_mj_multiray() -> None:
    xml = _EDGE_CASES.replace(
        'name="near_ball" type="sphere"',
        'name="near_ball" type="sphere" contype="0" conaffinity="0"',
    )
    model, data, k, rays, groups, pose = _edge_scene(xml)
    caster = WindowCaster(model, groups, rays, k, 50.0)
    assert caster.split and not caster.compiled  # mj_multiRay culls such a geom by its body
    np.testing.assert_array_equal(
        WindowCaster(model, groups, rays, k, 50.0, cache=False).distances(
            data, pose, (0, 80, 0, 80)
        ),
        caster.distances(data, pose, (0, 80, 0, 80)),
    )
    model, data, k, rays, groups, pose = _edge_scene()
    bent = rays.copy()
    bent[..., 0] += 1e-3 * bent[..., 1]  # not one x per column: not a pinhole's rays
    assert not WindowCaster(model, groups, bent, k, 50.0).compiled


def test_a_tangent_ray_hits_as_in_mujoco() -> None:
    import mujoco

    from jarvis_mj.sim import _raycast_kernels as kernels

    pos, mat, size = np.zeros(3), np.eye(3).ravel(), np.array([1.0, 0.5, 0.0])
    lp, lv = np.empty(3), np.empty(3)
    for kind, v in [(kernels.SPHERE, [0.0, 1.0, 0.0]), (kernels.CAPSULE, [0.0, 0.0, 1.0])]:
        o, d = np.array([1.0, -5.0, 0.0]), np.array(v)
        if kind == kernels.CAPSULE:
            o = np.array([1.0, 0.0, -5.0])
        want = mujoco.mju_rayGeom(pos, mat, size, o, d, kind)
        got = kernels._ray_primitive.py_func(kind, pos, mat, size, o, d, lp, lv)
        assert got == want, (kind, got, want)


def test_pixel_rays_are_shared_read_only_and_through_the_pixel_centres() -> None:
    k = CameraIntrinsics(fx=500.0, fy=480.0, cx=159.5, cy=119.5, width=320, height=240)
    rays = pixel_rays(k)
    assert rays.shape == (240, 320, 3) and not rays.flags.writeable
    assert pixel_rays(CameraIntrinsics(**vars(k))) is rays  # one array per camera and process
    v, u = 17, 301
    np.testing.assert_array_equal(rays[v, u], [(u - 159.5) / 500.0, (v - 119.5) / 480.0, 1.0])
    other = pixel_rays(
        CameraIntrinsics(fx=500.0, fy=480.0, cx=160.0, cy=119.5, width=320, height=240)
    )
    assert other is not rays and other[0, 0, 0] == -160.0 / 500.0
