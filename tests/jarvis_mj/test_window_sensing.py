"""Window sensing: ray-cast depth of the pixels perception reads, against the full render."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from jarvis_mj.batch.evaluate import read_records, run_batch
from jarvis_mj.episode.loop import Episode, build_episode
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.sensors import DepthCamera, DepthNoise
from perception import Box, Perceiver, PerceptionConfig, Skeleton, Status, aoi_pixel_window


def _offering(sensing: str) -> Episode:
    """An episode stepped until the person holds the board out (2.2 s)."""
    ep = build_episode("nominal", 3, sensing=sensing)
    while ep.data.time < 2.2:
        ep.world.step()
    mujoco.mj_forward(ep.model, ep.data)
    return ep


@pytest.fixture(scope="module")
def offering() -> Episode:
    return _offering("full")


def test_ray_cast_depth_matches_the_render(offering: Episode) -> None:
    ep = offering
    cam = ep.camera
    skeleton = ep.tracker.read(ep.data, np.random.default_rng(0))
    window = ep.sensing_window(skeleton)
    assert window is not None
    r0, r1, c0, c1 = window
    assert (r1 - r0) * (c1 - c0) > 2000  # the AoI is well inside the view
    rendered = cam.render_clean(ep.data)[r0:r1, c0:c1]
    cast = cam.cast_clean(ep.data, window)
    assert cast.shape == rendered.shape and cast.dtype == np.float32
    assert (
        np.array_equal(cast == 0, rendered == 0) or np.mean((cast == 0) != (rendered == 0)) < 0.01
    )
    both = (cast > 0) & (rendered > 0)
    err = np.abs(cast - rendered)[both]
    # Same z-depth convention and pinhole: equal but for the rasteriser's depth precision and
    # pixels on a depth edge (whose centre falls either side).
    assert np.median(err) < 1e-4
    assert np.mean(err < 1e-3) > 0.99


def test_window_frame_measures_only_the_window_with_the_same_noise_model(
    offering: Episode,
) -> None:
    ep = offering
    noise = DepthNoise()
    cam = DepthCamera(ep.model, noise=noise, sensing="window")
    skeleton = ep.tracker.read(ep.data, np.random.default_rng(0))
    window = ep.sensing_window(skeleton)
    assert window is not None
    r0, r1, c0, c1 = window
    frame = cam.capture(ep.data, np.random.default_rng(1), window)
    outside = np.ones(frame.depth_m.shape, bool)
    outside[r0:r1, c0:c1] = False
    assert not np.any(frame.depth_m[outside])
    inside = frame.depth_m[r0:r1, c0:c1]
    clean = cam.cast_clean(ep.data, window)
    # The noise model's own output on the same clean window, same stream.
    expected = noise.apply(clean, np.random.default_rng(1))
    np.testing.assert_array_equal(inside, expected)
    dropped = (clean > 0) & (inside == 0)
    assert dropped.any()  # edge dropouts happen in the window too
    # No window (nothing to perceive): no return anywhere.
    empty = cam.capture(ep.data, np.random.default_rng(1), None)
    assert not np.any(empty.depth_m)
    np.testing.assert_array_equal(empty.world_from_camera, frame.world_from_camera)


def test_bad_windows_and_modes_are_named() -> None:
    ep = _offering("window")
    with pytest.raises(ConfigError, match="sensing must be one of"):
        DepthCamera(ep.model, sensing="fast")
    with pytest.raises(ConfigError, match="window must lie in the 480 x 640 image"):
        ep.camera.cast_clean(ep.data, (10, 5, 0, 10))
    with pytest.raises(ConfigError, match=r"window must be \(row0, row1, col0, col1\)"):
        ep.camera.capture(ep.data, np.random.default_rng(0), (1, 2))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="margin_px must be an integer >= 0"):
        aoi_pixel_window(Box(np.zeros(3), np.ones(3)), ep.camera.intrinsics, np.eye(4), -1)


def test_expected_aoi_is_the_aoi_of_the_next_update_and_changes_nothing() -> None:
    cfg = PerceptionConfig(robot_reference=(0.0, 0.0, 1.0))
    rng = np.random.default_rng(5)
    a, b = Perceiver(cfg), Perceiver(cfg)
    ep = _offering("full")
    frame = ep.camera.capture(ep.data, np.random.default_rng(0))
    for i in range(40):
        hand = np.array([0.7, 0.1, 1.1]) + rng.normal(0, 0.01, 3)
        if i % 7 == 3:
            hand = hand + np.array([0.0, 0.0, 0.4])  # an outlier burst frame
        elbow = np.array([0.95, 0.2, 1.0]) + rng.normal(0, 0.01, 3)
        skel = Skeleton(elbow=elbow, hand=hand, stamp_s=i / 30)
        box = a.expected_aoi(skel)
        ra = a.update(frame, skel)
        rb = b.update(frame, skel)
        assert ra.status == rb.status
        if ra.aoi is None:
            assert box is None or ra.status.name != "OK"
        else:
            assert box is not None
            np.testing.assert_array_equal(box.center, ra.aoi.center)
        if ra.skeleton is not None:
            np.testing.assert_array_equal(ra.skeleton.hand, rb.skeleton.hand)  # type: ignore[union-attr]


class _Windows:
    """Observer: each cycle, the sensed window and perception's crop window."""

    def __init__(self) -> None:
        self.checked = 0

    def on_start(self, episode: Episode) -> None: ...

    def on_cycle(self, episode: Episode, frame, result, command) -> None:  # type: ignore[no-untyped-def]
        if frame is None or result is None or result.aoi is None:
            return
        if result.status is Status.HAND_NOT_OFFERED:
            return  # the AoI is known, but perception crops nothing
        crop = aoi_pixel_window(result.aoi, frame.intrinsics, frame.world_from_camera)
        if crop is None:
            return
        sensed = episode.last_window
        assert sensed is not None
        # Everything the crop reads was measured; outside the sensed window, no return.
        r0, r1, c0, c1 = crop
        s0, s1, t0, t1 = sensed
        assert s0 <= r0 and r1 <= s1 and t0 <= c0 and c1 <= t1
        outside = frame.depth_m.copy()
        outside[s0:s1, t0:t1] = 0
        assert not np.any(outside)
        self.checked += 1

    def on_event(self, episode: Episode, text: str) -> None: ...

    def on_end(self, episode: Episode, result) -> None: ...  # type: ignore[no-untyped-def]


def test_window_episode_measures_what_perception_crops_and_records_its_mode() -> None:
    ep = build_episode("nominal", 4, sensing="window")
    obs = _Windows()
    result = ep.run(obs)
    assert obs.checked > 30
    assert result.sensing == "window" and result.to_dict()["sensing"] == "window"
    assert result.outcome == "success", result.reason


def test_eval_records_and_resumes_by_sensing(tmp_path: Path) -> None:
    out = tmp_path / "r.jsonl"
    run_batch(["withhold"], 1, out, workers=1, seed=7, progress=False, sensing="window")
    (rec,) = read_records(out)
    assert rec["sensing"] == "window"
    # Resuming in the other mode runs the episode again, in that mode.
    run_batch(["withhold"], 1, out, workers=1, seed=7, progress=False, resume=True, sensing="full")
    modes = sorted(r["sensing"] for r in read_records(out))
    assert modes == ["full", "window"]
    with pytest.raises(ConfigError, match=r"--sensing must be one of \['window', 'full'\]"):
        run_batch(["withhold"], 1, out, workers=1, progress=False, sensing="fast")


def test_cli_rejects_an_unknown_sensing_mode(tmp_path: Path) -> None:
    for cmd in (["episode"], ["eval", "--scenario", "nominal", "--json", str(tmp_path / "x")]):
        proc = subprocess.run(
            [sys.executable, "-m", "jarvis_mj", *cmd, "--sensing", "fast"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 2
        assert "--sensing" in proc.stderr and "'window', 'full'" in proc.stderr


def test_episode_json_carries_sensing(tmp_path: Path) -> None:
    path = tmp_path / "e.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "jarvis_mj",
            "episode",
            "--scenario",
            "withhold",
            "--seed",
            "1",
            "--sensing",
            "window",
            "--json",
            str(path),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(path.read_text())["sensing"] == "window"
    assert math.isfinite(json.loads(path.read_text())["min_clearance_m"])
