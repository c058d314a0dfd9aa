"""The board in an adult's hand (issue 17 on issue 18's board choice).

An adult pinches the board in the thumb–index web, at the palm's radial edge: its plane passes
4–5 cm from the palm centre the tracker reports, the palm is a flat face 9–12 cm long and the
middle, ring and little fingers curl under the board (``synth.make_adult_hand_scene``, scaled
from stature 1.50–1.95 m by Drillis & Contini's fractions). Fixed 4 cm hand tolerances reject
such a board as held by nobody and take the palm's face; tolerances scaled by the hand length
estimated from the tracked forearm (``perception.skeleton.hand_length``) give the board.
"""

from __future__ import annotations

import collections
import functools
import math
from collections.abc import Iterator

import numpy as np
import pytest
from synth import HandScene, angle_deg, make_adult_hand_scene

from perception import FiltersConfig, Perceiver, PerceptionConfig, PerceptionError, Status
from perception.segment import hand_tolerances
from perception.skeleton import (
    FOREARM_PER_STATURE,
    HAND_PER_STATURE,
    PALM_CENTRE_PER_HAND,
    hand_length,
)

CFG = PerceptionConfig(robot_reference=(0.0, 0.0, 0.0), filters=FiltersConfig(plane=False))
STATURES = (1.50, 1.72, 1.95)


@functools.lru_cache(maxsize=64)
def _scene(seed: int, stature: float, **scene) -> HandScene:
    """``make_adult_hand_scene``, each frame synthesised once for the two tests that read the
    same 20 frames per stature (scaled and fixed tolerances): synthesis, not perception, is
    most of their time. The depth is read-only, so neither test can change the other's frame."""
    sc = make_adult_hand_scene(seed, stature, left=seed % 3 == 2, **scene)
    sc.frame.depth_m.flags.writeable = False
    return sc


@pytest.fixture(scope="module", autouse=True)
def _drop_scenes() -> Iterator[None]:
    yield
    _scene.cache_clear()


@pytest.mark.parametrize("stature", [1.40, 1.50, 1.72, 1.95, 2.10])
def test_hand_length_matches_the_cited_proportions(stature: float) -> None:
    """Elbow to palm centre = forearm 0.146 H + 0.3 hand lengths (Winter 2009, Fig. 4.1):
    the estimate is the hand's 0.108 H."""
    tracked = (FOREARM_PER_STATURE + PALM_CENTRE_PER_HAND * HAND_PER_STATURE) * stature
    elbow = np.array([0.3, 0.8, 1.0])
    u = np.array([0.2, -1.0, -0.3]) / math.sqrt(1.13)
    assert hand_length(elbow, elbow + tracked * u) == pytest.approx(0.108 * stature, rel=1e-9)


def test_hand_length_is_clipped_to_adults() -> None:
    e = np.zeros(3)
    assert hand_length(e, np.array([0.0, 0.1, 0.0])) == 0.15  # a tracker glitch: 10 cm
    assert hand_length(e, np.array([0.0, 0.6, 0.0])) == 0.23
    assert hand_length(e, np.full(3, np.nan)) == 0.15
    assert hand_length(e, np.array([0.0, 0.3, 0.0]), bounds_m=(0.1, 0.3)) == pytest.approx(
        0.3 * 0.108 / (0.146 + 0.3 * 0.108)
    )


def test_hand_tolerances_grow_with_the_hand_only_when_asked() -> None:
    e, short, tall = np.zeros(3), np.array([0.0, 0.265, 0.0]), np.array([0.0, 0.345, 0.0])
    d_short, x_short = hand_tolerances(CFG, e, short)
    d_tall, x_tall = hand_tolerances(CFG, e, tall)
    assert d_short == pytest.approx(0.4 * hand_length(e, short))
    assert d_tall == pytest.approx(0.4 * hand_length(e, tall)) and d_tall > d_short > 0.06
    assert x_tall == pytest.approx(0.25 * hand_length(e, tall)) and x_tall > x_short
    fixed = CFG.replace(board=CFG.board.replace(hand_scaled_tolerances=False))
    assert hand_tolerances(fixed, e, tall) == (0.04, 0.04)
    assert hand_tolerances(CFG, None, None) == (0.04, 0.04)
    small = CFG.replace(board=CFG.board.replace(max_hand_distance_hands=0.1))
    assert hand_tolerances(small, e, short)[0] == 0.04  # the metre value is a floor


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_hand_distance_hands", -0.1),
        ("hand_exclusion_hands", math.nan),
        ("hand_scaled_tolerances", 1),
    ],
)
def test_new_fields_are_validated(field: str, value: object) -> None:
    with pytest.raises(PerceptionError, match=field):
        CFG.replace(board=CFG.board.replace(**{field: value}))


def _run(cfg: PerceptionConfig, stature: float, seeds: range, **scene):
    normal, grasp, misses = [], [], collections.Counter()
    for seed in seeds:
        sc = _scene(seed, stature, **scene)
        r = Perceiver(cfg).update(sc.frame, sc.skeleton)
        if not r.ok:
            misses[r.status.name] += 1
            continue
        assert r.grasp is not None and r.plane is not None and r.aoi is not None
        assert np.all(np.abs(r.grasp.position - r.aoi.center) <= r.aoi.half_size + 1e-12)
        normal.append(angle_deg(r.plane.normal, sc.board.normal))
        grasp.append(1e3 * float(np.linalg.norm(r.grasp.position - sc.true_grasp_point_in(r.aoi))))
    return np.array(normal), np.array(grasp), misses


@pytest.mark.parametrize("stature", STATURES)
def test_adult_hands_give_the_board(stature: float) -> None:
    """Every frame, left and right hands: normal p95 <= 1°, grasp p95 <= 5 mm (measured at
    1.50 / 1.72 / 1.95 m: normal p95 0.6 / 0.8 / 0.6°, grasp p95 3.0 / 3.0 / 2.4 mm)."""
    normal, grasp, misses = _run(CFG, stature, range(20))
    assert not misses, misses
    assert normal.max() < 3.0, normal  # never the palm's face
    assert np.percentile(normal, 95) <= 1.0
    assert np.percentile(grasp, 95) <= 5.0


@pytest.mark.parametrize("stature", STATURES)
def test_fixed_tolerances_miss_the_adult_board(stature: float) -> None:
    """The failure the scaled tolerances fix: with the fixed 4 cm ones nearly every frame is
    NOT_A_BOARD or takes the palm's face (measured: 19-20 of 20)."""
    fixed = CFG.replace(board=CFG.board.replace(hand_scaled_tolerances=False))
    normal, _, misses = _run(fixed, stature, range(20))
    wrong = sum(misses.values()) + int(np.sum(normal >= 3.0))
    assert wrong >= 16, (wrong, misses, normal)


@pytest.mark.parametrize("stature", [1.50, 1.95])
@pytest.mark.parametrize("below", [0.05, 0.08, 0.11, 0.15])
def test_adult_hand_above_the_bench_gives_the_board(stature: float, below: float) -> None:
    """The larger tolerances do not let the bench in: a bench top 5-15 cm below an adult's
    hand (and at least 1 cm below the fingers) is never taken (measured: 18-20 of 20 the
    board, the rest a status)."""
    normal, grasp, misses = _run(CFG, stature, range(20), bench_below_m=below)
    assert normal.size >= 17, misses
    assert normal.max() < 3.0, normal
    assert grasp.max() < 10.0, grasp
    assert set(misses) <= {Status.NO_PLANE.name, Status.NOT_A_BOARD.name}, misses
