"""The compiled weighted score equals its numpy reference; the interval helpers."""

from __future__ import annotations

import numpy as np

import ccrobot
from ccrobot.estimation.locate import (
    interval_from_profile,
    parabola,
    weighted_scores,
    weighted_scores_reference,
)
from ccrobot.statics import Contact, model_arrays


def test_compiled_scores_equal_the_reference(dual):
    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 9)
    T = np.array([2.0, 3.0, 1.0, 0.3, 0.3, 0.3, 0.3, 0.3])
    F = np.array([0.1, -0.2, 0.03])
    res = ccrobot.Solver(dual).solve(T, contacts=Contact(F, s=s, theta=0.4))
    rng = np.random.default_rng(3)
    wc = rng.normal(size=6) * np.array([0.1, 0.1, 0.1, 1e-3, 1e-3, 1e-3])
    G = rng.normal(size=(6, 6)) * 1e-3
    cov = G @ G.T + np.diag([1e-5] * 3 + [1e-9] * 3)
    lm = rng.normal(size=8) * 1e-4
    lm[5] = np.nan  # a slack cable
    ls = np.full(8, 5e-5)
    tstd = np.where(s >= m.length - 1e-6, np.inf, 0.01)
    args = (m, res, s, wc, cov, F, 0.5e-3 + 0.01 * s, lm, ls, tstd)
    a, b = weighted_scores(*args), weighted_scores_reference(*args)
    assert np.allclose(a.cost, b.cost, rtol=1e-9, atol=1e-9)
    assert np.allclose(a.chi2, b.chi2, rtol=1e-9, atol=1e-9) and np.all(a.chi2 >= 0)
    assert np.allclose(a.force, b.force, rtol=1e-9, atol=1e-12)  # N
    assert np.allclose(a.force_cov, b.force_cov, rtol=1e-9, atol=1e-15)
    # the side candidates' force on the tube's surface, the end face's on its centre
    radius = np.where(s >= m.length - 1e-6, 0.0, 1.75e-3)
    a = weighted_scores(*args, 0.5, None, None, radius)
    b = weighted_scores_reference(*args, 0.5, None, None, radius)
    assert np.allclose(a.cost, b.cost, rtol=1e-9, atol=1e-9)
    assert np.allclose(a.force, b.force, rtol=1e-9, atol=1e-12)  # N
    assert np.array_equal(a.point, weighted_scores(*args).point)  # the backbone's points
    assert not np.allclose(a.cost, weighted_scores(*args).cost, rtol=1e-6)


def test_parabola_and_profile_interval():
    x = np.array([1.0, 2.0, 4.0])
    x0, a = parabola(x, 3.0 * (x - 2.5) ** 2 + 1.0)
    assert np.isclose(x0, 2.5) and np.isclose(a, 3.0)
    assert np.isnan(parabola(x, -(x**2))[0])
    g = np.linspace(0.0, 10.0, 11)
    lo, hi = interval_from_profile(g, (g - 5.0) ** 2, 5, 3.84)
    # the level is crossed between grid points 3 and 4 (6 and 7): linear interpolation
    assert abs(lo - (4 - (3.84 - 1) / 3)) < 1e-12
    assert abs(hi - (6 + (3.84 - 1) / 3)) < 1e-12


def test_compiled_frames_equal_the_reference(dual):
    """On rings, on beams, at the base and the tip: the compiled backbone frames are the
    numpy reference's, and the point is the one the model's contact moment uses (radius 0:
    M = r x F to 1e-6 N m at 0.18 N, the chord of a 0.7 mm beam)."""
    from ccrobot.estimation.geometry import backbone_frames, backbone_frames_reference

    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 57)
    T = np.array([1.5, 3.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    F = np.array([0.1, -0.15, 0.05])
    res = ccrobot.Solver(dual).solve(T, contacts=Contact(F, s=s, theta=0.0, radius=0.0))
    p, R = backbone_frames(m, res, s)
    p0, R0 = backbone_frames_reference(m, res, s)
    assert np.allclose(p, p0, atol=1e-15) and np.allclose(R, R0, atol=1e-12)
    assert np.allclose(np.einsum("bij,bkj->bik", R, R), np.eye(3), atol=1e-12)
    from ccrobot.estimation.geometry import cable_wrench_matrix
    from ccrobot.statics import cable_entry_directions

    W = cable_wrench_matrix(res, cable_entry_directions(dual))
    wc = res.sensed_wrench - T @ W.T
    assert np.allclose(wc[:, :3], F, atol=1e-12)  # N
    assert np.abs(wc[:, 3:] - np.cross(p, F)).max() < 2e-6  # N m
