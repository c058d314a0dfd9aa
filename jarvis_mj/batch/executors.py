"""Where batch episodes run: in-process, a local process pool, or a Ray cluster.

Every executor takes the same jobs ``(scenario, seed)`` and a picklable ``run(job) -> record``
function, and yields each record as its episode finishes, so the caller writes JSON lines as
results arrive whatever ran them. A job whose worker dies is retried a bounded number of times
and then reported as a ``crash`` record; each job is reported exactly once.

Every executor is a generator that cleans up after itself: when it is closed, or an exception
(``KeyboardInterrupt``, a SIGTERM turned into an exception by the caller) arrives while it
waits, the jobs not yet started are cancelled and the worker processes are stopped (pool
workers terminated, then killed; Ray tasks cancelled with ``force=True`` and a Ray instance
started here shut down) before the exception goes on, so no worker outlives the batch.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable, Generator
from typing import Any

from jarvis_mj.errors import ConfigError

__all__ = ["EXECUTORS", "check_executor", "execute"]

EXECUTORS = ("process", "ray")
Job = tuple[str, int]
Record = dict[str, Any]
Results = Generator[tuple[Job, Record], None, None]

#: How long a stopped pool worker gets to exit after SIGTERM before it is killed [s].
STOP_GRACE_S = 1.0
#: Set (to a token of this batch) in the environment a local Ray instance starts with, so what
#: Ray leaves running after an early stop can be found and killed.
RAY_OWNER_ENV = "JARVIS_MJ_RAY_OWNER"
#: How often the Ray executor wakes up while it waits, so a signal is acted on at once [s].
RAY_POLL_S = 0.2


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


def _in_process(todo: list[Job], run: Callable[[Job], Record]) -> Results:
    for job in todo:
        yield job, run(job)


def _ignore_sigint() -> None:
    """Pool worker initializer: Ctrl-C reaches the whole process group, but only the parent
    decides what happens (it stops the workers); a worker must not print a traceback of its own.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what has not started and stop the workers now: SIGTERM, then SIGKILL."""
    # The executor forgets its processes on shutdown; take them first.
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(STOP_GRACE_S)


def _process_pool(
    todo: list[Job], workers: int, run: Callable[[Job], Record], max_retries: int
) -> Results:
    """A spawn-context pool (no GL context or MuJoCo state crosses a fork).

    A worker that dies breaks the whole pool; the jobs it took down are resubmitted to a fresh
    pool, each at most ``max_retries`` times. Leaving early (closed, or an exception while
    waiting) cancels the rest and stops the workers at once, instead of letting the pool run
    its queue out as ``with ProcessPoolExecutor()`` would.
    """
    ctx = mp.get_context("spawn")
    attempts = dict.fromkeys(todo, 0)
    pending = list(todo)
    while pending:
        retry: list[Job] = []
        pool = cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_ignore_sigint
        )
        try:
            futures = {pool.submit(run, job): job for job in pending}
            for fut in cf.as_completed(futures):
                job = futures[fut]
                try:
                    result = fut.result()
                except cf.process.BrokenProcessPool as exc:
                    attempts[job] += 1
                    if attempts[job] > max_retries:
                        yield job, _crash(job, f"worker died {attempts[job]} times: {exc}")
                    else:
                        retry.append(job)
                else:
                    yield job, result
        except BaseException:  # KeyboardInterrupt, SIGTERM, GeneratorExit: stop everything
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
        pending = retry


def _ray_init(ray: Any, workers: int, address: str | None, token: str) -> None:
    """Start (or join, with ``address``) Ray, keeping the caller's SIGTERM handler.

    ``ray.init`` installs SIGTERM handlers of its own (clean up Ray's processes and exit). Where
    the caller installed one (``evaluate.stop_on_signals``), it is put back, so a SIGTERM stops
    the batch as it does with the process pool; a SIGTERM while Ray starts, which Ray's handler
    turns into ``SystemExit``, is handed to it too. A local instance's processes carry
    ``RAY_OWNER_ENV=token`` in their environment (see :func:`_kill_ray_leftovers`).
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGTERM) if main else None
    try:
        if address is None:
            # A local instance on loopback only, without the dashboard.
            os.environ[RAY_OWNER_ENV] = token
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                log_to_driver=False,
                configure_logging=False,
            )
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    except SystemExit:
        if callable(previous):
            previous(signal.SIGTERM, None)
        raise
    finally:
        os.environ.pop(RAY_OWNER_ENV, None)
        if callable(previous):
            signal.signal(signal.SIGTERM, previous)


def _kill_ray_leftovers(token: str) -> None:
    """SIGKILL what a local Ray instance left running after ``ray.shutdown()`` (Linux).

    Stopped while it starts, Ray can leave agents behind that wait for a GCS that is gone; they
    are found by the token in their environment, so nothing else is touched.
    """
    needle = f"{RAY_OWNER_ENV}={token}".encode()
    try:
        pids = [int(e) for e in os.listdir("/proc") if e.isdigit()]
    except OSError:
        return
    for pid in pids:
        if pid == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/environ", "rb") as f:
                if needle not in f.read().split(b"\0"):
                    continue
            os.kill(pid, signal.SIGKILL)
        except OSError:  # gone meanwhile, or not ours to read
            continue


def _ray(
    todo: list[Job],
    workers: int,
    run: Callable[[Job], Record],
    max_retries: int,
    address: str | None,
) -> Results:
    """One Ray task per episode; Ray itself retries a task whose worker process died.

    Leaving early shuts down the Ray instance if it was started here (its workers go with it,
    and any left are killed); on a cluster it joined, it cancels every task not yet reported
    (``force=True`` kills a running one's worker process).
    """
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--executor ray needs the optional extra: pip install 'jarvis-mj[ray]'"
        ) from None
    started_here = not ray.is_initialized()
    token = f"{os.getpid()}-{time.time_ns()}"
    refs: dict[Any, Job] = {}
    stopped_early = False
    try:
        if started_here:
            _ray_init(ray, workers, address, token)
        remote = ray.remote(max_retries=max_retries, retry_exceptions=False)(_call)
        refs = {remote.remote(run, job): job for job in todo}
        while refs:
            try:
                # With a timeout: Ray's wait looks at signals only every few seconds.
                ready, _ = ray.wait(list(refs), num_returns=1, timeout=RAY_POLL_S)
            except SystemError as exc:
                # A signal handler's exception (KeyboardInterrupt, SIGTERM's) raised while
                # Ray's Cython wait ran comes out wrapped; let it go on as itself.
                cause = exc.__cause__
                if isinstance(cause, BaseException) and not isinstance(cause, Exception):
                    raise cause from None
                raise
            for ref in ready:
                job = refs.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:  # retries exhausted: the worker kept dying
                    result = _crash(job, f"ray task failed after {max_retries} retries: {exc}")
                yield job, result
    except BaseException:  # KeyboardInterrupt, SIGTERM, GeneratorExit: stop every task
        stopped_early = True
        if not (started_here and address is None):
            # On a cluster that outlives this batch, cancel each task (``force=True`` kills a
            # running one's worker). A local instance started here is not: its shutdown below
            # ends every worker, and cancelling a task while it reports back can trip an
            # internal check that kills the driver (Ray's task manager race, e.g.
            # ray-project/ray#54785), turning a clean SIGTERM exit into exit code 1.
            for ref in refs:
                with contextlib.suppress(Exception):  # finished meanwhile, or Ray already gone
                    ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
            if stopped_early and address is None:
                _kill_ray_leftovers(token)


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
) -> Results:
    """Run every job once, yielding ``(job, record)`` as each finishes.

    Close the generator (or let an exception reach it) to stop early: pending jobs are
    cancelled and the workers stopped before ``close()`` returns.
    """
    check_executor(executor, address)
    if executor == "ray":
        return _ray(todo, workers, run, max_retries, address)
    if workers == 1 or len(todo) <= 1:
        return _in_process(todo, run)
    return _process_pool(todo, workers, run, max_retries)
