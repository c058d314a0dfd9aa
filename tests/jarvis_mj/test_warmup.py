"""The warm-up leaves the kernels compiled on disk: a new process compiles none of them."""

from __future__ import annotations

import os
import subprocess
import sys

from jarvis_mj.warmup import warm


def test_after_the_warm_up_a_new_process_compiles_no_kernel() -> None:
    warm()  # compiles whatever this checkout's cache lacks (nothing after `make kernels`)
    out = subprocess.run(
        [sys.executable, "-m", "jarvis_mj.warmup"],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        timeout=300,
    ).stdout
    assert "jarvis-mj warmup: 0 kernels compiled" in out, out
