"""The bench results (``bench/results/*.json``) as Markdown tables a person reads.

Each ``bench/*.py`` writes a flat JSON object of figures; :func:`bench_section` turns one into a
heading line, tables with a unit on every column and a sentence on what the figures mean, and,
so that a figure a bench adds later is never dropped, a table of the keys no formatter here
knows. Used by ``scripts/update_readme.py``; every number comes from the JSON file.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["BENCHES", "bench_section"]

Figures = dict[str, Any]


def _num(value: Any, digits: int = 4) -> str:
    """A figure as text: floats to ``digits`` significant digits, None as '-'."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


class _Reader:
    """Reads figures from one JSON object and remembers which keys were read."""

    def __init__(self, data: Figures) -> None:
        self.data, self.used = data, {"machine", "date"}

    def __call__(self, key: str, digits: int = 4) -> str:
        self.used.add(key)
        return _num(self.data.get(key), digits)

    def has(self, key: str) -> bool:
        return key in self.data

    def left_over(self) -> list[str]:
        return [k for k in self.data if k not in self.used]


def _table(header: list[str], rows: list[list[str]], align: str = "") -> list[str]:
    """Markdown table; ``align`` has one letter a column, ``l`` or ``r`` (default: the first
    column left, the others right, as numbers are)."""
    align = align or "l" + "r" * (len(header) - 1)
    return [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|",
        *("| " + " | ".join(r) + " |" for r in rows),
    ]


_FRAME_SETS = (
    ("", "synthetic board, ~1.5 m (`make_scene`)"),
    ("hand_0.9m_", "hand-held board, camera 0.9 m (`make_hand_scene`)"),
    ("hand_1.5m_", "hand-held board, camera 1.5 m (`make_hand_scene`)"),
    ("adult_hand_", "adult hand, camera 0.9-1.5 m (`make_adult_hand_scene`)"),
)


def _perception(f: _Reader) -> list[str]:
    sets = [(p, label) for p, label in _FRAME_SETS if f.has(f"ours_{p}median_ms")]
    latency = [
        [
            label,
            f(f"ours_{p}median_ms"),
            f(f"ours_{p}p99_ms"),
            f(f"open3d_{p}median_ms"),
            f(f"open3d_{p}p99_ms"),
            f(f"speedup_{p}vs_open3d"),
        ]
        for p, label in sets
    ]
    accuracy = [
        [
            label,
            f"{f(f'ours_{p}normal_err_deg')} / {f(f'ours_{p}normal_err_p95_deg')}",
            f"{f(f'open3d_{p}normal_err_deg')} / {f(f'open3d_{p}normal_err_p95_deg')}",
            f"{f(f'ours_{p}grasp_err_mm')} / {f(f'ours_{p}grasp_err_p95_mm')}",
            f"{f(f'open3d_{p}grasp_err_mm')} / {f(f'open3d_{p}grasp_err_p95_mm')}",
        ]
        for p, label in sets
    ]
    return [
        "Wall time of one perception update per frame, ours (`perception.Perceiver`) against "
        "the Open3D pipeline a user would write, on the same frames; speed-up = Open3D median "
        "/ ours median:",
        "",
        *_table(
            [
                "frames",
                "ours median [ms]",
                "ours p99 [ms]",
                "Open3D median [ms]",
                "Open3D p99 [ms]",
                "speed-up [x]",
            ],
            latency,
        ),
        "",
        "Accuracy against the analytic truth, median / 95th percentile:",
        "",
        *_table(
            [
                "frames",
                "ours normal error [deg]",
                "Open3D normal error [deg]",
                "ours grasp error [mm]",
                "Open3D grasp error [mm]",
            ],
            accuracy,
        ),
        "",
        f"{f('frames')} frames of `make_scene`, {f('hand_frames_per_distance')} hand frames per "
        f"camera distance; the process's first update (loading the compiled kernels) took "
        f"{f('ours_first_update_s')} s; Open3D {f('open3d_version')}.",
    ]


_LOOP_FIGURES = (
    ("episode_wall_s", "episode wall time [s]", "one `nominal` episode, median"),
    ("episode_sim_s", "episode simulated time [s]", "the same episodes"),
    ("physics_sensing_s", "physics + sensing [s]", "wall time of the physics steps and sensing inside them"),
    ("overhead_ratio", "overhead ratio [x]", "episode wall / (physics + sensing)"),
    ("realtime_factor", "real-time factor [x]", "simulated seconds per wall second, one worker"),
    ("recording_wall_s", "episode wall time, recorded [s]", "with the Rerun recorder on"),
    ("recording_overhead_ratio", "recording overhead ratio [x]", "recorded wall / plain wall"),
    ("workers1_episodes_per_s", "throughput, 1 worker [episodes/s]", "steady state, start-up left out"),
    ("workers2_episodes_per_s", "throughput, 2 workers [episodes/s]", "steady state, start-up left out"),
    ("workers2_speedup", "2-worker speed-up [x]", "2 workers / 1 worker"),
)  # fmt: skip
_LOOP_STAGES = (
    ("sense", "sense: depth camera and skeleton tracker (camera check inside)"),
    ("camera_check", "of which the camera check"),
    ("perceive", "perceive: `Perceiver.update` (self-filter inside)"),
    ("self_filter", "of which the self-filter"),
    ("plan", "plan: `HandoffController.step`"),
    ("score_cycle", "score, once per cycle (`Scorer.on_cycle`)"),
    ("physics_step", "physics: `World.step` between cycles"),
    ("score_step", "score, every physics step (`Scorer.on_step`)"),
    ("other", "everything else in the loop"),
)
_MODES = ("window", "full")


def _loop(f: _Reader) -> list[str]:
    modes = [m for m in _MODES if f.has(f"{m}_episode_wall_s")]
    figures = [
        [label, *(f(f"{m}_{k}") for m in modes), meaning]
        for k, label, meaning in _LOOP_FIGURES
        if any(f.has(f"{m}_{k}") for m in modes)
    ]
    stages = [
        [label, *(f(f"{m}_{k}_ms_per_cycle") for m in modes)]
        for k, label in _LOOP_STAGES
        if any(f.has(f"{m}_{k}_ms_per_cycle") for m in modes)
    ]
    # The unprefixed keys repeat the default (window) mode's figures.
    for k in ("overhead_ratio", "realtime_factor", "workers2_speedup", "recording_overhead_ratio"):
        if f.has(k):
            f(k)
    columns = [f"`--sensing {m}`" for m in modes]
    return [
        "The closed loop in both sensing modes (`--sensing window` is the default):",
        "",
        *_table(["figure", *columns, "what it is"], figures, "l" + "r" * len(modes) + "l"),
        "",
        "Where a camera cycle's wall time goes, per cycle, median over the episodes [ms]:",
        "",
        *_table(["stage", *(f"{c} [ms]" for c in columns)], stages),
        "",
        f"Full-render episode wall / window episode wall: {f('window_speedup_vs_full')} x; "
        f"2 Ray workers on a local instance, start-up included: "
        f"{f('ray2_episodes_per_s')} episodes/s.",
        *_uncached(f),
    ]


def _uncached(f: _Reader) -> list[str]:
    """The window cast without its static-cell cache and culling, timed in the same run."""
    if not f.has("window_uncached_sense_ms_per_cycle"):
        return []
    return [
        "",
        "The same episodes with the window cast uncached (every ray against every geom, "
        "`DepthCamera.set_ray_cache(False)`; the same depth), alternating with the cached ones: "
        f"sense {f('window_uncached_sense_ms_per_cycle')} ms a cycle "
        f"({f('window_ray_cache_sense_speedup')} x the cached cast's), real-time factor "
        f"{f('window_uncached_realtime_factor')} x.",
        *(
            [
                "",
                "The same episodes with the moving geoms cast by `mj_multiRay` instead of the "
                "compiled ray tests (`DepthCamera.set_ray_cache(True, compiled=False)`; the same "
                f"depth): sense {f('window_multiray_sense_ms_per_cycle')} ms a cycle "
                f"({f('window_compiled_sense_speedup')} x the compiled cast's), real-time factor "
                f"{f('window_multiray_realtime_factor')} x.",
            ]
            if f.has("window_multiray_sense_ms_per_cycle")
            else []
        ),
    ]


def _planner(f: _Reader) -> list[str]:
    rows = [
        [label, f(f"{k}_median_ms"), f(f"{k}_p99_ms")]
        for k, label in (
            ("step", "controller step, grasp set on (the default)"),
            ("no_grasp_set_step", "controller step, grasp set off"),
            ("grasp_set_search", "one scoring of the grasp set (inside the steps above)"),
        )
        if f.has(f"{k}_median_ms")
    ]
    return [
        "Wall time of one `HandoffController.step` with collision avoidance active (the "
        "perceived forearm and hand next to the arm, the approach and grasp run kinematically):",
        "",
        *_table(["figure", "median [ms]", "p99 [ms]"], rows),
        "",
        f"{f('steps')} steps, {f('steps_with_obstacle_in_detection_range')} of them with the "
        f"obstacle in detection range; {f('grasp_set_searches')} grasp-set scorings.",
    ]


def _self_filter(f: _Reader) -> list[str]:
    modes = [m for m in _MODES if f.has(f"{m}_median_ms")]
    rows = [
        [
            f"`--sensing {m}`",
            f(f"{m}_median_ms"),
            f(f"{m}_p99_ms"),
            f(f"{m}_frames"),
            f(f"{m}_masked_fraction"),
            f(f"{m}_check_first_ms"),
            f(f"{m}_check_rays_first"),
            f(f"{m}_recheck_median_ms"),
            f(f"{m}_check_ms_per_cycle"),
        ]
        for m in modes
    ]
    for k in ("median_ms", "p99_ms", "cores", "cpu"):  # the window mode's again; the machine
        if f.has(k):
            f(k)
    return [
        f"The robot self-filter per perceived frame and the camera check, on "
        f"{f('episodes_per_mode')} `cameras` episodes per sensing mode (each episode's first "
        "frame left out):",
        "",
        *_table(
            [
                "sensing",
                "self mask median [ms]",
                "self mask p99 [ms]",
                "frames",
                "frames with robot pixels in the AoI [fraction]",
                "first camera check [ms]",
                "rays of the first check",
                "re-check median [ms]",
                "camera check per cycle [ms]",
            ],
            rows,
        ),
    ]


_BAGS = (
    ("full_32fc1_mcap", "full frames, `32FC1`, MCAP (zstd chunks)"),
    ("full_16uc1_sqlite", "full frames, `16UC1`, SQLite (zstd messages)"),
    ("window_32fc1_mcap", "window-sensed frames, `32FC1`, MCAP"),
    ("committed_test_bag", "the committed test bag (`tests/data/ros/`, 30 frames)"),
)


def _ros(f: _Reader) -> list[str]:
    rows = [
        [
            label,
            f(f"{k}_frames_per_s", 3),
            f(f"{k}_read_median_ms", 3),
            f(f"{k}_perceive_median_ms", 3),
            f(f"{k}_frames"),
            f(f"{k}_mb_per_frame", 3),
            f(f"{k}_setup_s", 2),
        ]
        for k, label in _BAGS
        if f.has(f"{k}_frames_per_s")
    ]
    for k in ("cores", "cpu"):
        if f.has(k):
            f(k)
    return [
        f"`jarvis-mj perceive` on ROS 2 bags of `nominal` episodes, one core "
        f"({f('cores_used')} pinned), self-filter on, the median of {f('repeats')} passes "
        "(goal: >= 100 frames a second, reading and perception together):",
        "",
        *_table(
            [
                "bag",
                "frames/s",
                "read median [ms]",
                "self-filter + perception median [ms]",
                "frames",
                "MB a frame",
                "setup [s]",
            ],
            rows,
        ),
    ]


def _cameras(f: _Reader) -> list[str]:
    from jarvis_mj.sim.cameras import CAMERA_MODELS

    rows = []
    for name in CAMERA_MODELS:
        for d in ("0.9", "1.8"):
            p = f"{name}_{d}m_"
            if not f.has(p + "ours_median_ms"):
                continue
            rows.append(
                [
                    f"`{name}`",
                    d,
                    f(p + "ours_median_ms", 3),
                    f(p + "open3d_median_ms", 3),
                    f(p + "speedup_vs_open3d", 3),
                    f(p + "ours_normal_err_deg", 3),
                    f(p + "open3d_normal_err_deg", 3),
                    f(p + "ours_grasp_err_mm", 3),
                    f(p + "open3d_grasp_err_mm", 3),
                    f(p + "ours_grasp_err_p95_mm", 3),
                    f(p + "ours_ok_fraction", 3),
                ]
            )
            for k in (
                "ours_p99_ms", "open3d_p99_ms", "ours_normal_err_p95_deg",
                "open3d_normal_err_p95_deg", "open3d_grasp_err_p95_mm",
            ):  # fmt: skip
                if f.has(p + k):
                    f(p + k)
    for k in ("open3d_version", "machine"):
        if f.has(k):
            f(k)
    return [
        f"Perception per camera model (`jarvis_mj.sim.cameras`: its resolution, focal length and "
        f"noise) on {f('scenes_per_model_and_distance')} hand scenes per model and distance, "
        f"{f('repeats')} timed repeats, ours with what the robot knows of the camera against "
        f"Open3D {f('open3d_version')} (5 mm slab) on the same frames; medians:",
        "",
        *_table(
            [
                "model",
                "distance [m]",
                "ours [ms]",
                "Open3D [ms]",
                "speed-up",
                "ours normal err [deg]",
                "Open3D normal err [deg]",
                "ours grasp err [mm]",
                "Open3D grasp err [mm]",
                "ours grasp err p95 [mm]",
                "ours ok [fraction]",
            ],
            rows,
        ),
    ]


def _regression(f: _Reader) -> list[str]:
    rows = [
        [
            label,
            f(f"{k}_episodes"),
            f(f"{k}_wall_s", 3),
            f(f"{k}_cpu_s", 3),
            f(f"{k}_power_min", 3),
            f(f"{k}_passed"),
        ]
        for k, label in (
            ("sequential", "stopping rules (the regression test)"),
            ("fixed", "fixed batch (issue 14)"),
        )
        if f.has(f"{k}_episodes")
    ]
    return [
        f"The regression test's batch against the fixed batch it replaced, on the same seeds "
        f"with {f('workers')} workers, one after the other in one run: time ratio "
        f"{f('time_ratio', 3)}, CPU ratio {f('cpu_ratio', 3)} (goal: <= 0.5 with at least the "
        "fixed batch's power; power: the least chance, over the scenarios, to fail a system 15 "
        "points below its threshold):",
        "",
        *_table(["batch", "episodes", "wall [s]", "CPU [s]", "power", "passed"], rows),
    ]


BENCHES: dict[str, Callable[[_Reader], list[str]]] = {
    "perception": _perception,
    "planner": _planner,
    "loop": _loop,
    "self_filter": _self_filter,
    "ros": _ros,
    "cameras": _cameras,
    "regression": _regression,
}
"""Bench name (``bench/NAME.py`` writes ``bench/results/NAME.json``) -> its table formatter."""


def _machine(data: Figures) -> str:
    machine = data.get("machine", {"cores": data.get("cores"), "cpu": data.get("cpu")})
    if isinstance(machine, dict):
        return f"{machine.get('cores')} cores, {machine.get('cpu')}"
    return str(machine)


def bench_section(name: str, data: Figures) -> list[str]:
    """Markdown lines for ``bench/results/NAME.json``: heading, tables, unknown keys last."""
    f = _Reader(data)
    body = BENCHES[name](f)
    rest = [k for k in f.left_over() if not isinstance(data[k], dict)]
    lines = [f"### `bench/{name}.py`", "", f"{_machine(data)}, {data.get('date')}.", "", *body]
    if rest:
        other = [[f"`{k}`", _num(data[k])] for k in rest]
        lines += ["", "Other figures:", "", *_table(["figure", "value"], other)]
    return [*lines, ""]
