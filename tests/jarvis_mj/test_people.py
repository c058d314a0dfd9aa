"""A population of people: scaled bodies, handedness, person-relative offers, redraws."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from jarvis_mj.config.scenario import load_scenario
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.body import DRILLIS_CONTINI, HANDEDNESS, human_spec, model_handedness
from jarvis_mj.sim.human import (
    MIN_FORWARD_FRAC,
    HumanBehaviour,
    HumanScript,
    offer_problem,
    place_board_in_hand,
)
from jarvis_mj.sim.scene import HumanConfig, SceneConfig, SceneNames, build_person_check
from jarvis_mj.sim.sensors import SkeletonNoise, SkeletonTracker
from models import human_xml

NAMES = SceneNames()


def _posed(stature: float, side: str = "right") -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = human_spec(stature, side).compile()  # type: ignore[arg-type]
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # arms hanging straight (all joints at 0)
    return model, data


@pytest.mark.parametrize("stature", [1.50, 1.72, 1.95])
def test_scaled_bodies_match_drillis_and_contini(stature: float) -> None:
    """Landmarks of the compiled model, standing with the arms hanging, are at Winter's
    (2009, Fig. 4.1) fractions of stature within 0.3 % of H (the figure's own rounding)."""
    model, d = _posed(stature)
    h, f = stature, DRILLIS_CONTINI
    shoulder, elbow = d.site("shoulder").xpos, d.site("elbow").xpos
    wrist = d.xpos[model.body("hand").id]
    tol = 0.003 * h
    assert shoulder[2] == pytest.approx(f["shoulder_height"] * h, abs=tol)
    assert elbow[2] == pytest.approx(f["elbow_height"] * h, abs=tol)
    assert wrist[2] == pytest.approx(f["wrist_height"] * h, abs=tol)
    assert np.linalg.norm(shoulder - elbow) == pytest.approx(f["upper_arm_length"] * h, abs=1e-9)
    assert np.linalg.norm(elbow - wrist) == pytest.approx(f["forearm_length"] * h, abs=1e-9)
    # Shoulder joints a biacromial width apart; the head's crown at the stature.
    idle = d.xpos[model.body("idle_arm").id]
    assert abs(idle[1] - shoulder[1]) == pytest.approx(f["shoulder_width"] * h, abs=1e-9)
    head = model.geom("head_geom")
    assert d.geom_xpos[head.id][2] + head.size[0] == pytest.approx(h, abs=1e-9)
    assert d.geom_xpos[head.id][2] - head.size[0] == pytest.approx(f["chin_height"] * h, abs=1e-9)
    legs = model.geom("legs_geom")
    assert 2 * legs.size[1] == pytest.approx(f["hip_width"] * h, abs=1e-9)
    assert 2 * legs.size[2] == pytest.approx(f["hip_height"] * h, abs=1e-9)


def test_hand_has_a_palm_thumb_and_four_fingers_pinching_the_board() -> None:
    model = build_person_check(SceneConfig(human=HumanConfig(stature_m=1.72))).compile()
    hand = model.body("human/hand").id
    names = {model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] == hand}
    for part in ("palm", "thumb", "thumb_base", "index", "middle", "ring", "little"):
        assert f"human/{part}_geom" in names
    data = mujoco.MjData(model)
    script = HumanScript(model, HumanBehaviour(offer_reach_frac=0.87))
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    data.qpos[qadr] = script.q_offer
    place_board_in_hand(model, data, NAMES)
    mujoco.mj_kinematics(model, data)
    board = model.body("board/board").id
    normal = data.xmat[board].reshape(3, 3)[:, 2]
    origin = data.xpos[board]

    def side(geom: str) -> float:  # signed height of a geom's centre over the board plane
        return float(normal @ (data.geom_xpos[model.geom(f"human/{geom}").id] - origin))

    assert side("thumb_geom") > 0  # thumb on top
    for finger in ("index_geom", "fingers_geom", "middle_geom", "ring_geom", "little_geom"):
        assert side(finger) < 0, finger  # index and the curled fingers under the board
    assert side("palm_geom") < 0


@pytest.mark.parametrize("stature", [1.55, 1.9])
def test_left_handed_person_is_the_mirror_image(stature: float) -> None:
    mr, dr = _posed(stature, "right")
    ml, dl = _posed(stature, "left")
    mirror = np.array([1.0, -1.0, 1.0])
    for site in ("shoulder", "elbow", "hand", "grip", "idle_hand", "head"):
        np.testing.assert_allclose(dl.site(site).xpos, dr.site(site).xpos * mirror, atol=1e-9)
    # The same joint angles give the mirrored pose.
    q = np.array([0.8, 0.3, -0.4, 1.2, 0.3, -0.2, 0.1])
    for m, d in ((mr, dr), (ml, dl)):
        d.qpos[:7] = q
        mujoco.mj_kinematics(m, d)
    for site in ("elbow", "hand", "grip"):
        np.testing.assert_allclose(dl.site(site).xpos, dr.site(site).xpos * mirror, atol=1e-9)
    assert model_handedness(ml) == "left" and model_handedness(mr) == "right"
    assert dl.site("shoulder").xpos[1] > 0  # the offering arm on the person's left


def test_default_person_is_unchanged() -> None:
    default = human_spec().compile()
    original = mujoco.MjSpec.from_file(str(human_xml())).compile()
    assert default.ngeom == original.ngeom and default.nbody == original.nbody
    np.testing.assert_array_equal(default.geom_size, original.geom_size)
    np.testing.assert_array_equal(default.body_pos, original.body_pos)
    assert model_handedness(default) == "right"


@pytest.mark.parametrize("side", HANDEDNESS)
def test_tracker_reports_the_offering_arm(side: str) -> None:
    """The skeleton tracker reports the arm that holds the board, left for a left-hander."""
    cfg = SceneConfig(human=HumanConfig(stature_m=1.65, handedness=side))  # type: ignore[arg-type]
    model = build_person_check(cfg).compile()
    data = mujoco.MjData(model)
    script = HumanScript(model, HumanBehaviour(offer_reach_frac=0.87))
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    data.qpos[qadr] = script.q_offer
    place_board_in_hand(model, data, NAMES)
    mujoco.mj_kinematics(model, data)
    tracker = SkeletonTracker(model, SkeletonNoise(jitter_m=0.0, latency_frames=0))
    skel = tracker.read(data, np.random.default_rng(0))
    assert tracker.arm == side
    np.testing.assert_allclose(skel.hand, data.site("human/hand").xpos)
    np.testing.assert_allclose(skel.elbow, data.site("human/elbow").xpos)
    # In the person's frame (facing -x in world, so the person's left is world -y): the
    # reported elbow is on the offering side, the other arm's elbow on the other.
    left_of_person = float(skel.elbow[1]) < 0
    assert left_of_person == (side == "left")
    assert (float(data.site("human/idle_elbow").xpos[1]) < 0) != left_of_person
    # and the hand is the one holding the board
    board = data.xpos[model.body("board/board").id]
    assert np.linalg.norm(skel.hand - board) < 0.15


@pytest.mark.parametrize("reach,height,lateral", [(0.8, -0.65, 0.35), (0.95, -0.4, 0.1)])
def test_person_relative_offer_is_where_it_says(
    reach: float, height: float, lateral: float
) -> None:
    cfg = SceneConfig(human=HumanConfig(stature_m=1.6, handedness="left", yaw_rad=math.pi - 0.3))
    model = build_person_check(cfg).compile()
    b = HumanBehaviour(offer_reach_frac=reach, offer_height_frac=height, offer_lateral_frac=lateral)
    script = HumanScript(model, b)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    shoulder = data.site("human/shoulder").xpos
    rel = (script.offer_hand_pos - shoulder) / script.arm_length_m
    assert np.linalg.norm(rel) == pytest.approx(reach, abs=1e-9)
    assert rel[2] == pytest.approx(height, abs=1e-9)
    assert rel @ script.medial == pytest.approx(lateral, abs=1e-9)
    assert script.offer_error_m < 0.01  # reachable by construction
    assert offer_problem(model, b) is None


def test_impossible_offer_fractions_are_rejected_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="offer_reach_frac"):
        HumanBehaviour(offer_reach_frac=0.5, offer_height_frac=-0.5, offer_lateral_frac=0.1)
    assert HumanBehaviour(offer_reach_frac=0.5, offer_height_frac=-0.4).offer_forward_frac >= (
        MIN_FORWARD_FRAC
    )


def test_scenario_with_unreachable_corner_is_rejected_at_load(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bad.toml"
    path.write_text(
        'name = "bad"\n[human]\noffer_reach_frac = 0.9\n[randomize]\n'
        '"human.offer_reach_frac" = [0.6, 0.9]\n"human.offer_height_frac" = [-0.6, -0.3]\n'
        '"human.offer_lateral_frac" = [0.0, 0.3]\n'
    )
    with pytest.raises(ConfigError, match="offer_reach_frac"):
        load_scenario(path)


def test_peak_hand_speed_is_the_drawn_one() -> None:
    model = build_person_check(SceneConfig(human=HumanConfig(stature_m=1.8))).compile()
    b = HumanBehaviour(offer_reach_frac=0.85, reach_peak_speed_m_s=0.9, start_delay_s=0.0)
    script = HumanScript(model, b)
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    dt, prev, peak = 0.002, None, 0.0
    for t in np.arange(0.0, script.reach_duration_s + 0.1, dt):
        data.qpos[qadr] = script.targets(float(t))
        mujoco.mj_kinematics(model, data)
        p = data.site("human/hand").xpos.copy()
        if prev is not None:
            peak = max(peak, float(np.linalg.norm(p - prev)) / dt)
        prev = p
    assert peak == pytest.approx(0.9, rel=0.02)
    assert 0.3 < script.reach_duration_s < 3.0


def test_sway_moves_the_hand_by_millimetres_and_starts_at_rest() -> None:
    model = build_person_check(SceneConfig(human=HumanConfig(stature_m=1.7))).compile()
    base = HumanBehaviour(offer_reach_frac=0.87, start_delay_s=0.0, reach_duration_s=1.0)
    sway = HumanBehaviour(
        offer_reach_frac=0.87,
        start_delay_s=0.0,
        reach_duration_s=1.0,
        sway_amplitude_m=(0.005, 0.0),
        sway_phase_rad=(1.0, 0.0),
    )
    a, b = HumanScript(model, base), HumanScript(model, sway)
    np.testing.assert_allclose(a.targets(0.0), b.targets(0.0))
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    moves = []
    for t in np.arange(1.0, 5.0, 0.05):
        pts = []
        for s in (a, b):
            data.qpos[qadr] = s.targets(float(t))
            mujoco.mj_kinematics(model, data)
            pts.append(data.site("human/hand").xpos.copy())
        moves.append(float(np.linalg.norm(pts[1] - pts[0])))
    assert 0.007 < max(moves) < 0.0115  # peak-to-peak of a 5 mm sine, sin(phase) offset


def test_people_scenario_draws_the_population_reproducibly() -> None:
    sc = load_scenario("people")
    specs = [sc.sample(np.random.default_rng(seed).spawn(5)[0]) for seed in range(12)]
    again = [sc.sample(np.random.default_rng(seed).spawn(5)[0]) for seed in range(3)]
    assert specs[:3] == again
    statures = [s.scene.human.stature_m for s in specs]
    assert all(1.5 <= h <= 1.95 for h in statures)  # type: ignore[operator]
    assert {s.scene.human.handedness for s in specs} == {"left", "right"}
    assert "people" in load_scenario("random").mix


def test_unrealisable_world_offer_is_redrawn_not_a_crash(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A world-coordinate offer out of some drawn person's reach is redrawn from the stream."""
    path = tmp_path / "far.toml"
    path.write_text(
        'name = "far"\n[human]\noffer_hand_pos = [0.66, 0.08, 1.08]\n[randomize]\n'
        '"scene.human.base_xy" = [[1.0, -0.1], [1.35, 0.1]]\n'
    )
    sc = load_scenario(path)
    for seed in range(6):
        spec = sc.sample(np.random.default_rng(seed))
        assert spec.scene.human.base_xy[0] < 1.2  # a person 1.2 m+ away cannot reach it
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    assert sc.sample(rng_a) == sc.sample(rng_b)


def test_withheld_board_needs_no_reachable_offer() -> None:
    cfg = SceneConfig(human=HumanConfig(base_xy=(1.4, 0.0)))
    model = build_person_check(cfg).compile()
    assert offer_problem(model, HumanBehaviour(withhold=True, releases=False)) is None
    assert "reach" in str(offer_problem(model, HumanBehaviour()))


def test_bad_human_config_names_the_field() -> None:
    with pytest.raises(ConfigError, match="handedness"):
        HumanConfig(handedness="both")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="stature_m"):
        HumanConfig(stature_m=2.5)
    with pytest.raises(ConfigError, match="sway_amplitude_m"):
        HumanBehaviour(sway_amplitude_m=(0.1, 0.0))
