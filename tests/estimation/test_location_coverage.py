"""The location interval's width against the errors it must cover: the friction's lever on the
tube's surface (``NoiseModel.position_std``'s ``turn`` / ``radius`` term, against a Monte
Carlo of the surface point's moment) and the re-tared moments' noise as the no-contact frames
measure it (``MomentRetare.measured``), a Monte Carlo of the estimator's interval coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.estimation import EstimateStatus
from ccrobot.estimation.noise import NoiseModel, bend_turn
from ccrobot.estimation.retare import MomentRetare
from normal_contact import LOAD, tared_press
from normal_contact import frame as _frame


@pytest.mark.parametrize("turn", [0.02, 0.5])
def test_friction_lever_is_the_surface_points_moment(turn):
    """A side contact's force F = F_n (-n) + F_t t acts on the surface point r + R n, R the
    tube's radius: its moment about the base differs from the backbone point's by
    R n x F = R F_t (n x t), across the force, as a backbone error R F_t / F_n along t
    would move it. With t . F / |F| uniform over +-min(cone, turn) (a sticking probe keeps
    its push while the surface turns by ``turn``; at most the cone's edge), the moment
    error's spread per newton over 200k draws is position_std's friction term,
    R min(cone, turn) / sqrt(3), within 1 %, and 0 without the radius."""
    nz = NoiseModel(position_model=0.0, position_model_rel=0.0, position_bend_rel=0.0)
    R = 1.75e-3
    bound = min(nz.tangential_cone(), turn)
    rng = np.random.default_rng(3)
    sin_phi = rng.uniform(-bound, bound, 200_000)
    t = np.array([0.0, 0.0, 1.0])
    n = np.array([math.cos(0.7), math.sin(0.7), 0.0])
    F = np.outer(-np.sqrt(1.0 - sin_phi**2), n) + np.outer(sin_phi, t)  # |F| = 1 N
    dM = np.cross(R * n, F)  # the surface point's moment less the backbone point's
    assert np.allclose(np.einsum("bi,bi->b", dM, F), 0.0, atol=1e-15)  # across the force
    u = np.cross(n, t)
    assert np.allclose(dM, (R * sin_phi)[:, None] * u, atol=1e-15)
    want = float(nz.position_std(np.array([0.02]), 0.0, np.array([turn]), R)[0])
    assert float(np.std(dM @ u)) == pytest.approx(want, rel=0.01)  # m (per N)
    assert want == pytest.approx(R * bound / math.sqrt(3.0), rel=1e-12)
    assert nz.position_std(np.array([0.02]), 0.0, np.array([turn]))[0] == 0.0  # no radius
    # the cone's edge bounds it; no cone (the Gaussian prior), no lever
    cone_edge = nz.position_std(np.array([0.02]), 0.0, np.array([5.0]), R)[0]
    assert cone_edge == pytest.approx(R * nz.tangential_cone() / math.sqrt(3.0), rel=1e-12)
    flat = NoiseModel(position_model=0.0, position_bend_rel=0.0, friction_coefficient=0.0)
    assert flat.position_std(np.array([0.02]), 0.0, np.array([turn]), R)[0] == 0.0


def test_bend_turn_sums_the_proximal_notches_angles():
    """The turn at s is sum |theta_j| over the notches proximal to s: k s for a uniform bend
    at the notch boundaries, 0 on the base ring and for a straight robot; a distal notch or a
    sign slip moves it."""
    L, N = 0.04, 40
    k = math.radians(60.0) / L
    h = L / N
    mid = (np.arange(N) + 0.5) * h
    theta = np.full((1, N), k * h)
    for m in (1, 9, 40):
        assert bend_turn(np.array([m * h]), theta, mid)[0] == pytest.approx(k * m * h, rel=1e-12)
    mid3 = np.array([1e-3, 3e-3, 5e-3])
    th = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]])
    got = bend_turn(np.array([4e-3, 4e-3]), th, mid3)
    assert got[0] == 0.0 and got[1] == pytest.approx(0.3, abs=1e-15)
    assert bend_turn(np.array([0.0]), th[1:], mid3)[0] == 0.0


def _coverage(dual, retare, q, rng):
    """(coverage, median width [m]) of the 95 % location interval of a normal 0.25 N contact
    at 8 mm on the bent robot over 150 frames whose F/T torques carry white noise of sqrt(q)
    times the noise model's (the model's own static shapes, no other error); 80 no-contact
    frames with that noise before it. ``retare``: the estimator's moment re-tare."""
    sd_m = 3e-5  # N m, the model's torque noise per sample (the interval's main term here)
    nz = NoiseModel(ft_torque=sd_m, ft_force=2e-4, ft_drift_force=0.0, ft_drift_torque=0.0,
                    tension_floor=1e-5, tension_rel=0.0, tension_common=0.0,
                    friction_coefficient=0.0, position_model=1e-6, position_bend_rel=0.0)  # fmt: skip
    s = 8e-3
    est, bent, hit, u0, u1 = tared_press(dual, nz, s, retare)

    def noisy(w):
        return (
            np.asarray(w, float) + np.r_[np.zeros(3), math.sqrt(q) * sd_m * rng.standard_normal(3)]
        )

    for k in range(80):
        e = est.update(_frame(0.01 + 1e-3 * k, LOAD, noisy(bent.sensed_wrench), u0))
        assert e.valid and not e.contact
    inside, width = [], []
    for k in range(150):
        e = est.update(_frame(0.1 + 1e-3 * k, LOAD, noisy(hit.sensed_wrench), u1))
        if e.status == EstimateStatus.OK:
            inside.append(e.s_low <= s <= e.s_high)
            width.append(e.s_high - e.s_low)
    assert len(inside) >= 140
    return float(np.mean(inside)), float(np.median(width)), est.moment_retare.scale


def test_the_location_interval_covers_at_the_measured_moment_noise(dual):
    """The F/T's torques carry 0.35 of the model's noise variance (a noise model that keeps a
    slow part the re-tare takes off): the no-contact frames measure that (scale 0.22-0.5),
    and the 95 % interval of a contact at 8 mm, whose width there is the moments' noise,
    covers 0.88-0.985 of 150 frames with it (0.93-0.97 over three seeds). With the model's
    noise kept for the location (``MomentRetare(scale_min=10**6)``: never measured) the
    interval is sqrt(1 / scale) wider and covers at least 0.99: the over-wide interval
    the measured noise removes."""
    q = 0.35
    cov, width, scale = _coverage(dual, MomentRetare(), q, np.random.default_rng(7))
    old_cov, old_width, old_scale = _coverage(
        dual, MomentRetare(scale_min=10**6), q, np.random.default_rng(7)
    )
    assert 0.22 <= scale <= 0.5 and old_scale == 1.0, (scale, old_scale)
    assert 0.88 <= cov <= 0.985, (cov, width)
    assert old_cov >= 0.99, (old_cov, old_width)
    assert width / old_width == pytest.approx(math.sqrt(scale), rel=0.15), (width, old_width)
