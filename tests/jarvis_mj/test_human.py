"""The human script: poses from task space, smooth tracking, the cues it shows."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.human import HumanBehaviour, HumanPhase, HumanScript, place_board_in_hand
from jarvis_mj.sim.scene import SceneNames, build_physics

NAMES = SceneNames()


def _run(behaviour: HumanBehaviour, seconds: float) -> tuple[float, HumanScript, mujoco.MjData]:
    model = build_physics().compile()
    data = mujoco.MjData(model)
    script = HumanScript(model, behaviour)
    qadr = [model.joint(j).qposadr[0] for j in NAMES.human_joints]
    act = [model.actuator(a).id for a in NAMES.human_actuators]
    data.qpos[qadr] = script.initial_q
    data.ctrl[act] = script.initial_q
    place_board_in_hand(model, data, NAMES)
    mujoco.mj_forward(model, data)
    scratch = mujoco.MjData(model)
    worst = 0.0
    while data.time < seconds:
        q = script.targets(data.time)
        data.ctrl[act] = q
        mujoco.mj_step(model, data)
        scratch.qpos[:] = data.qpos
        scratch.qpos[qadr] = q
        mujoco.mj_kinematics(model, scratch)
        worst = max(
            worst,
            float(np.linalg.norm(scratch.site("human/hand").xpos - data.site("human/hand").xpos)),
        )
    return worst, script, data


def test_arm_follows_its_script_within_1cm() -> None:
    worst, script, data = _run(HumanBehaviour(), 2.4)
    assert worst < 0.01
    assert script.phase is HumanPhase.OFFERING
    np.testing.assert_allclose(
        data.site("human/hand").xpos, HumanBehaviour().offer_hand_pos, atol=0.005
    )


def test_offer_puts_hand_closer_to_robot_than_elbow_and_withhold_the_elbow() -> None:
    robot = np.array([0.0, 0.0, 0.75])
    _, _, data = _run(HumanBehaviour(), 2.0)
    d_hand = np.linalg.norm(data.site("human/hand").xpos - robot)
    d_elbow = np.linalg.norm(data.site("human/elbow").xpos - robot)
    assert d_hand < d_elbow
    _, script, data = _run(HumanBehaviour(withhold=True), 2.0)
    assert script.phase is HumanPhase.WITHHOLDING
    d_hand = np.linalg.norm(data.site("human/hand").xpos - robot)
    d_elbow = np.linalg.norm(data.site("human/elbow").xpos - robot)
    assert d_elbow < d_hand


def test_board_stays_in_the_hand_through_the_weld() -> None:
    _, _, data = _run(HumanBehaviour(board_roll_rad=0.4, board_pitch_rad=-0.3), 2.0)
    rel = data.body("board/board").xpos - data.site("human/grip").xpos
    assert np.linalg.norm(rel) < 0.03


def test_drift_moves_the_hand_by_its_amplitude() -> None:
    b = HumanBehaviour(drift_amplitude_m=(0.0, 0.03, 0.0), drift_period_s=2.0)
    _, _script, data = _run(b, 1.8 + 0.5)  # a quarter period after the reach ends
    assert data.site("human/hand").xpos[1] - b.offer_hand_pos[1] == pytest.approx(0.03, abs=0.008)


def test_withdraw_triggers_on_gripper_proximity_and_returns() -> None:
    model = build_physics().compile()
    script = HumanScript(model, HumanBehaviour(withdraw=True, withdraw_hold_s=0.2))
    t = 0.0
    while t < 2.0:
        script.targets(t, gripper_to_board_m=1.0)
        t += 0.01
    assert script.phase is HumanPhase.OFFERING
    script.targets(t, gripper_to_board_m=0.05)
    assert script.phase is HumanPhase.WITHDRAWING
    for _ in range(200):
        t += 0.01
        script.targets(t, gripper_to_board_m=0.05)
    assert script.phase in (HumanPhase.REACHING, HumanPhase.OFFERING)


def test_unreachable_offer_is_a_clear_error() -> None:
    model = build_physics().compile()
    with pytest.raises(ConfigError, match="offer_hand_pos"):
        HumanScript(model, HumanBehaviour(offer_hand_pos=(0.0, 0.0, 1.0)))


@pytest.mark.parametrize("event", ["release", "withdraw", "forced_withdraw"])
def test_targets_do_not_jump_when_a_drifting_offer_ends(event: str) -> None:
    # Letting go or pulling back starts from where the drifting hand is: the targets move on
    # smoothly (they used to drop the drift's offset at once: up to its amplitude, a 2-3 cm
    # snap of the hand into the robot's pads as the person let go, pinch seeds 22 and 28).
    model = build_physics().compile()
    b = HumanBehaviour(
        drift_amplitude_m=(0.0, 0.03, 0.02), drift_period_s=2.0, withdraw=event == "withdraw"
    )
    script = HumanScript(model, b)
    dt, t = 0.002, 0.0
    while t < 2.3:  # the reach ends at 1.8 s: a quarter period into the drift
        q_prev = script.targets(t, gripper_to_board_m=1.0)
        t += dt
    assert script.phase is HumanPhase.OFFERING
    if event == "release":
        script.release()
    elif event == "forced_withdraw":
        assert script.force_withdraw()
    q = script.targets(t, gripper_to_board_m=0.05)
    assert script.phase is not HumanPhase.OFFERING
    # The drift's joint speed over one step, with room: not its amplitude.
    assert float(np.max(np.abs(q - q_prev))) < 0.01
    q_next = script.targets(t + dt, gripper_to_board_m=0.05)
    assert float(np.max(np.abs(q_next - q))) < 0.01
