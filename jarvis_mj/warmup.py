"""Compile the numba kernels once, before anything runs them in parallel:
``python -m jarvis_mj.warmup``.

The compiled loops (``perception/_*_kernels.py``, ``jarvis_mj/sim/_raycast_kernels.py``,
``jarvis_mj/robot/_self_filter_kernels.py``, ``planner/grasp_set/_edges_kernels.py``) are cached
on disk beside their modules, so only the first process on a machine compiles them: about 100 s
of one core on the 2-core machine this project is measured on (2026-12-21, most of it numba's
type inference and LLVM on ``perception._segment_kernels``). A process that starts while the
cache is empty compiles them too, each on its own: a fresh checkout's test suite started that
way three times over (the regression batch's two workers and the other xdist worker), and its
first Ray and process-pool tests waited on it. The Makefile's ``kernels`` target (a
prerequisite of ``make test``) runs this module once after the install, and again only when a
kernel module changes.

What it runs is an ordinary episode (``nominal`` seed 0, window sensing; its record is
discarded), so every kernel an episode calls compiles for the argument types episodes pass:
on 2026-12-21 a full-sensing ``nominal`` episode and a ``steep`` one compiled nothing after
it. It prints how many kernels it compiled: 0 when the cache was already warm.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

__all__ = ["main", "warm"]


def _counter() -> tuple[Any, list[str]]:
    """A numba event listener that notes each kernel compiled (a cache miss: numba's
    ``numba:compile`` event is not raised for an overload loaded from the cache)."""
    from numba.core import event

    names: list[str] = []

    class Counter(event.Listener):  # type: ignore[misc]
        def on_start(self, ev: Any) -> None:
            pass

        def on_end(self, ev: Any) -> None:
            fn = getattr(ev.data.get("dispatcher"), "py_func", None)
            names.append("?" if fn is None else f"{fn.__module__}.{fn.__qualname__}")

    return Counter(), names


def warm() -> list[str]:
    """Run the warm-up episode; the kernels it compiled (none when the cache was warm)."""
    from numba.core import event

    from jarvis_mj.episode.loop import build_episode

    listener, names = _counter()
    event.register("numba:compile", listener)
    try:
        build_episode("nominal", 0, sensing="window").run()
    finally:
        event.unregister("numba:compile", listener)
    return sorted(set(names))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m jarvis_mj.warmup",
        description="Compile the numba kernels into their on-disk cache (once per checkout; "
        "a warm cache compiles nothing).",
    )
    parser.parse_args(argv)
    t0 = time.perf_counter()
    compiled = warm()
    print(
        f"jarvis-mj warmup: {len(compiled)} kernels compiled in {time.perf_counter() - t0:.1f} s "
        "(0: the cache was warm)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
