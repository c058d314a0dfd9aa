"""Executors: the process pool and Ray give the same records; a killed Ray worker is retried."""

from __future__ import annotations

import json
import re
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


def test_ray_retries_a_killed_worker_and_gives_the_same_records(tmp_path: Path) -> None:
    """One Ray instance for both claims: a worker killed while it runs an episode is retried,
    every episode is reported exactly once, and the records (the retried one too) equal those
    of the same jobs run in this process (``_run_one``, as each pool worker runs them). The
    reference runs here, not in a pool: a spawned worker's first episode costs about 5 s of
    CPU more than the rest, and under the suite's load the test took 236 s with one."""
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

    # The two workers start the window-sensed "mine!" episode (it senses nothing and ends in
    # about a second) and the nominal one (a few seconds of sensing and planning), so when the
    # first record comes in the worker still busy is the nominal one's: that is the one killed.
    jobs = dict(scenarios=["withhold", "nominal"], episodes=1, seed=1000, progress=False)
    here = run_batch(json_path=tmp_path / "here.jsonl", workers=1, **jobs)  # type: ignore[arg-type]
    out = tmp_path / "ray.jsonl"
    ray = run_batch(
        json_path=out,
        workers=2,
        executor="ray",
        on_record=kill_a_busy_worker,
        **jobs,  # type: ignore[arg-type]
    )
    assert killed, "no busy Ray worker was found to kill"
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    seeds = [("nominal", 1000), ("withhold", 1000)]
    assert sorted((r["scenario"], r["seed"]) for r in lines) == seeds  # each exactly once
    assert all(r["outcome"] != "crash" for r in lines), [r.get("reason") for r in lines]
    assert _seeded(here) == _seeded(ray)


def test_one_batch_runs_a_count_of_episodes_per_scenario(tmp_path: Path) -> None:
    """``episodes`` as a mapping: each scenario its own count, in one batch (the regression
    test's rounds); a resumed batch with more asked runs only the new seeds."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    for path in (a, b):  # nominal episodes cut to 2 s: a second of CPU each
        path.write_text(f'name = "{path.stem}"\ntime_limit_s = 2.0\n')
    sa, sb = str(a), str(b)
    out = tmp_path / "per.jsonl"
    records = run_batch([sa, sb], {sa: 1, sb: 2}, out, workers=1, seed=50, progress=False)
    assert sorted((r["_job"], r["seed"]) for r in records) == [(sa, 50), (sb, 50), (sb, 51)]
    more = run_batch([sa], {sa: 2}, out, workers=1, seed=50, resume=True, progress=False)
    assert sorted(r["seed"] for r in more) == [50, 51]
    assert len(out.read_text().splitlines()) == 4  # seed 51 of a alone was run
    with pytest.raises(ConfigError, match=r"must name each scenario run \(\['nominal'\]\)"):
        run_batch(["nominal"], {"withhold": 1}, out, workers=1, progress=False)
    with pytest.raises(ConfigError, match=re.escape("integers of at least 1; got {'nominal': 0}")):
        run_batch(["nominal"], {"nominal": 0}, out, workers=1, progress=False)
