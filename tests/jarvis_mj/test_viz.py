"""Rerun recording: an episode recorded to .rrd carries every entity on ``sim_time``."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun.blueprint as rrb

from jarvis_mj.viz import _METRICS, METRIC_PANELS, Recorder, blueprint, xyzw_from_wxyz

# Entities that must carry data on the sim_time timeline after a 1.5 s nominal episode.
TIMED_ENTITIES = (
    "/world/camera",
    "/world/camera/depth",
    "/world/bodies/robot/wrist_3_link",
    "/world/bodies/human/forearm",
    "/world/bodies/board/board",
    "/world/perception/aoi",
    "/world/perception/aoi_points",
    "/world/perception/forearm",
    "/world/skeleton/filtered",
    "/world/truth/forearm",
    "/world/truth/hand/palm_geom",
    "/world/robot/tcp_path",
    "/world/planner/tcp_target",
    "/metrics/clearance_m",
    "/metrics/perception_ms",
    "/metrics/ik_ms",
    "/metrics/gripper_opening",
    "/events",
)
_CHUNK = re.compile(r"^Chunk\(\S+\) with (\d+) rows \([^)]*\) - (\S+)")


def _rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    found = str(exe) if exe.exists() else shutil.which("rerun")
    if found is None:
        pytest.skip("the rerun CLI is not installed")
    return found


def rows_on_sim_time(rrd: Path) -> Counter[str]:
    """Rows per entity path in chunks indexed by ``sim_time``, read with ``rerun rrd print``."""
    out = subprocess.run(
        [_rerun_cli(), "rrd", "print", "-vv", str(rrd)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    rows: Counter[str] = Counter()
    entity, count, timed = None, 0, False
    for line in [*out.splitlines(), "Chunk(end) with 0 rows () - /"]:
        match = _CHUNK.match(line)
        if match:
            if entity is not None and timed:
                rows[entity] += count
            count, entity, timed = int(match[1]), match[2], False
        elif "index_name: sim_time" in line:
            timed = True
    return rows


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    from jarvis_mj.episode.loop import build_episode

    rrd = tmp_path_factory.mktemp("viz") / "nominal.rrd"
    episode = build_episode("nominal", 0)
    episode.spec = dataclasses.replace(episode.spec, time_limit_s=1.5)
    result = episode.run(Recorder(rrd_path=rrd))
    return rrd, result


def test_recording_is_a_complete_rrd(recorded: tuple[Path, object]) -> None:
    rrd, _ = recorded
    assert rrd.stat().st_size > 0
    subprocess.run([_rerun_cli(), "rrd", "verify", str(rrd)], check=True, timeout=120)


def test_recording_carries_the_entities_on_sim_time(recorded: tuple[Path, object]) -> None:
    rrd, result = recorded
    rows = rows_on_sim_time(rrd)
    missing = [e for e in TIMED_ENTITIES if rows[e] == 0]
    assert not missing, f"no sim_time data for {missing}; recorded: {sorted(rows)}"
    cycles = result.cycles  # type: ignore[attr-defined]
    assert rows["/world/bodies/robot/wrist_3_link"] >= cycles  # one pose a cycle (+ the start)
    assert rows["/world/robot/tcp_path"] >= cycles - 1
    assert rows["/events"] >= 2  # start and outcome


def test_geometry_is_logged_once(recorded: tuple[Path, object]) -> None:
    """Meshes and boxes are static; the loader logs primitives once, at the start time."""
    rrd, _ = recorded
    out = subprocess.run(
        [_rerun_cli(), "rrd", "print", str(rrd)], capture_output=True, text=True, check=True
    ).stdout
    geometry = {m[2] for line in out.splitlines() if (m := _CHUNK.match(line))}
    assert any(p.startswith("/world/visual_geometries/robot/") for p in geometry)
    assert any(p.startswith("/world/visual_geometries/human/") for p in geometry)
    timed = rows_on_sim_time(rrd)
    assert all(n <= 1 for p, n in timed.items() if p.startswith("/world/visual_geometries/"))


def test_blueprint_lays_out_the_views() -> None:
    bp = blueprint()
    assert isinstance(bp, rrb.Blueprint)
    root = bp.root_container
    assert isinstance(root, rrb.Horizontal)
    left, right = list(root.contents)
    assert isinstance(right, rrb.Vertical)
    views = [left, *right.contents]
    kinds = [type(v) for v in views]
    series = [rrb.TimeSeriesView] * len(METRIC_PANELS)
    assert kinds == [rrb.Spatial3DView, rrb.Spatial2DView, *series, rrb.TextLogView]
    assert [str(getattr(v, "origin", None)) for v in views] == [
        "world",
        "world/camera",
        *["metrics"] * len(METRIC_PANELS),
        "events",
    ]


def test_each_metric_is_in_one_panel_of_one_unit() -> None:
    """Metres, milliseconds and the gripper opening never share an axis."""
    logged = set(_METRICS)
    panels = [set(series) for series in METRIC_PANELS.values()]
    assert set().union(*panels) == logged
    assert sum(len(p) for p in panels) == len(logged)  # each series in exactly one panel
    units = {"clearance [m]": "_m", "latency [ms]": "_ms"}
    for panel, suffix in units.items():
        assert all(name.endswith(suffix) for name in METRIC_PANELS[panel]), panel
    for name, label in _METRICS.items():
        panel = next(p for p, series in METRIC_PANELS.items() if name in series)
        unit = panel[panel.index("[") :]
        assert label.endswith(unit) or panel.startswith("gripper"), (name, label, panel)


def test_quaternion_order_is_converted() -> None:
    wxyz = np.array([[1.0, 0.0, 0.0, 0.0], [0.5, 0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(xyzw_from_wxyz(wxyz), [[0, 0, 0, 1], [0.1, 0.2, 0.3, 0.5]])


@pytest.mark.parametrize("kwargs", [{"depth_every": -1}, {"depth_stride": 0}, {"pose_batch": 0}])
def test_recorder_rejects_bad_settings(kwargs: dict[str, int]) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Recorder(**kwargs)  # type: ignore[arg-type]


def test_dropped_frames_and_missing_results_are_logged_without_error() -> None:
    from jarvis_mj.episode.loop import build_episode

    episode = build_episode("nominal", 0)
    recorder = Recorder(depth_every=1)  # no sink: the data stays in memory
    recorder.on_start(episode)
    command = episode.controller.step(episode.measured_q(), None, float(episode.data.time))
    recorder.on_cycle(episode, None, None, command)
    recorder.on_event(episode, "CONTACT robot-human: a / b")
    recorder.flush_bodies()
    recorder.close()
    recorder.close()  # idempotent
    episode.camera.close()
