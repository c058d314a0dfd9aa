"""Scene assembly: models compile warning-free and step under random controls (Menagerie style)."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.scene import (
    BoardConfig,
    CameraConfig,
    SceneConfig,
    SceneNames,
    build_physics,
    build_planning_model,
    robot_spec,
)
from models import scene_xml
from planner import RobotNames

SCENES = {
    "default": SceneConfig(),
    "round": SceneConfig(board=BoardConfig(shape="round", length_m=0.09)),
    "L": SceneConfig(board=BoardConfig(shape="L", length_m=0.14, width_m=0.12)),
    "small": SceneConfig(board=BoardConfig(length_m=0.06, width_m=0.06)),
    "large": SceneConfig(board=BoardConfig(length_m=0.16, width_m=0.16)),
}


def _step_random(model: mujoco.MjModel, seed: int = 0) -> mujoco.MjData:
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    while data.time < 0.1:
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    return data


@pytest.mark.parametrize("name", sorted(SCENES))
def test_physics_scene_steps_without_warnings(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = build_physics(SCENES[name]).compile()
    data = _step_random(model)
    assert all(w.number == 0 for w in data.warning), [
        (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(data.warning) if w.number
    ]
    assert np.all(np.isfinite(data.qpos))


def test_planning_model_steps_without_warnings() -> None:
    model = build_planning_model()
    data = _step_random(model)
    assert all(w.number == 0 for w in data.warning)
    pn = RobotNames()
    for geom in (pn.forearm_geom, pn.hand_geom):
        g = model.geom(geom)
        # mink's CollisionAvoidanceLimit drops pairs that could not collide.
        assert g.contype[0] and g.conaffinity[0]
    assert model.nmocap == 2
    assert "human" not in " ".join(model.body(i).name for i in range(model.nbody))


def test_planning_model_keeps_what_collides_or_is_seen_and_poses_it_as_the_robot() -> None:
    """The planning model drops the Menagerie's visual-only geoms and their meshes (a copy of it
    is made twice an episode); every robot geom that collides or that a depth sensor sees is
    kept, in its body, with its shape, posed exactly as in the full robot model, and the
    bodies keep their masses."""
    model = build_planning_model()
    full = robot_spec().compile()
    robot = RobotNames().robot_prefix

    def wanted(m: mujoco.MjModel, g: int) -> bool:
        return bool(m.geom_contype[g] or m.geom_conaffinity[g] or m.geom_group[g] in (0, 1, 3))

    assert not [g for g in range(model.ngeom) if model.geom_group[g] == 2]
    assert model.nmeshvert < full.nmeshvert / 5  # most vertices were the visual meshes'
    pairs = []  # (geom in full, the same geom in the planning model)
    for b in range(1, full.nbody):
        body = model.body(robot + full.body(b).name).id
        assert model.body_mass[body] == full.body_mass[b]
        mine = [g for g in range(full.ngeom) if full.geom_bodyid[g] == b and wanted(full, g)]
        theirs = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        assert len(mine) == len(theirs), full.body(b).name
        pairs += list(zip(mine, theirs, strict=True))
    assert len(pairs) >= 20
    for a, b in pairs:
        assert full.geom_type[a] == model.geom_type[b]
        np.testing.assert_array_equal(full.geom_size[a], model.geom_size[b])
    rng = np.random.default_rng(3)
    d_full, d_plan = mujoco.MjData(full), mujoco.MjData(model)
    assert model.nq == full.nq  # the planning model adds only mocap bodies to the robot
    base_f, base_p = 1, model.body(robot + full.body(1).name).id
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, full.nq)
        d_full.qpos[:], d_plan.qpos[:] = q, q
        mujoco.mj_kinematics(full, d_full)
        mujoco.mj_kinematics(model, d_plan)
        # The robot stands at the configured base pose in the planning model: in the base's
        # frame every kept geom is where it is in the full model.
        rf, rp = d_full.xmat[base_f].reshape(3, 3), d_plan.xmat[base_p].reshape(3, 3)
        for a, b in pairs:
            np.testing.assert_allclose(
                rf.T @ (d_full.geom_xpos[a] - d_full.xpos[base_f]),
                rp.T @ (d_plan.geom_xpos[b] - d_plan.xpos[base_p]),
                atol=1e-12,
            )


def test_scene_xml_composes_the_menagerie_parts() -> None:
    model = mujoco.MjModel.from_xml_path(str(scene_xml()))
    data = _step_random(model)
    assert all(w.number == 0 for w in data.warning)
    assert model.body("human/hand") and model.body("board/board")


def test_robot_is_the_unmodified_menagerie_arm_with_gripper() -> None:
    model = build_physics().compile()
    names = SceneNames()
    for j in names.arm_joints:
        assert model.joint(j)
    assert model.site(names.pinch_site)
    assert model.opt.impratio == 10.0
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.key("robot/home")


def test_board_mass_and_weld() -> None:
    model = build_physics().compile()
    names = SceneNames()
    board = model.body(names.board_body)
    assert board.mass[0] == pytest.approx(0.030, rel=1e-6)
    eq = model.equality(names.board_weld)
    assert model.eq_type[eq.id] == mujoco.mjtEq.mjEQ_WELD
    data = model.eq_data[eq.id]
    assert np.linalg.norm(data[6:10]) == pytest.approx(1.0)  # an explicit relative pose


def test_camera_is_kinect_like() -> None:
    cfg = CameraConfig()
    model = build_physics(SceneConfig(camera=cfg)).compile()
    cam = model.camera(SceneNames().camera)
    fy = 0.5 * 480 / np.tan(np.radians(cam.fovy[0]) / 2)
    assert fy == pytest.approx(525.0, rel=1e-4)
    dist = np.linalg.norm(np.subtract(cfg.target, cfg.pos))
    assert 1.0 <= dist <= 2.0


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: BoardConfig(shape="hexagon"), "board.shape"),
        (lambda: BoardConfig(length_m=0.5), "board.length_m"),
        (lambda: CameraConfig(pos=(0, 0)), "camera.pos"),
        (lambda: SceneConfig(timestep_s=0.1), "timestep_s"),
    ],
)
def test_bad_config_names_the_field(make, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        make()
