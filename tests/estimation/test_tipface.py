"""The tip's end face beside the side (``ccrobot.estimation.tipface``): the end face's prior
mass against the side's density, the candidates' weights against an analytic two-hypothesis
posterior, and the mixture's moments against Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.estimation.noise import NoiseModel
from ccrobot.estimation.tipface import (
    end_face_mass,
    face_reach,
    hypothesis_weights,
    mixture,
    side_cells,
    with_face,
)
from ccrobot.statics import model_arrays


def test_the_end_face_weighs_its_area_against_the_sides_per_unit_length():
    """A prior uniform over a capped tube's surface: points drawn uniformly on it (side and
    end disc by area) fall on the end face as often as on R / 2 of side."""
    R, Lc = 1.75e-3, 40.3e-3
    assert end_face_mass(2 * R) == pytest.approx(0.875e-3, rel=1e-12)  # m
    rng = np.random.default_rng(3)
    n = 2_000_000
    on_face = rng.random(n) < math.pi * R**2 / (math.pi * R**2 + 2 * math.pi * R * Lc)
    s = rng.random(n) * Lc  # the side's points, uniform in arc length
    per_length = np.count_nonzero(~on_face & (s > Lc - 5e-3)) / 5e-3  # side points per m
    ratio = np.count_nonzero(on_face) / per_length  # m of side as likely as the end face
    assert ratio == pytest.approx(end_face_mass(2 * R), rel=0.01)  # (binomial: 0.3 %)


def test_side_cells():
    np.testing.assert_allclose(side_cells(np.array([1.0, 2.0, 3.0]), 10.0), [1, 1, 1])
    # uneven: half-way to each neighbour, the outer cells mirrored, the robot's ends bound
    np.testing.assert_allclose(side_cells(np.array([0.2, 1.0, 3.0]), 3.5), [0.6, 1.4, 1.5])
    np.testing.assert_allclose(side_cells(np.array([1.0, 3.0]), 3.5), [2.0, 1.5])
    assert side_cells(np.array([2.0]), 3.5).tolist() == [0.0]


@pytest.mark.parametrize("birge", [1.0, 2.5])
@pytest.mark.parametrize("face_cost", [-3.0, 0.0, 4.0])
def test_the_weights_are_the_two_hypotheses_posterior(face_cost, birge):
    """A side likelihood Gaussian in s (cost (s - s0)^2 / sigma^2) sampled at candidates
    a quarter sigma apart, the end face's cost beside it: the end face's share is
    l_f exp(-c_f / 2 r) / (l_f exp(-c_f / 2 r) + sqrt(2 pi r) sigma), r the tempering."""
    L, sig, s0 = 40e-3, 0.4e-3, 35e-3
    lf = end_face_mass(3.5e-3)
    side = np.arange(s0 - 8 * sig, s0 + 8 * sig + 1e-12, sig / 4)
    s = np.concatenate([side, [L]])[::-1]  # (any order)
    cost = np.concatenate([((side - s0) / sig) ** 2, [face_cost]])[::-1]
    w, w_face = hypothesis_weights(s, cost, np.ones(s.size, bool), birge, L - 1e-6, L, lf)
    face_mass = lf * math.exp(-0.5 * face_cost / birge)
    want = face_mass / (face_mass + math.sqrt(2 * math.pi * birge) * sig)
    assert w_face == pytest.approx(want, rel=1e-6)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert w[0] == pytest.approx(w_face, rel=1e-12)  # the end face is one candidate
    # the side's weights follow its likelihood: their mean is s0
    assert np.sum(w[1:] * s[1:]) / np.sum(w[1:]) == pytest.approx(s0, abs=1e-9)


def test_weights_without_a_face_or_with_unusable_candidates():
    s = np.array([10e-3, 11e-3, 12e-3])
    cost = np.array([2.0, 0.0, np.inf])
    w, w_face = hypothesis_weights(s, cost, np.array([True, True, True]), 1.0, 20e-3, 20e-3,
                                   1e-3)  # fmt: skip
    assert w_face == 0.0 and w[2] == 0.0
    assert w[0] / w[1] == pytest.approx(math.exp(-1.0), rel=1e-12)  # equal cells
    # an unconverged end face takes no weight
    s = np.array([18e-3, 19e-3, 20e-3])
    w, w_face = hypothesis_weights(s, np.array([1.0, 0.0, -5.0]), np.array([True, True, False]),
                                   1.0, 20e-3 - 1e-6, 20e-3, 1e-3)  # fmt: skip
    assert w_face == 0.0 and w[2] == 0.0


def test_the_mixtures_moments_against_monte_carlo():
    """Two Gaussian hypotheses (the side's force, the end face's) with weight w on the end
    face: the mixture's mean and covariance are those of draws from it."""
    rng = np.random.default_rng(7)
    Fs, Ff = np.array([0.10, -0.05, 0.02]), np.array([0.12, -0.02, 0.08])  # N
    A = rng.normal(size=(3, 3)) * 0.01
    B = rng.normal(size=(3, 3)) * 0.02
    Cs, Cf = A @ A.T + 1e-5 * np.eye(3), B @ B.T + 1e-5 * np.eye(3)  # N^2
    w = 0.3
    n = 400_000
    pick = rng.random(n) < w
    x = np.where(pick[:, None], rng.multivariate_normal(Ff, Cf, n),
                 rng.multivariate_normal(Fs, Cs, n))  # fmt: skip
    F, C = mixture(w, (Fs, Cs), (Ff, Cf))
    sd = np.sqrt(np.diag(C))
    np.testing.assert_allclose(F, x.mean(axis=0), atol=5 * float(sd.max()) / math.sqrt(n))
    np.testing.assert_allclose(
        C, np.cov(x.T), atol=5 * float(np.max(np.diag(C))) * math.sqrt(2 / n)
    )
    # the limits: one hypothesis alone
    F0, C0 = mixture(0.0, (Fs, Cs), (Ff, Cf))
    np.testing.assert_array_equal(F0, Fs)
    np.testing.assert_allclose(C0, Cs, rtol=0, atol=1e-18)
    F1, C1 = mixture(1.0, (Fs, Cs), (Ff, Cf))
    np.testing.assert_allclose(F1, Ff, rtol=0, atol=1e-15)
    np.testing.assert_allclose(C1, Cf, rtol=0, atol=1e-18)


def _scores(rng, s, wc):
    """Scores-like fields of candidates ``s``: GLS forces gain @ wc, covariances, costs."""
    from types import SimpleNamespace

    B = s.size
    gain = rng.normal(size=(B, 3, 6)) * 0.1
    A = rng.normal(size=(B, 3, 3)) * 0.01
    return SimpleNamespace(
        cost=rng.normal(size=B),
        converged=np.ones(B, dtype=bool),
        force=np.einsum("bij,j->bi", gain, wc),
        force_cov=np.einsum("bij,bkj->bik", A, A) + 1e-6 * np.eye(3),
        gain=gain,
    )


def test_side_or_face_is_the_mixture_of_the_best_side_and_the_face():
    from ccrobot.estimation._kernels import spread_covariance
    from ccrobot.estimation.tipface import side_or_face

    rng = np.random.default_rng(11)
    L = 40e-3
    s = np.array([37e-3, 38e-3, 39e-3, L])
    wc = rng.normal(size=6)
    sc = _scores(rng, s, wc)
    F, C, w_face, G = side_or_face(s, sc, 1.0, L - 1e-6, L, 0.875e-3)
    w, share = hypothesis_weights(s, sc.cost, sc.converged, 1.0, L - 1e-6, L, 0.875e-3)
    assert w_face == share
    b = int(np.argmin(sc.cost[:3]))
    Cs = np.empty((3, 3))
    spread_covariance(w[:3] / w[:3].sum(), np.array([1, 1, 1, 0], bool), sc.force, sc.force_cov,
                      b, Cs)  # fmt: skip
    F2, C2 = mixture(w_face, (sc.force[b], Cs), (sc.force[3], sc.force_cov[3]))
    np.testing.assert_allclose(F, F2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(C, C2, rtol=0, atol=1e-18)
    # the force-only path's gain gives the mixture's force from the same wrench
    np.testing.assert_allclose(G @ wc, F, rtol=0, atol=1e-14)
    # no end face, or one side candidate: not the mixture's case
    assert side_or_face(s[:3], _scores(rng, s[:3], wc), 1.0, L - 1e-6, L, 0.875e-3) is None
    assert side_or_face(s[2:], _scores(rng, s[2:], wc), 1.0, L - 1e-6, L, 0.875e-3) is None


def test_with_face_adds_the_end_face_within_reach():
    from types import SimpleNamespace

    L = 40e-3
    asked = []

    def score(s):
        asked.append(s.tolist())
        return [9], "window"

    cache = SimpleNamespace(arc_length=np.array([36e-3, 37e-3, 38e-3, L]),
                            window=lambda slots: ("window of", slots))  # fmt: skip
    est = (37e-3, 36.2e-3, 37.8e-3, 1, [0, 1, 2], "scores", 0.4e-3)
    out = with_face(est, score, cache, L - 1e-6, L, 2.7e-3)  # interval ends 2.2 mm short
    assert asked == [[L]] and out[4] == [0, 1, 2, 9] and out[5] == ("window of", [0, 1, 2, 9])
    assert out[:4] == est[:4] and out[6] == est[6]
    asked.clear()
    assert with_face(est, score, cache, L - 1e-6, L, 2.0e-3) is est and not asked  # beyond
    near = (39e-3, 38e-3, 39.5e-3, 1, [1, 2, 3], "scores", 0.4e-3)  # its window holds it
    assert with_face(near, score, cache, L - 1e-6, L, 2.7e-3) is near and not asked
    # the budget spent: as it was
    assert with_face(est, lambda s: None, cache, L - 1e-6, L, 2.7e-3) is est


def _beam_mid(robot) -> np.ndarray:
    m = model_arrays(robot)
    return 0.5 * (m.ring_start[:-1] + m.ring_length[:-1] + m.ring_start[1:])


def test_the_reach_is_the_radius_and_three_sigma_of_the_prior_at_the_tip(dual):
    """The reach is the tube's radius R plus three sigma of the position prior at the tip,
    in closed form for a robot bent evenly by 60 deg (every notch proximal of the tip:
    the lever sum_j |theta_j| (L - s_j), the turn 60 deg, the friction's lever R min(cone,
    turn) / sqrt(3)), for the defaults and for other priors: it follows the prior's
    fields, not a copy of their values."""
    mid = _beam_mid(dual)
    L, R = dual.length, dual.outer_diameter / 2
    theta = np.full(mid.size, math.radians(60.0) / mid.size)
    lever = float(np.sum(theta * (L - mid)))  # m rad
    assert lever > 15e-3
    for nz in (
        NoiseModel(),
        NoiseModel(position_model=0.3e-3, position_bend_rel=0.08),
        NoiseModel(position_model_rel=0.01, position_bend_rel=0.0),
    ):
        a, b, e = nz.position_model, nz.position_model_rel * L, nz.position_bend_rel * lever
        f = R * min(nz.tangential_cone(), math.radians(60.0))  # the friction's lever
        want = R + 3.0 * math.sqrt(a * a + b * b + e * e + f * f / 3.0)
        assert face_reach(dual, nz, theta, mid) == pytest.approx(want, rel=1e-12)
        assert face_reach(dual, nz, -theta, mid) == pytest.approx(want, rel=1e-12)  # |theta|
        assert face_reach(dual, nz) == pytest.approx(R + 3.0 * math.hypot(a, b), rel=1e-12)
    assert face_reach(dual, NoiseModel(), 0 * theta, mid) == face_reach(dual, NoiseModel())


def test_a_side_track_near_the_tip_scores_the_end_face_with_the_default_prior(dual):
    """With the default prior a side track whose interval ends 1.5 mm short of the tip
    scores the end face (the side's sites for an end-face load lie of the order of the
    tube's radius R = 1.75 mm proximal), straight or bent; one ending half-way between
    the straight robot's reach and the bent one's (60 deg, evenly) only where the bend
    widens the position prior at the tip."""
    from types import SimpleNamespace

    L, mid, nz = dual.length, _beam_mid(dual), NoiseModel()
    straight = np.zeros(mid.size)
    bent = np.full(mid.size, math.radians(60.0) / mid.size)
    r0, r1 = face_reach(dual, nz, straight, mid), face_reach(dual, nz, bent, mid)
    assert nz.position_bend_rel > 0 and r1 > r0 + 0.2e-3  # m
    asked = []

    def score(s):
        asked.append(s.tolist())
        return [9], "window"

    cache = SimpleNamespace(arc_length=np.array([L - 3e-3, L - 2e-3, L - 1e-3, L]),
                            window=lambda slots: ("window of", slots))  # fmt: skip
    near = (L - 1.9e-3, L - 2.3e-3, L - 1.5e-3, 1, [0, 1], "scores", 0.2e-3)
    short = 0.5 * (r0 + r1)  # m
    far = (L - short - 0.4e-3, L - short - 0.8e-3, L - short, 1, [0, 1], "scores", 0.2e-3)
    for theta, track, scored in (
        (straight, near, True),
        (bent, near, True),
        (straight, far, False),
        (bent, far, True),
    ):
        asked.clear()
        out = with_face(track, score, cache, L - 1e-6, L, face_reach(dual, nz, theta, mid))
        assert (asked == [[L]]) is scored and (out is track) is not scored, (theta[0], track[2])


def test_at_tip_scores_the_end_face_alone():
    """A load known to hang from the tip: the one candidate s = L, its interval [L, L];
    None when the budget cannot hold its solve or it did not converge."""
    from types import SimpleNamespace

    from ccrobot.estimation.tipface import at_tip

    L = 40e-3
    asked = []

    def score(s):
        asked.append(s.tolist())
        return [4], SimpleNamespace(converged=np.array([True]))

    x, lo, hi, i, slots, sc, sig = at_tip(score, L)
    assert asked == [[L]] and (x, lo, hi, i, slots, sig) == (L, L, L, 0, [4], 0.0)
    assert at_tip(lambda s: None, L) is None  # the budget spent

    def unconverged(s):
        return [4], SimpleNamespace(converged=np.array([False]))

    assert at_tip(unconverged, L) is None
