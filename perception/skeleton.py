"""Human arm model from the skeleton tracker (paper §3, §4.1 cue, §5 filter).

* :func:`forearm_capsule` – §3: a volume about the elbow→hand vector. The paper says
  "cylinder"; a capsule (cylinder with hemispherical caps) is used so the elbow and
  wrist ends are covered too and distance queries stay convex and cheap.
* :func:`hand_sphere` – departure: the paper leaves the hand out of the obstacle "to avoid
  over-constraining the planner"; here an optional sphere (on by default) centred a
  little beyond the hand along elbow→hand protects the fingers. The grasp lies on the
  board edge *away* from the hand, so the sphere does not block it.
* :func:`hand_offered` – §4.1 cue ("grab this" vs "mine!"), made exact:
  ``||hand − r|| < ||elbow − r||`` for the robot reference point ``r``.
* :func:`hand_length` – departure: the person's hand length estimated from the tracked
  elbow→hand segment by anthropometric proportions, so that the hand tolerances of the
  board choice scale with the person (an adult hand is 16–22 cm long).
* :class:`SkeletonFilter` – §5 lists skeleton noise ("a 4 cm forearm in the human's head")
  as the main failure and filtering as not done; here it is done: per-joint jump gating
  with hold-over, re-acquisition of a persistent jump, dropout hold-over and EMA smoothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.types import Capsule, Skeleton, Sphere

__all__ = [
    "SkeletonFilter",
    "forearm_capsule",
    "hand_length",
    "hand_offered",
    "hand_sphere",
    "is_degenerate",
]

#: Segment lengths as fractions of stature H, Drillis & Contini (1966) as tabulated in
#: Winter, *Biomechanics and Motor Control of Human Movement* (4th ed., 2009), Fig. 4.1:
#: forearm (elbow to wrist) 0.146 H, hand (wrist crease to the tip of the middle finger)
#: 0.108 H.
FOREARM_PER_STATURE = 0.146
HAND_PER_STATURE = 0.108
#: Where a skeleton tracker's hand point lies beyond the wrist, as a fraction of hand length:
#: the palm centre (Kinect v2's ``HandRight``/``HandLeft`` joint; the palm is about 0.55-0.6
#: of the hand's length, Buryanov & Kotiuk 2010, "Proportions of hand segments", Int. J.
#: Morphol. 28(3), so its centre is about 0.3 hand lengths beyond the wrist).
PALM_CENTRE_PER_HAND = 0.3
#: Hand length per metre of tracked elbow→hand segment: 0.108 / (0.146 + 0.3 × 0.108) = 0.605.
HAND_PER_TRACKED_FOREARM = HAND_PER_STATURE / (
    FOREARM_PER_STATURE + PALM_CENTRE_PER_HAND * HAND_PER_STATURE
)


def hand_length(
    elbow: np.ndarray,
    hand: np.ndarray,
    ratio: float = HAND_PER_TRACKED_FOREARM,
    bounds_m: tuple[float, float] = (0.15, 0.23),
) -> float:
    """The person's hand length [m] from the tracked ``elbow`` and ``hand`` points (3,) [m].

    ``ratio`` × |hand − elbow| (default :data:`HAND_PER_TRACKED_FOREARM`: the tracked
    segment is the forearm plus the wrist-to-palm-centre part of the hand), clipped to
    ``bounds_m`` (default 0.108 × stature 1.40–2.10 m: the adult range; a tracker's error
    in one frame does not make a child's or a giant's hand). NaN points give the lower bound.
    """
    v = np.asarray(hand, float) - np.asarray(elbow, float)
    length = math.sqrt(float(v @ v)) * ratio
    if not math.isfinite(length):
        return float(bounds_m[0])
    return float(min(max(length, bounds_m[0]), bounds_m[1]))


def forearm_capsule(elbow: np.ndarray, hand: np.ndarray, radius_m: float) -> Capsule:
    """Capsule from ``elbow`` (3,) [m] to ``hand`` (3,) [m] of radius ``radius_m`` [m]."""
    return Capsule(p0=elbow, p1=hand, radius_m=float(radius_m))


def hand_sphere(
    elbow: np.ndarray, hand: np.ndarray, radius_m: float, offset_m: float
) -> Sphere | None:
    """Sphere of ``radius_m`` [m] at ``hand + offset_m · unit(hand − elbow)``.

    Returns None when elbow and hand coincide (no direction).
    """
    v = np.asarray(hand, float) - np.asarray(elbow, float)
    n = math.sqrt(v @ v)
    if not n > 0.0:
        return None
    return Sphere(center=np.asarray(hand, float) + offset_m * v / n, radius_m=float(radius_m))


def hand_offered(elbow: np.ndarray, hand: np.ndarray, robot_reference: np.ndarray) -> bool:
    """Paper §4.1 cue: True when the hand is strictly closer to ``robot_reference`` than the
    elbow (all (3,) [m], world frame)."""
    r = np.asarray(robot_reference, float).tolist()
    return math.dist(np.asarray(hand, float).tolist(), r) < math.dist(
        np.asarray(elbow, float).tolist(), r
    )


def is_degenerate(elbow: np.ndarray, hand: np.ndarray, min_length_m: float) -> bool:
    """True when the forearm is shorter than ``min_length_m`` [m] (no usable direction)."""
    length = math.dist(np.asarray(hand, float).tolist(), np.asarray(elbow, float).tolist())
    return not length >= min_length_m


@dataclass
class _State:
    elbow: np.ndarray
    hand: np.ndarray
    stamp_s: float


class SkeletonFilter:
    """Outlier gate, dropout hold-over and EMA smoother for the elbow and hand.

    Rules, per :meth:`update` with a raw skeleton:

    * No accepted skeleton yet (or the last one is older than ``hold_s``): a tracked raw
      skeleton is accepted as is (nothing to compare with).
    * Dropout (any NaN joint): the last accepted skeleton is held over while
      ``stamp_s − last_stamp ≤ hold_s``; after that the output is None (NO_SKELETON).
    * Jump: if either joint moved more than ``max_jump_m`` from its last accepted value,
      the frame is rejected and the last accepted skeleton is held over. A jump that
      persists — each following raw frame within ``max_jump_m`` of the previous jumped
      one — is re-acquired on its ``max_burst_frames + 1``-th consecutive frame (bursts of
      up to ``max_burst_frames`` frames are rejected, a real fast move is not lost).
      Re-acquisition restarts the smoother at the new position.
    * Accepted frames are smoothed: ``s ← α·raw + (1 − α)·s`` with ``α = smoothing``
      (1 = no smoothing).
    * A stamp earlier than the last accepted one (a new stream) resets the filter.

    Args:
        max_jump_m: per-update gate on each joint's displacement [m].
        hold_s: longest hold-over of the last accepted skeleton [s].
        smoothing: EMA weight of the new sample, in (0, 1].
        max_burst_frames: longest outlier burst that is rejected [frames].
    """

    def __init__(
        self, max_jump_m: float, hold_s: float, smoothing: float, max_burst_frames: int
    ) -> None:
        self.max_jump_m = float(max_jump_m)
        self.hold_s = float(hold_s)
        self.smoothing = float(smoothing)
        self.max_burst_frames = int(max_burst_frames)
        self.reset()

    def reset(self) -> None:
        """Forget the accepted skeleton and any pending jump."""
        self._state: _State | None = None
        self._candidate: tuple[np.ndarray, np.ndarray] | None = None
        self._candidate_count = 0

    def _held(self, stamp_s: float) -> Skeleton | None:
        s = self._state
        if s is None or stamp_s - s.stamp_s > self.hold_s:
            return None
        return Skeleton(elbow=s.elbow, hand=s.hand, stamp_s=s.stamp_s)

    def _accept(self, raw: Skeleton, smooth: bool) -> Skeleton:
        s = self._state
        if smooth and s is not None:
            a = self.smoothing
            elbow = a * raw.elbow + (1.0 - a) * s.elbow
            hand = a * raw.hand + (1.0 - a) * s.hand
        else:
            elbow, hand = raw.elbow.copy(), raw.hand.copy()
        self._state = _State(elbow=elbow, hand=hand, stamp_s=raw.stamp_s)
        self._candidate, self._candidate_count = None, 0
        return Skeleton(elbow=elbow, hand=hand, stamp_s=raw.stamp_s)

    def update(self, raw: Skeleton) -> tuple[Skeleton | None, bool]:
        """Filter one raw skeleton.

        Returns:
            (skeleton to use or None, rejected) where ``rejected`` is True when the raw
            skeleton was not accepted this frame (dropout or outlier jump).
        """
        s = self._state
        if s is not None and raw.stamp_s < s.stamp_s:
            self.reset()
            s = None
        if not raw.tracked:
            return self._held(raw.stamp_s), True
        if s is None or raw.stamp_s - s.stamp_s > self.hold_s:
            return self._accept(raw, smooth=False), False
        elbow, hand = raw.elbow.tolist(), raw.hand.tolist()
        jump = max(math.dist(elbow, s.elbow.tolist()), math.dist(hand, s.hand.tolist()))
        if jump <= self.max_jump_m:
            return self._accept(raw, smooth=True), False
        c = self._candidate
        if (
            c is not None
            and max(math.dist(elbow, c[0].tolist()), math.dist(hand, c[1].tolist()))
            <= self.max_jump_m
        ):
            self._candidate_count += 1
        else:
            self._candidate_count = 1
        self._candidate = (raw.elbow, raw.hand)
        if self._candidate_count > self.max_burst_frames:
            return self._accept(raw, smooth=False), False
        return self._held(raw.stamp_s), True
