"""The contact force at the estimated location (:mod:`ccrobot.estimation.located_force`) and
the axial tension error's level from the no-contact frames
(:mod:`ccrobot.estimation.axial_level`)."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.estimation.axial_level import AxialLevel
from ccrobot.estimation.located_force import force_at_location, lagrange_weights, spread_about


def _quadratic(s):
    """A force (B, 3) [N] quadratic in s [m] on each component (on z about 28 mN per mm at
    20 mm: a side contact's axial force as the moments' lever sees it)."""
    s = np.asarray(s, float)
    return np.column_stack([0.1 + 2.0 * s, -0.05 + 30.0 * s**2, 0.2 + 40.0 * s - 300.0 * s**2])


def test_lagrange_weights_reproduce_a_quadratic_and_sum_to_one():
    s = np.array([0.010, 0.0113, 0.0131])  # m, unequal steps
    for x in (0.010, 0.0121, 0.0131, 0.0105):
        w = lagrange_weights(s, x)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)
        assert w @ _quadratic(s) == pytest.approx(_quadratic([x])[0], abs=1e-12)
    assert lagrange_weights(s, s[1]) == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)


def test_the_force_at_the_vertex_is_interpolated_not_the_nearest_candidates():
    """Three window candidates 0.5 mm apart, the vertex 0.3 mm from the middle one: the
    force there is the quadratic's (exact for a quadratic F(s)), 8 mN (on z) from the
    middle candidate's; the gain likewise (gain @ wrench = force stays true)."""
    s = np.array([0.0195, 0.0200, 0.0205])
    F = _quadratic(s)
    rng = np.random.default_rng(3)
    wc = rng.standard_normal(6)
    gain = rng.standard_normal((3, 3, 6))
    gain[:, :, 0] += (F - np.einsum("bkl,l->bk", gain, wc)) / wc[0]  # gain_b @ wc = F_b
    x = 0.0203
    Fx, Gx = force_at_location(s, F, gain, np.ones(3, bool), 1, x)
    assert Fx == pytest.approx(_quadratic([x])[0], abs=1e-12)  # N
    assert np.linalg.norm(Fx - F[1]) > 7e-3  # N: the offset the nearest candidate keeps
    assert Gx @ wc == pytest.approx(Fx, abs=1e-12)


def test_force_at_location_neighbours_order_and_fallbacks():
    """Candidates in any order (a window with the end face appended, a grid with gaps):
    the nearest converged neighbour on each side; the candidate's own force (and gain)
    when x is on it, outside its neighbours, or a side has none."""
    s = np.array([0.020, 0.019, 0.021, 0.042, 0.0185])
    F = _quadratic(s)
    ok = np.array([True, False, True, True, True])  # the left neighbour did not converge
    x = 0.0197
    Fx, G = force_at_location(s, F, None, ok, 0, x)
    w = lagrange_weights(np.array([0.0185, 0.020, 0.021]), x)
    assert G is None
    assert Fx == pytest.approx(w @ F[[4, 0, 2]], abs=1e-15)
    assert Fx == pytest.approx(_quadratic([x])[0], abs=1e-12)
    for x_off in (0.020, 0.0225, 0.018):  # on the candidate; beyond the neighbours
        assert np.array_equal(force_at_location(s, F, None, ok, 0, x_off)[0], F[0])
    edge = np.array([True, False, True, True, False])  # no converged candidate left of 0
    assert np.array_equal(force_at_location(s, F, None, edge, 0, 0.0197)[0], F[0])
    assert np.array_equal(force_at_location(s, F, None, ok, 0, float("nan"))[0], F[0])


def test_axial_level_is_the_no_contact_frames_variance_ratio_clipped():
    """Monte Carlo: axial forces of sd 0.7 x the model's, one every 10 ms: the scale
    (``margin`` 1) is their mean chi^2 over the last 5 s (500 frames: 0.49, sd 0.49 x
    sqrt(2 / 500) = 0.031; within 4 sd), 1 before 32 frames; frames older than the span
    leave the mean; the default margin triples it; a level above the model's stays 1, one
    far below it stops at ``lowest``; non-finite or non-positive variances are left out."""
    rng = np.random.default_rng(7)
    v = 4e-4  # N^2, the model's variance (20 mN)
    lv = AxialLevel(margin=1.0)
    t = 0.0
    for _ in range(31):
        t += 0.01
        lv.add(t, 20.0 * 0.02 * rng.standard_normal(), v)  # loud, but too few to count
        assert lv.scale == 1.0
    for _ in range(1000):
        t += 0.01
        lv.add(t, 0.7 * 0.02 * rng.standard_normal(), v)
    assert len(lv._z2) == 501  # the frames of the last 5 s (both ends in)
    assert abs(lv.scale - 0.49) < 4 * 0.031, lv.scale
    assert lv.scale == pytest.approx(np.mean(lv._z2), rel=1e-9)
    n = len(lv._z2)
    lv.add(t, float("nan"), v)
    lv.add(t, 0.01, 0.0)
    lv.add(t, 0.01, float("inf"))
    assert len(lv._z2) == n
    wide = AxialLevel()  # the default margin: three times the free frames' level
    for k, z2 in enumerate(lv._z2):
        wide.add(0.01 * k, float(np.sqrt(0.5 * z2 * v)), v)  # (half of it: not clipped)
    assert wide.scale == pytest.approx(min(3.0 * 0.5 * lv.scale, 1.0), rel=1e-9)
    assert wide.scale < 1.0
    loud, quiet = AxialLevel(), AxialLevel(lowest=0.25)
    for k in range(64):
        loud.add(0.01 * k, 2.0 * 0.02 * rng.standard_normal(), v)
        quiet.add(0.01 * k, 0.1 * 0.02 * rng.standard_normal(), v)
    assert loud.scale == 1.0 and quiet.scale == 0.25
    lv.reset()
    assert lv.scale == 1.0 and not lv._z2


def test_axial_level_scales_the_axial_row_and_column_only():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((6, 6))
    cov = A @ A.T + 0.1 * np.eye(6)
    lv = AxialLevel(min_frames=4, margin=1.0)
    assert lv.scaled(cov) is cov  # scale 1: untouched
    for k in range(4):
        lv.add(0.01 * k, 0.5, 1.0)
    assert lv.scale == 0.25
    out = lv.scaled(cov)
    assert out[2, 2] == pytest.approx(0.25 * cov[2, 2])
    assert out[2, 4] == pytest.approx(0.5 * cov[2, 4]) and out[4, 2] == out[2, 4]
    keep = [0, 1, 3, 4, 5]
    assert np.array_equal(out[np.ix_(keep, keep)], cov[np.ix_(keep, keep)])
    assert np.all(np.linalg.eigvalsh(out) > 0)


@pytest.mark.parametrize(
    "kw, match",
    [({"lowest": 0.0}, "lowest"), ({"lowest": 1.5}, "lowest"), ({"min_frames": 0}, "min_frames"),
     ({"min_frames": 2.5}, "min_frames"), ({"span": 0.0}, "span"), ({"margin": 0.5}, "margin")],
)  # fmt: skip
def test_axial_level_refuses_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        AxialLevel(**kw)


def test_spread_about_another_force_is_the_brute_force_spread():
    """Five candidates' forces with weights: the spread about candidate 1's force plus its
    own covariance, recentred (:func:`spread_about`) on a force 6 mN away, equals the
    spread written out about that force (to 1e-12 relative), stays positive semi-definite,
    and recentring on the reference itself changes nothing."""
    rng = np.random.default_rng(11)
    F = 0.2 + 0.01 * rng.standard_normal((5, 3))  # N
    w = rng.random(5)
    w /= w.sum()
    own = np.diag([1e-6, 2e-6, 4e-5])  # N^2, candidate 1's GLS covariance
    d = F - F[1]
    C = own + np.einsum("b,bi,bj->ij", w, d, d)
    m = F[1] + np.array([0.002, -0.001, 0.0056])  # N, the force reported
    brute = own + np.einsum("b,bi,bj->ij", w, F - m, F - m)
    out = spread_about(C, w, d, m - F[1])
    np.testing.assert_allclose(out, brute, rtol=1e-12, atol=1e-20)
    assert np.all(np.linalg.eigvalsh(out - own) > -1e-15)
    np.testing.assert_allclose(spread_about(C, w, d, np.zeros(3)), C, rtol=1e-15, atol=0)


def test_force_over_candidates_about_the_reported_force():
    """``force_over_candidates(..., about=F)``: the force F and the spread about it, an
    unconverged candidate (NaN force) left out; ``about`` equal to the candidate's own
    force gives the plain result bit for bit."""
    from ccrobot.estimation.candidates import force_over_candidates
    from ccrobot.estimation.locate import Scores

    cost = np.array([1.0, 0.0, 3.0, 0.5])
    F = np.array([[0.10, 0.0, 0.02], [0.10, 0.0, 0.0], [0.11, 0.0, -0.03], [np.nan] * 3])
    C = np.stack([np.eye(3) * v for v in (1e-6, 2e-6, 3e-6, 4e-6)])
    ok = np.array([True, True, True, False])
    sc = Scores(cost, cost, F, C, np.zeros((4, 3)), np.zeros((4, 3, 3)), ok)
    m = np.array([0.101, 0.0, 0.004])
    Fm, Cm = force_over_candidates(sc, 1, 1.5, about=m)
    w = np.exp(-0.5 * cost[:3] / 1.5)
    w /= w.sum()
    brute = C[1] + np.einsum("b,bi,bj->ij", w, F[:3] - m, F[:3] - m)
    np.testing.assert_array_equal(Fm, m)
    np.testing.assert_allclose(Cm, brute, rtol=1e-12, atol=1e-20)
    plain = force_over_candidates(sc, 1, 1.5)
    same = force_over_candidates(sc, 1, 1.5, about=F[1].copy())
    np.testing.assert_array_equal(same[1], plain[1])
