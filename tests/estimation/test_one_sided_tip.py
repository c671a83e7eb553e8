"""The tracking's one-sided interval at the tip (``WeightedTracking.one_sided_tip``) on a
score profile made by hand, not by the estimator: a track at the tip whose windows widen
there (h, 2 h, 4 h, each ending at the robot's end cut L) until the last one holds a minimum
whose interval closes proximally and not distally. That update ends at [lo, L]: the end cut
is the bound, the location the parabola's vertex in the last window (inside it), ``lo`` the
profile's linear crossing of the 95 % level. Off (the default): the track is lost ("moved")
and the caller re-acquires on the grid."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ccrobot.estimation.locate import parabola
from ccrobot.estimation.search import CHI2_95
from ccrobot.estimation.tracking import WeightedTracking

L = 40.3e-3  # the robot's length [m]
H = 1.0e-3  # the track's sigma: the first window's half-width [m]
M = L - H  # the profile's minimum [m]


def cost(s: np.ndarray) -> np.ndarray:
    """A chi^2 profile [-] with its minimum at M: A (M - s)^2 proximally (A H^2 = 0.2: the
    windows of half-width H and 2 H stay inside the 95 % level proximally, the one of 4 H
    crosses it) and B (s - M)^2 distally (B H^2 = 3: the tip L stays inside the level)."""
    d = (np.asarray(s, dtype=float) - M) / H
    return np.where(d < 0.0, 0.2 * d**2, 3.0 * d**2)


def _tracker(one_sided: bool, track=(M, H)):
    lost = []
    me = SimpleNamespace(
        _track=track,
        _tip_face=L - 1e-6,  # (the estimator's: the end face's candidate)
        lost_chi2=1e9,
        one_sided_tip=one_sided,
        _lost=lambda why: lost.append(why),
    )
    windows = []

    def score(s):
        windows.append(np.array(s, dtype=float))
        c = cost(s)
        sc = SimpleNamespace(cost=c, chi2=c - c.min(), converged=np.ones(len(s), dtype=bool))
        return list(range(len(s))), sc

    return me, score, windows, lost


def test_a_track_at_the_tip_ends_in_the_one_sided_interval_to_the_end_cut():
    me, score, windows, lost = _tracker(True)
    got = WeightedTracking._follow(me, score, 3, L, None)
    assert got is not None and not lost
    x, lo, hi, i, slots, sc, sig = got
    # the three windows, each ending at the tip (within round-off of L)
    assert [round(float(w[1] - w[0]) / H, 9) for w in windows] == [1.0, 2.0, 4.0]
    for w in windows:
        assert w[2] == pytest.approx(L, abs=1e-15)
    s = windows[-1]
    assert hi == L  # the end cut bounds the interval, not the location
    assert i == 1
    x0, a = parabola(s, cost(s))
    assert x == pytest.approx(min(max(x0, s[0]), s[2]), abs=1e-15)
    assert s[0] < x < L and hi > x  # the location inside, the interval reaching past it
    # lo: the linear crossing of the level between the last window's first two candidates
    c = cost(s) - cost(s)[1]
    t = (CHI2_95 - c[1]) / (c[0] - c[1])
    assert lo == pytest.approx(s[1] + t * (s[0] - s[1]), abs=1e-12)
    assert s[0] < lo < x
    # the sigma: at least the half-width the widening reached (4 H)
    assert sig == pytest.approx(max(np.sqrt(1.0 / a), s[2] - s[1]), rel=1e-12)
    assert sig >= 4 * H * (1 - 1e-12)


def test_without_the_one_sided_rule_the_same_track_is_lost():
    me, score, windows, lost = _tracker(False)
    assert WeightedTracking._follow(me, score, 3, L, None) is None
    assert lost == ["moved"] and len(windows) == 3


def test_a_minimum_closed_on_both_sides_keeps_its_own_interval():
    """A profile steep at the tip as well (the tip outside the level): the second window
    holds the interval, which ends before L; the one-sided rule does not apply."""
    me, score, windows, lost = _tracker(True)

    def steep(s):
        d = (np.asarray(s, dtype=float) - M) / H
        return np.where(d < 0.0, 2.0 * d**2, 30.0 * d**2)

    def score_steep(s):
        windows.append(np.array(s, dtype=float))
        c = steep(s)
        return list(range(len(s))), SimpleNamespace(
            cost=c, chi2=c - c.min(), converged=np.ones(len(s), dtype=bool)
        )

    x, lo, hi, i, *_ = WeightedTracking._follow(me, score_steep, 3, L, None)
    assert not lost and hi < L and lo < x < hi
