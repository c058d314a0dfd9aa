"""Every example runs as shipped (with small settings), so none rots."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from jarvis_mj.config.scenario import load_scenario
from perception import Status

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
FRAME = EXAMPLES / "data" / "kinect_frame.npz"


def run(*cmd: str | Path, timeout: float = 180, **env: str) -> str:
    """Run a command from the repository root; returns stdout (fails with its stderr)."""
    full_env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **env}
    proc = subprocess.run(
        [str(c) for c in cmd],
        cwd=ROOT,
        env=full_env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def load(name: str) -> ModuleType:
    """Import ``examples/<name>.py`` as a module (examples/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_live_episode_saves_a_recording(tmp_path: Path) -> None:
    rrd = tmp_path / "live.rrd"
    out = run(sys.executable, EXAMPLES / "live_episode.py", "--rrd", rrd, "--time-limit", "1.0")
    assert re.search(r"^nominal seed 0: timeout ", out, re.M), out
    assert rrd.stat().st_size > 10_000
    assert f"recording: {rrd}" in out


def test_custom_scenario_file_differs_from_nominal() -> None:
    custom = load_scenario(EXAMPLES / "custom_scenario.toml")
    spec = custom.sample(np.random.default_rng(0))
    nominal = load_scenario("nominal").sample(np.random.default_rng(0))
    assert (spec.scene.board.shape, spec.scene.board.length_m) == ("round", 0.09)
    assert spec.scene.human.base_xy != nominal.scene.human.base_xy
    assert spec.human.offer_hand_pos != nominal.human.offer_hand_pos


def test_custom_scenario_script_writes_a_report_and_compares(tmp_path: Path) -> None:
    jarvis = Path(sys.executable).with_name("jarvis-mj")
    if not jarvis.exists() or shutil.which("bash") is None:
        pytest.skip("needs bash and the jarvis-mj entry point next to this Python")
    old = tmp_path / "old.jsonl"  # a baseline where nominal seed 0 timed out
    old.write_text(
        json.dumps({"_job": "nominal", "scenario": "nominal", "seed": 0, "outcome": "timeout"})
        + "\n"
    )
    out = run(
        "bash",
        EXAMPLES / "custom_scenario.sh",
        "--no-progress",
        "--compare",
        old,
        EPISODES="1",
        WORKERS="1",
        OUT=str(tmp_path / "custom"),
        JARVIS=str(jarvis),
        timeout=300,
    )
    assert "| examples/custom_scenario.toml | 1 |" in out
    assert "compared with" in out and "only in new" in out
    page = tmp_path / "custom" / "report" / "report.md"
    assert f"report: {page}" in out
    text = page.read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(links) == 5
    assert all((page.parent / link).stat().st_size > 5_000 for link in links)
    assert "## Compared with the baseline" in text
    assert len((tmp_path / "custom" / "results.jsonl").read_text().splitlines()) == 2


def test_custom_segmentation_compares_both_ways() -> None:
    out = run(
        sys.executable,
        EXAMPLES / "custom_segmentation.py",
        "--episodes",
        "1",
        "--time-limit",
        "2.5",
    )
    assert re.search(r"^default\s+0/1 ", out, re.M), out  # 2.5 s is too short to hand over
    assert re.search(r"^euclidean\s+0/1 ", out, re.M), out


def test_swapped_segmentation_finds_the_board_like_the_default() -> None:
    seg = load("custom_segmentation")
    kinect = load("kinect_frame")
    frame, skeleton, reference = kinect.load_frame(FRAME)
    config = seg.PerceptionConfig(robot_reference=tuple(reference))
    default = seg.Perceiver(config).update(frame, skeleton)
    custom = seg.Perceiver(config, segmenter=seg.euclidean_segmentation).update(frame, skeleton)
    assert custom.status == default.status == Status.OK
    assert "custom_segment" in custom.timings_ms
    assert custom.grasp is not None and default.grasp is not None
    assert np.linalg.norm(custom.grasp.position - default.grasp.position) < 0.01
    assert abs(custom.plane.normal @ default.plane.normal) > np.cos(np.radians(3))

    def nothing(cloud: object, config: object, rng: object) -> None:
        return None

    none = seg.Perceiver(config, segmenter=nothing).update(frame, skeleton)
    assert none.status == Status.NO_PLANE and none.grasp is None


def test_kinect_frame_runs_without_the_simulator() -> None:
    assert FRAME.stat().st_size < 300_000
    # The script must not pull in mujoco (a real-Kinect user may not have it).
    probe = (
        "import runpy, sys; sys.argv = ['kinect_frame.py']\n"
        "try:\n    runpy.run_path('examples/kinect_frame.py', run_name='__main__')\n"
        "except SystemExit as e:\n    code = e.code\n"
        "print('MUJOCO_LOADED' if 'mujoco' in sys.modules else 'NO_MUJOCO', code)\n"
    )
    out = run(sys.executable, "-c", probe)
    assert "status: OK" in out
    assert re.search(r"^plane normal: \[", out, re.M)
    assert "grasp rotation" in out
    assert out.strip().endswith("NO_MUJOCO 0")


def test_saved_frame_has_the_documented_layout() -> None:
    data = np.load(FRAME)
    assert data["depth_mm"].dtype == np.uint16
    h, w = data["depth_mm"].shape
    assert data["intrinsics"][4:].tolist() == [w, h]
    assert data["world_from_camera"].shape == (4, 4)
    for key in ("elbow", "hand", "robot_reference"):
        assert data[key].shape == (3,)


def test_make_frame_regenerates_the_frame(tmp_path: Path) -> None:
    out = tmp_path / "frame.npz"
    run(sys.executable, EXAMPLES / "data" / "make_frame.py", "--out", out)
    fresh, shipped = np.load(out), np.load(FRAME)
    assert sorted(fresh.files) == sorted(shipped.files)
    assert fresh["depth_mm"].shape == shipped["depth_mm"].shape
    assert out.stat().st_size < 300_000
