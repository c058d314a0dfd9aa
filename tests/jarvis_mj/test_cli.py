"""CLI and scenario input errors (issue 7): exit code 2 and one line naming the field.

Everything runs in-process through ``jarvis_mj.cli.main``; no episode is simulated (a bad input
must fail before any physics is built).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from jarvis_mj.cli import main


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The error line of stderr (argparse prints its usage lines first)."""
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines, "nothing on stderr"
    return lines[-1]


def _flag_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return _error_line(capsys)


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["eval", "--scenario", "nominal", "--episodes", "0"], ["--episodes", "positive"]),
        (["eval", "--scenario", "nominal", "--episodes", "x"], ["--episodes", "integer"]),
        (["eval", "--scenario", "nominal", "--workers", "-1"], ["--workers", "positive"]),
        (["eval", "--scenario", "nominal", "--min-success", "2"], ["--min-success", "[0, 1]"]),
        (["eval", "--scenario", "nominal", "--min-success", "a"], ["--min-success", "number"]),
        (["eval", "--scenario", "nominal"], ["--json", "required"]),
        (["eval", "--json", "x.jsonl"], ["--scenario", "required"]),
        (["episode", "--seed", "-3"], ["--seed", "positive"]),
        (["bench", "nope"], ["name", "perception", "planner", "loop"]),
        (["fly"], ["command", "episode", "eval", "scenarios", "bench"]),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(
    argv: list[str], needles: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if "eval" in argv and "--json" not in argv and "--episodes" in argv:
        argv = [*argv, "--json", str(tmp_path / "out.jsonl")]
    line = _flag_error(argv, capsys)
    for needle in needles:
        assert needle in line, line


def _config_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("jarvis-mj: error: "), lines[0]
    return lines[0]


def test_unknown_scenario_lists_the_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    line = _config_error(["episode", "--scenario", "nominl"], capsys)
    assert "unknown scenario 'nominl'" in line and "nominal" in line and "faults" in line


def test_missing_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.toml"
    line = _config_error(["episode", "--scenario", str(missing)], capsys)
    assert "does not exist" in line and str(missing) in line


def test_eval_rejects_a_bad_scenario_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[faults]\ncamera_bump_deg = 20.0\n')
    out = tmp_path / "out.jsonl"
    argv = ["eval", "--scenario", "nominal", "--scenario", str(bad), "--json", str(out)]
    line = _config_error(argv, capsys)
    assert "faults.camera_bump_deg" in line and "[0.0, 10.0]" in line
    assert not out.exists()  # nothing ran


BAD_FILES = [
    ('name = "x"\nfoo = 1\n', ["unknown field 'foo'", "accepted fields", "time_limit_s"]),
    ('name = "x"\n[human]\nhnd = 1\n', ["unknown field human.hnd", "offer_hand_pos"]),
    ('name = "x"\n[faults]\nyank = 1\n', ["unknown field faults.yank", "yank_at_s", "yank_m"]),
    ('name = "x"\n[scene.lamp]\n', ["unknown section scene.lamp", "board", "camera"]),
    ('name = "x"\n[faults]\nwithdraw_on_close = "yes"\n', ["faults.withdraw_on_close", "true"]),
    ('name = "x"\n[faults]\nslow_perception_frames = 2.5\n', ["slow_perception_frames", "integer"]),
    ('name = "x"\n[faults]\nyank_m = [0.1, 0.0]\n', ["faults.yank_m", "3 numbers"]),
    ('name = "x"\n[faults]\nyank_m = [0.3, 0.0, 0.0]\n', ["faults.yank_m", "0.15"]),
    ('name = "x"\n[faults]\ncamera_bump_deg = -1\n', ["faults.camera_bump_deg", "[0.0, 10.0]"]),
    ('name = "x"\n[faults]\ndepth_drop_rate_hz = 99\n', ["depth_drop_rate_hz", "[0.0, 30.0]"]),
    ('name = "x"\ntime_limit_s = 0\n', ["time_limit_s", "[1.0, 600.0]"]),
    ('name = "x"\nexpect = "maybe"\n', ["expect", "handover", "keep"]),
    ('name = "x"\n[skeleton_noise]\ndropout_max_s = 9\n', ["dropout_max_s", "[0.0, 5.0]"]),
    ('name = "x"\n[randomize]\n"faults.camera_bump_deg" = [1, 20]\n', ["camera_bump_deg", "10.0"]),
    ('name = "x"\n[randomize]\n"human.board_roll_rad" = 3\n', ["randomize", "[low, high]"]),
    pytest.param(
        'name = "x"\nmix = ["nominal", "nope"]\n',
        ["mix", "unknown scenario 'nope'"],
    ),
    ("time_limit_s = 5\n", ["missing field 'name'"]),
    ('name = "x"\ntime_limit_s = \n', ["not valid TOML"]),
]


@pytest.mark.parametrize(("text", "needles"), BAD_FILES)
def test_bad_scenario_file_is_one_line_naming_the_field(
    text: str, needles: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    line = _config_error(["episode", "--scenario", str(path)], capsys)
    assert str(path) in line, line
    for needle in needles:
        assert needle in line, line


def test_scenarios_lists_every_fault_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in (
        "faults ",
        "faults_skeleton",
        "faults_depth",
        "faults_yank",
        "faults_withdraw_close",
        "faults_camera_bump",
        "faults_slow_perception",
    ):
        assert name in out, name
