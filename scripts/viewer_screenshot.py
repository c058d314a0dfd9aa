"""Screenshot of the Rerun viewer on a real episode, for the README (headless).

    python scripts/viewer_screenshot.py [--scenario nominal] [--seed 1000] [--until-phase CLOSE]

Records the episode up to shortly after the controller first enters ``--until-phase`` (the
viewer opens a file at its end with the time panel "following"), then runs the native viewer
under Xvfb with ``--screenshot-to``. Needs Debian's xvfb and mesa-vulkan-drivers.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jarvis_mj.episode.loop import build_episode  # noqa: E402
from jarvis_mj.viz import Recorder  # noqa: E402


class _StopAfterPhase(Recorder):
    """A recorder that ends the episode ``extra_s`` after the controller enters a phase."""

    def __init__(self, phase: str, extra_s: float, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self.phase, self.extra_s, self.t_phase = phase, extra_s, None

    def on_cycle(self, episode, frame, result, command):  # type: ignore[no-untyped-def]
        super().on_cycle(episode, frame, result, command)
        if command.phase.name == self.phase and self.t_phase is None:
            self.t_phase = episode.data.time
        if self.t_phase is not None and episode.data.time > self.t_phase + self.extra_s:
            episode.spec = dataclasses.replace(episode.spec, time_limit_s=episode.data.time)

    def on_end(self, episode, result):  # type: ignore[no-untyped-def]
        # The episode was cut short for the picture: say so instead of logging a timeout.
        self.on_event(episode, f"(recording stopped for the screenshot in {self.phase})")
        self.flush_bodies()
        self.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--until-phase", default="CLOSE")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "viewer.png")
    args = ap.parse_args()
    rrd = ROOT / "out" / "screenshot.rrd"
    episode = build_episode(args.scenario, args.seed, sensing="full")  # the whole image
    episode.run(_StopAfterPhase(args.until_phase, 0.4, rrd_path=rrd, play_state="following"))
    if shutil.which("xvfb-run") is None:
        sys.exit("xvfb-run not found: apt-get install xvfb mesa-vulkan-drivers")
    rerun = Path(sys.executable).with_name("rerun")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", str(rerun), str(rrd),
         "--window-size", "1600x1000", "--screenshot-to", str(args.out)],
        check=True, timeout=300,
    )  # fmt: skip
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
