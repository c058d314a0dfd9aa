"""Where batch episodes run: in-process, a local process pool, or a Ray cluster.

Every executor takes the same jobs ``(scenario, seed)`` and a picklable ``run(job) -> record``
function, and yields each record as its episode finishes, so the caller writes JSON lines as
results arrive whatever ran them. A job whose worker dies is retried a bounded number of times
and then reported as a ``crash`` record; each job is reported exactly once.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from collections.abc import Callable, Iterator
from typing import Any

from jarvis_mj.errors import ConfigError

__all__ = ["EXECUTORS", "check_executor", "execute"]

EXECUTORS = ("process", "ray")
Job = tuple[str, int]
Record = dict[str, Any]


def _crash(job: Job, reason: str) -> Record:
    return {
        "scenario": job[0],
        "seed": job[1],
        "outcome": "crash",
        "success": False,
        "reason": reason,
    }


def _call(run: Callable[[Job], Record], job: Job) -> Record:
    """A plain function for Ray to wrap (``run`` may be a partial, which Ray cannot)."""
    return run(job)


def _in_process(todo: list[Job], run: Callable[[Job], Record]) -> Iterator[tuple[Job, Record]]:
    for job in todo:
        yield job, run(job)


def _process_pool(
    todo: list[Job], workers: int, run: Callable[[Job], Record], max_retries: int
) -> Iterator[tuple[Job, Record]]:
    """A spawn-context pool (no GL context or MuJoCo state crosses a fork).

    A worker that dies breaks the whole pool; the jobs it took down are resubmitted to a fresh
    pool, each at most ``max_retries`` times.
    """
    ctx = mp.get_context("spawn")
    attempts = dict.fromkeys(todo, 0)
    pending = list(todo)
    while pending:
        retry: list[Job] = []
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(run, job): job for job in pending}
            for fut in cf.as_completed(futures):
                job = futures[fut]
                try:
                    yield job, fut.result()
                except cf.process.BrokenProcessPool as exc:
                    attempts[job] += 1
                    if attempts[job] > max_retries:
                        yield job, _crash(job, f"worker died {attempts[job]} times: {exc}")
                    else:
                        retry.append(job)
        pending = retry


def _ray(
    todo: list[Job],
    workers: int,
    run: Callable[[Job], Record],
    max_retries: int,
    address: str | None,
) -> Iterator[tuple[Job, Record]]:
    """One Ray task per episode; Ray itself retries a task whose worker process died."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--executor ray needs the optional extra: pip install 'jarvis-mj[ray]'"
        ) from None
    started_here = not ray.is_initialized()
    if started_here:
        if address is None:
            # A local instance on loopback only, without the dashboard.
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                log_to_driver=False,
                configure_logging=False,
            )
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(max_retries=max_retries, retry_exceptions=False)(_call)
        refs = {remote.remote(run, job): job for job in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                job = refs.pop(ref)
                try:
                    yield job, ray.get(ref)
                except ray.exceptions.RayError as exc:  # retries exhausted: the worker kept dying
                    yield job, _crash(job, f"ray task failed after {max_retries} retries: {exc}")
    finally:
        if started_here:
            ray.shutdown()


def check_executor(executor: str, address: str | None) -> None:
    """Raise :class:`ConfigError` for an unknown executor or a stray ``--address``."""
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {list(EXECUTORS)}; got {executor!r}")
    if address is not None and executor != "ray":
        raise ConfigError("--address is only for --executor ray")


def execute(
    todo: list[Job],
    run: Callable[[Job], Record],
    workers: int,
    executor: str = "process",
    address: str | None = None,
    max_retries: int = 2,
) -> Iterator[tuple[Job, Record]]:
    """Run every job once, yielding ``(job, record)`` as each finishes."""
    check_executor(executor, address)
    if executor == "ray":
        return _ray(todo, workers, run, max_retries, address)
    if workers == 1 or len(todo) <= 1:
        return _in_process(todo, run)
    return _process_pool(todo, workers, run, max_retries)
