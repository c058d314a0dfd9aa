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
