"""No close on a board the grasp set found no valid pinch of (issue 31). ``pinch`` seed 3214, an
83 x 60 mm round board held deep: on the frame the approach latched its target, the grasp set
found the person's fingers where every member's pads would close (``no_pinch``). The set is
not scored while latched, and the approach went on to close a pad on the fingers (11 N). The
verdict now counts as fingers in the way: the robot backs off and takes another member."""

from __future__ import annotations

import pytest

from jarvis_mj.episode.loop import build_episode
from planner.controller import HandoffController


def test_a_latched_no_pinch_backs_off_and_hands_over() -> None:
    rec = build_episode("pinch", 3214).run()
    assert rec.outcome == "success"
    assert rec.back_offs.get("fingers_in_the_way", 0) >= 1


def test_without_the_verdict_the_pad_closes_on_the_fingers(monkeypatch: pytest.MonkeyPatch) -> None:
    """The defect, so the test above can fail: the latch-time verdict ignored."""
    original = HandoffController._check_fingers

    def ignoring(self, result, tcp_p, tcp_r, t):  # type: ignore[no-untyped-def]
        chooser = self.grasp_set
        saved, chooser.no_pinch = chooser.no_pinch, False
        try:
            original(self, result, tcp_p, tcp_r, t)
        finally:
            chooser.no_pinch = saved

    monkeypatch.setattr(HandoffController, "_check_fingers", ignoring)
    rec = build_episode("pinch", 3214).run()
    assert rec.outcome == "hand_contact"
