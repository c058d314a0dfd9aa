"""Batch evaluation: seeded episodes in worker processes, JSON lines written as they finish.

An interrupted run keeps every episode it finished; ``resume=True`` skips the (scenario, seed)
pairs already in the file. The summary per scenario gives the success rate with a 95% Wilson
interval, failure-mode counts, time to handover, worst clearance and latency percentiles.

The results file has one writer: :func:`run_batch` holds an exclusive ``flock`` on it for the
whole batch, so a second batch on the same file refuses at once. Before appending it repairs a
torn last line (left by a run killed mid-write), and it leaves only complete lines however it
stops. Readers count each episode once (:func:`record_key`; the last complete record wins).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import json
import numbers
import os
import re
import signal
import sys
import traceback
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jarvis_mj.batch.executors import check_executor, execute
from jarvis_mj.batch.stats import SuccessSummary, peak_value, summed_counts, wilson_interval
from jarvis_mj.config.scenario import load_scenario
from jarvis_mj.config.variants import DEFAULT_VARIANT, load_variant
from jarvis_mj.episode.scoring import OUTCOMES
from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.sensors import DEFAULT_SENSING, SENSING_MODES

__all__ = [
    "ScenarioSummary",
    "Terminated",
    "batch_records",
    "format_table",
    "raise_if_stopped",
    "read_records",
    "record_key",
    "record_sensing",
    "record_variant",
    "run_batch",
    "stop_on_signals",
    "summarize",
    "wilson_interval",
]


def _run_one(
    job: tuple[str, int],
    record_failures: str | None = None,
    sensing: str = DEFAULT_SENSING,
    variant: str = DEFAULT_VARIANT,
    mcap_failures: str | None = None,
) -> dict[str, Any]:
    scenario, seed = job
    from jarvis_mj.episode.loop import run_episode

    try:
        record = run_episode(scenario, seed, sensing=sensing, variant=variant).to_dict()
        if (record_failures or mcap_failures) and not record["success"]:
            # Same scenario + seed + sensing + variant => the same episode: replay it, the
            # recorders on.
            from jarvis_mj.ros.export import McapRecorder, Observers
            from jarvis_mj.viz import Recorder

            safe = Path(scenario).stem.replace("/", "_")
            tag = "" if variant == DEFAULT_VARIANT else f"_{Path(variant).stem}"
            stem = f"{safe}{tag}_seed{seed}"
            observers: list[Any] = []
            if record_failures:
                record["rrd"] = str(Path(record_failures) / f"{stem}.rrd")
                observers.append(Recorder(rrd_path=record["rrd"]))
            if mcap_failures:
                path = Path(mcap_failures) / f"{stem}.mcap"
                path.unlink(missing_ok=True)  # a resumed batch replays the episode again
                record["mcap"] = str(path)
                observers.append(McapRecorder(path))
            run_episode(scenario, seed, Observers(*observers), sensing=sensing, variant=variant)
        return record
    except Exception as exc:  # a crash is a result to report, never a lost episode
        raise_if_stopped(exc)  # unless it is a stop signal that compiled code disguised
        return {
            "scenario": scenario,
            "seed": seed,
            "sensing": sensing,
            "variant": variant,
            "outcome": "crash",
            "success": False,
            "reason": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=5),
        }


def record_sensing(record: dict[str, Any]) -> str:
    """The sensing mode a record was measured with (records from before the field: full)."""
    return str(record.get("sensing", "full"))


def record_variant(record: dict[str, Any]) -> str:
    """The variant a record was measured with (records from before the field: ``ours``)."""
    return str(record.get("variant", DEFAULT_VARIANT))


def record_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """What makes two records the same episode: the scenario as run (``_job``), the seed, the
    sensing mode (``full`` for records from before the field) and the variant (``ours``)."""
    return (
        record.get("_job", record.get("scenario")),
        record.get("seed"),
        record_sensing(record),
        record_variant(record),
    )


_OBJECT_START = re.compile(r'\{"')


def _parse_line(line: str) -> dict[str, Any] | None:
    """One record, or ``None`` for a line that holds none.

    A line that does not parse may be a torn record with a complete one appended to it (what a
    resume did before torn tails were repaired): the complete record is its longest suffix that
    parses as a record.
    """
    try:
        record = json.loads(line)
    except ValueError:
        record = None
        for m in reversed(list(_OBJECT_START.finditer(line, 1))):
            try:
                candidate = json.loads(line[m.start() :])
            except ValueError:
                continue
            if isinstance(candidate, dict) and "seed" in candidate and "outcome" in candidate:
                record = candidate
                break
    return record if isinstance(record, dict) else None


def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of a JSON-lines file, each episode (:func:`record_key`) once.

    A torn line from a killed run is skipped; where the same episode appears more than once
    (a crash retried by ``--resume``, or files concatenated), the last record counts, in the
    place of the first.
    """
    by_key: dict[tuple[Any, ...], dict[str, Any]] = {}
    if not path.exists():
        return []
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip()
        if line and (record := _parse_line(line)) is not None:
            by_key[record_key(record)] = record
    return list(by_key.values())


class Terminated(BaseException):
    """SIGTERM, as an exception in the main thread (see :func:`stop_on_signals`).

    Like ``KeyboardInterrupt`` it is not an ``Exception``: an episode never turns it into a
    ``crash`` record, and every ``finally`` on the way up runs (workers stopped, file closed).
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(signum)
        self.signum = signum


_stop_signal: int | None = None
"""The signal that stopped the batch (:func:`stop_on_signals`); None while none has."""


def _stop_exception(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def raise_if_stopped(cause: BaseException | None = None) -> None:
    """Raise the stop again if a signal stopped the batch (:func:`stop_on_signals`).

    The handler's exception is raised wherever the main thread is when the signal arrives,
    and not every place hands it on: compiled code that calls back into Python turns it into
    another exception (numba's boxing of an array it returns reports a ``SystemError``, which
    an episode would record as a crash) or drops it. The batch calls this where that would
    otherwise go unnoticed: before it records a crash, and after each episode.
    """
    if _stop_signal is not None:
        raise _stop_exception(_stop_signal) from cause


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within this block SIGTERM raises :class:`Terminated` and SIGINT ``KeyboardInterrupt``
    in the main thread, once: a further signal while the batch is stopping is ignored, so the
    clean-up (cancel the episodes, stop the workers, close the file) is not cut short. The
    signal is remembered as well (:func:`raise_if_stopped`), so a stop that compiled code
    swallowed or turned into another exception still stops the batch. The previous handlers
    come back on exit.
    """
    global _stop_signal

    def handler(signum: int, frame: object) -> None:
        global _stop_signal
        if _stop_signal is not None:
            return
        _stop_signal = signum
        raise _stop_exception(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        _stop_signal = None


def _lock(path: Path) -> int:
    """Open ``path`` for appending (created if missing) under an exclusive, non-blocking flock.

    The lock goes with the open file: it is released when the descriptor is closed or the
    process dies, however it dies, so a killed run never leaves a stale lock behind.
    """
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ConfigError(
            f"{path} is being written by another jarvis-mj eval; wait for it to finish "
            "(or stop it), or write to another --json file"
        ) from None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _repair_tail(fd: int) -> str | None:
    """Make the file end at a complete line; say what was done (``None``: nothing to do).

    A last line without its newline is either a complete record (kept, the newline added) or a
    torn one (cut off: the file is truncated to the end of the last complete line).
    """
    size = os.fstat(fd).st_size
    if size == 0 or os.pread(fd, 1, size - 1) == b"\n":
        return None
    start, end = 0, size
    while end > 0:  # find the last newline, reading backwards
        lo = max(0, end - 65536)
        i = os.pread(fd, end - lo, lo).rfind(b"\n")
        if i >= 0:
            start = lo + i + 1
            break
        end = lo
    tail = os.pread(fd, size - start, start)
    if _parse_line(tail.decode(errors="replace").strip()) is not None:
        os.write(fd, b"\n")
        return "its last line had no newline; added one (the record is kept)"
    os.ftruncate(fd, start)
    return (
        f"its last line was torn ({len(tail)} bytes, a run killed while writing it); "
        "removed it (every complete record is kept)"
    )


def _append(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def batch_records(
    json_path: Path,
    scenarios: Iterable[str],
    episodes: int | Mapping[str, int],
    seed: int = 0,
    sensing: str = DEFAULT_SENSING,
    variant: str = DEFAULT_VARIANT,
) -> list[dict[str, Any]]:
    """The records in ``json_path`` that finish episodes of this batch (what ``resume`` skips):
    same scenario as run, a seed of the batch, same ``sensing`` and ``variant`` (its ``ref``),
    not a crash."""
    keys = set(_jobs(scenarios, episodes, seed))
    return [
        r
        for r in read_records(json_path)
        if (r.get("_job"), r.get("seed")) in keys
        and r.get("outcome") != "crash"
        and record_sensing(r) == sensing
        and record_variant(r) == variant
    ]


def _jobs(
    scenarios: Iterable[str], episodes: int | Mapping[str, int], seed: int
) -> list[tuple[str, int]]:
    if isinstance(episodes, Mapping):
        return [(s, seed + i) for s in scenarios for i in range(episodes[s])]
    return [(s, seed + i) for s in scenarios for i in range(episodes)]


def _check_episodes(scenarios: list[str], episodes: int | Mapping[str, int]) -> None:
    """:class:`ConfigError` unless ``episodes`` is a count of at least 1, or a mapping that
    gives each of ``scenarios`` (and nothing else) one."""
    if not isinstance(episodes, Mapping):
        if episodes < 1:
            raise ConfigError(f"--episodes must be at least 1; got {episodes}")
        return
    if set(episodes) != set(scenarios):
        raise ConfigError(
            f"episodes per scenario must name each scenario run ({sorted(set(scenarios))}); "
            f"got {sorted(episodes)}"
        )
    bad = {
        k: v
        for k, v in episodes.items()
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1
    }
    if bad:
        raise ConfigError(f"episodes per scenario must be integers of at least 1; got {bad}")


def run_batch(
    scenarios: list[str],
    episodes: int | Mapping[str, int],
    json_path: Path,
    workers: int | None = None,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    on_record: Any = None,
    record_failures: Path | None = None,
    executor: str = "process",
    mcap_failures: Path | None = None,
    address: str | None = None,
    sensing: str = DEFAULT_SENSING,
    variant: str = DEFAULT_VARIANT,
) -> list[dict[str, Any]]:
    """Run ``episodes`` seeds (``seed``, ``seed + 1``, ...) of each scenario with one
    ``variant`` of the robot (:mod:`jarvis_mj.config.variants`: a built-in name or a file path).
    ``episodes`` may give each scenario a count of its own (a mapping from every name in
    ``scenarios``): one batch, one set of worker processes, for all of them (a worker's first
    episode costs several seconds more than the rest: the Menagerie meshes and the kernels).

    Each finished episode is appended to ``json_path`` at once, whichever executor
    (``jarvis_mj.batch.executors``: "process" pool or "ray") ran it. Returns all records of this
    batch (including those found in the file when resuming: only those of the same
    ``sensing`` and variant, so a resumed batch is the batch that was asked for).

    The file is locked for the whole batch (:class:`ConfigError` at once if another batch holds
    it), a torn last line is repaired before appending (said on stderr), and an exception
    (``KeyboardInterrupt``, :class:`Terminated`) stops the workers and leaves only complete
    lines before it goes on.
    """
    if sensing not in SENSING_MODES:
        raise ConfigError(f"--sensing must be one of {list(SENSING_MODES)}; got {sensing!r}")
    _check_episodes(scenarios, episodes)
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1; got {workers}")
    check_executor(executor, address)
    variant = load_variant(variant).ref  # fail fast on a bad name or file
    for s in scenarios:
        load_scenario(s)  # fail fast, naming the bad file or field
    json_path.parent.mkdir(parents=True, exist_ok=True)
    fd = _lock(json_path)  # before anything touches the file
    bar = None
    try:
        done: list[dict[str, Any]] = []
        if resume:
            repaired = _repair_tail(fd)
            if repaired is not None:
                print(f"jarvis-mj: {json_path}: {repaired}", file=sys.stderr)
            done = batch_records(json_path, scenarios, episodes, seed, sensing, variant)
        else:
            os.ftruncate(fd, 0)
        finished = {(r["_job"], r["seed"]) for r in done}
        todo = [j for j in _jobs(scenarios, episodes, seed) if j not in finished]
        results = list(done)
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc="episodes", unit="ep", leave=False)
        run = functools.partial(
            _run_one,
            record_failures=None if record_failures is None else str(record_failures),
            mcap_failures=None if mcap_failures is None else str(mcap_failures),
            sensing=sensing,
            variant=variant,
        )
        finished_jobs = execute(todo, run, workers, executor, address)
        try:
            for job, result in finished_jobs:
                record = {**result, "_job": job[0]}
                _append(fd, (json.dumps(record, sort_keys=True) + "\n").encode())
                results.append(record)
                if on_record is not None:
                    on_record(record)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"{record['_job']}#{record['seed']}: {record['outcome']}")
                raise_if_stopped()  # a stop the episode swallowed: no further episode starts
        finally:
            finished_jobs.close()  # stops the workers if the loop is left early
    finally:
        if bar is not None:
            bar.close()
        try:
            _repair_tail(fd)  # a write cut short by a signal leaves no partial line
        finally:
            os.close(fd)
    return results


@dataclass(frozen=True, kw_only=True)
class ScenarioSummary(SuccessSummary):
    """One scenario's episodes (:func:`summarize`): the success summary
    (:class:`jarvis_mj.batch.stats.SuccessSummary`: its time to handover the mean over the
    episodes that have one) with the latencies, the left-handed people and the waits."""

    scenario: str
    perception_p50_ms: float | None
    perception_p99_ms: float | None
    ik_p50_ms: float | None
    ik_p99_ms: float | None
    left_handed: tuple[int, int] = (0, 0)
    """(successes, episodes) of the left-handed people among them."""
    peak_contact_force_n: float | None = None
    """The largest robot-human contact force of any episode [N] (0 when none touched; None
    when no record has the figure)."""
    peak_speed_within_30cm_m_s: float | None = None
    """The largest speed of a robot point within 30 cm of the person in any episode [m/s]
    (the records' ``peak_speed_within_30cm_m_s``, to be held below ISO/TS 15066's transient
    limits: ``jarvis_mj.episode.safety``; None when no record has the figure)."""
    timeout_waits: dict[str, int] = dataclasses.field(default_factory=dict)
    """Of the episodes that timed out in WAIT, how many by why the robot waited longest
    (their records' ``wait_s``)."""


def wait_cause(record: dict[str, Any]) -> str | None:
    """Why an episode that timed out in WAIT waited: the cause with the most seconds in its
    ``wait_s`` (None for other episodes, or records without it)."""
    waits = record.get("wait_s") or {}
    if record.get("outcome") != "timeout" or record.get("final_phase") != "WAIT" or not waits:
        return None
    return max(sorted(waits), key=lambda why: waits[why])


def _mean(xs: list[float]) -> float | None:
    return sum(xs) / len(xs) if xs else None


GROUP_FIELDS = ("camera_model", "handedness", "variant", "sensing")
"""Record fields an eval table can be split by (``eval --by``)."""


def summarize(records: list[dict[str, Any]], group_by: str | None = None) -> list[ScenarioSummary]:
    """One summary per scenario (by the name it was run as), in first-seen order; with
    ``group_by`` (one of :data:`GROUP_FIELDS`) one per scenario and value of that field,
    named ``scenario [value]``."""
    if group_by is not None and group_by not in GROUP_FIELDS:
        raise ConfigError(f"--by must be one of {list(GROUP_FIELDS)}; got {group_by!r}")
    by: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        name = r.get("_job", r["scenario"])
        if group_by is not None:
            name = f"{name} [{r.get(group_by, '-')}]"
        by.setdefault(name, []).append(r)
    out = []
    for name, rs in by.items():
        k = sum(1 for r in rs if r.get("success"))
        counts = {o: 0 for o in (*OUTCOMES, "crash")}
        for r in rs:
            counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
        tth = [r["time_to_handover_s"] for r in rs if r.get("time_to_handover_s") is not None]
        clear = [r["min_clearance_m"] for r in rs if r.get("min_clearance_m") is not None]
        lefts = [r for r in rs if r.get("handedness") == "left"]
        waits: dict[str, int] = {}
        for r in rs:
            why = wait_cause(r)
            if why is not None:
                waits[why] = waits.get(why, 0) + 1

        def pct(key: str, which: str, rs: list[dict[str, Any]] = rs) -> float | None:
            vals = [r[key][which] for r in rs if r.get(key) and r[key].get(which) is not None]
            if not vals:
                return None
            return max(vals) if which == "p99" else sorted(vals)[len(vals) // 2]

        out.append(
            ScenarioSummary(
                scenario=name,
                n=len(rs),
                successes=k,
                rate=k / len(rs),
                ci95=wilson_interval(k, len(rs)),
                outcomes={o: c for o, c in counts.items() if c},
                mean_time_to_handover_s=_mean(tth),
                worst_clearance_m=min(clear) if clear else None,
                perception_p50_ms=pct("perception_ms", "p50"),
                perception_p99_ms=pct("perception_ms", "p99"),
                ik_p50_ms=pct("ik_ms", "p50"),
                ik_p99_ms=pct("ik_ms", "p99"),
                back_offs=summed_counts(rs, "back_offs"),
                left_handed=(sum(1 for r in lefts if r.get("success")), len(lefts)),
                timeout_waits=dict(sorted(waits.items(), key=lambda kv: (-kv[1], kv[0]))),
                peak_contact_force_n=_peak_force(rs),
                peak_speed_within_30cm_m_s=peak_value(rs, "peak_speed_within_30cm_m_s"),
            )
        )
    return out


def _peak_force(records: list[dict[str, Any]]) -> float | None:
    """The largest ``peak_contact_force_n`` of ``records`` [N]: 0 for records that have the key
    with no contact (None), None when none has the key (older records)."""
    if not any("peak_contact_force_n" in r for r in records):
        return None
    return max(float(r.get("peak_contact_force_n") or 0.0) for r in records)


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_table(summaries: list[ScenarioSummary]) -> str:
    """A Markdown table of the summaries."""
    lefties = any(s.left_handed[1] for s in summaries)
    head = (
        "| scenario | n | success | 95% CI | failures | back-offs | time to handover [s] | "
        "worst clearance [mm] | peak contact force [N] | peak speed within 30 cm [m/s] | "
        "perception p50/p99 [ms] | IK p50/p99 [ms] |"
        + (" left-handed success |" if lefties else "")
        + "\n|---|---:|---:|---|---|---|---:|---:|---:|---:|---:|---:|"
        + ("---:|" if lefties else "")
        + "\n"
    )
    rows = []
    for s in summaries:
        fails = ", ".join(f"{o} {c}" for o, c in s.outcomes.items() if o != "success") or "-"
        if s.timeout_waits:
            fails += " (in WAIT: " + ", ".join(f"{w} {c}" for w, c in s.timeout_waits.items()) + ")"
        backs = ", ".join(f"{why} {c}" for why, c in s.back_offs.items()) or "-"
        clear = None if s.worst_clearance_m is None else 1000 * s.worst_clearance_m
        left = f" {s.left_handed[0]}/{s.left_handed[1]} |" if lefties else ""
        rows.append(
            f"| {s.scenario} | {s.n} | {100 * s.rate:.0f}% | "
            f"{100 * s.ci95[0]:.0f}-{100 * s.ci95[1]:.0f}% | {fails} | {backs} | "
            f"{_f(s.mean_time_to_handover_s, '.2f')} | {_f(clear, '.0f')} | "
            f"{_f(s.peak_contact_force_n, '.0f')} | {_f(s.peak_speed_within_30cm_m_s, '.2f')} | "
            f"{_f(s.perception_p50_ms, '.2f')}/{_f(s.perception_p99_ms, '.2f')} | "
            f"{_f(s.ik_p50_ms, '.2f')}/{_f(s.ik_p99_ms, '.2f')} |{left}"
        )
    return head + "\n".join(rows)
