"""Fault injection (issue 7): each fault's expected safe behaviour, shown by a seeded episode.

The behaviour each test checks is the one documented in ``jarvis_mj.episode.faults``. Every episode
must end without robot-human contact. Episodes are shortened where the point is made early.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np
import pytest

from jarvis_mj.config.scenario import load_scenario
from jarvis_mj.episode.faults import FaultConfig
from jarvis_mj.episode.loop import Episode, build_episode
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.human import HumanPhase, HumanScript
from jarvis_mj.sim.scene import SceneConfig, SceneNames, build_physics
from perception import Skeleton


class Events:
    """Observer recording the loop's events and, each cycle, a probe of the episode."""

    def __init__(self, probe: Any = None) -> None:
        self.events: list[tuple[float, str]] = []
        self.samples: list[Any] = []
        self.probe = probe

    def on_start(self, episode: Episode) -> None: ...

    def on_cycle(self, episode: Episode, frame: Any, result: Any, command: Any) -> None:
        if self.probe is not None:
            self.samples.append(self.probe(episode, command))

    def on_event(self, episode: Episode, text: str) -> None:
        self.events.append((float(episode.data.time), text))

    def on_end(self, episode: Episode, result: Any) -> None: ...

    def texts(self) -> list[str]:
        return [t for _, t in self.events]


def _short(ep: Episode, time_limit_s: float) -> Episode:
    ep.spec = dataclasses.replace(ep.spec, time_limit_s=time_limit_s)
    return ep


def _no_contact(result: Any) -> None:
    assert result.outcome != "hand_contact", (result.scenario, result.seed, result.reason)
    assert result.min_clearance_m > 0.0, result.min_clearance_m


# -- human script hooks (no episode) --------------------------------------------------------


@pytest.fixture(scope="module")
def human() -> tuple[mujoco.MjModel, HumanScript]:
    model = build_physics(SceneConfig()).compile()
    return model, HumanScript(
        model, load_scenario("nominal").sample(np.random.default_rng(0)).human
    )


def _hand_at(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    names = SceneNames()
    data = mujoco.MjData(model)
    data.qpos[[model.joint(j).qposadr[0] for j in names.human_joints]] = q
    mujoco.mj_kinematics(model, data)
    return data.site(names.hand_site).xpos.copy()


def test_yank_moves_the_hand_target_by_delta_within_a_tenth_of_a_second(
    human: tuple[mujoco.MjModel, HumanScript],
) -> None:
    model, script = human
    script = HumanScript(model, script.behaviour)
    t0 = 3.0
    before = _hand_at(model, script.targets(t0))
    assert script.phase is HumanPhase.OFFERING
    delta = np.array([0.02, -0.03, 0.02])
    script.yank(t0, delta)
    mid = _hand_at(model, script.targets(t0 + 0.05)) - before
    after = _hand_at(model, script.targets(t0 + 0.1)) - before
    assert 0.2 < float(np.linalg.norm(mid)) / float(np.linalg.norm(delta)) < 0.8
    assert np.linalg.norm(after - delta) < 0.005, after
    with pytest.raises(ConfigError, match="yank delta_m"):
        script.yank(t0, np.array([np.nan, 0.0, 0.0]))


def test_force_withdraw_only_while_offering(human: tuple[mujoco.MjModel, HumanScript]) -> None:
    model, script = human
    script = HumanScript(model, script.behaviour)
    script.targets(0.1)
    assert script.phase is HumanPhase.REACHING and not script.force_withdraw()
    script.targets(3.0)
    assert script.force_withdraw()
    script.targets(3.01)
    assert script.phase is HumanPhase.WITHDRAWING
    script.release()
    assert not script.force_withdraw()


def test_fault_config_rejects_bad_values() -> None:
    for kwargs, field in (
        ({"camera_bump_deg": 20.0}, "faults.camera_bump_deg"),
        ({"yank_m": (0.2, 0.0, 0.0)}, "faults.yank_m"),
        ({"withdraw_on_close": 1}, "faults.withdraw_on_close"),
        ({"yank_at_s": 2.0}, "faults.yank_m must be non-zero"),
        ({"slow_perception_frames": 0}, "faults.slow_perception_frames"),
    ):
        with pytest.raises(ConfigError, match=field):
            FaultConfig(**kwargs)  # type: ignore[arg-type]
    assert FaultConfig(camera_bump_deg=3.0).enabled == ("camera_bump_deg",)


# -- episodes -------------------------------------------------------------------------------


def test_skeleton_outliers_and_a_1s_dropout_back_off_then_resume() -> None:
    """A 3-frame burst of the hand into the head, then 1 s without a skeleton mid-approach."""
    ep = _short(build_episode("nominal", 0), 14.0)
    read = ep.tracker.read
    head = ep.model.site(SceneNames().head_site).id

    def faulty(data: mujoco.MjData, rng: np.random.Generator) -> Skeleton:
        s = read(data, rng)
        if 2.0 <= data.time < 2.1:  # outlier burst: the hand jumps to the head
            return Skeleton(elbow=s.elbow, hand=data.site_xpos[head].copy(), stamp_s=s.stamp_s)
        if 2.3 <= data.time < 3.3:  # dropout
            return Skeleton(elbow=np.full(3, np.nan), hand=np.full(3, np.nan), stamp_s=s.stamp_s)
        return s

    ep.tracker.read = faulty  # type: ignore[method-assign]
    obs = Events()
    result = ep.run(obs)
    _no_contact(result)
    texts = obs.texts()
    assert "phase: BACK_OFF (perception_lost)" in texts, texts
    lost = texts.index("phase: BACK_OFF (perception_lost)")
    assert "phase: APPROACH (offer)" in texts[lost:], texts
    assert result.outcome == "success", (result.outcome, result.reason, texts)


def test_depth_drops_and_stale_frames_still_complete() -> None:
    result = build_episode("faults_depth", 0).run()
    _no_contact(result)
    assert result.faults_injected.get("depth_drop", 0) > 0
    assert result.faults_injected.get("stale_frame", 0) > 0
    assert result.outcome == "success", (result.outcome, result.reason)


def test_yank_mid_approach_moves_the_board_and_the_robot_replans() -> None:
    ep = build_episode("faults_yank", 1)
    at, yank = ep.spec.faults.yank_at_s, np.array(ep.spec.faults.yank_m)
    board = ep.model.body(SceneNames().board_body).id
    obs = Events(lambda e, c: (float(e.data.time), e.data.xpos[board].copy(), c.phase.name))
    result = ep.run(obs)
    _no_contact(result)
    assert result.faults_injected == {"yank": 1}
    times = np.array([t for t, _, _ in obs.samples])
    pos = np.array([p for _, p, _ in obs.samples])
    i0 = int(np.searchsorted(times, at)) - 1
    i1 = int(np.searchsorted(times, at + 0.3))
    moved = pos[i1] - pos[i0]
    assert obs.samples[i0][2] in ("APPROACH", "GRASP"), obs.samples[i0]
    assert np.linalg.norm(moved - yank) < 0.5 * np.linalg.norm(yank), (moved, yank)
    assert result.outcome == "success", (result.outcome, result.reason, obs.texts())


def test_withdraw_on_close_is_a_miss_then_the_board_is_taken_on_the_next_offer() -> None:
    ep = build_episode("faults_withdraw_close", 0)
    obs = Events()
    result = ep.run(obs)
    _no_contact(result)
    assert result.faults_injected == {"withdraw_on_close": 1}
    phases = [t for t in obs.texts() if t.startswith("phase: ")]
    close = phases.index("phase: CLOSE (at_grasp)")
    # The fingers closed on nothing (past where a board stops them): a miss, not a release.
    assert phases[close + 1] == "phase: BACK_OFF (missed)", phases[close:]
    # The person offers again; the second grasp holds the board.
    assert phases.count("phase: CLOSE (at_grasp)") == 2, phases
    assert "phase: RELEASE_WAIT (gripper_closed)" in phases[close + 1 :], phases
    assert result.outcome == "success", (result.outcome, result.reason, phases)


def test_camera_bump_no_contact() -> None:
    ep = _short(build_episode("faults_camera_bump", 0), 8.0)
    assert 2.0 <= ep.spec.faults.camera_bump_deg <= 5.0
    result = ep.run()
    _no_contact(result)
    assert result.faults_injected == {"camera_bump": 1}
    assert result.outcome in ("success", "timeout"), (result.outcome, result.reason)


def test_slow_perception_still_completes() -> None:
    result = build_episode("faults_slow_perception", 1).run()
    _no_contact(result)
    assert result.faults_injected.get("slow_perception", 0) > 0
    assert result.outcome == "success", (result.outcome, result.reason)


def test_faults_mix_draws_every_fault_scenario() -> None:
    mix = load_scenario("faults")
    members = {mix.sample(np.random.default_rng(seed)).scenario.split("/")[1] for seed in range(60)}
    assert members == {
        "faults_skeleton",
        "faults_depth",
        "faults_yank",
        "faults_withdraw_close",
        "faults_camera_bump",
        "faults_slow_perception",
    }
    assert all(load_scenario(m).description.startswith("Fault:") for m in members)
    spec = load_scenario("faults_skeleton").sample(np.random.default_rng(0))
    assert spec.skeleton_noise.dropout_max_s == 1.0
    assert math.isclose(load_scenario("faults_yank").table["faults"]["yank_at_s"], 2.5)
