"""Make the small ROS 2 test bags under ``tests/data/ros/`` (issue 32), from one episode.

``nominal`` seed 0 (window sensing, the default variant) runs once; the cycles from
``START_S`` to ``STOP_S`` of simulated time are written twice, as a real robot's recorder would
store them:

* ``nominal_seed0_32fc1.mcap``: MCAP, depth ``32FC1`` (float32 metres);
* ``nominal_seed0_16uc1/``: a rosbag2 folder of SQLite storage (``metadata.yaml`` + ``.db3``),
  depth ``16UC1`` (millimetres);

and the episode's own perception of those frames goes to ``nominal_seed0_perception.jsonl``
(stamp, status, grasp position), which ``tests/jarvis_mj/test_ros_bags.py`` compares
``jarvis-mj perceive`` with. The images hold what the window sensor measured (the pixels
perception reads; NaN / 0 elsewhere), which keeps the two bags under 5 MB together.

Run: ``.venv/bin/python scripts/make_test_bags.py`` (it replaces the files).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jarvis_mj.episode.loop import build_episode  # noqa: E402
from jarvis_mj.ros.export import McapRecorder, Observers  # noqa: E402

OUT = ROOT / "tests" / "data" / "ros"
SCENARIO, SEED = "nominal", 0
START_S, STOP_S = 3.5, 4.5


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    mcap = OUT / f"{SCENARIO}_seed{SEED}_32fc1.mcap"
    sqlite = OUT / f"{SCENARIO}_seed{SEED}_16uc1"
    golden = OUT / f"{SCENARIO}_seed{SEED}_perception.jsonl"
    mcap.unlink(missing_ok=True)
    shutil.rmtree(sqlite, ignore_errors=True)
    episode = build_episode(SCENARIO, SEED)
    lines: list[str] = []
    update = episode.perceiver.update

    def recorded(frame, skeleton, self_mask=None):  # type: ignore[no-untyped-def]
        result = update(frame, skeleton, self_mask=self_mask)
        if START_S <= frame.stamp_s <= STOP_S:
            grasp = None if result.grasp is None else result.grasp.position.tolist()
            lines.append(
                json.dumps(
                    {"stamp_s": frame.stamp_s, "status": result.status.value, "grasp": grasp}
                )
            )
        return result

    episode.perceiver.update = recorded  # type: ignore[method-assign]
    result = episode.run(
        Observers(
            McapRecorder(mcap, "32FC1", start_s=START_S, stop_s=STOP_S),
            McapRecorder(sqlite, "16UC1", start_s=START_S, stop_s=STOP_S, storage="sqlite3"),
        )
    )
    golden.write_text("\n".join(lines) + "\n")
    size = mcap.stat().st_size + sum(p.stat().st_size for p in sqlite.iterdir())
    print(f"{SCENARIO} seed {SEED}: {result.outcome}; {len(lines)} frames; {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
