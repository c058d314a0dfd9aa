"""Executors: the process pool and Ray give the same records; a killed Ray worker is retried."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jarvis_mj.batch.evaluate import run_batch
from jarvis_mj.batch.executors import execute
from jarvis_mj.episode.scoring import EpisodeResult
from jarvis_mj.errors import ConfigError

WALL = set(EpisodeResult.WALL_CLOCK_FIELDS)


def _seeded(records: list[dict]) -> dict[tuple[str, int], dict]:
    return {(r["_job"], r["seed"]): {k: v for k, v in r.items() if k not in WALL} for r in records}


def test_unknown_executor_and_stray_address_are_clear_errors() -> None:
    with pytest.raises(ConfigError, match=r"--executor must be one of \['process', 'ray'\]"):
        execute([("nominal", 0)], lambda job: {}, 1, executor="dask")
    with pytest.raises(ConfigError, match="--address is only for --executor ray"):
        execute([("nominal", 0)], lambda job: {}, 1, executor="process", address="x:1")


def test_ray_gives_the_same_records_as_the_process_pool(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the optional extra 'ray' is not installed")
    jobs = dict(scenarios=["withhold", "nominal"], episodes=1, workers=2, seed=1000, progress=False)
    pool = run_batch(json_path=tmp_path / "pool.jsonl", **jobs)  # type: ignore[arg-type]
    ray = run_batch(json_path=tmp_path / "ray.jsonl", executor="ray", **jobs)  # type: ignore[arg-type]
    assert _seeded(pool) == _seeded(ray)
    assert len((tmp_path / "ray.jsonl").read_text().splitlines()) == 2


def test_a_killed_ray_worker_is_retried_and_every_episode_reported_once(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the optional extra 'ray' is not installed")
    import psutil

    killed: list[int] = []

    def kill_a_busy_worker(record: dict) -> None:
        if killed:
            return
        for proc in psutil.process_iter(["pid", "cmdline"]):
            cmd = " ".join(proc.info["cmdline"] or [])
            if cmd.startswith("ray::_call"):
                proc.kill()
                killed.append(proc.info["pid"])
                return

    out = tmp_path / "kill.jsonl"
    # Full sensing keeps each episode busy for seconds (a window-sensed "mine!" episode senses
    # nothing and can finish before the first record is reported), so a worker is caught busy.
    records = run_batch(
        ["withhold"], 3, out, workers=2, seed=1000, progress=False, executor="ray",
        on_record=kill_a_busy_worker, sensing="full",
    )  # fmt: skip
    assert killed, "no busy Ray worker was found to kill"
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted(r["seed"] for r in lines) == [1000, 1001, 1002]  # each exactly once
    assert sorted(r["seed"] for r in records) == [1000, 1001, 1002]
    assert all(r["outcome"] != "crash" for r in lines), [r.get("reason") for r in lines]
