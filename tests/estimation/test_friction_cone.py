"""The friction-cone prior of a side contact's tangential force: its posterior against
quadrature, its limits, and the weighted score's cone candidates (compiled = reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import NoiseModel
from ccrobot.estimation.friction_cone import cone_posterior
from ccrobot.estimation.locate import weighted_scores, weighted_scores_reference
from ccrobot.statics import Contact, model_arrays


def _quadrature(m, v, c, g, n=400001):
    """Posterior mean, variance and -2 log p(m) of tau ~ U[-c, c] * N(0, g^2) seen as
    N(m, v), by brute-force quadrature on a fine grid (the second method)."""
    from math import erf

    lo, hi = -c - 12 * g - 12 * math.sqrt(v), c + 12 * g + 12 * math.sqrt(v)
    t = np.linspace(lo, hi, n)
    cdf = np.vectorize(lambda x: 0.5 * (1 + erf(x / math.sqrt(2))))
    prior = (cdf((c - t) / g) - cdf((-c - t) / g)) / (2 * c)
    like = np.exp(-0.5 * (m - t) ** 2 / v) / math.sqrt(2 * math.pi * v)
    w = prior * like
    Z = np.trapezoid(w, t)
    mean = np.trapezoid(w * t, t) / Z
    return mean, np.trapezoid(w * (t - mean) ** 2, t) / Z, -2 * math.log(Z)


@pytest.mark.parametrize(
    "m, v, c, g",
    [
        (0.03, 0.02**2, 0.05, 0.01),  # inside the cone, the data about as wide as it
        (0.2, 0.02**2, 0.05, 0.01),  # 7 sigma beyond its edge
        (-0.1, 0.03**2, 0.02, 0.005),  # beyond the other edge, a narrow cone
        (0.001, 0.005**2, 0.08, 0.003),  # precise data deep inside
    ],
)
def test_cone_posterior_is_the_quadrature(m, v, c, g):
    mean, var, nll2, slope, chi = cone_posterior(m, v, c, g)
    qm, qv, qn = _quadrature(m, v, c, g)
    assert abs(mean - qm) < 1e-6 * max(c, 1e-3)  # N
    assert abs(var - qv) < 1e-5 * qv  # N^2
    assert abs(nll2 - qn) < 1e-5  # -2 log L
    h = 1e-7
    fd = (cone_posterior(m + h, v, c, g)[0] - cone_posterior(m - h, v, c, g)[0]) / (2 * h)
    assert abs(slope - fd) < 1e-5
    s2 = v + g * g
    assert chi == pytest.approx(max(abs(m) - c, 0.0) ** 2 / s2, rel=1e-12)


def test_cone_posterior_limits_and_symmetry():
    v, g = 0.02**2, 0.01
    s2 = v + g * g
    # no cone: the Gaussian prior N(0, g^2), the GLS with a tangent precision 1/g^2
    mean, var, nll2, slope, chi = cone_posterior(0.05, v, 0.0, g)
    assert mean == pytest.approx(0.05 * g * g / s2, rel=1e-12)
    assert var == pytest.approx(v * g * g / s2, rel=1e-12)
    assert nll2 == pytest.approx(0.05**2 / s2 + math.log(2 * math.pi * s2), rel=1e-12)
    assert slope == pytest.approx(g * g / s2) and chi == pytest.approx(0.05**2 / s2)
    # a cone narrower than the data tells apart tends to it continuously
    near = cone_posterior(0.05, v, 1e-5 * math.sqrt(s2), g)
    assert abs(near[0] - mean) < 1e-9 and abs(near[2] - nll2) < 1e-6
    # odd in m: the mean flips, the rest stays
    a, b = cone_posterior(0.07, v, 0.04, g), cone_posterior(-0.07, v, 0.04, g)
    assert a[0] == pytest.approx(-b[0], rel=1e-14) and a[1:] == pytest.approx(b[1:], rel=1e-14)
    # a wide cone leaves tau to the data: the mean is m, the cost the Occam factor
    w = cone_posterior(0.01, v, 5.0, 0.0)
    assert w[0] == pytest.approx(0.01, abs=1e-12) and w[1] == pytest.approx(v, rel=1e-9)
    assert w[2] == pytest.approx(2 * math.log(2 * 5.0), abs=1e-9)
    # far beyond the edge the mean is held at it (less the Mills ratio's asymptote)
    c, s = 0.02, math.sqrt(s2)
    for k in (30.0, 36.99, 37.01, 60.0):  # both sides of the tail branch at 37 s
        mean, var, nll2, slope, chi = cone_posterior(c + k * s, v, c, g)
        expect = (v * (c - s2 / (k * s)) + g * g * (c + k * s)) / s2
        assert mean == pytest.approx(expect, rel=2e-3)
        assert nll2 == pytest.approx(
            2 * math.log(2 * c) + k * k + math.log(2 * math.pi) + 2 * math.log(k), rel=1e-3
        )


def _case(dual, seed=3):
    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 9)
    T = np.array([2.0, 3.0, 1.0, 0.3, 0.3, 0.3, 0.3, 0.3])
    F = np.array([0.1, -0.2, 0.03])
    res = ccrobot.Solver(dual).solve(T, contacts=Contact(F, s=s, theta=0.4))
    rng = np.random.default_rng(seed)
    wc = rng.normal(size=6) * np.array([0.1, 0.1, 0.1, 1e-3, 1e-3, 1e-3])
    G = rng.normal(size=(6, 6)) * 1e-3
    cov = G @ G.T + np.diag([1e-5] * 3 + [1e-9] * 3)
    lm = rng.normal(size=8) * 1e-4
    lm[5] = np.nan  # a slack cable
    ls = np.full(8, 5e-5)
    tip = s >= m.length - 1e-6
    tstd = np.where(tip, np.inf, 0.0067)
    cone = np.where(tip, 0.0, 0.0375)  # 0.17 / sqrt(1 + 0.17^2) x 0.224 N
    return m, res, s, (m, res, s, wc, cov, F, 0.5e-3 + 0.01 * s, lm, ls, tstd), cone


def test_cone_candidates_compiled_equal_the_reference(dual):
    m, res, s, args, cone = _case(dual)
    a = weighted_scores(*args, 0.5, None, cone)
    b = weighted_scores_reference(*args, 0.5, None, cone)
    assert np.allclose(a.cost, b.cost, rtol=1e-9, atol=1e-9)
    assert np.allclose(a.chi2, b.chi2, rtol=1e-9, atol=1e-9) and np.all(a.chi2 >= 0)
    assert np.allclose(a.force, b.force, rtol=1e-9, atol=1e-12)  # N
    assert np.allclose(a.force_cov, b.force_cov, rtol=1e-9, atol=1e-15)  # N^2
    # the gain is the secant map: it gives the posterior force at this wrench
    wc = args[3]
    assert np.allclose(np.einsum("bij,j->bi", a.gain, wc), a.force, rtol=0, atol=1e-12)
    # the tip's end face (tangent free) is unchanged by the side's cone
    free = weighted_scores(*args)
    assert a.cost[-1] == free.cost[-1] and np.array_equal(a.force[-1], free.force[-1])


def test_cone_holds_the_tangential_force_inside_it(dual):
    """Against the data alone (tangent free): a tangential force the data puts far outside
    the cone is pulled to its edge; one well inside is left nearly as the data says (a
    Gaussian prior of the same spread pulls it toward zero)."""
    m, res, s, args, _ = _case(dual)
    free = weighted_scores(*args[:9], np.full(s.size, np.inf))
    tan = free.rotation[:, :, 2]
    m_t = np.einsum("bi,bi->b", tan, free.force)
    v_t = np.einsum("bi,bij,bj->b", tan, free.force_cov, tan)
    side = np.arange(s.size - 1)
    g = 0.0067
    s2 = v_t + g * g
    # beyond the edge (a fifth of |m|): E[tau] = (v E[u] + g^2 m) / s^2 with |E[u]| <= c
    c = 0.2 * np.abs(m_t)
    sc = weighted_scores(*args, 0.5, None, np.append(c[side], 0.0))
    got = np.einsum("bi,bi->b", tan, sc.force)[side]
    bound = c + g * g * np.abs(m_t) / s2
    assert np.all(np.abs(got) <= bound[side] + 1e-12) and np.all(got * m_t[side] > 0)
    gauss = weighted_scores(*args[:9], np.full(s.size, math.hypot(g, 0.1 * 0.224)))
    # deep inside (the edges 6 sigma away): the data's, not pulled toward zero
    c = np.abs(m_t) + 6 * np.sqrt(s2)
    sc = weighted_scores(*args, 0.5, None, np.append(c[side], 0.0))
    got = np.einsum("bi,bi->b", tan, sc.force)[side]
    assert np.all(np.abs(got - m_t[side]) < 1e-3 * np.sqrt(v_t[side]))  # N
    pulled = np.einsum("bi,bi->b", tan, gauss.force)[side]
    assert np.all(np.abs(pulled) < np.abs(m_t[side]))  # (the Gaussian prior's shrinkage)


def test_noise_model_cone():
    n = NoiseModel()
    assert n.tangential_cone() == pytest.approx(0.17 / math.sqrt(1 + 0.17**2))
    assert n.tangential_std() == n.tangent_model  # the friction is the cone's
    g = NoiseModel(friction_coefficient=0.0)
    assert g.tangential_cone() == 0.0
    assert g.tangential_std() == pytest.approx(math.hypot(0.03, 0.1))
    with pytest.raises(ValueError, match="friction_coefficient"):
        NoiseModel(friction_coefficient=-0.1)


def test_the_estimators_tangential_prior(dual):
    """Side candidates: the friction cone seen through the angle error; the end face: an
    isotropic direction (uniform over +-|F| along the axis); a known direction or no cone:
    as before (free end face, the side's Gaussian)."""
    from ccrobot.estimation import ContactEstimator

    est = ContactEstimator(dual)
    L = est.model.length
    s = np.array([0.2 * L, 0.9 * L, L])
    sd, c = est._tangential_prior(s, 0.3)
    mu = 0.17 / math.sqrt(1 + 0.17**2)
    np.testing.assert_allclose(sd, 0.03 * 0.3 + 1e-6, rtol=1e-12)  # N
    np.testing.assert_allclose(c, [mu * 0.3, mu * 0.3, 0.3], rtol=1e-12)  # N
    est.noise = NoiseModel(friction_coefficient=0.0)
    sd, c = est._tangential_prior(s, 0.3)
    np.testing.assert_allclose(sd[:2], math.hypot(0.03, 0.1) * 0.3 + 1e-6, rtol=1e-12)
    assert math.isinf(sd[2]) and not np.any(c)
    known = ContactEstimator(dual, load_direction=(0, -1, 0))
    sd, c = known._tangential_prior(s, 0.3)
    assert np.all(np.isinf(sd)) and not np.any(c)
