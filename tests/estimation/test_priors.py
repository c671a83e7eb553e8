"""The tracking's per-candidate priors in a few array operations
(:mod:`ccrobot.estimation.priors`) against the noise model's functions they stand for, bit for
bit; and the window's slice gather (:class:`ccrobot.estimation.candidates.Window`) against
numpy's gather by the slot list."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from ccrobot.estimation.candidates import CandidateCache, Window
from ccrobot.estimation.noise import NoiseModel, bend_lever, bend_turn
from ccrobot.estimation.priors import candidate_priors, tip_position_std, tip_weights
from ccrobot.estimation.tipface import face_reach

N, L = 24, 0.1
TIP = L - 1e-6
R = 1.75e-3


def _reference(nz, s, theta, touch, mid, force, free, surface_point):
    """The composition the tracking used: bend_lever, bend_turn, position_std and
    tangential_prior."""
    lever = bend_lever(s, theta, mid)
    turn = bend_turn(s, theta if touch is None else theta - touch, mid)
    if free:
        tangential = nz.tangential_prior(s >= TIP, force, turn)
    else:
        tangential = np.full(s.shape, np.inf), np.zeros(s.shape)
    if surface_point:
        return nz.position_std(s, lever), *tangential
    side = np.where(s >= TIP, 0.0, turn)
    return nz.position_std(s, lever, side, R), *tangential


NOISES = [
    NoiseModel(),
    NoiseModel(friction_coefficient=0.0),
    NoiseModel(position_bend_rel=0.37, position_model_rel=0.013, tangent_model=0.21),
]


@pytest.mark.parametrize("k", range(len(NOISES)))
def test_candidate_priors_equal_the_noise_models_functions_bit_for_bit(k):
    nz = NOISES[k]
    rng = np.random.default_rng(11 + k)
    mid = np.sort(rng.uniform(0.0, L, N))
    for trial in range(300):
        B = int(rng.integers(1, 9))
        s = rng.uniform(0.0, L, B)
        s[rng.random(B) < 0.3] = L  # the end face
        s[rng.random(B) < 0.1] = 0.0
        s[rng.random(B) < 0.1] = mid[int(rng.integers(N))]  # on a notch's mid
        # shapes of every size of bend (theta a strided view, as the solve's state[..., 2])
        state = rng.normal(size=(B, N, 3)) * 10.0 ** rng.uniform(-4, 0)
        if trial % 17 == 0:
            state[0, 3, 2] = np.nan  # an unconverged shape's NaN
        theta = state[..., 2]
        touch = None if trial % 3 == 0 else rng.normal(size=N) * 0.05
        force = float(10.0 ** rng.uniform(-3, 1))
        free, surface = trial % 5 != 0, trial % 7 == 0
        got = candidate_priors(nz, s, theta, touch, mid, TIP, force, R, free, surface)
        want = _reference(nz, s, theta, touch, mid, force, free, surface)
        for g, w in zip(got, want, strict=True):
            assert g.shape == (B,) and g.dtype == np.float64
            np.testing.assert_array_equal(g, w)  # (NaN where numpy gives NaN)
            assert np.all((g == w) | (np.isnan(g) & np.isnan(w)))


def test_tip_position_std_gives_face_reach_bit_for_bit():
    rng = np.random.default_rng(5)
    robot = SimpleNamespace(length=L, outer_diameter=2 * R)
    mid = np.sort(rng.uniform(0.0, L, N))
    w = tip_weights(L, mid)
    for k in range(200):
        nz = NOISES[k % len(NOISES)]
        state = rng.normal(size=(N, 3)) * 10.0 ** rng.uniform(-4, 0)
        theta = state[:, 2]  # (a strided view, as the kept shape's)
        want = face_reach(robot, nz, theta, mid)
        assert R + 3.0 * tip_position_std(nz, theta, L, w, R) == want


def test_candidate_priors_follow_the_noise_model_they_are_given():
    """A changed noise model changes the priors as the noise model's own functions do (no
    value of a model kept between calls)."""
    rng = np.random.default_rng(2)
    mid = np.sort(rng.uniform(0.0, L, N))
    s = np.array([0.02, 0.05, L])
    theta = rng.normal(size=(3, N)) * 0.05
    a = candidate_priors(NOISES[0], s, theta, None, mid, TIP, 0.3, R, True)
    nz = dataclasses.replace(NOISES[0], position_model=2 * NOISES[0].position_model)
    b = candidate_priors(nz, s, theta, None, mid, TIP, 0.3, R, True)
    assert np.all(b[0] > a[0])
    np.testing.assert_array_equal(b[0], _reference(nz, s, theta, None, mid, 0.3, True, False)[0])


def _filled_cache(rng, n):
    cache = CandidateCache()
    cache.clear(n)
    cache.n = n
    for name in ("cost", "chi2", "force", "force_cov", "point", "rotation", "gain"):
        a = getattr(cache, name)
        a[...] = rng.normal(size=a.shape)
    cache.converged[:] = rng.random(n) > 0.3
    return cache


@pytest.mark.parametrize("slots", [[0, 1, 2], [3, 4, 5, 6], [5], [2, 1, 0], [0, 2, 3], [4, 4],
                                   [1, 2, 3, 7], []])  # fmt: skip
def test_window_fields_equal_the_gather_by_the_slot_list_and_are_copies(slots):
    rng = np.random.default_rng(len(slots))
    cache = _filled_cache(rng, 8)
    win = Window(cache, list(slots))
    for name in ("cost", "chi2", "force", "force_cov", "point", "rotation", "converged", "gain"):
        src = getattr(cache, name)
        want = src[list(slots)]
        got = getattr(win, name)
        assert got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        assert not np.shares_memory(got, src)  # (a later batch's slots leave it as it is)
        assert getattr(win, name) is got  # (gathered once)
    with pytest.raises(AttributeError):
        win.not_a_field  # noqa: B018
