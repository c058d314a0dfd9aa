"""A person seated on a stool at the bench, and the low_offer scenario that uses one."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from jarvis_mj.config.scenario import load_scenario
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.body import (
    DRILLIS_CONTINI,
    SEATED_FRACTIONS,
    SHOE_ALLOWANCE_M,
    human_spec,
    model_posture,
    seated_dimensions,
)
from jarvis_mj.sim.human import (
    CHEST_POSE,
    HumanBehaviour,
    HumanScript,
    offer_problem,
    place_board_in_hand,
)
from jarvis_mj.sim.scene import HumanConfig, SceneConfig, SceneNames, build_person_check
from models import human_xml

NAMES = SceneNames()
BENCH_TOP_Z = 0.75  # models/jarvis_cell/cell.xml: the bench top's upper face
STATURES = [1.55, 1.72, 1.90]


def _seated(stature: float, **kw: object) -> tuple[mujoco.MjModel, mujoco.MjData]:
    cfg = SceneConfig(human=HumanConfig(stature_m=stature, posture="seated", **kw))  # type: ignore[arg-type]
    model = build_person_check(cfg).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return model, data


def _distance(model: mujoco.MjModel, data: mujoco.MjData, a: str, b: str) -> float:
    fromto = np.zeros(6)
    return mujoco.mj_geomDistance(model, data, model.geom(a).id, model.geom(b).id, 1.0, fromto)


@pytest.mark.parametrize("stature", STATURES)
def test_seated_landmarks_match_the_sitting_fractions(stature: float) -> None:
    """Seat at popliteal height + shoe allowance; shoulder (acromion) at the sitting shoulder
    height above it, the crown at the sitting height (within 0.3 % of H), the thighs' top at
    the thigh thickness; the arm's segments as long as standing."""
    model, d = _seated(stature)
    h, f = stature, SEATED_FRACTIONS
    seat = f["popliteal_height"] * h + SHOE_ALLOWANCE_M
    s = seated_dimensions(h)
    assert s.seat_height_m == pytest.approx(seat, abs=1e-12)
    shoulder = d.site("human/shoulder").xpos
    assert shoulder[2] == pytest.approx(seat + f["sitting_shoulder_height"] * h, abs=1e-9)
    assert s.drop_m == pytest.approx(DRILLIS_CONTINI["shoulder_height"] * h - shoulder[2])
    head = model.geom("human/head_geom")
    crown = d.geom_xpos[head.id][2] + head.size[0]
    assert crown == pytest.approx(seat + f["sitting_height"] * h, abs=0.003 * h)
    seat_geom = model.geom("human/stool_seat_geom")
    assert d.geom_xpos[seat_geom.id][2] + seat_geom.size[1] == pytest.approx(seat, abs=1e-9)
    legs = model.geom("human/legs_geom")
    assert d.geom_xpos[legs.id][2] - legs.size[2] == pytest.approx(seat, abs=1e-9)
    assert d.geom_xpos[legs.id][2] + legs.size[2] == pytest.approx(
        seat + f["thigh_thickness"] * h, abs=1e-9
    )
    assert 2 * legs.size[0] == pytest.approx(f["buttock_knee_length"] * h, abs=1e-9)
    shanks = model.geom("human/shanks_geom")
    assert d.geom_xpos[shanks.id][2] - shanks.size[2] == pytest.approx(0.0, abs=1e-9)
    elbow = d.site("human/elbow").xpos
    assert np.linalg.norm(shoulder - elbow) == pytest.approx(
        DRILLIS_CONTINI["upper_arm_length"] * h, abs=1e-9
    )
    assert model_posture(model) == "seated"


@pytest.mark.parametrize("stature", [1.60, 1.72, 1.90])
@pytest.mark.parametrize("side", ["right", "left"])
def test_seated_body_clears_the_bench_and_the_stool_at_rest(stature: float, side: str) -> None:
    """At the scenario's default place (torso centre 15 cm behind the bench's front edge) no
    fixed geom of the seated person or the stool is inside the bench top; the thighs pass under
    it; the hanging other arm clears the stool; the thighs rest on the seat."""
    model, d = _seated(stature, handedness=side)
    fixed = [
        model.geom(g).name
        for g in range(model.ngeom)
        if model.geom(g).name.startswith("human/")
        and model.body_weldid[model.geom_bodyid[g]] == 0
        and model.geom_contype[g]
    ]
    assert {"human/legs_geom", "human/shanks_geom", "human/stool_seat_geom"} <= set(fixed)
    for name in fixed:
        assert _distance(model, d, name, "bench_top") > 0.0, name
    legs = model.geom("human/legs_geom")
    bench = model.geom("bench_top")
    bench_underside = d.geom_xpos[bench.id][2] - bench.size[2]
    assert d.geom_xpos[legs.id][2] + legs.size[2] < bench_underside
    assert d.geom_xpos[legs.id][0] - legs.size[0] < 0.85  # the knees are under the bench top
    for arm in ("human/idle_upper_arm_geom", "human/idle_forearm_geom", "human/idle_palm_geom"):
        for stool in ("human/stool_seat_geom", "human/stool_column_geom"):
            assert _distance(model, d, arm, stool) > 0.0, (arm, stool)
    assert _distance(model, d, "human/legs_geom", "human/stool_seat_geom") == pytest.approx(
        0.0, abs=1e-6
    )
    # At the chest pose (the start of every reach) the arm is clear of the bench too.
    y = 0.22 if side == "right" else -0.22
    assert offer_problem(model, HumanBehaviour(offer_hand_pos=(0.80, y, 0.82))) is None


def test_a_short_sitter_on_a_feet_flat_stool_is_redrawn() -> None:
    """At 1.55 m the stool adjusted for flat feet puts the elbow about 8 cm below the 0.75 m
    bench top: the board held at the chest puts the forearm into the bench's edge, so the draw
    is unrealisable (low_offer redraws it) rather than simulated through the bench."""
    model, _ = _seated(1.55)
    problem = offer_problem(model, HumanBehaviour(offer_hand_pos=(0.80, 0.22, 0.82)))
    assert problem is not None and problem.startswith("at the chest") and "bench_top" in problem


def test_thighs_that_would_not_fit_under_the_bench_are_an_unrealisable_draw() -> None:
    model, _ = _seated(1.90, seat_height_m=0.65)  # thighs' top at 0.82 m: into the bench top
    problem = offer_problem(model, HumanBehaviour(offer_hand_pos=(0.80, 0.22, 0.85)))
    assert problem is not None and "legs_geom" in problem and "bench_top" in problem


def test_seated_chest_pose_keeps_the_elbow_behind_the_bench_edge() -> None:
    model, d = _seated(1.72)
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    d.qpos[qadr] = CHEST_POSE["seated"]
    mujoco.mj_kinematics(model, d)
    assert d.site("human/elbow").xpos[0] > 0.85
    script = HumanScript(model, HumanBehaviour(offer_hand_pos=(0.80, 0.22, 0.82)), NAMES)
    assert np.array_equal(script.initial_q, CHEST_POSE["seated"])


def test_the_default_and_standing_people_are_unchanged() -> None:
    """No posture given: the default person is human.xml as it is, a scaled person stands,
    with neither stool nor shanks nor a posture text."""
    plain = mujoco.MjSpec.from_file(str(human_xml())).to_xml()
    assert human_spec().to_xml() == plain
    assert human_spec(None, "right", "standing").to_xml() == plain
    assert human_spec(1.72).to_xml() == human_spec(1.72, "right", "standing").to_xml()
    model = human_spec(1.72).compile()
    names = {model.geom(g).name for g in range(model.ngeom)}
    assert not names & {"stool_seat_geom", "stool_column_geom", "shanks_geom"}
    assert model_posture(model) == "standing"
    standing = build_person_check(SceneConfig()).compile()
    script = HumanScript(standing, HumanBehaviour(), NAMES)
    assert np.array_equal(script.initial_q, CHEST_POSE["standing"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"stature_m": 1.7, "posture": "kneeling"},
            r"posture must be one of \['standing', 'seated'\]",
        ),
        ({"posture": "seated"}, "needs human.stature_m"),
        ({"stature_m": 1.7, "seat_height_m": 0.45}, "seated' only"),
        ({"stature_m": 1.7, "posture": "seated", "seat_height_m": 0.9}, r"\[0.35, 0.65\]"),
    ],
)
def test_posture_fields_are_validated(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        HumanConfig(**kwargs)  # type: ignore[arg-type]


def test_human_spec_refuses_what_it_cannot_build() -> None:
    with pytest.raises(ValueError, match=r"posture must be one of \('standing', 'seated'\)"):
        human_spec(1.7, "right", "kneeling")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs a stature_m"):
        human_spec(None, "right", "seated")
    with pytest.raises(ValueError, match="seated' only"):
        human_spec(1.7, "right", "standing", 0.45)


def test_a_scenario_file_naming_an_unknown_posture_says_what_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[scene.human]\nstature_m = 1.7\nposture = "lying"\n')
    with pytest.raises(
        ConfigError, match=r"scene.human.posture must be one of \['standing', 'seated'\]"
    ):
        load_scenario(path)


def _offer_heights(seeds: range) -> list[tuple[str, float, float, int]]:
    """(posture, palm centre above the bench top [m], distance from the target [m], bench
    contacts) for each seed's low_offer person, simulated (no robot) to 0.5 s after the reach,
    drawn from the same stream as the episode's (``default_rng(seed).spawn(5)[0]``)."""
    scenario = load_scenario("low_offer")
    out = []
    for seed in seeds:
        spec = scenario.sample(np.random.default_rng(seed).spawn(5)[0])
        model = build_person_check(spec.scene).compile()
        data = mujoco.MjData(model)
        script = HumanScript(model, spec.human, NAMES)
        qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
        act = [model.actuator(a).id for a in NAMES.human_actuators]
        data.qpos[qadr] = data.ctrl[act] = script.initial_q
        place_board_in_hand(model, data, NAMES)
        end = spec.human.start_delay_s + script.reach_duration_s + 0.5
        bench = model.geom("bench_top").id
        touches = 0
        while data.time < end:
            data.ctrl[act] = script.targets(float(data.time))
            mujoco.mj_step(model, data)
            touches += sum(
                bench in (data.contact[i].geom1, data.contact[i].geom2) for i in range(data.ncon)
            )
        hand = data.site(NAMES.hand_site).xpos
        err = float(np.linalg.norm(hand - script.offer_hand_pos))
        out.append((spec.scene.human.posture, float(hand[2]) - BENCH_TOP_Z, err, touches))
    return out


def test_low_offer_hands_span_5_to_15_cm_above_the_bench() -> None:
    """Ground truth over 40 seeds (the eval seeds 1000-1039): every hand within 5-15 cm of the
    bench top and at its target, nothing of the person or board touching the bench; seated
    people cover the band's bottom and top, both postures occur."""
    rows = _offer_heights(range(1000, 1040))
    heights = {p: [h for q, h, _, _ in rows if q == p] for p in ("seated", "standing")}
    assert len(heights["seated"]) >= 20 and len(heights["standing"]) >= 3
    assert all(0.05 - 0.003 <= h <= 0.15 + 0.003 for _, h, _, _ in rows)
    assert min(heights["seated"]) < 0.06 and max(heights["seated"]) > 0.14
    assert sum(h < 0.10 for h in heights["seated"]) >= 10  # the band's lower half, not a tail
    assert all(err < 0.005 for _, _, err, _ in rows)
    assert all(t == 0 for _, _, _, t in rows)
    assert not math.isnan(float(np.median([h for _, h, _, _ in rows])))
