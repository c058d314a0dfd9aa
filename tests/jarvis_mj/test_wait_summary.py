"""Timeouts in WAIT are summarised by why the robot waited (records' ``wait_s``)."""

from __future__ import annotations

from jarvis_mj.batch.evaluate import format_table, summarize, wait_cause


def _record(seed: int, outcome: str, final_phase: str, wait_s: dict[str, float]) -> dict:
    return {
        "scenario": "steep",
        "seed": seed,
        "outcome": outcome,
        "success": outcome == "success",
        "final_phase": final_phase,
        "time_to_handover_s": 4.0 if outcome == "success" else None,
        "min_clearance_m": 0.05,
        "perception_ms": {"p50": 0.5, "p99": 1.0},
        "ik_ms": {"p50": 0.8, "p99": 2.0},
        "wait_s": wait_s,
    }


def test_the_longest_wait_is_the_cause_of_a_timeout_in_wait() -> None:
    r = _record(1, "timeout", "WAIT", {"hand_not_offered": 0.9, "grasp_set_in_hand": 13.8})
    assert wait_cause(r) == "grasp_set_in_hand"
    assert wait_cause(_record(2, "timeout", "APPROACH", {"settling": 1.0})) is None
    assert wait_cause(_record(3, "success", "HOLD", {"settling": 1.0})) is None
    assert wait_cause({"outcome": "timeout", "final_phase": "WAIT"}) is None  # older records


def test_the_table_names_the_causes_of_timeouts_in_wait() -> None:
    records = [
        _record(1, "timeout", "WAIT", {"grasp_set_in_hand": 13.8, "hand_not_offered": 0.9}),
        _record(2, "timeout", "WAIT", {"grasp_set_in_hand": 12.0}),
        _record(3, "timeout", "WAIT", {"target_too_small": 9.0, "settling": 1.0}),
        _record(4, "timeout", "APPROACH", {"settling": 1.0}),
        _record(5, "success", "HOLD", {"settling": 1.0}),
    ]
    (s,) = summarize(records)
    assert s.timeout_waits == {"grasp_set_in_hand": 2, "target_too_small": 1}
    row = format_table([s]).splitlines()[-1]
    assert "timeout 4 (in WAIT: grasp_set_in_hand 2, target_too_small 1)" in row
    (ok,) = summarize([records[-1]])
    assert ok.timeout_waits == {} and "in WAIT" not in format_table([ok])


def test_the_table_gives_each_scenarios_peak_speed_near_the_person() -> None:
    """The eval table's speed column: the largest robot point speed within 30 cm of the person
    over the scenario's episodes (an episode that never came near has none)."""
    records = [_record(k, "success", "HOLD", {}) for k in range(3)]
    for r, v in zip(records, (0.18, 0.23, None), strict=True):
        r["peak_speed_within_30cm_m_s"] = v
    (s,) = summarize(records)
    assert s.peak_speed_within_30cm_m_s == 0.23
    table = format_table([s])
    header, _, row = table.splitlines()
    col = header.split(" | ").index("peak speed within 30 cm [m/s]")
    assert row.split(" | ")[col] == "0.23"
    (old,) = summarize([_record(9, "success", "HOLD", {})])  # records without the figure
    assert old.peak_speed_within_30cm_m_s is None
