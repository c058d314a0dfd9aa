"""The camera check from the robot's own arm (issue 15): a knocked camera is corrected to within
0.5 deg and 5 mm of the truth (scored from ground truth), or reported and the robot holds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jarvis_mj.episode.faults import bump_rotation
from jarvis_mj.episode.loop import build_episode
from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.camera_check import CameraCheckConfig, fit, pose_error
from jarvis_mj.sim.sensors import world_from_optical

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _reader(ep, mode: str):
    rng = np.random.default_rng(7)
    if mode == "full":
        z = ep.camera.noise.apply(ep.camera.render_clean(ep.data), rng)
        return lambda r, c: z[r, c]
    return lambda r, c: ep.camera.measure_pixels(ep.data, r, c, rng)


@pytest.mark.parametrize("mode", ["window", "full"])
@pytest.mark.parametrize("bump_deg", [0.0, 2.0, 5.0])
def test_a_knocked_camera_is_corrected_from_the_arm(mode: str, bump_deg: float) -> None:
    ep = build_episode("nominal", 11, sensing=mode)
    truth = world_from_optical(ep.data, ep.camera_id)
    believed = truth.copy()
    if bump_deg:
        believed[:3, :3] = truth[:3, :3] @ bump_rotation(np.random.default_rng(5), bump_deg)
    res = ep.camera_monitor.check.run(ep.measured_q(), believed, _reader(ep, mode))
    ep.camera.close()
    assert res.ok, res.why
    deg, m = pose_error(res.world_from_camera, truth)
    assert deg < 0.5 and m < 0.005, (deg, m)
    assert abs(res.correction_deg - bump_deg) < 0.5


def test_a_camera_that_measures_none_of_the_arm_fails_and_the_robot_holds() -> None:
    ep = build_episode("nominal", 12, sensing="window")
    mon = ep.camera_monitor
    believed = world_from_optical(ep.data, ep.camera_id)
    text = mon.update(0.0, ep.measured_q(), believed, lambda r, c: np.zeros(len(r)))
    ep.camera.close()
    assert not mon.calibrated and text is not None and "holding still" in text
    assert mon.last is not None and not mon.last.ok and "too few returns" in mon.last.why
    # The loop gives the controller no perception while the camera is not calibrated.
    assert ep.perceive(None, ep.tracker.read(ep.data, np.random.default_rng(0))) is None


def test_the_bump_episode_records_the_corrected_camera_error() -> None:
    ep = build_episode("faults_camera_bump", 1003, sensing="window")
    ep.spec = dataclasses.replace(ep.spec, time_limit_s=0.3)
    rec = ep.run()
    assert rec.faults_injected.get("camera_bump") == 1
    assert rec.camera_error_deg is not None and rec.camera_error_mm is not None
    assert rec.camera_error_deg < 0.5 and rec.camera_error_mm < 5.0
    # ... scored against the truth: the calibration alone is off by the bump (2-5 deg).
    truth = world_from_optical(ep.data, ep.camera_id)
    assert pose_error(ep.faults.calibration(truth), truth)[0] > 1.9


def test_bad_config_and_pixels_are_named() -> None:
    with pytest.raises(ConfigError, match=r"camera_check\.trim_m"):
        CameraCheckConfig(trim_m=())
    with pytest.raises(ConfigError, match=r"camera_check\.max_pixels"):
        CameraCheckConfig(max_pixels=0)
    ep = build_episode("nominal", 1, sensing="window")
    with pytest.raises(ConfigError, match="rows and cols"):
        ep.camera.measure_pixels(ep.data, np.array([1.0]), np.array([2]))
    with pytest.raises(ConfigError, match="pixels must lie"):
        ep.camera.measure_pixels(ep.data, np.array([480]), np.array([2]))
    ep.camera.close()


def _looking_away(ep) -> np.ndarray:
    """The camera's true pose turned 180 degrees about its vertical image axis: the robot
    (and the whole cell) behind it."""
    truth = world_from_optical(ep.data, ep.camera_id)
    away = truth.copy()
    away[:3, :3] = truth[:3, :3] @ np.diag([-1.0, 1.0, -1.0])
    return away


def test_a_camera_that_cannot_see_the_robot_uses_its_installed_calibration() -> None:
    """No check can contradict a calibration while the robot is out of the camera's view: the
    installed one is used (``trusted``), nothing is measured, and the check is tried again;
    the first check with the robot in view calibrates as at the start."""
    ep = build_episode("nominal", 12, sensing="window")
    mon = ep.camera_monitor
    never = lambda r, c: pytest.fail("a check with the robot out of view measured pixels")  # noqa: E731
    text = mon.update(0.0, ep.measured_q(), _looking_away(ep), never)
    assert text is not None and "out of the camera's view" in text
    assert mon.trusted and mon.unverified and not mon.calibrated
    assert mon.last is not None and not mon.last.in_view and mon.last.pixels == 0
    assert mon.due(mon.check.config.retry_s) and not mon.due(0.5 * mon.check.config.retry_s)
    assert mon.update(0.2, ep.measured_q(), _looking_away(ep), never) is None  # still no view
    truth = world_from_optical(ep.data, ep.camera_id)
    text = mon.update(0.4, ep.measured_q(), truth, _reader(ep, "window"))
    ep.camera.close()
    assert text is not None and "calibrated" in text
    assert mon.calibrated and not mon.unverified and mon.trusted


def test_an_unverified_camera_that_the_arm_contradicts_holds_still() -> None:
    """Unverified, then a check with the robot well in view that measures none of it: the
    camera is not what the robot believes, and the loop holds still."""
    ep = build_episode("nominal", 12, sensing="window")
    mon = ep.camera_monitor
    mon.update(0.0, ep.measured_q(), _looking_away(ep), lambda r, c: np.zeros(len(r)))
    assert mon.trusted
    truth = world_from_optical(ep.data, ep.camera_id)
    text = mon.update(0.2, ep.measured_q(), truth, lambda r, c: np.zeros(len(r)))
    ep.camera.close()
    assert mon.last is not None and mon.last.in_view
    assert mon.last.visible >= 2 * mon.check.config.min_inliers
    assert text is not None and "holding still" in text
    assert not mon.trusted


@pytest.mark.parametrize(("seed", "model"), [(69, "kinect_v1"), (3017, "realsense_d415")])
def test_cameras_high_over_the_zone_hand_over(seed: int, model: str) -> None:
    """``sensors`` cameras that see the arm at its ready pose hardly or not at all (a Kinect 1
    m above the handover zone sees 113 robot points, 150 needed; a D415 2 m up and looking
    down 75 degrees, 130): they held still for the whole episode. Now the installed
    calibration is used until the arm comes into view during the approach, and checked
    there."""
    events: list[str] = []

    class Watch:
        def on_start(self, e: object) -> None: ...
        def on_cycle(self, *a: object) -> None: ...
        def on_end(self, e: object, r: object) -> None: ...

        def on_event(self, e: object, text: str) -> None:
            if text.startswith("camera check"):
                events.append(text)

    ep = build_episode("sensors", seed, sensing="window")
    assert ep.spec.scene.camera.model == model
    rec = ep.run(Watch())  # type: ignore[arg-type]
    assert rec.outcome == "success"
    assert "out of the camera's view" in events[0]
    assert any("calibrated" in t for t in events[1:])
    assert not any("holding still" in t for t in events)
    assert rec.camera_error_deg is not None and rec.camera_error_deg < 0.5


def test_a_fit_that_slides_off_the_arm_is_not_taken(monkeypatch: pytest.MonkeyPatch) -> None:
    """``sensors`` seed 3089: a Kinect v2 2 m up, looking down 75 degrees on the arm. With the
    fixed trimming distances alone (``TRIM_MEDIANS`` off) the ICP slid 8 degrees off the
    true pose along the arm's top surfaces (a few bench points 5-6 cm from the gripper pulled
    it, the first trimming distance being 6 cm), and retry by retry to 20 degrees, where 168
    points fitted with 5.1 mm of residual and it was taken as the calibration. The model at
    that pose explains 9% of the robot's pixels; a good fit 70% or more: no such estimate is
    taken (the robot holds still: safe, though it would time out)."""
    monkeypatch.setattr(fit, "TRIM_MEDIANS", math.inf)
    ep = build_episode("sensors", 3089, sensing="window")
    assert ep.spec.scene.camera.model == "kinect_v2"
    ep.spec = dataclasses.replace(ep.spec, time_limit_s=6.5)
    rec = ep.run()
    mon = ep.camera_monitor
    assert not mon.calibrated and not mon.trusted
    assert mon.checks > 10 and mon.failures == mon.checks
    # the pose the robot used all along is the installed one, never the slid estimate
    assert rec.camera_error_deg is not None and rec.camera_error_deg < 1.0


def test_a_top_down_view_of_the_arm_calibrates() -> None:
    """The same seed with the correspondences trimmed to ``TRIM_MEDIANS`` median distances:
    the bench points under the gripper are left out from the first round, and the check
    calibrates within 0.5 deg and 5 mm of the truth; the episode hands over."""
    ep = build_episode("sensors", 3089, sensing="window")
    rec = ep.run()
    assert rec.outcome == "success"
    assert rec.camera_error_deg is not None and rec.camera_error_deg < 0.5
    assert rec.camera_error_mm is not None and rec.camera_error_mm < 5.0


def test_good_fits_explain_the_robots_pixels() -> None:
    """The agreement of a good check is high (what ``min_agreement`` is set from)."""
    ep = build_episode("nominal", 11, sensing="window")
    truth = world_from_optical(ep.data, ep.camera_id)
    res = ep.camera_monitor.check.run(ep.measured_q(), truth, _reader(ep, "window"))
    ep.camera.close()
    assert res.ok and res.agreement > 0.8
