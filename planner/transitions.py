"""The handoff state machine as data: one table of (phase, guard, next phase, reason).

Each control cycle the controller runs the current phase (:mod:`planner.handoff`):

1. the phase's ``before_work`` rows, in table order;
2. if none fired, the phase's work (``HandoffMachine.work_<phase>``: set the goal pose, track
   the target), then its other rows, in table order.

The first row whose guard holds fires: its ``action`` runs, then the next phase is entered
(``HandoffMachine.enter_<phase>``, where one exists) with the row's reason. A row whose
``next`` is None holds the phase and ends the cycle's transitions (the phase's work is skipped).
A ``same_cycle`` row runs the next phase in the same cycle too, so the arm starts toward the
new goal at once. Guards and actions are named by ``HandoffMachine`` methods (``guard_<name>``,
``action_<name>``); a name that does not resolve fails at import.

``docs/state_machine.md`` draws this table (:func:`mermaid`) and lists what each guard and
action means (``planner.handoff.markdown``); a test keeps the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.types import Phase, Reason

__all__ = ["TRANSITIONS", "Transition", "mermaid", "rows_of"]


@dataclass(frozen=True)
class Transition:
    """One row of the table.

    Attributes:
        phase: the phase the row belongs to.
        guard: name of the condition (``HandoffMachine.guard_<guard>``).
        next: the phase entered when the guard holds; None holds ``phase`` this cycle.
        reason: the reason given for entering ``next`` (None with ``next`` None).
        action: what is done on the way (``HandoffMachine.action_<action>``), or None.
        before_work: checked before the phase's work (else after it).
        same_cycle: the next phase also runs this cycle.
    """

    phase: Phase
    guard: str
    next: Phase | None
    reason: Reason | None
    action: str | None = None
    before_work: bool = False
    same_cycle: bool = False


P, R, T = Phase, Reason, Transition

# fmt: off
TRANSITIONS: tuple[Transition, ...] = (
    T(P.WAIT,         "offer_ready",        P.APPROACH,     R.OFFER, same_cycle=True),
    T(P.APPROACH,     "hand_withheld",      P.BACK_OFF,     R.HAND_NOT_OFFERED, before_work=True),
    T(P.APPROACH,     "offer_stale",        P.BACK_OFF,     R.PERCEPTION_LOST, before_work=True),
    T(P.APPROACH,     "no_target",          P.BACK_OFF,     R.PERCEPTION_LOST, before_work=True),
    T(P.APPROACH,     "at_goal",            P.GRASP,        R.AT_PREGRASP, same_cycle=True),
    T(P.APPROACH,     "stalled_other_grasp", P.APPROACH,    R.OTHER_GRASP, "switch_grasp"),
    T(P.APPROACH,     "stalled",            P.BACK_OFF,     R.UNREACHABLE, "count_retry"),
    T(P.GRASP,        "hand_withheld",      P.BACK_OFF,     R.HAND_NOT_OFFERED),
    T(P.GRASP,        "skeleton_lost",      P.BACK_OFF,     R.PERCEPTION_LOST),
    T(P.GRASP,        "board_moved",        P.BACK_OFF,     R.WITHDRAWN),
    T(P.GRASP,        "hand_moving",        P.BACK_OFF,     R.HAND_MOVING),
    T(P.GRASP,        "fingers_in_the_way", P.BACK_OFF,     R.FINGERS_IN_THE_WAY, "switch_grasp"),
    T(P.GRASP,        "board_turned",       P.BACK_OFF,     R.BOARD_TURNED),
    T(P.GRASP,        "at_grasp",           P.CLOSE,        R.AT_GRASP),
    T(P.GRASP,        "stalled",            P.BACK_OFF,     R.UNREACHABLE, "count_retry"),
    T(P.CLOSE,        "hand_withheld",      P.BACK_OFF,     R.HAND_NOT_OFFERED),
    T(P.CLOSE,        "closed_on_nothing",  P.BACK_OFF,     R.MISSED, "note_miss"),
    T(P.CLOSE,        "gripper_blocked",    P.BACK_OFF,     R.BLOCKED, "switch_grasp"),
    T(P.CLOSE,        "gripper_stopped",    P.RELEASE_WAIT, R.GRIPPER_CLOSED),
    T(P.CLOSE,        "close_timed_out",    P.RELEASE_WAIT, R.CLOSE_TIMEOUT),
    T(P.RELEASE_WAIT, "hand_moved_away",    P.RETREAT,      R.RELEASED),
    T(P.RELEASE_WAIT, "hand_untracked",     P.RETREAT,      R.HAND_UNTRACKED),
    T(P.RELEASE_WAIT, "hand_withheld",      P.BACK_OFF,     R.HAND_NOT_OFFERED),
    T(P.RELEASE_WAIT, "release_timed_out",  P.BACK_OFF,     R.RELEASE_TIMEOUT, "reject_offer"),
    T(P.RETREAT,      "at_goal",            P.HOLD,         R.AT_HOLD),
    T(P.RETREAT,      "stalled",            P.HOLD,         R.UNREACHABLE, "stop_here"),
    T(P.BACK_OFF,     "gripper_opening",    None,           None, before_work=True),
    T(P.BACK_OFF,     "offer_ready_again",  P.APPROACH,     R.OFFER),
    T(P.BACK_OFF,     "at_ready",           P.WAIT,         R.AT_READY),
    T(P.BACK_OFF,     "ready_stalled",      P.WAIT,         R.UNREACHABLE),
)
# fmt: on

_ROWS: dict[Phase, tuple[tuple[Transition, ...], tuple[Transition, ...]]] = {
    phase: (
        tuple(t for t in TRANSITIONS if t.phase is phase and t.before_work),
        tuple(t for t in TRANSITIONS if t.phase is phase and not t.before_work),
    )
    for phase in Phase
}


def rows_of(phase: Phase) -> tuple[tuple[Transition, ...], tuple[Transition, ...]]:
    """The rows of ``phase``: (checked before its work, checked after), in table order."""
    return _ROWS[phase]


def mermaid() -> str:
    """The table as a Mermaid ``stateDiagram-v2`` (``docs/state_machine.md`` holds it).

    Each arrow is labelled ``n. guard / reason``: ``n`` is the order in which the phase
    checks its rows (``n*``: before the phase's work), the action follows in brackets, and
    ``⇒`` marks a row that runs the next phase in the same cycle. A row that holds its phase
    is a note on the phase.
    """
    lines = ["stateDiagram-v2", f"    [*] --> {Phase.WAIT.name}: {Reason.RESET}"]
    for phase in Phase:
        before, after = rows_of(phase)
        for n, t in enumerate((*before, *after), start=1):
            order = f"{n}*" if t.before_work else f"{n}"
            if t.next is None:
                lines.append(f"    note right of {phase.name}: {order}. holds while {t.guard}")
                continue
            label = f"{order}. {t.guard} / {t.reason}"
            if t.action:
                label += f" [{t.action}]"
            if t.same_cycle:
                label += " ⇒"
            lines.append(f"    {phase.name} --> {t.next.name}: {label}")
    return "\n".join(lines) + "\n"
